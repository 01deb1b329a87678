"""The built-in controllers of the lwr scenarios of 002_af88d1007f7aae78.txt: 16 voltages a tick.

Each is stepped with the scenario's :class:`~sims.controller.Observation` only (``q``, ``v``
in Pinocchio's conventions, the sensors of :mod:`sims.lwr.setup`) and built from an
:class:`~sims.lwr.setup.LwrSetup`:

- :class:`JointStepControl` (``lwr-joint-step``): the low level of :mod:`sims.lwr.lowlevel`
  holding the non-rigid joints at the reference, the hips and wheels at rest;
- :class:`MotionControl` (the wheeled scenarios' ``thesis``): every 40 ms the path tracker
  of :mod:`sims.lwr.tracking` on the ``pose`` sensor, through the kinematic model to the
  references of :class:`sims.lwr.drive.WheeledDrive`; every 10 ms the low level;
- :class:`ClimbControl` (``lwr-climb``): :class:`MotionControl`, plus in hybrid mode the
  legs of :class:`sims.lwr.hybrid.StepClimber`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

import robots
from sims.controller import Command, Controller, Observation, Setup
from sims.lwr.drive import WheeledDrive
from sims.lwr.hybrid import StepClimber
from sims.lwr.lowlevel import SS_GAINS, LowLevel
from sims.lwr.plant import MOTION_PERIOD, ROBOT, PlanarPose
from sims.lwr.setup import LwrJoints, LwrSetup
from sims.lwr.tracking import BodyVelocity, PathReference, TrackerOutput
from workbench.errors import ScenarioError

STOPPED = BodyVelocity(0.0, 0.0, 0.0)


def joints_of(setup: Setup) -> LwrJoints:
    """The joints' places in ``q``, ``v``: the :class:`LwrSetup`'s, or the lwr model's."""
    if isinstance(setup, LwrSetup):
        return setup.joints
    return LwrJoints.from_model(robots.load(ROBOT).model)


def pose_of(obs: Observation) -> PlanarPose:
    """The ``pose`` sensor as a :class:`PlanarPose`.

    Raises:
        ScenarioError: the observation has no ``pose`` sensor.
    """
    if "pose" not in obs.sensors:
        raise ScenarioError(
            "the lwr motion control needs the 'pose' sensor (x, y, theta); the observation "
            f"has {', '.join(obs.sensors) or 'no sensors'}"
        )
    x, y, theta = (float(c) for c in obs.sensors["pose"])
    return PlanarPose(x, y, theta)


class JointStepControl(Controller):
    """Section 4.6.1: the low level with the state-space gains ``gains`` ((4.9) or (4.45)).

    The reference (``Observation.reference``) is the joints' (4, 2) angles [rad] (joints 1
    and 2 per leg); hips and wheels are held at 0. Logs ``x_a``, the additional-dynamics
    state of joint 1 of leg ``leg``.

    Args:
        gains: a key of :data:`sims.lwr.lowlevel.SS_GAINS`.
        leg: index in :data:`sims.lwr.plant.LEGS` of the leg whose ``x_a`` is logged.

    Raises:
        ScenarioError: unknown gains.
    """

    def __init__(self, gains: str = "4.9", leg: int = 0) -> None:
        if gains not in SS_GAINS:
            raise ScenarioError(f"unknown state-space gains {gains!r}; valid: "
                                f"{', '.join(SS_GAINS)}")
        self.name = gains
        self.leg = leg

    def reset(self, setup: Setup) -> None:
        """A new low level, every reference at 0."""
        self.low = LowLevel(joints_of(setup), SS_GAINS[self.name])

    def step(self, obs: Observation) -> Command:
        """The 16 voltages for the tick's joint reference."""
        self.low.joint_ref[:] = obs.reference
        ctrl = self.low(obs.q, obs.v)
        return Command(ctrl, info={"x_a": float(self.low.joints.x_a[self.leg, 0])})


