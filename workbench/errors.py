"""The workbench's exceptions: one root and a subclass per failure a user can act on."""

from __future__ import annotations

from typing import Any


class WorkbenchError(Exception):
    """Root of every error the workbench raises on purpose."""


class ProblemError(WorkbenchError, ValueError):
    """A QP whose data is malformed: NaN or inf, shapes that disagree, P not symmetric or not PSD.

    Attributes:
        field: the name of the offending field (``"P"``, ``"q"``, ``"G"``, ...).
        index: the first offending index, where there is one.
    """

    def __init__(self, message: str, field: str | None = None, index: Any = None) -> None:
        super().__init__(message)
        self.field = field
        self.index = index


class SolverNotFound(WorkbenchError, LookupError):
    """A backend name that is unknown, or known but not installed."""


class NoSolutionFound(WorkbenchError):
    """A solve that did not produce a checked solution; carries the problem and the solution."""

    def __init__(self, message: str, problem: Any = None, solution: Any = None) -> None:
        super().__init__(message)
        self.problem = problem
        self.solution = solution


class ModelError(WorkbenchError):
    """A robot description that cannot be loaded; names the path and the reason."""

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(f"{message}" + (f" ({path})" if path else ""))
        self.path = path


class ScenarioError(WorkbenchError, ValueError):
    """A scenario configured wrongly: unknown name, negative duration, bad control period."""


__all__ = [
    "ModelError",
    "NoSolutionFound",
    "ProblemError",
    "ScenarioError",
    "SolverNotFound",
    "WorkbenchError",
]
