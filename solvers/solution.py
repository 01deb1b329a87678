"""What a backend returns: the point, its duals, the status and the workbench's own residuals."""

from __future__ import annotations

from enum import StrEnum
from typing import NamedTuple

import numpy as np


class Status(StrEnum):
    """How a solve ended. ``INACCURATE``: the backend said solved, the residuals say otherwise."""

    SOLVED = "solved"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    NUMERICAL_ERROR = "numerical_error"


class Solution(NamedTuple):
    """A solve's result, checked by the workbench.

    Attributes:
        x: the primal point (NaN-filled where the backend gave none).
        duals: multipliers of the stacked rows ``[G; A]`` (qpsolvers' signs).
        z_box: multipliers of the bounds (positive at ub, negative at lb).
        status: how the solve ended, after the residual check.
        found: True only if the residuals are within the settings' tolerances.
        objective: 1/2 x'Px + q'x.
        primal_residual: largest constraint violation [inf-norm].
        dual_residual: largest stationarity error or dual sign violation.
        duality_gap: |x'Px + q'x + support terms|.
        iterations: the backend's iteration count (-1 where it reports none).
        setup_time: seconds spent building or updating the workspace.
        solve_time: seconds spent in the backend's solve call.
        backend: the backend's registry name.
        m_ineq: number of rows of G (to split ``duals``).
    """

    x: np.ndarray
    duals: np.ndarray
    z_box: np.ndarray
    status: Status
    found: bool
    objective: float
    primal_residual: float
    dual_residual: float
    duality_gap: float
    iterations: int
    setup_time: float
    solve_time: float
    backend: str
    m_ineq: int

    @property
    def z(self) -> np.ndarray:
        """Multipliers of ``Gx <= h`` (nonnegative)."""
        return self.duals[: self.m_ineq]

    @property
    def y(self) -> np.ndarray:
        """Multipliers of ``Ax = b``."""
        return self.duals[self.m_ineq :]
