"""Controllers: an :class:`Observation` in, a :class:`Command` out, once per control tick.

A controller is built with what it controls (:class:`Setup`: the robot's model, the control
period, a backend factory, the scenario's options) and stepped with observations; it never
reads the simulator. Each scenario lists the built-in controllers that suit it
(:attr:`sims.Scenario.controllers`); a user's own is any :class:`Controller` subclass, passed
as ``sims.run(name, controller=MyController())`` or, from the command line, as
``--controller path/to/file.py:MyController`` (:func:`load_controller`).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

import solvers
from solvers.factory import BackendFactory
from workbench.errors import ScenarioError

NO_INFO: Mapping[str, float | np.ndarray] = MappingProxyType({})
"""The empty :attr:`Command.info`."""


class Observation(NamedTuple):
    """What a controller sees at one tick (immutable; a named tuple: built every tick, five
    times faster than a frozen dataclass).

    Attributes:
        t: the controller's clock [s]: tick number times the nominal control period (the
            plant's own clock may run off it, see :class:`sims.Perturbation`).
        q: measured configuration in Pinocchio's conventions (nq,): a floating base is
            position, then quaternion ``(x, y, z, w)``, then the joints.
        v: measured velocity in Pinocchio's conventions (nv,): a floating base's linear and
            angular velocity in its own frame, then the joints.
        sensors: the scenario's other measurements by name (contact forces, obstacles, ...;
            each scenario's docstring lists its own).
        reference: the scenario's reference at ``t`` (its type is the scenario's).
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    sensors: Mapping[str, np.ndarray] = MappingProxyType({})
    reference: Any = None


@dataclass(frozen=True)
class Setup:
    """What a controller is built for, handed to :meth:`Controller.reset` once per episode.

    A robot family may subclass it with typed fields of its own.

    Attributes:
        scenario: the scenario's registry name.
        control_period: [s].
        backends: call it for a new QP backend (the run's by default; ``backends("osqp")``
            for another): recording and instrumentation wrap this factory.
        actuators: the actuator names, in the order of :attr:`Command.ctrl`.
        observation: the first observation.
        robot: the model the controller works with (for the legged families a
            :class:`robots.Robot`: Pinocchio model plus description); None where none.
        params: the scenario's options (its ``Params``).
    """

    scenario: str
    control_period: float
    backends: BackendFactory
    actuators: tuple[str, ...]
    observation: Observation
    robot: Any = None
    params: Any = None


class Command(NamedTuple):
    """One control tick's output.

    Attributes:
        ctrl: actuator command, written to ``data.ctrl`` (``nu``,).
        qp_found: the tick's QP was solved with checked residuals (True for a tick without QP).
        qp_status: the backend's status name, ``""`` for a tick without QP.
        iterations: the backend's iteration count (-1 where none).
        solve_time: the backend's solve time [s] (NaN for a tick without QP).
        primal_residual: the workbench's primal residual of the tick's QP (NaN without).
        dual_residual: its dual residual (NaN without).
        info: the controller's internals to log, by column name (the same names and
            lengths every tick).
    """

    ctrl: np.ndarray
    qp_found: bool = True
    qp_status: str = ""
    iterations: int = -1
    solve_time: float = float("nan")
    primal_residual: float = float("nan")
    dual_residual: float = float("nan")
    info: Mapping[str, float | np.ndarray] = NO_INFO

    @classmethod
    def from_solution(
        cls,
        ctrl: np.ndarray,
        sol: solvers.Solution,
        info: Mapping[str, float | np.ndarray] = NO_INFO,
    ) -> Command:
        """The command ``ctrl`` with the QP outcome of ``sol``."""
        return cls(ctrl, sol.found, sol.status.value, sol.iterations, sol.solve_time,
                   sol.primal_residual, sol.dual_residual, info)


class Controller(ABC):
    """Observation -> Command. Subclass it and implement :meth:`step` (and :meth:`reset`).

    One instance may serve several runs: :meth:`reset` starts each one and must build
    everything a run changes (workspaces, integrators, filters).

    Attributes:
        name: shown in logs, summaries and comparisons; default the class name.
    """

    name: str = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.__dict__.get("name"):
            cls.name = cls.__name__

    def reset(self, setup: Setup) -> None:  # noqa: B027 (an optional hook)
        """Prepare for an episode (default: nothing)."""

    @abstractmethod
    def step(self, obs: Observation) -> Command:
        """The tick's command from the tick's observation."""


def load_controller(spec: str) -> Controller:
    """A user's controller from ``path/to/file.py:ClassName`` or ``package.module:ClassName``.

    The class is instantiated without arguments.

    Raises:
        ScenarioError: a spec without ``:``, a missing file or module, a missing name, or a
            name that is not a :class:`Controller` subclass.
    """
    source, sep, attr = spec.rpartition(":")
    if not sep or not source or not attr:
        raise ScenarioError(
            f"controller {spec!r}: expected a scenario's controller name or "
            "'path/to/file.py:ClassName' or 'package.module:ClassName'"
        )
    if source.endswith(".py"):
        path = Path(source)
        if not path.is_file():
            raise ScenarioError(f"controller {spec!r}: no file {path}")
        name = f"workbench_user_controller_{path.stem}"
        module_spec = importlib.util.spec_from_file_location(name, path)
        if module_spec is None or module_spec.loader is None:
            raise ScenarioError(f"controller {spec!r}: {path} cannot be imported")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module  # dataclasses and pickling look the module up by name
        module_spec.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(source)
        except ModuleNotFoundError as err:
            raise ScenarioError(f"controller {spec!r}: no module {source!r} ({err})") from None
    cls = getattr(module, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ScenarioError(
            f"controller {spec!r}: {attr!r} in {source} is not a sims.Controller subclass"
        )
    return cls()
