"""The QP controller workbench: CLI and Python entry points (list, run, bench, compare, report)."""

from workbench.errors import (
    ModelError,
    NoSolutionFound,
    ProblemError,
    ScenarioError,
    SolverNotFound,
    WorkbenchError,
)

__all__ = [
    "ModelError",
    "NoSolutionFound",
    "ProblemError",
    "ScenarioError",
    "SolverNotFound",
    "WorkbenchError",
]
