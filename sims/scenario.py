"""The scenario interface: a plant, a reference, disturbances, observations and metrics.

The hooks follow dm_control's composer: :meth:`Scenario.initialize_episode` once (the
initial state and the reference), :meth:`Scenario.setup` for the controller's
:class:`~sims.controller.Setup`; then per control tick :meth:`Scenario.advance` (the
world besides the robot), :meth:`Scenario.observe` (the
:class:`~sims.controller.Observation` the controller is stepped with),
:meth:`Scenario.disturb` (writes external forces for the tick) and, after the physics
steps, :meth:`Scenario.after_step` (returns the tick's log row). A scenario never computes
a command: the controller does (a built-in one by name, :meth:`Scenario.make_controller`,
or a user's :class:`~sims.controller.Controller`). One seeded ``np.random.Generator`` goes
through every hook; a scenario draws all its randomness from it, so a run is reproduced
by its seed.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

import solvers
from sims.controller import Command, Controller, Observation, Setup, load_controller
from sims.options import Option, options
from workbench.errors import ScenarioError


class Fallback(StrEnum):
    """What the runner applies when the controller's QP fails in the loop.

    Attributes:
        HOLD: hold the last applied command.
        STOP: the scenario's safe-stop command (:meth:`Scenario.safe_command`).
    """

    HOLD = "hold"
    STOP = "stop"


@dataclass
class Physics:
    """The plant: a compiled MuJoCo model and its data.

    Attributes:
        model: the compiled model (robot, terrain, actuators).
        data: its data.
    """

    model: mujoco.MjModel
    data: mujoco.MjData

    @property
    def timestep(self) -> float:
        """Physics step [s]."""
        return float(self.model.opt.timestep)


@dataclass(frozen=True)
class Perturbation:
    """An offset of a run far above floating-point noise, to test that an outcome is robust.

    Attributes:
        pose: ``(dx [m], dyaw [rad])``: the floating base's start moved along world x and
            turned about world z, after :meth:`Scenario.initialize_episode` (the controller
            was built for the unperturbed start and meets the offset as an error).
        timestep_scale: the physics timestep times this; a control tick keeps its number
            of physics steps, so the plant's tick is off by the same factor while the
            controller keeps its nominal period (its clock is that much off the plant's).
    """

    pose: tuple[float, ...] = (0.0, 0.0)
    timestep_scale: float = 1.0

    def __post_init__(self) -> None:
        if len(self.pose) != 2 or not np.all(np.isfinite(self.pose)):
            raise ScenarioError(f"perturb_pose must be (dx [m], dyaw [rad]), got {self.pose!r}")
        if not 0.5 <= self.timestep_scale <= 2.0:
            raise ScenarioError(
                f"timestep_scale must be in [0.5, 2.0], got {self.timestep_scale!r}"
            )

    def apply_pose(self, physics: Physics) -> None:
        """Move and turn the floating base (joint 0, a free joint) by :attr:`pose`.

        Raises:
            ScenarioError: a nonzero pose on a plant whose first joint is not free.
        """
        dx, dyaw = self.pose
        if dx == 0.0 and dyaw == 0.0:
            return
        model, data = physics.model, physics.data
        if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ScenarioError("perturb_pose needs a floating base (a free first joint)")
        adr = model.jnt_qposadr[0]
        data.qpos[adr] += dx
        turn = np.array([np.cos(dyaw / 2), 0.0, 0.0, np.sin(dyaw / 2)])
        quat = data.qpos[adr + 3 : adr + 7].copy()
        mujoco.mju_mulQuat(data.qpos[adr + 3 : adr + 7], turn, quat)
        vel = model.jnt_dofadr[0]  # the base's world-frame linear velocity turns with it
        linear = data.qvel[vel : vel + 3].copy()
        mujoco.mju_rotVecQuat(data.qvel[vel : vel + 3], linear, turn)
        mujoco.mj_forward(model, data)


PERTURBATIONS: dict[str, dict[str, Any]] = {
    "start +1 mm, +1 mrad": {"perturb_pose": (1e-3, 1e-3)},
    "start -1 mm, -1 mrad": {"perturb_pose": (-1e-3, -1e-3)},
    "timestep +1%": {"timestep_scale": 1.01},
    "timestep -1%": {"timestep_scale": 0.99},
}
"""Run options of the standard robustness runs: far above floating-point noise (another CPU's
last bits), far below anything that should change a result a test or the README asserts."""


LogRow = Mapping[str, float | np.ndarray]
"""One tick's named values: scalars or 1-D arrays of a fixed length per name."""


class Scenario(ABC):
    """A closed-loop experiment, configured by name and options and stepped by the runner.

    A subclass sets the class attributes, a frozen dataclass ``Params`` of its options
    with defaults, and the abstract hooks. Adding a scenario is one file in its robot
    family's package (``sims/<family>/``) plus one line in :data:`sims.registry.SCENARIOS`.

    Args:
        controller: a name in ``controllers`` (default ``default_controller``), a
            :class:`~sims.controller.Controller` of the user's, or where to load one from
            (``path/to/file.py:ClassName``, :func:`~sims.controller.load_controller`).
        backend: QP backend name (``solvers.installed_backends()``).
        settings: solver accuracy preset or a ``solvers.Settings``.
        duration: simulated time [s]; default ``default_duration``.
        perturb_pose: :attr:`Perturbation.pose` ``(dx [m], dyaw [rad])``.
        timestep_scale: :attr:`Perturbation.timestep_scale`.
        **options: fields of ``Params`` to override.

    Raises:
        ScenarioError: an unknown controller or option, a negative duration or a bad
            perturbation; the message lists what is valid.
        SolverNotFound: an unknown or uninstalled backend (lists the installed ones).

    Attributes:
        name: registry name.
        summary: one line for ``workbench list scenarios``.
        controllers: the names of the built-in controllers (:meth:`make_controller`).
        default_controller: used when ``controller`` is None.
        default_duration: [s].
        control_period: [s]; a whole multiple of the physics timestep.
        fallback: what a failed QP tick applies.
        Params: the options dataclass; its docstring's ``Attributes:`` lines document
            the options (meaning and ``[unit]``, listed by :meth:`options`).
        key_metrics: the metrics a comparison shows first (the report's headline).
        outcome: ``(log column, label)`` of the control outcome a comparison overlays
            across runs; a vector column's entry ``j`` is ``name[j]``.
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    controllers: ClassVar[tuple[str, ...]]
    default_controller: ClassVar[str]
    default_duration: ClassVar[float]
    control_period: ClassVar[float]
    fallback: ClassVar[Fallback] = Fallback.HOLD
    Params: ClassVar[type]
    key_metrics: ClassVar[tuple[str, ...]] = ()
    outcome: ClassVar[tuple[tuple[str, str], ...]] = ()

    @classmethod
    def options(cls) -> list[Option]:
        """The scenario's options: name, type, default, unit, meaning (from ``Params``).

        A class attribute ``defaults`` (the walking scenarios') overrides the dataclass's.
        """
        return options(cls.Params, getattr(cls, "defaults", None))

    def __init__(
        self,
        controller: str | Controller | None = None,
        backend: str = "daqp",
        settings: Any = "mid",
        duration: float | None = None,
        perturb_pose: tuple[float, float] = (0.0, 0.0),
        timestep_scale: float = 1.0,
        **options: Any,
    ) -> None:
        if isinstance(controller, str) and ":" in controller:
            controller = load_controller(controller)
        self.user_controller = controller if isinstance(controller, Controller) else None
        if isinstance(controller, Controller):
            controller = controller.name
        controller = self.default_controller if controller is None else controller
        if self.user_controller is None and controller not in self.controllers:
            raise ScenarioError(
                f"unknown controller {controller!r} for scenario {self.name!r}; "
                f"valid controllers: {', '.join(self.controllers)}, or a sims.Controller "
                "('path/to/file.py:ClassName' from the command line)"
            )
        duration = self.default_duration if duration is None else float(duration)
        if not duration >= 0.0:
            raise ScenarioError(
                f"duration must be a non-negative number of seconds, got {duration}"
            )
        fields = [f.name for f in dataclasses.fields(self.Params)]
        unknown = sorted(set(options) - set(fields))
        if unknown:
            raise ScenarioError(
                f"unknown option(s) {', '.join(unknown)} for scenario {self.name!r}; "
                f"valid options: {', '.join(fields)}"
            )
        self.backends = solvers.Backends(backend, settings)  # SolverNotFound before any work
        self.controller = controller
        self.backend = backend
        self.settings = settings
        self.duration = duration
        self.perturbation = Perturbation(tuple(map(float, perturb_pose)), float(timestep_scale))
        self.params = self.Params(**options)

    # -- hooks ------------------------------------------------------------------
    @abstractmethod
    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """Compile the plant (robot spec plus terrain) for one episode."""

    def initialize_episode(  # noqa: B027 (an optional hook)
        self, physics: Physics, random_state: np.random.Generator
    ) -> None:
        """Set the initial state and the reference (default: nothing)."""

    @abstractmethod
    def make_controller(self, name: str) -> Controller:
        """The built-in controller ``name`` (one of :attr:`controllers`)."""

    def controller_for_run(self) -> Controller:
        """The run's controller: the user's, or the built-in one named by ``controller``."""
        if self.user_controller is not None:
            return self.user_controller
        return self.make_controller(self.controller)

    def advance(  # noqa: B027 (an optional hook)
        self, physics: Physics, random_state: np.random.Generator, tick: int
    ) -> None:
        """Once per tick, before its observation: move what the scenario moves besides the
        robot (people, a reference's progress); default nothing."""

    def observe(self, physics: Physics, t: float) -> Observation:
        """The tick's observation at the controller's clock ``t`` [s] (default: the raw state)."""
        return Observation(t, physics.data.qpos.copy(), physics.data.qvel.copy())

    def setup(
        self, physics: Physics, backends: solvers.BackendFactory, first: Observation
    ) -> Setup:
        """What the controller is built for (default: no robot model)."""
        model = physics.model
        actuators = tuple(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"actuator{i}"
            for i in range(model.nu)
        )
        return Setup(self.name, self.control_period, backends, actuators, first, None, self.params)

    def disturb(  # noqa: B027 (an optional hook)
        self, physics: Physics, random_state: np.random.Generator
    ) -> None:
        """Write the tick's external forces (``xfrc_applied``, ``qfrc_applied``); default none."""

    @abstractmethod
    def after_step(
        self, physics: Physics, random_state: np.random.Generator, command: Command
    ) -> LogRow:
        """The tick's log row (state, reference, internals), read after the physics steps."""

    def safe_command(self, physics: Physics) -> np.ndarray:
        """The safe-stop command of :attr:`Fallback.STOP` (default: zero actuation)."""
        return np.zeros(physics.model.nu)

    @abstractmethod
    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """Flat named metrics of a run from its log columns."""

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """PNG plots of a run into ``out``; returns the files (default: none)."""
        return []

