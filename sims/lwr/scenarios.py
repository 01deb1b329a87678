"""The experiments of 002_af88d1007f7aae78.txt, section 4.6, on the MuJoCo ``lwr`` plant.

- ``lwr-joint-step`` (section 4.6.1): the body fixed in the air, the reference of joint 1
  of the front-left leg steps from 0 to 1 rad; controller ``4.9`` (tuned gains, about
  7.5 % overshoot in the thesis, Fig. 4.23) or ``4.45`` (Pinto et al., about 14.7 %,
  Fig. 4.22).
- ``lwr-line`` / ``lwr-curve`` (section 4.6.4, Tables 4.10-4.13): from (-0.601, 0.266) at
  -10 deg, follow the line (0, 0) -> (3, 4) or the arc (0, 0) -> (1.5, -2.5) about
  (0.75, -1.25) and stop within 3 cm of the target.
- ``lwr-climb`` (section 4.6.2): drive in wheeled mode over two 0.200 x 0.400 m obstacles,
  4 cm and 6 cm high.

Every scenario's built-in controller (:mod:`sims.lwr.controllers`) runs the low level of
:mod:`sims.lwr.lowlevel` at 10 ms; the wheeled ones run the motion control of
:mod:`sims.lwr.tracking` every 40 ms through :class:`sims.lwr.drive.WheeledDrive`. The
scenarios observe ``q``, ``v`` in Pinocchio's conventions and the sensors of
:mod:`sims.lwr.setup`; the wheeled ones give the path as a
:class:`~sims.lwr.tracking.PathReference` and judge the progress along it themselves with
the state machine of Fig. 4.14 (the segment, the stop), so that their metrics hold for any
controller.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

import robots
import solvers
from sims.controller import Command, Controller, Observation, Setup
from sims.lwr.controllers import ClimbControl, JointStepControl, MotionControl
from sims.lwr.lowlevel import SS_GAINS
from sims.lwr.plant import (
    CONTROL_PERIOD,
    LEGS,
    MOTION_PERIOD,
    ROBOT,
    LwrPlant,
    PlanarPose,
    build,
    world_geom,
)
from sims.lwr.setup import LwrJoints, LwrSetup
from sims.lwr.tracking import (
    TOL_DIST,
    Curve,
    Line,
    PathReference,
    SpeedProfile,
    Trajectory,
)
from sims.metrics import wrap_angle
from sims.scenario import LogRow, Physics, Scenario
from workbench.errors import ScenarioError

START = (-0.601, 0.266, np.radians(-10.0))
"""Start pose of the line and curve runs (section 4.6.4): (x [m], y [m], heading [rad])."""
CONVERGED = 0.05
"""A run has converged (Table 4.13) from the tick after which |dist| stays below this [m]."""


def set_planar_pose(physics: Physics, x: float, y: float, theta: float) -> None:
    """Place the free-floating robot at ``(x, y)`` with heading ``theta`` (height kept)."""
    data = physics.data
    data.qpos[0:2] = (x, y)
    data.qpos[3:7] = (np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2))
    data.qvel[:] = 0.0
    mujoco.mj_forward(physics.model, data)


def settling_time(t: np.ndarray, y: np.ndarray, ref: float, t_step: float,
                  band: float = 0.02) -> float:
    """Time from ``t_step`` after which ``y`` stays within ``band * |ref|`` of ``ref`` [s].

    NaN if it never settles within the record.
    """
    outside = np.abs(y - ref) > band * abs(ref)
    if outside[-1]:
        return float("nan")
    idx = np.flatnonzero(outside)
    last = t[idx[-1] + 1] if idx.size else t[0]
    return float(max(last - t_step, 0.0))


class LwrScenario(Scenario):
    """An lwr scenario: the plant's read-outs, the Pinocchio state, the :class:`LwrSetup`."""

    plant: LwrPlant
    joints: LwrJoints

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The plant's read-outs and the joints' places in the Pinocchio state."""
        self.plant = LwrPlant(physics)
        self.joints = LwrJoints.from_model(robots.load(ROBOT).model)

    def setup(self, physics: Physics, backends: solvers.BackendFactory, first: Observation
              ) -> Setup:
        """An :class:`LwrSetup` with ``robots.load("lwr")`` and its joint map."""
        base = super().setup(physics, backends, first)
        fields = {**vars(base), "robot": robots.load(ROBOT)}
        return LwrSetup(**fields, joints=self.joints)


@dataclass(frozen=True)
class JointStepParams:
    """Options of ``lwr-joint-step``.

    Attributes:
        step: reference after the step [rad] (1 in section 4.6.1).
        step_time: time of the step [s].
        leg: the leg whose joint 1 steps (``fl``, ``fr``, ``rl``, ``rr``).
    """

    step: float = 1.0
    step_time: float = 0.1
    leg: str = "fl"


class LwrJointStep(LwrScenario):
    """Section 4.6.1: a 0 -> 1 rad step of a non-rigid joint with the body fixed.

    The reference (``Observation.reference``) is the non-rigid joints' angles, (4, 2) [rad]:
    0 but for joint 1 of ``leg``, ``step`` from ``step_time`` on. No sensors.

    Overshoot with (4.9) / (4.45): 1.5 / 12.5 % here, 7.53 / 14.7 % in the thesis. No
    documented parameter read otherwise closes the gap for (4.9) without breaking
    (4.45) (measured on this plant): armature (J1, not given) 0.001-0.05 kg m^2 gives
    1.4-1.6 / 12.4-13.1 %; the spring damper of Table 4.9 (0.239 instead of Table 4.2's
    0.477 N m s) 1.6 / 12.7 %; no spring limit, the same; the controller every 20 ms
    -1.0 / 1.6 %, every 5 ms 12.8 / 31.6 %. What moves both is the load the joint lifts,
    which the thesis does not give (pose of the fixed body, joint 2, the omni bar): half
    gravity 3.1 / 18.4 %, none 5.8 / 26.6 %, joint 2 held at +-1.5 rad 2.7-2.9 /
    14.8-16.3 %. In every case (4.9) stays 2-5 times below 7.5 % while (4.45) brackets
    14.7 %: the two figures are not one setting of this model.
    """

    name: ClassVar[str] = "lwr-joint-step"
    summary: ClassVar[str] = "002 4.6.1: non-rigid joint step 0 -> 1 rad, state-space control"
    controllers: ClassVar[tuple[str, ...]] = tuple(SS_GAINS)
    default_controller: ClassVar[str] = "4.9"
    default_duration: ClassVar[float] = 3.0
    control_period: ClassVar[float] = CONTROL_PERIOD
    Params: ClassVar[type] = JointStepParams
    key_metrics: ClassVar[tuple[str, ...]] = ("overshoot", "settling_time", "final_error")
    outcome: ClassVar[tuple[tuple[str, str], ...]] = (
        ("theta_abs", "joint angle [rad]"), ("voltage", "motor voltage [V]"),
    )
    params: JointStepParams

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The robot welded in the air, legs hanging free."""
        if self.params.leg not in LEGS:
            raise ScenarioError(f"unknown leg {self.params.leg!r}; valid legs: {', '.join(LEGS)}")
        if self.duration <= self.params.step_time:
            raise ScenarioError(
                f"duration {self.duration:g} s ends before the step at step_time = "
                f"{self.params.step_time:g} s; give a longer duration (default "
                f"{self.default_duration:g} s)"
            )
        return build(fixed_base=True)

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """Every reference at 0."""
        super().initialize_episode(physics, random_state)
        self.leg = LEGS.index(self.params.leg)
        self.ref = np.zeros((len(LEGS), 2))

    def make_controller(self, name: str) -> Controller:
        """The low level with the gains ``name`` ((4.9) or (4.45))."""
        return JointStepControl(name, LEGS.index(self.params.leg))

    def observe(self, physics: Physics, t: float) -> Observation:
        """The state and the joint reference, stepped at ``step_time``."""
        q, v = self.plant.state(physics)
        self.ref = np.zeros((len(LEGS), 2))
        self.ref[self.leg, 0] = self.params.step if t >= self.params.step_time - 1e-9 else 0.0
        return Observation(t, q, v, {}, self.ref)

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> LogRow:
        """Reference, absolute and relative angle of the joint and its voltage."""
        th_rel, _, th_abs, _ = self.joints.nonrigid_state(*self.plant.state(physics))
        return {
            "ref": float(self.ref[self.leg, 0]),
            "theta_abs": float(th_abs[self.leg, 0]),
            "theta_rel": float(th_rel[self.leg, 0]),
            "voltage": float(command.ctrl[4 * self.leg + 1]),
        }

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """``overshoot`` [%], ``settling_time`` (2 %) [s], ``final_error`` [rad], ``peak`` [rad]."""
        t = columns["t"] + self.control_period  # the state is read after the tick's physics
        y = columns["theta_abs"]
        after = t > self.params.step_time
        peak = float(np.max(y[after]))
        step = self.params.step
        return {
            "overshoot": 100.0 * (peak - step) / step,
            "settling_time": settling_time(t[after], y[after], step, self.params.step_time),
            "final_error": float(step - y[-1]),
            "peak": peak,
        }

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """Figs. 4.22 / 4.23: the joint angle against its step reference."""
        from sims.lwr.plots import joint_step_figure

        return [joint_step_figure(columns, self.controller, out / "joint_step.png")]


