"""Backends by name, imported lazily. Adding a backend is one file plus one line in BACKENDS."""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
from typing import Any, NamedTuple

from solvers.backend import Backend
from solvers.settings import Settings
from workbench.errors import SolverNotFound


class Entry(NamedTuple):
    """Where a backend lives and what it needs."""

    module: str
    cls: str
    package: str  # the import name of the solver it wraps
    dist: str  # the PyPI distribution that provides it


BACKENDS: dict[str, Entry] = {
    "daqp": Entry("solvers.daqp_", "DaqpBackend", "daqp", "daqp"),
    "quadprog": Entry("solvers.quadprog_", "QuadprogBackend", "quadprog", "quadprog"),
    "osqp": Entry("solvers.osqp_", "OsqpBackend", "osqp", "osqp"),
    "proxqp": Entry("solvers.proxqp_", "ProxqpDenseBackend", "proxsuite", "proxsuite"),
    "proxqp_sparse": Entry("solvers.proxqp_", "ProxqpSparseBackend", "proxsuite", "proxsuite"),
    "clarabel": Entry("solvers.clarabel_", "ClarabelBackend", "clarabel", "clarabel"),
    "piqp": Entry("solvers.piqp_", "PiqpDenseBackend", "piqp", "piqp"),
    "piqp_sparse": Entry("solvers.piqp_", "PiqpSparseBackend", "piqp", "piqp"),
    "highs": Entry("solvers.highs_", "HighsBackend", "highspy", "highspy"),
    "scs": Entry("solvers.scs_", "ScsBackend", "scs", "scs"),
    "cvxpy": Entry("solvers.cvxpy_", "CvxpyBackend", "cvxpy", "cvxpy"),
}

QPSOLVERS_PREFIX = "qpsolvers:"


def _installed(package: str) -> bool:
    return importlib.util.find_spec(package) is not None


def installed_backends() -> list[str]:
    """Names of the native backends whose solver package is importable."""
    return [name for name, e in BACKENDS.items() if _installed(e.package)]


def qpsolvers_backends() -> list[str]:
    """``qpsolvers:<name>`` for every solver qpsolvers finds installed."""
    import qpsolvers

    return [QPSOLVERS_PREFIX + s for s in qpsolvers.available_solvers]


def version(name: str) -> str | None:
    """The installed version of a backend's solver package, or None."""
    dist = BACKENDS[name].dist if name in BACKENDS else "qpsolvers"
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def backend_class(name: str) -> type[Backend]:
    """The class of a native backend.

    Raises:
        SolverNotFound: unknown name (lists the known ones), or solver not installed
            (says which package to install).
    """
    entry = BACKENDS.get(name)
    if entry is None:
        raise SolverNotFound(
            f"unknown backend {name!r}; known backends: {', '.join(BACKENDS)}, "
            f"or '{QPSOLVERS_PREFIX}<solver>' for any solver qpsolvers knows"
        )
    if not _installed(entry.package):
        raise SolverNotFound(
            f"backend {name!r} needs the package {entry.dist!r}, which is not installed "
            f"(pip install {entry.dist}); installed backends: {', '.join(installed_backends())}"
        )
    module = importlib.import_module(entry.module)
    cls: type[Backend] = getattr(module, entry.cls)
    return cls


def get_backend(name: str, settings: str | Settings = "mid", **options: Any) -> Backend:
    """A new backend instance by registry name.

    Args:
        name: a key of :data:`BACKENDS`, or ``qpsolvers:<solver>``.
        settings: an accuracy preset name or a Settings.
        **options: solver-specific options, passed through.

    Raises:
        SolverNotFound: see :func:`backend_class`.
    """
    if name.startswith(QPSOLVERS_PREFIX):
        from solvers.qpsolvers_ import QpsolversBackend

        solver = name[len(QPSOLVERS_PREFIX) :]
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise SolverNotFound(
                f"qpsolvers has no installed solver {solver!r}; it has: "
                f"{', '.join(qpsolvers.available_solvers)}"
            )
        return QpsolversBackend(solver, settings, **options)
    cls = backend_class(name)
    return cls(settings, **options)
