"""Backend factories: how a controller obtains its backends without naming the registry.

A controller is handed a :class:`BackendFactory` and calls it for each QP it keeps a
workspace for. The run's factory (:class:`Backends`) gives the run's backend and settings;
a wrapper (recording, a user's instrumentation) is another factory around it, so nothing
replaces :func:`solvers.get_backend`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from solvers.backend import Backend
from solvers.registry import get_backend
from solvers.settings import Settings


class BackendFactory(Protocol):
    """A callable that returns a new backend (a new workspace) per call."""

    def __call__(
        self, name: str | None = None, *, settings: str | Settings | None = None, **options: Any
    ) -> Backend:
        """A new backend: ``name`` or the factory's default, ``settings`` or its default."""
        ...


@dataclass(frozen=True)
class Backends:
    """The run's factory: a new backend of the run's choice per call.

    Attributes:
        name: the default backend (a key of :data:`solvers.BACKENDS` or ``qpsolvers:<solver>``).
        settings: the default accuracy preset or Settings.

    Raises:
        SolverNotFound: at construction, an unknown or uninstalled ``name``.
    """

    name: str = "daqp"
    settings: str | Settings = "mid"

    def __post_init__(self) -> None:
        get_backend(self.name, settings=self.settings)  # SolverNotFound before any work

    def __call__(
        self, name: str | None = None, *, settings: str | Settings | None = None, **options: Any
    ) -> Backend:
        """A new backend (``name`` or :attr:`name`, ``settings`` or :attr:`settings`)."""
        return get_backend(
            self.name if name is None else name,
            settings=self.settings if settings is None else settings,
            **options,
        )