class MotionControl(Controller):
    """The thesis's wheeled mode (Figs. 3.8, 4.11): the path tracker every 40 ms, the low level
    every 10 ms.

    The reference (``Observation.reference``) is a :class:`PathReference`; the tracker is
    stepped on the ``pose`` sensor. Logs ``command`` (the body velocity of the motion
    period), ``hip_ref`` and ``wheel_ref`` (the low level's references).

    Args:
        hysteresis: :class:`WheeledDrive`'s option.
        accel: :class:`WheeledDrive`'s bound on the wheel-reference change [m/s^2].
    """

    name = "thesis"

    def __init__(self, hysteresis: bool = False, accel: float | None = None) -> None:
        self.hysteresis = hysteresis
        self.accel = accel

    def reset(self, setup: Setup) -> None:
        """A new drive and tracker.

        Raises:
            ScenarioError: the reference is not a :class:`PathReference`.
        """
        reference = setup.observation.reference
        if not isinstance(reference, PathReference):
            raise ScenarioError(f"{type(self).__name__} follows a PathReference, got "
                                f"{type(reference).__name__}")
        self.joints = joints_of(setup)
        self.drive = WheeledDrive(self.joints, hysteresis=self.hysteresis, accel=self.accel)
        self.tracker = reference.tracker(MOTION_PERIOD)
        self._every = round(MOTION_PERIOD / setup.control_period)
        self._tick = 0
        self._cmd = STOPPED
        self._scale = 1.0

    def motion(self, obs: Observation, pose: PlanarPose, out: TrackerOutput) -> BodyVelocity:
        """The body velocity sent to the robot (default: the tracker's command)."""
        return out.command

    def step(self, obs: Observation) -> Command:
        """Every fourth tick the motion control; every tick the low level."""
        motion_tick = self._tick % self._every == 0
        if motion_tick:
            pose = pose_of(obs)
            self._cmd = self.motion(obs, pose, self.tracker(pose))
            self.drive.set_velocity(self._cmd, self._scale)
        self._tick += 1
        return self.command(self.drive(obs.q, obs.v), motion_tick)

    def command(self, ctrl: np.ndarray, motion_tick: bool) -> Command:
        """The tick's :class:`Command` with :meth:`info`."""
        return Command(ctrl, info=self.info())

    def info(self) -> dict[str, float | np.ndarray]:
        """The logged internals."""
        low = self.drive.low
        return {"command": np.array(self._cmd), "hip_ref": low.hip_ref.copy(),
                "wheel_ref": low.wheel_ref.copy()}


class ClimbControl(MotionControl):
    """:class:`MotionControl` over steps; in hybrid mode the legs lift the wheels over them.

    Logs also ``joint_ref`` (8,) and ``phase`` (front and rear pair's
    :class:`sims.lwr.hybrid.Phase`, 0 in wheeled mode).

    Args:
        steps: the steps ``(face x [m], height [m])`` for :class:`StepClimber` (hybrid
            mode: known as the obstacles of section 4.6.2 are), or None (wheeled mode).
    """

    name = "thesis"

    def __init__(self, steps: Sequence[tuple[float, float]] | None = None) -> None:
        super().__init__()
        self.steps = None if steps is None else tuple(steps)

    def reset(self, setup: Setup) -> None:
        """The wheeled start, plus the step climber in hybrid mode."""
        super().reset(setup)
        self.climber = None if self.steps is None else StepClimber(self.steps, MOTION_PERIOD)

    def motion(self, obs: Observation, pose: PlanarPose, out: TrackerOutput) -> BodyVelocity:
        """The tracker's command; in hybrid mode scaled to the climber's speed, legs posed.

        The whole body velocity is scaled, so that the wheels keep the directions of the
        tracking law: scaling ``v`` alone would turn the hips (and the planes the legs
        bend in) towards the lateral correction as ``v`` drops.
        """
        if self.climber is None or out.done:
            return out.command
        speed = self.climber(pose.x)
        self.drive.low.joint_ref[:] = self.climber.joint_ref
        scale = min(1.0, speed / out.command.v) if out.command.v > 0 else 1.0
        return BodyVelocity(*(scale * c for c in out.command))

    def info(self) -> dict[str, float | np.ndarray]:
        """The wheeled internals plus ``joint_ref`` and ``phase``."""
        row = super().info()
        row["joint_ref"] = self.drive.low.joint_ref.ravel().copy()
        c = self.climber
        row["phase"] = np.array([0.0, 0.0]) if c is None else np.array(
            [float(c.phase[True]), float(c.phase[False])])
        return row
