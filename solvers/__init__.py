"""QP backends with persistent workspaces, checked answers and a common interface."""

from solvers.backend import Backend, Capabilities, RawResult
from solvers.cvxpy_model import CompiledForm, CvxpyModel
from solvers.factory import BackendFactory, Backends
from solvers.qp import QP
from solvers.registry import (
    BACKENDS,
    backend_class,
    get_backend,
    installed_backends,
    qpsolvers_backends,
    version,
)
from solvers.settings import PRESETS, Settings, get_settings
from solvers.solution import Solution, Status
from solvers.solve import solve

__all__ = [
    "BACKENDS",
    "PRESETS",
    "QP",
    "Backend",
    "BackendFactory",
    "Backends",
    "Capabilities",
    "CompiledForm",
    "CvxpyModel",
    "RawResult",
    "Settings",
    "Solution",
    "Status",
    "backend_class",
    "get_backend",
    "get_settings",
    "installed_backends",
    "qpsolvers_backends",
    "solve",
    "version",
]
