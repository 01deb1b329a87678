"""One-shot solve: set up a backend, solve once, return the checked Solution."""

from __future__ import annotations

from typing import Any

import qpsolvers

from solvers.registry import get_backend
from solvers.settings import Settings
from solvers.solution import Solution


def solve(
    problem: qpsolvers.Problem,
    backend: str = "daqp",
    settings: str | Settings = "mid",
    **options: Any,
) -> Solution:
    """Solve one problem on a backend by name (for repeated solves keep a Backend instead)."""
    b = get_backend(backend, settings, **options)
    b.setup(problem)
    return b.solve(warm_start=False)
