"""PIQP (proximal interior point), dense and sparse, two-sided inequalities and bounds native."""

from __future__ import annotations

from typing import Any

import numpy as np
import piqp

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status
from solvers.sparse_pattern import PatternCache

_STATUS = {
    piqp.PIQP_SOLVED: Status.SOLVED,
    piqp.PIQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS,
    piqp.PIQP_PRIMAL_INFEASIBLE: Status.INFEASIBLE,
    piqp.PIQP_DUAL_INFEASIBLE: Status.UNBOUNDED,
}


class _Piqp(Backend):
    """Shared by the dense and sparse PIQP backends."""

    package = "piqp"
    sparse_mode: bool

    def _mat(self, qp: QP, name: str) -> Any:
        M = getattr(qp, name)
        if M is None:
            return None
        if self.sparse_mode:  # a fixed pattern (full for a dense source), refreshed in place
            return self._patterns.csc(name, M)
        return np.asfortranarray(qp.dense(name))

    def _data(self, qp: QP, fields: tuple[str, ...] | None = None) -> dict[str, Any]:
        every = fields is None
        d: dict[str, Any] = {}
        if every or "P" in fields:  # type: ignore[operator]
            d["P"] = self._mat(qp, "P")
        if every or "q" in fields:  # type: ignore[operator]
            d["c"] = qp.q
        if qp.A is not None:
            if every or "A" in fields:  # type: ignore[operator]
                d["A"] = self._mat(qp, "A")
            if every or "b" in fields:  # type: ignore[operator]
                d["b"] = qp.b
        if qp.G is not None:
            if every or "G" in fields:  # type: ignore[operator]
                d["G"] = self._mat(qp, "G")
            if every or "h" in fields:  # type: ignore[operator]
                d["h_u"] = qp.h
        if qp.has_bounds and (every or {"lb", "ub"}.intersection(fields)):  # type: ignore[arg-type]
            d["x_l"] = qp.lb
            d["x_u"] = qp.ub
        return d

    def _setup(self, qp: QP) -> None:
        self._patterns = PatternCache()
        self.solver = piqp.SparseSolver() if self.sparse_mode else piqp.DenseSolver()
        st = self.solver.settings
        st.verbose = False
        s = self.settings
        if not s.native:
            # absolute 100x tighter than the check, at least 1e-12 (at 1e-10, ``high``'s
            # check failed 2 of 3 sparse ConvexMpc answers); relative 300x: PIQP's dual
            # test is relative to its largest term, the check's to each variable's own (at
            # 100x, 22 of 3000 solo12 trot whole-body QPs missed in the forces, at 200x 1;
            # beyond 700x, test_solvers_scaling's diagonal QP is found 2.7e-4 off)
            st.eps_abs = s.solver_tolerances(0.01, floor=1e-12)[0]
            st.eps_rel = s.solver_tolerances(1 / 300, floor=1e-12)[1]
            st.max_iter = min(s.max_iter, 500)
        for k, v in self.options.items():
            setattr(st, k, v)
        self.solver.setup(**self._data(qp))

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        self.solver.update(**self._data(qp, changed))

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        status = _STATUS.get(self.solver.solve(), Status.NUMERICAL_ERROR)
        r = self.solver.result
        z = np.asarray(r.z_u) - np.asarray(r.z_l) if qp.G is not None else np.zeros(0)
        y = np.asarray(r.y) if qp.A is not None else np.zeros(0)
        z_box = np.asarray(r.z_bu) - np.asarray(r.z_bl) if qp.has_bounds else np.zeros(qp.n)
        return RawResult(np.array(r.x), np.concatenate([z, y]), z_box, status, int(r.info.iter))


class PiqpDenseBackend(_Piqp):
    """PIQP's dense solver."""

    name = "piqp"
    sparse_mode = False
    capabilities = Capabilities(dense=True, sparse=False, warm_start=False, update=True)


class PiqpSparseBackend(_Piqp):
    """PIQP's sparse solver."""

    name = "piqp_sparse"
    sparse_mode = True
    capabilities = Capabilities(dense=False, sparse=True, warm_start=False, update=True)
