"""HiGHS (active-set QP, sparse): the model is passed once; costs and bounds change in place."""

from __future__ import annotations

import highspy
import numpy as np
import scipy.sparse as sp

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.quiet import c_stdout_silenced
from solvers.solution import Status

_STATUS = {
    highspy.HighsModelStatus.kOptimal: Status.SOLVED,
    highspy.HighsModelStatus.kInfeasible: Status.INFEASIBLE,
    highspy.HighsModelStatus.kUnbounded: Status.UNBOUNDED,
    highspy.HighsModelStatus.kUnboundedOrInfeasible: Status.INFEASIBLE,
    highspy.HighsModelStatus.kIterationLimit: Status.MAX_ITERATIONS,
    highspy.HighsModelStatus.kTimeLimit: Status.TIME_LIMIT,
}


class HighsBackend(Backend):
    """HiGHS's QP solver; rows ``l <= C x <= u``, columns ``lb <= x <= ub``.

    Vector updates go through ``changeColsCost``/``changeRowsBounds``/``changeColsBounds``
    and keep HiGHS's basis (a hot start); a matrix update passes the model again.

    Every preset sets ``qp_iteration_limit`` and ``time_limit``: HiGHS 1.16's QP solver
    cycles on some friction-pyramid force QPs (96,000 iterations in 2 s on 12 variables,
    README findings), and its own limits are unbounded.
    """

    name = "highs"
    package = "highspy"
    capabilities = Capabilities(
        dense=False, sparse=True, warm_start=True, update=True, time_limit=True
    )

    def _setup(self, qp: QP) -> None:
        n = qp.n
        model = highspy.HighsModel()
        Pl = sp.tril(sp.csc_matrix(qp.P), format="csc")
        model.hessian_.dim_ = n
        model.hessian_.start_ = Pl.indptr
        model.hessian_.index_ = Pl.indices
        model.hessian_.value_ = Pl.data
        lp = model.lp_
        lp.num_col_ = n
        lp.col_cost_ = qp.q
        lp.col_lower_ = np.where(np.isfinite(qp.lb), qp.lb, -highspy.kHighsInf)
        lp.col_upper_ = np.where(np.isfinite(qp.ub), qp.ub, highspy.kHighsInf)
        lp.num_row_ = qp.m
        if qp.m:
            C = sp.csc_matrix(qp.C)
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            lp.a_matrix_.start_ = C.indptr
            lp.a_matrix_.index_ = C.indices
            lp.a_matrix_.value_ = C.data
            lp.a_matrix_.num_row_ = qp.m
            lp.a_matrix_.num_col_ = n
            lp.row_lower_ = self._inf(qp.l)
            lp.row_upper_ = self._inf(qp.u)
        if getattr(self, "h", None) is None:
            with c_stdout_silenced():
                self.h = highspy.Highs()
            self.h.setOptionValue("output_flag", False)
        else:
            self.h.clearModel()
        s = self.settings
        if not s.native:
            self.h.setOptionValue("primal_feasibility_tolerance", max(s.eps_abs * 0.1, 1e-10))
            self.h.setOptionValue("dual_feasibility_tolerance", max(s.eps_abs * 0.1, 1e-10))
        self.h.setOptionValue("qp_iteration_limit", s.max_iter)
        for k, v in self.options.items():
            self.h.setOptionValue(k, v)
        self.h.passModel(model)
        self._idx = np.arange(n, dtype=np.int32)
        self._ridx = np.arange(qp.m, dtype=np.int32)

    @staticmethod
    def _inf(v: np.ndarray) -> np.ndarray:
        return np.clip(v, -highspy.kHighsInf, highspy.kHighsInf)

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        if {"P", "G", "A"}.intersection(changed):
            self._setup(qp)
            return
        n = qp.n
        if "q" in changed:
            self.h.changeColsCost(n, self._idx, qp.q)
        if {"lb", "ub"}.intersection(changed):
            self.h.changeColsBounds(n, self._idx, self._inf(qp.lb), self._inf(qp.ub))
        if {"h", "b"}.intersection(changed) and qp.m:
            # in highspy since 1.7, missing from its stubs
            self.h.changeRowsBounds(  # type: ignore[attr-defined]
                qp.m, self._ridx, self._inf(qp.l), self._inf(qp.u)
            )

    def _solve(self, warm_start: bool) -> RawResult:
        if not warm_start:
            self.h.clearSolver()
        limit = self.options.get("time_limit", self.settings.time_limit)
        if limit is not None:  # HiGHS's clock runs on across calls: the limit is cumulative
            self.h.setOptionValue("time_limit", self.h.getRunTime() + limit)
        self.h.run()
        status = _STATUS.get(self.h.getModelStatus(), Status.NUMERICAL_ERROR)
        sol = self.h.getSolution()
        info = self.h.getInfo()
        x = np.array(sol.col_value) if sol.value_valid else None
        duals = -np.array(sol.row_dual) if sol.dual_valid else None
        z_box = -np.array(sol.col_dual) if sol.dual_valid else None
        return RawResult(x, duals, z_box, status, int(info.qp_iteration_count))
