"""Any solver qpsolvers knows, through its stateless ``solve_problem`` (rebuilt every call)."""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
import qpsolvers

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.settings import Settings
from solvers.solution import Status


def preset_options(solver: str, s: Settings) -> dict[str, Any]:
    """The preset as ``solver``'s keyword options in qpsolvers (tolerances as the native
    backends set them; the iteration cap and time limit).

    Solvers not listed here run at their defaults and are judged at the preset.
    """
    tol, rel, it, t = s.eps_abs * 0.1, s.eps_rel * 0.1, s.max_iter, s.time_limit
    tol2, rel2 = s.solver_tolerances(0.01)  # OSQP's and SCS's, as their backends set them
    tight = not s.native
    if solver == "clarabel":  # imported here: clarabel may be absent
        from solvers.clarabel_ import clarabel_options

        return clarabel_options(s)
    opts: dict[str, dict[str, Any]] = {
        # unpolished: osqp 1.1 prints "Polishing not needed" whatever `verbose` says
        "osqp": {"eps_abs": tol2, "eps_rel": rel2, "max_iter": it, "polishing": False}
        if tight else {},
        "scs": {"eps_abs": tol2, "eps_rel": rel2, "max_iters": 10 * it} if tight else {},
        "piqp": dict(zip(("eps_abs", "eps_rel"), s.solver_tolerances(0.01, floor=1e-12),
                         strict=True), max_iter=min(it, 500)) if tight else {},
        # qpsolvers passes no inner-iteration cap to ProxQP: its total is max_iter * 1500
        "proxqp": {"eps_abs": tol, "eps_rel": rel, "eps_duality_gap_abs": tol,
                   "eps_duality_gap_rel": rel, "check_duality_gap": True} if tight else {},
        "daqp": {"primal_tol": max(tol, 1e-12), "iter_limit": it} if tight else {},
        "highs": {"primal_feasibility_tolerance": max(tol, 1e-10),
                  "dual_feasibility_tolerance": max(tol, 1e-10)} if tight else {},
    }
    out = dict(opts.get(solver, {}))
    if solver == "proxqp":
        out["max_iter"] = min(it, 100)
    if solver == "highs":
        out["qp_iteration_limit"] = it
    if t is not None:
        key = {"osqp": "time_limit", "highs": "time_limit",
               "daqp": "time_limit", "scs": "time_limit_secs"}.get(solver)
        if key is not None:
            out[key] = t
    return out


class QpsolversBackend(Backend):
    """``qpsolvers:<solver>``: generality at qpsolvers' cost; warm start through ``initvals``.

    The preset reaches the solver as keyword options (:func:`preset_options`). qpsolvers
    reports only found or not found, so a failure (or an exception qpsolvers raises, e.g.
    on a singular P) is NUMERICAL_ERROR here unless the workbench's checks say more.
    """

    name = "qpsolvers"
    package = "qpsolvers"
    capabilities = Capabilities(
        dense=True,
        sparse=True,
        warm_start=True,
        update=False,
        certifies_infeasible=False,
        certifies_unbounded=False,
    )

    def __init__(
        self,
        solver: str,
        settings: str | Settings = "mid",
        equilibrate: bool = True,
        **options: Any,
    ) -> None:
        super().__init__(settings, equilibrate=equilibrate, **options)
        self.solver = solver
        self.name = f"qpsolvers:{solver}"  # type: ignore[misc]
        self._kwargs = {**preset_options(solver, self.settings), **options}

    def _setup(self, qp: QP) -> None:
        self._problem = qp.problem()

    def _update(self, changed: tuple[str, ...]) -> None:
        self._setup(self._work_qp())

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._work_qp()
        init = self._prev.x if warm_start and self._prev is not None else None
        quiet: contextlib.AbstractContextManager[None] = contextlib.nullcontext()
        if self.solver == "highs":  # qpsolvers builds a Highs per call, which prints a banner
            from solvers.quiet import c_stdout_silenced

            quiet = c_stdout_silenced()
        try:
            with quiet:
                sol = qpsolvers.solve_problem(
                    self._problem, self.solver, initvals=init, **self._kwargs
                )
        except qpsolvers.QPError:
            return RawResult(None, None, None, Status.NUMERICAL_ERROR)
        if not sol.found or sol.x is None:
            return RawResult(None, None, None, Status.NUMERICAL_ERROR)
        z = sol.z if sol.z is not None and qp.G is not None else np.zeros(qp.m_ineq)
        y = sol.y if sol.y is not None and qp.A is not None else np.zeros(qp.m_eq)
        z_box = sol.z_box if sol.z_box is not None and qp.has_bounds else np.zeros(qp.n)
        return RawResult(
            np.asarray(sol.x), np.concatenate([z, y]), np.asarray(z_box), Status.SOLVED
        )