@dataclass(frozen=True)
class TrackingParams:
    """Options of the wheeled scenarios.

    Attributes:
        v_nom: cruise speed of (4.13) [m/s] (0.70).
        v_final: arrival speed of (4.13) [m/s] (0.20).
        tol: stop tolerance [m] (TOL_DIST, 3 cm).
        start: start pose (x [m], y [m], heading [rad]).
        timestep: physics step [s] (the 10 ms period must be a whole multiple); the ward
            run at 1 ms and at 2 ms reaches the target at the same time (52.4 s) with the
            same final error (0.034 m), so 2 ms is the default.
    """

    v_nom: float = 0.70
    v_final: float = 0.20
    tol: float = TOL_DIST
    start: tuple[float, float, float] = START
    timestep: float = 0.002


class LwrWheeled(LwrScenario):
    """A wheeled-mode run: the motion control every 40 ms, the low level every 10 ms.

    The reference is the path (:class:`PathReference`); sensors: ``pose``. The log's
    ``segment``, ``done`` and tracking errors are the scenario's judgement of the progress
    (Fig. 4.14's state machine on the pose every 40 ms, as the thesis's controller).
    """

    controllers: ClassVar[tuple[str, ...]] = ("thesis",)
    default_controller: ClassVar[str] = "thesis"
    control_period: ClassVar[float] = CONTROL_PERIOD
    Params: ClassVar[type] = TrackingParams
    key_metrics: ClassVar[tuple[str, ...]] = (
        "reached", "time_to_target", "final_e_dist", "max_abs_dist"
    )
    outcome: ClassVar[tuple[tuple[str, str], ...]] = (
        ("dist", "distance to the path [m]"), ("e_theta", "heading error [rad]"),
        ("e_dist", "distance to go [m]"),
    )
    params: TrackingParams

    def world(self, spec: mujoco.MjSpec) -> None:  # noqa: B027 (optional hook)
        """Add walls or obstacles to the spec (default: the bare floor)."""

    @abstractmethod
    def make_path(self) -> Sequence[Trajectory]:
        """The trajectories to follow."""

    def make_reference(self) -> PathReference:
        """The path of :meth:`make_path` with the speed profile and stop tolerance."""
        p = self.params
        return PathReference(tuple(self.make_path()), SpeedProfile(p.v_nom, p.v_final), p.tol)

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The plant with this scenario's world."""
        return build(self.world, timestep=self.params.timestep)

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """Place the robot at the start pose; the reference and its progress."""
        super().initialize_episode(physics, random_state)
        set_planar_pose(physics, *self.params.start)
        self.reference = self.make_reference()
        self.progress = self.reference.tracker(MOTION_PERIOD)
        self.every = round(MOTION_PERIOD / self.control_period)

    def make_controller(self, name: str) -> Controller:
        """The thesis's motion control."""
        return MotionControl()

    def observe(self, physics: Physics, t: float) -> Observation:
        """The state, the ``pose`` sensor (and the scenario's others), the path."""
        q, v = self.plant.state(physics)
        return Observation(t, q, v, self.sensors(physics), self.reference)

    def advance(self, physics: Physics, random_state: np.random.Generator, tick: int) -> None:
        """Every motion period, the progress along the path at the pose of the tick."""
        if tick % self.every == 0:
            self.progress(self.plant.pose(physics))

    def sensors(self, physics: Physics) -> dict[str, np.ndarray]:
        """``pose``: the body's planar pose (x, y, theta)."""
        return {"pose": np.array(self.plant.pose(physics))}

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> LogRow:
        """Pose, tracking errors and progress, measured joint values, height, contacts."""
        pose = self.plant.pose(physics)
        err = self.reference.path[self.progress.segment].errors(pose)
        q, v = self.plant.state(physics, base=False)
        return {
            "pose": np.array(pose),
            "e_dist": err.e_dist,
            "dist": err.dist,
            "e_theta": err.e_theta,
            "segment": float(self.progress.segment),
            "done": float(self.progress.done),
            "hip": self.joints.hip_angles(q).copy(),
            "wheel": self.joints.wheel_rates(v).copy(),
            "height": float(physics.data.xpos[self.plant.body_id, 2]),
            "world_contacts": float(self.plant.world_contacts(physics)),
        }

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """Tables 4.12 and 4.13 and the run's own figures.

        ``final_e_dist`` [m]: distance to the final target at the end of the run;
        ``final_e_theta`` [rad]: the reference heading at the target minus the final
        heading; ``mean_dist``, ``mean_e_theta``: averages over the last trajectory from the
        tick after which ``|dist|`` stays below 5 cm (convergence) to the stop (Table 4.13);
        ``max_abs_dist`` [m]: largest distance to the trajectory over the run;
        ``time_to_target`` [s] (NaN if never reached); ``reached`` (1 or 0);
        ``wall_contact_ticks``: ticks with a robot-wall or robot-obstacle contact.
        """
        pose = columns["pose"]
        final = self.reference.path[-1]
        end = final.errors(_pose(pose[-1]))
        done = columns["done"] > 0
        t = columns["t"] + self.control_period
        last = columns["segment"] == len(self.reference.path) - 1
        moving = last & ~done
        away = np.flatnonzero(moving & (np.abs(columns["dist"]) >= CONVERGED))
        window = moving.copy()
        if away.size:
            window[: away[-1] + 1] = False
        return {
            "final_e_dist": end.e_dist,
            "final_e_theta": float(wrap_angle(end.alpha - pose[-1, 2])),
            "mean_dist": float(np.mean(columns["dist"][window])) if window.any() else float("nan"),
            "mean_e_theta": (float(np.mean(columns["e_theta"][window])) if window.any()
                             else float("nan")),
            "max_abs_dist": float(np.max(np.abs(columns["dist"]))),
            "time_to_target": float(t[np.argmax(done)]) if done.any() else float("nan"),
            "reached": float(done.any()),
            "wall_contact_ticks": float(np.count_nonzero(columns["world_contacts"])),
        }

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """Figs. 4.29 and 4.30: position, heading and the tracking errors against time."""
        from sims.lwr.plots import tracking_figures

        return tracking_figures(columns, self.reference.path, self.name, out)


