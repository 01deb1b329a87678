"""One-shot solve: set up a backend, solve once, return the checked Solution."""

from __future__ import annotations

from typing import Any

import qpsolvers

from solvers.registry import get_backend
from solvers.settings import Settings
from solvers.solution import Solution
from workbench.errors import NoSolutionFound


def solve(
    problem: qpsolvers.Problem,
    backend: str = "daqp",
    settings: str | Settings = "mid",
    require: bool = False,
    **options: Any,
) -> Solution:
    """Solve one problem on a backend by name (for repeated solves keep a Backend instead).

    Args:
        problem: the QP.
        backend: a backend name (``solvers.installed_backends()``).
        settings: an accuracy preset or Settings.
        require: raise instead of returning a solution that is not ``found``.
        **options: the backend's own options.

    Raises:
        NoSolutionFound: with ``require``, the solve gave no checked solution; the error
            carries the problem and the solution (save them, replay them elsewhere).
    """
    b = get_backend(backend, settings, **options)
    b.setup(problem)
    sol = b.solve(warm_start=False)
    if require and not sol.found:
        raise NoSolutionFound(
            f"{backend} found no checked solution: status {sol.status.value}, primal residual "
            f"{sol.primal_residual:.3g}, dual residual {sol.dual_residual:.3g}, duality gap "
            f"{sol.duality_gap:.3g}",
            problem=problem,
            solution=sol,
        )
    return sol
