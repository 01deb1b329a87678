"""quadprog (Goldfarb-Idnani dual active set, dense); needs P positive definite; no warm start."""

from __future__ import annotations

import numpy as np
import quadprog

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.solution import Status


class QuadprogBackend(Backend):
    """quadprog's ``solve_qp``: constraints ``C'x >= b`` with the equalities first.

    The constraint matrix is preallocated at set-up with one column per equality,
    per variable fixed by ``lb == ub`` (an equality too), per finite inequality and per
    finite bound; updates refill it in place. A bound or ``h`` entry that changes
    between finite and infinite, or a variable that becomes fixed or free, rebuilds it.

    A fixed variable given as two opposite inequality columns made quadprog report
    "constraints are inconsistent" on feasible QPs once rounding left the second column
    of the pair violated (19% of the quadruped crawl's whole-body QPs); as one equality
    column it solves them all.
    """

    name = "quadprog"
    package = "quadprog"
    capabilities = Capabilities(
        dense=True,
        sparse=False,
        warm_start=False,
        update=True,
        needs_pd=True,
        certifies_unbounded=False,
    )

    def _setup(self, qp: QP) -> None:
        self._masks = self._finite_masks(qp)
        fin_h, fin_ub, fin_lb, fixed = self._masks
        self._ih = np.flatnonzero(fin_h)
        self._ifix = np.flatnonzero(fixed)
        self._iub = np.flatnonzero(fin_ub & ~fixed)
        self._ilb = np.flatnonzero(fin_lb & ~fixed)
        self._meq = qp.m_eq + len(self._ifix)
        k = self._meq + len(self._ih) + len(self._iub) + len(self._ilb)
        # quadprog reads out of bounds (IndexError) with no constraint column: a zero
        # column with b = -1 (0 >= -1, never active) stands in
        self.Ct = np.zeros((qp.n, max(k, 1)))
        self.bq = np.zeros(max(k, 1))
        self.bq[k:] = -1.0
        self.H = np.array(qp.dense("P"))
        self._fill(qp, matrices=True)

    @staticmethod
    def _finite_masks(qp: QP) -> tuple[np.ndarray, ...]:
        """Which ``h`` rows and bounds become columns, and which variables are fixed.

        An inequality row on fixed variables only is a constant: left out (a feasible one
        is ``0 <= h - G x_fixed``, checked by the residuals). Kept, it is active and
        linearly dependent on the fixed variables' equality columns whenever ``x_fixed``
        sits on it (a swing foot's pyramid rows at zero force), and quadprog then reports
        "constraints are inconsistent" on a feasible QP (the convex MPC's schedules).
        """
        h = qp.h if qp.h is not None else np.zeros(0)
        fixed = (qp.lb == qp.ub) if qp.has_bounds else np.zeros(qp.n, dtype=bool)
        rows = np.isfinite(h)
        if fixed.any() and h.size:
            rows &= np.abs(qp.dense("G")[:, ~fixed]).sum(axis=1) > 0
        return rows, np.isfinite(qp.ub), np.isfinite(qp.lb), fixed

    def _fill(self, qp: QP, matrices: bool) -> None:
        me0, nh, nu = qp.m_eq, len(self._ih), len(self._iub)
        me = self._meq
        if matrices:
            if qp.A is not None:
                self.Ct[:, :me0] = qp.dense("A").T
            self.Ct[self._ifix, me0 + np.arange(len(self._ifix))] = 1.0
            if nh:
                self.Ct[:, me : me + nh] = -qp.dense("G")[self._ih].T
            self.Ct[self._iub, me + nh + np.arange(nu)] = -1.0
            self.Ct[self._ilb, me + nh + nu + np.arange(len(self._ilb))] = 1.0
        if qp.b is not None:
            self.bq[:me0] = qp.b
        self.bq[me0:me] = qp.lb[self._ifix]
        if nh:
            self.bq[me : me + nh] = -qp.h[self._ih]  # type: ignore[index]
        self.bq[me + nh : me + nh + nu] = -qp.ub[self._iub]
        self.bq[me + nh + nu : me + nh + nu + len(self._ilb)] = qp.lb[self._ilb]

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        masks = self._finite_masks(qp)
        if any(not np.array_equal(a, b) for a, b in zip(masks, self._masks, strict=True)):
            self._setup(qp)
            return
        if "P" in changed:
            np.copyto(self.H, qp.dense("P"))
        self._fill(qp, matrices="G" in changed or "A" in changed)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        try:
            x, _, _, iters, lam, _ = quadprog.solve_qp(self.H, -qp.q, self.Ct, self.bq, self._meq)
        except ValueError as e:
            msg = str(e)
            status = Status.INFEASIBLE if "inconsistent" in msg else Status.NUMERICAL_ERROR
            return RawResult(None, None, None, status)
        me0, me, nh, nu = qp.m_eq, self._meq, len(self._ih), len(self._iub)
        duals = np.zeros(qp.m)
        duals[self._ih] = lam[me : me + nh]
        duals[qp.m_ineq :] = -lam[:me0]
        z_box = np.zeros(qp.n)
        z_box[self._ifix] = -lam[me0:me]
        z_box[self._iub] += lam[me + nh : me + nh + nu]
        z_box[self._ilb] -= lam[me + nh + nu :]
        return RawResult(x, duals, z_box, Status.SOLVED, int(iters[0]))
