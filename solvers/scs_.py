"""SCS (ADMM, conic, sparse): rows ``[A; G; I; -I]`` in a zero and a nonnegative cone."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scs

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status
from solvers.sparse_pattern import bound_rows, selector

_STATUS = {
    1: Status.SOLVED,
    2: Status.INACCURATE,
    -1: Status.UNBOUNDED,
    -6: Status.UNBOUNDED,
    -2: Status.INFEASIBLE,
    -7: Status.INFEASIBLE,
    -3: Status.NUMERICAL_ERROR,
    -4: Status.NUMERICAL_ERROR,
    -5: Status.NUMERICAL_ERROR,
}


class ScsBackend(Backend):
    """SCS's persistent solver: ``b`` and ``c`` are updated in place, warm-started from (x, y, s).

    Rows with infinite right-hand sides are left out; a change of which are finite,
    or of a matrix, sets SCS up again.
    """

    name = "scs"
    package = "scs"
    capabilities = Capabilities(dense=False, sparse=True, warm_start=True, update=True)

    def _options(self) -> dict[str, Any]:
        s = self.settings
        opts: dict[str, Any] = {"verbose": False}
        if not s.native:
            opts.update(eps_abs=s.eps_abs * 0.1, eps_rel=s.eps_rel * 0.1, max_iters=s.max_iter * 10)
        opts.update(self.options)
        return opts

    def _rows(self, qp: QP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = qp.h if qp.h is not None else np.zeros(0)
        return (np.flatnonzero(np.isfinite(h)), *bound_rows(qp.lb, qp.ub))

    def _rhs(self, qp: QP) -> np.ndarray:
        return np.concatenate(
            [
                qp.b if qp.b is not None else [],
                qp.h[self._ih] if qp.h is not None else [],
                qp.ub[self._iub],
                -qp.lb[self._ilb],
            ]
        )

    def _setup(self, qp: QP) -> None:
        n = qp.n
        self._ih, self._iub, self._ilb = self._rows(qp)
        blocks = []
        if qp.A is not None:
            blocks.append(sp.csc_matrix(qp.A))
        if qp.G is not None:
            blocks.append(sp.csc_matrix(qp.G)[self._ih])
        blocks += [selector(self._iub, n), selector(self._ilb, n, -1.0)]
        Acl = sp.csc_matrix(sp.vstack(blocks, format="csc"))
        data = {
            "P": sp.triu(sp.csc_matrix(qp.P), format="csc"),
            "A": Acl,
            "b": self._rhs(qp),
            "c": qp.q.copy(),
        }
        cone = {"z": qp.m_eq, "l": Acl.shape[0] - qp.m_eq}
        self.solver = scs.SCS(data, cone, **self._options())
        self._last: dict[str, np.ndarray] | None = None

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._require_qp()
        rows = self._rows(qp)
        same = all(
            np.array_equal(a, b)
            for a, b in zip(rows, (self._ih, self._iub, self._ilb), strict=True)
        )
        if not same or {"P", "G", "A"}.intersection(changed):
            self._setup(qp)
            return
        kw: dict[str, Any] = {}
        if "q" in changed:
            kw["c"] = qp.q
        if {"h", "b", "lb", "ub"}.intersection(changed):
            kw["b"] = self._rhs(qp)
        self.solver.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._require_qp()
        if warm_start and self._last is not None:
            sol = self.solver.solve(True, self._last["x"], self._last["y"], self._last["s"])
        else:
            sol = self.solver.solve(False)
        info = sol["info"]
        status = _STATUS.get(int(info["status_val"]), Status.NUMERICAL_ERROR)
        self._last = {k: sol[k] for k in ("x", "y", "s")} if status is Status.SOLVED else None
        y = np.asarray(sol["y"])
        me, nh, nu = qp.m_eq, len(self._ih), len(self._iub)
        duals = np.zeros(qp.m)
        duals[self._ih] = y[me : me + nh]
        duals[qp.m_ineq :] = y[:me]
        z_box = np.zeros(qp.n)
        z_box[self._iub] += y[me + nh : me + nh + nu]
        z_box[self._ilb] -= y[me + nh + nu :]
        return RawResult(np.array(sol["x"]), duals, z_box, status, int(info["iter"]))
