"""Clarabel (interior point, sparse): conic form ``A x + s = b``, data updated in place."""

from __future__ import annotations

from typing import Any

import clarabel
import numpy as np

from solvers.backend import Backend, Capabilities, RawResult
from solvers.conic_rows import ConicRows
from solvers.qp import QP
from solvers.settings import Settings
from solvers.solution import Status
from solvers.sparse_pattern import FixedPattern

_STATUS = {
    "Solved": Status.SOLVED,
    "AlmostSolved": Status.INACCURATE,
    "PrimalInfeasible": Status.INFEASIBLE,
    "AlmostPrimalInfeasible": Status.INFEASIBLE,
    "DualInfeasible": Status.UNBOUNDED,
    "AlmostDualInfeasible": Status.UNBOUNDED,
    "MaxIterations": Status.MAX_ITERATIONS,
    "MaxTime": Status.TIME_LIMIT,
}


def clarabel_options(s: Settings) -> dict[str, Any]:
    """The preset as Clarabel settings (here, for ``qpsolvers:clarabel`` and cvxpy's).

    Tolerances 1000x tighter than the check (at least 1e-12: at 1e-10, ``high``'s check
    failed the sparse ConvexMpc's forces by 5e-11 in stationarity): Clarabel's feasibility and
    gap tests are relative to the data's norms (1e4 N force bounds); at 10x, 74 of 540
    feasible fuzz solves at mid missed the formulation's acceptance, at 1000x 31 (17 with
    the infeasibility tolerances at 1e-12).
    """
    out: dict[str, Any] = {}
    if not s.native:
        tol, rel = s.solver_tolerances(1e-3, floor=1e-12)
        out.update(tol_gap_abs=tol, tol_feas=tol, tol_gap_rel=rel, max_iter=min(s.max_iter, 500))
        # its default 1e-8 called 14 of 540 feasible force QPs dual infeasible
        out["tol_infeas_abs"] = out["tol_infeas_rel"] = 1e-12
    if s.time_limit is not None:
        out["time_limit"] = s.time_limit
    return out


class ClarabelBackend(Backend):
    """Clarabel with rows ``[A; G_finite; I_ub; -I_lb]`` in a zero cone and a nonnegative cone.

    Rows with an infinite right-hand side are left out; if an update changes which
    are finite, the workspace is rebuilt.
    """

    name = "clarabel"
    package = "clarabel"
    capabilities = Capabilities(
        dense=False, sparse=True, warm_start=False, update=True, time_limit=True
    )

    def _settings(self) -> Any:
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.presolve_enable = False  # keeps data updates allowed
        for k, v in {**clarabel_options(self.settings), **self.options}.items():
            setattr(st, k, v)
        return st

    def _setup(self, qp: QP) -> None:
        self.rows = ConicRows(qp)
        self.Ppat = FixedPattern(qp.P, "upper")  # full pattern if P is dense
        Acl = self.rows.matrix(qp)
        self.Apat = FixedPattern(Acl if qp.sparse else Acl.toarray())
        self.b_cl = self.rows.rhs(qp)
        cones = [clarabel.ZeroConeT(qp.m_eq), clarabel.NonnegativeConeT(len(self.b_cl) - qp.m_eq)]
        self.solver = clarabel.DefaultSolver(
            self.Ppat.csc, qp.q, self.Apat.csc, self.b_cl, cones, self._settings()
        )

    def _update(self, changed: tuple[str, ...]) -> None:
        qp = self._work_qp()
        if not self.rows.same(qp):
            self._setup(qp)
            return
        kw: dict[str, Any] = {}
        if "P" in changed:
            self.Ppat.refresh(qp.P)
            kw["P"] = self.Ppat.csc
        if "q" in changed:
            kw["q"] = qp.q
        if "G" in changed or "A" in changed:
            Acl = self.rows.matrix(qp)
            self.Apat.refresh(Acl if qp.sparse else Acl.toarray())
            kw["A"] = self.Apat.csc
        if {"h", "b", "lb", "ub"}.intersection(changed):
            self.b_cl = self.rows.rhs(qp)
            kw["b"] = self.b_cl
        self.solver.update(**kw)

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        sol = self.solver.solve()
        status = _STATUS.get(str(sol.status), Status.NUMERICAL_ERROR)
        duals, z_box = self.rows.duals(qp, np.asarray(sol.z))
        return RawResult(np.array(sol.x), duals, z_box, status, int(sol.iterations))
