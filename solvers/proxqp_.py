"""ProxQP (proximal augmented Lagrangian), dense and sparse, with its update and warm start."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from proxsuite import proxqp

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status
from solvers.sparse_pattern import PatternCache

_STATUS = {
    proxqp.PROXQP_SOLVED: Status.SOLVED,
    proxqp.PROXQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS,
    proxqp.PROXQP_PRIMAL_INFEASIBLE: Status.INFEASIBLE,
    proxqp.PROXQP_DUAL_INFEASIBLE: Status.UNBOUNDED,
}
_OUTER = 1000  # outer iterations at most
_INNER = 50  # inner iterations per outer one at most
if hasattr(proxqp, "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE"):
    _STATUS[proxqp.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE] = Status.INFEASIBLE


class _Proxqp(Backend):
    """Shared by the dense and sparse ProxQP backends: inequalities ``l <= G x <= u``."""

    package = "proxsuite"
    sparse_mode: bool

    def _configure(self) -> None:
        s = self.settings
        st = self.solver.settings
        st.verbose = False
        if not s.native:
            # residuals absolute: judged at the whole QP's magnitude, a variable fixed at 0
            # (a lifted wheel) was left 6e-6 off its bound; the gap relative: absolute, a QP
            # with forces of hundreds of newtons never met it (3 million inner iterations)
            st.eps_abs = s.eps_abs * 0.1
            st.eps_rel = 0.0
            st.eps_duality_gap_abs = s.eps_abs * 0.1
            st.eps_duality_gap_rel = s.eps_rel * 0.1
            # its default 1e-4 called 10 (dense) and 25 (sparse) of 200 feasible force
            # QPs infeasible after a few iterations
            st.eps_primal_inf = st.eps_dual_inf = 1e-9
        # max_iter caps the outer (proximal) iterations only, and each runs up to
        # max_iter_in (default 1500) inner Newton steps: at max_iter 10,000 a force QP ran
        # 15 million iterations (233 s). Both capped: at most _OUTER * _INNER in all.
        st.max_iter = min(s.max_iter, _OUTER)
        st.max_iter_in = _INNER
        st.check_duality_gap = True
        for k, v in self.options.items():
            setattr(st, k, v)

    def _sparse(self, name: str, M: Any) -> sp.csc_matrix:
        """M in a pattern fixed at set-up (full for a dense source), refreshed in place."""
        return self._patterns.csc(name, M)

    def _ineq(self, qp: QP) -> tuple[Any, np.ndarray, np.ndarray]:
        """(C_in, l_in, u_in): G's rows, plus bounds as rows for the sparse solver."""
        l_in = np.full(qp.m_ineq, -np.inf)
        u_in = qp.h if qp.h is not None else np.zeros(0)
        if not self.sparse_mode:
            return (qp.dense("G") if qp.G is not None else np.zeros((0, qp.n))), l_in, u_in
        G = sp.csc_matrix(qp.G) if qp.G is not None else sp.csc_matrix((0, qp.n))
        if qp.has_bounds:
            l_in = np.concatenate([l_in, qp.lb])
            u_in = np.concatenate([u_in, qp.ub])
        if qp.G is not None and not qp.sparse:
            G = qp.dense("G")
            rows = np.vstack([G, np.eye(qp.n)]) if qp.has_bounds else G
            return self._sparse("C", rows), l_in, u_in
        if qp.has_bounds:
            G = sp.vstack([G, sp.identity(qp.n, format="csc")], format="csc")
        return self._sparse("C", G), l_in, u_in

    def _eq(self, qp: QP) -> Any:
        if qp.A is None:
            return sp.csc_matrix((0, qp.n)) if self.sparse_mode else np.zeros((0, qp.n))
        return self._sparse("A", qp.A) if self.sparse_mode else qp.dense("A")

    def _P(self, qp: QP) -> Any:
        return self._sparse("P", qp.P) if self.sparse_mode else qp.dense("P")

    def _box(self, qp: QP) -> dict[str, Any]:
        if self.sparse_mode or not qp.has_bounds:
            return {}
        return {"l_box": qp.lb, "u_box": qp.ub}

    def _setup(self, qp: QP) -> None:
        self._patterns = PatternCache()
        G, l_in, u_in = self._ineq(qp)
        n_in = G.shape[0]
        self._n_in = n_in
        if self.sparse_mode:
            self.solver = proxqp.sparse.QP(qp.n, qp.m_eq, n_in)
        else:
            self.solver = proxqp.dense.QP(qp.n, qp.m_eq, n_in, qp.has_bounds)
        self._configure()
        b = qp.b if qp.b is not None else np.zeros(0)
        self.solver.init(self._P(qp), qp.q, self._eq(qp), b, G, l_in, u_in, **self._box(qp))
        self._warm_mode = False

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        if {"P", "G", "A"}.intersection(changed):
            # proxsuite 0.8: update() (or init() again) of the matrices after a solve left
            # stale state: 26 of 200 force QPs updated in sequence failed, some running their
            # whole iteration budget (one stalled 233 s), where a new workspace solved all
            # but 2. A new workspace then (README findings).
            self._setup(qp)
            return
        kw: dict[str, Any] = {}
        if "q" in changed:
            kw["g"] = qp.q
        if "b" in changed:
            kw["b"] = qp.b
        if {"h", "lb", "ub"}.intersection(changed):
            _, l_in, u_in = self._ineq(qp)
            kw["l"] = l_in
            kw["u"] = u_in
            kw.update(self._box(qp))
        self.solver.update(**kw, update_preconditioner=False)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        if not warm_start and self._warm_mode:
            # proxsuite 0.8: switching to NO_INITIAL_GUESS after an update() that followed a
            # warm-started solve leaves stale iterates (measured: max_iter, wrong x); rebuild.
            self._setup(qp)
        self.solver.solve()
        r = self.solver.results
        status = _STATUS.get(r.info.status, Status.NUMERICAL_ERROR)
        # warm mode from here on, before the next update(): switched after an update that
        # ran in the initial-guess mode, the force QP's next solve took 1137 iterations
        # instead of 1, and 91,000 (1 s) at the high preset
        self.solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._warm_mode = True
        z = np.asarray(r.z)
        duals = np.concatenate([z[: qp.m_ineq], np.asarray(r.y)])
        z_box = z[qp.m_ineq : qp.m_ineq + qp.n] if qp.has_bounds else np.zeros(qp.n)
        return RawResult(np.array(r.x), duals, np.array(z_box), status, int(r.info.iter))


class ProxqpDenseBackend(_Proxqp):
    """ProxQP's dense solver, with box constraints native."""

    name = "proxqp"
    sparse_mode = False
    capabilities = Capabilities(dense=True, sparse=False, warm_start=True, update=True)


class ProxqpSparseBackend(_Proxqp):
    """ProxQP's sparse solver, bounds as identity rows."""

    name = "proxqp_sparse"
    sparse_mode = True
    capabilities = Capabilities(dense=False, sparse=True, warm_start=True, update=True)