def _pose(row: np.ndarray) -> PlanarPose:
    """A logged pose row as a :class:`PlanarPose`."""
    return PlanarPose(float(row[0]), float(row[1]), float(row[2]))


class LwrLine(LwrWheeled):
    """Table 4.10: the line (0, 0) -> (3.0, 4.0), inclination 0.927 rad."""

    name: ClassVar[str] = "lwr-line"
    summary: ClassVar[str] = "002 4.6.4: line tracking (0, 0) -> (3, 4), P laws of Table 4.7"
    default_duration: ClassVar[float] = 12.0

    def make_path(self) -> Sequence[Trajectory]:
        """One line."""
        return [Line((0.0, 0.0), (3.0, 4.0))]


CURVE_VIA = (0.75 + 1.4577 * 0.8575, -1.25 + 1.4577 * 0.5145)
"""The intermediate point of the curve [m]: Table 4.11 gives start, target, centre and
radius but no intermediate point; this is the middle of the clockwise half-circle, the
one whose end tangent is Table 4.12's target angle -2.608 rad."""


class LwrCurve(LwrWheeled):
    """Table 4.11: the half-circle (0, 0) -> (1.5, -2.5), centre (0.75, -1.25), r 1.458 m."""

    name: ClassVar[str] = "lwr-curve"
    summary: ClassVar[str] = "002 4.6.4: curve tracking (0, 0) -> (1.5, -2.5), PD laws of Table 4.8"
    default_duration: ClassVar[float] = 12.0

    def make_path(self) -> Sequence[Trajectory]:
        """One arc."""
        return [Curve((0.0, 0.0), (1.5, -2.5), CURVE_VIA)]


