"""cvxpy as a backend: the canonical QP as a cvxpy model with Parameters (for cross-checks).

Vectors (q, h, b, lb, ub) are Parameters, so an update re-solves without
recompiling; a matrix update rebuilds the model. This is the prototyping path
(about a millisecond a solve), not the control loop's.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from solvers.backend import Backend, Capabilities, RawResult
from solvers.clarabel_ import clarabel_options
from solvers.qp import QP
from solvers.solution import Status

_STATUS = {
    cp.OPTIMAL: Status.SOLVED,
    cp.OPTIMAL_INACCURATE: Status.INACCURATE,
    cp.INFEASIBLE: Status.INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: Status.INFEASIBLE,
    cp.UNBOUNDED: Status.UNBOUNDED,
    cp.UNBOUNDED_INACCURATE: Status.UNBOUNDED,
    cp.USER_LIMIT: Status.MAX_ITERATIONS,
}


class CvxpyBackend(Backend):
    """cvxpy with a conic or QP solver of its own (option ``solver``, default CLARABEL)."""

    name = "cvxpy"
    package = "cvxpy"
    capabilities = Capabilities(dense=True, sparse=True, warm_start=False, update=True)

    def _setup(self, qp: QP) -> None:
        n = qp.n
        x = cp.Variable(n)
        self.params = {"q": cp.Parameter(n, value=qp.q)}
        P = qp.P if sp.issparse(qp.P) else np.asarray(qp.P)
        cost = 0.5 * cp.quad_form(x, cp.psd_wrap(P)) + self.params["q"] @ x
        cons: list[Any] = []
        self._ineq = self._eq = self._lb = self._ub = None
        if qp.G is not None:
            fin = np.isfinite(qp.h)  # type: ignore[arg-type]
            self._hfin = fin
            self.params["h"] = cp.Parameter(int(fin.sum()), value=qp.h[fin])  # type: ignore[index]
            self._ineq = qp.G[fin] @ x <= self.params["h"]
            cons.append(self._ineq)
        if qp.A is not None:
            self.params["b"] = cp.Parameter(qp.m_eq, value=qp.b)
            self._eq = qp.A @ x == self.params["b"]
            cons.append(self._eq)
        if qp.has_bounds:
            self._ubfin = np.isfinite(qp.ub)
            self._lbfin = np.isfinite(qp.lb)
            self.params["ub"] = cp.Parameter(int(self._ubfin.sum()), value=qp.ub[self._ubfin])
            self.params["lb"] = cp.Parameter(int(self._lbfin.sum()), value=qp.lb[self._lbfin])
            self._ub = x[self._ubfin] <= self.params["ub"]
            self._lb = x[self._lbfin] >= self.params["lb"]
            cons += [self._ub, self._lb]
        self.x = x
        self.prob = cp.Problem(cp.Minimize(cost), cons)

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        masks_same = (qp.h is None or np.array_equal(np.isfinite(qp.h), self._hfin)) and (
            not qp.has_bounds
            or (
                np.array_equal(np.isfinite(qp.ub), self._ubfin)
                and np.array_equal(np.isfinite(qp.lb), self._lbfin)
            )
        )
        if {"P", "G", "A"}.intersection(changed) or not masks_same:
            self._setup(qp)
            return
        self.params["q"].value = qp.q
        if qp.h is not None:
            self.params["h"].value = qp.h[self._hfin]
        if qp.b is not None:
            self.params["b"].value = qp.b
        if qp.has_bounds:
            self.params["ub"].value = qp.ub[self._ubfin]
            self.params["lb"].value = qp.lb[self._lbfin]

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        opts: dict[str, Any] = {"solver": cp.CLARABEL, **self.options}
        if opts["solver"] == cp.CLARABEL:
            opts = {**clarabel_options(self.settings), **opts}
        try:
            self.prob.solve(**opts)
        except cp.SolverError:
            return RawResult(None, None, None, Status.NUMERICAL_ERROR)
        status = _STATUS.get(self.prob.status, Status.NUMERICAL_ERROR)
        if self.x.value is None:
            return RawResult(None, None, None, status)
        duals = np.zeros(qp.m)
        if self._ineq is not None:
            duals[np.flatnonzero(self._hfin)] = self._ineq.dual_value
        if self._eq is not None:
            duals[qp.m_ineq :] = np.asarray(self._eq.dual_value)
        z_box = np.zeros(qp.n)
        if self._ub is not None and self._lb is not None:
            z_box[self._ubfin] += self._ub.dual_value
            z_box[self._lbfin] -= self._lb.dual_value
        return RawResult(np.array(self.x.value), duals, z_box, status)
