"""Any solver qpsolvers knows, through its stateless ``solve_problem`` (rebuilt every call)."""

from __future__ import annotations

from typing import Any

import numpy as np
import qpsolvers

from solvers.backend import Backend, Capabilities, RawResult
from solvers.qp import QP
from solvers.settings import Settings
from solvers.solution import Status


class QpsolversBackend(Backend):
    """``qpsolvers:<solver>``: generality at qpsolvers' cost; warm start through ``initvals``.

    qpsolvers reports only found or not found, so a failure is NUMERICAL_ERROR here
    unless the workbench's residual check on the returned point says more.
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

    def __init__(self, solver: str, settings: str | Settings = "mid", **options: Any) -> None:
        super().__init__(settings, **options)
        self.solver = solver
        self.name = f"qpsolvers:{solver}"  # type: ignore[misc]

    def _setup(self, qp: QP) -> None:
        self._problem = qp.problem()

    def _update(self, changed: tuple[str, ...]) -> None:
        self._setup(self._require_qp())

    def _solve(self, warm_start: bool) -> RawResult:
        qp = self._require_qp()
        init = self._prev.x if warm_start and self._prev is not None else None
        sol = qpsolvers.solve_problem(self._problem, self.solver, initvals=init, **self.options)
        if not sol.found or sol.x is None:
            return RawResult(None, None, None, Status.NUMERICAL_ERROR)
        z = sol.z if sol.z is not None and qp.G is not None else np.zeros(qp.m_ineq)
        y = sol.y if sol.y is not None and qp.A is not None else np.zeros(qp.m_eq)
        z_box = sol.z_box if sol.z_box is not None and qp.has_bounds else np.zeros(qp.n)
        return RawResult(
            np.asarray(sol.x), np.concatenate([z, y]), np.asarray(z_box), Status.SOLVED
        )