OBSTACLES = ((1.3, 0.04), (2.6, 0.06))
"""The climbing obstacles: front face x [m] and height [m]; 0.200 x 0.400 m each (4.6.2).
Fig. 4.24 gives their positions only as a picture; these are chosen on a straight run."""


CLIMB_START = (-0.6, 0.0, 0.0)
"""Start pose of ``lwr-climb``: on the line, heading along it (Fig. 4.24 shows it only in a
picture). From :data:`START`, 0.27 m beside the line at -10 deg, the robot still swings
across the line (+-0.2 m, heading -0.2 rad) when it meets the first step; one front wheel
meets it first and the outcome depended on the last bit (module docstring of
:class:`LwrClimb`)."""
CLIMB_MODES = ("wheeled", "hybrid")
"""``lwr-climb`` modes: wheels only (section 4.6.2), or legs and wheels (:mod:`sims.lwr.hybrid`)."""


@dataclass(frozen=True)
class ClimbParams(TrackingParams):
    """Options of ``lwr-climb`` (besides the tracking ones).

    Attributes:
        heights: heights of obstacles 1 and 2 [m] (4 and 6 cm in section 4.6.2).
        start: start pose (x [m], y [m], heading [rad]), :data:`CLIMB_START`.
        mode: ``wheeled`` or ``hybrid`` (:data:`CLIMB_MODES`).
    """

    heights: tuple[float, float] = (OBSTACLES[0][1], OBSTACLES[1][1])
    start: tuple[float, float, float] = CLIMB_START
    mode: str = "wheeled"


class LwrClimb(LwrWheeled):
    """Section 4.6.2: straight over two 0.200 x 0.400 m obstacles, 4 and 6 cm high.

    The thesis passes both in 10.8 s ("up to 1.2 times higher than the wheels' radius").
    On each front leg the passive omni wheel (radius 5 cm, 0.11 m ahead of the driving
    wheel) meets a step first. A free wheel pushed against a step edge at height ``h`` is
    lifted only through the edge's normal, at ``acos((r - h) / r)`` from the vertical:
    78 deg for 4 cm (a push of about 5 times the wheel's load lifts it) and at or below
    the axle for ``h >= r``, where no push lifts it and, free to turn, it gets no lift
    from friction on the face. In wheeled mode (``mode="wheeled"``) the 4 cm step is
    passed as the push folds the leg's non-rigid joints (the omni wheel rides up at the
    second try); at the 6 cm step the robot backs off and retries until a fold tilts
    L3 far enough to put the omni wheel's axle above the edge, a chaotic event whose
    time varies by seconds with a millimetre of start pose. ``mode="hybrid"`` lifts the
    wheels over each step with the legs (:mod:`sims.lwr.hybrid`).

    Start: :data:`CLIMB_START`, on the line. From the line runs' :data:`START` the robot
    met the first step still swinging across the line, and a perturbation of 1e-9 m
    stayed below 1e-8 m up to that contact (2.06 s), then grew to 0.1 m by 5.2 s: which
    front wheel hit first decided whether it climbed, looped back or tipped. No decision
    of the drive was on a knife edge before that contact (no hip flip, no wheel-reference
    bound in this scenario, a continuous heading law).
    """

    name: ClassVar[str] = "lwr-climb"
    summary: ClassVar[str] = "002 4.6.2: climb 4 cm and 6 cm obstacles, wheeled or hybrid mode"
    default_duration: ClassVar[float] = 14.0
    hybrid_duration: ClassVar[float] = 18.0  # both steps take 15.9-16.0 s with the legs
    Params: ClassVar[type] = ClimbParams
    params: ClimbParams

    def __init__(self, controller: str | Controller | None = None, backend: str = "daqp",
                 settings: Any = "mid",
                 duration: float | None = None, **options: Any) -> None:
        if duration is None and options.get("mode") == "hybrid":
            duration = self.hybrid_duration
        super().__init__(controller, backend, settings, duration, **options)

    @property
    def obstacles(self) -> tuple[tuple[float, float], ...]:
        """Front face x [m] and height [m] of each obstacle."""
        return tuple((x, h) for (x, _), h in zip(OBSTACLES, self.params.heights, strict=True))

    def world(self, spec: mujoco.MjSpec) -> None:
        """The two obstacles across the robot's path."""
        for i, (x, h) in enumerate(self.obstacles):
            world_geom(spec, spec.worldbody, f"obstacle{i + 1}", [0.1, 0.2, h / 2],
                       [x + 0.1, 0.0, h / 2], [0.8, 0.35, 0.2, 1.0])

    def make_path(self) -> Sequence[Trajectory]:
        """A straight line from the start over both obstacles to x = 3.6 m."""
        return [Line((0.0, 0.0), (3.6, 0.0))]

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The plant with the obstacles (after checking ``mode``)."""
        if self.params.mode not in CLIMB_MODES:
            raise ScenarioError(f"unknown lwr-climb mode {self.params.mode!r}; valid modes: "
                                f"{', '.join(CLIMB_MODES)}")
        return super().build_physics(random_state)

    def make_controller(self, name: str) -> Controller:
        """The motion control; in hybrid mode the legs lift the wheels over the steps."""
        return ClimbControl(self.obstacles if self.params.mode == "hybrid" else None)

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> LogRow:
        """The wheeled log plus roll and pitch [rad] and ``qpos``."""
        row = dict(super().after_step(physics, random_state, command))
        R = physics.data.xmat[self.plant.body_id]
        row["roll"] = float(np.arctan2(R[7], R[8]))
        row["pitch"] = float(-np.arcsin(np.clip(R[6], -1.0, 1.0)))
        row["qpos"] = physics.data.qpos.copy()
        return row

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The tracking metrics plus, per obstacle ``k`` (1, 2), ``obstacle{k}_passed``,
        ``obstacle{k}_time`` [s] (NaN if not passed), ``obstacle{k}_max_roll`` and
        ``obstacle{k}_max_pitch`` [rad] (largest magnitudes from the front wheels reaching
        its face to the rear wheels leaving it, or to the end), and ``obstacles_passed``,
        ``first_obstacle_passed``, ``second_obstacle_passed``, ``time_past_obstacles`` [s],
        ``max_height_change`` [m].

        An obstacle is passed when the rear wheels (0.25 m behind the body centre, plus the
        0.16 m of the omni bar and wheel) are beyond its far edge.
        """
        out = super().metrics(columns)
        x = columns["pose"][:, 0]
        t = columns["t"] + self.control_period
        rear, front = x - 0.25 - 0.16, x + 0.25 + 0.16
        passed = []
        for k, (ox, _) in enumerate(self.obstacles, start=1):
            beyond = rear > ox + 0.2
            passed.append(bool(beyond.any()))
            end = int(np.argmax(beyond)) if beyond.any() else len(t) - 1
            on = (front >= ox) & (np.arange(len(t)) <= end)
            out[f"obstacle{k}_passed"] = float(beyond.any())
            out[f"obstacle{k}_time"] = float(t[end]) if beyond.any() else float("nan")
            for name in ("roll", "pitch"):
                out[f"obstacle{k}_max_{name}"] = (float(np.max(np.abs(columns[name][on])))
                                                  if on.any() else 0.0)
        out["obstacles_passed"] = float(sum(passed))
        out["first_obstacle_passed"] = float(passed[0])
        out["second_obstacle_passed"] = float(passed[1])
        out["time_past_obstacles"] = out[f"obstacle{len(passed)}_time"]
        out["max_height_change"] = float(np.max(columns["height"]) - columns["height"][0])
        return out

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """Figs. 4.29-4.30 and, like Fig. 4.25, snapshots of the climb with its time series."""
        from sims.lwr.plots import climb_figure

        paths = super().plot(columns, out)
        physics = self.build_physics(np.random.default_rng(0))
        return [*paths, climb_figure(columns, physics, self.obstacles, out / "climb.png")]
