"""The skid-steer experiments of 003_bb7750d12d53ccc7.txt, Section IV: Set 1 and Set 2.

- ``skidsteer-circle`` (Set 1): the circle (42) ``x = cos(0.1 t - pi/2)``,
  ``y = sin(0.1 t - pi/2) + 1`` on the flat floor, heading along the tangent
  (``phi_d = 0.1 t``); the full circle takes 2 pi / 0.1 = 62.8 s.
- ``skidsteer-rotate`` (Set 2): rotation on the spot (the document gives no rate; 0.5
  rad/s here) on a rough seeded heightfield on which the rigid chassis rests on two or
  three wheels at a time.

Controllers C1, C2, C3 of :mod:`sims.skidsteer.controllers`, control period 12 ms. The
observation is the chassis (free flyer) and its four wheel joints in Pinocchio's
conventions, its ``reference`` a :class:`~sims.skidsteer.controllers.Reference`, no other
sensors; the setup a :class:`~sims.skidsteer.controllers.SkidsteerSetup`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np
import pinocchio as pin

import robots
import solvers
from robots.plant import FLOOR_FRICTION
from sims.controller import Observation
from sims.metrics import chattering_index, max_abs, rms, wrap_angle
from sims.scenario import Command, LogRow, Physics, Scenario
from sims.skidsteer.controllers import (
    CONTROLLERS,
    ArcReference,
    Gains,
    SkidSteerController,
    SkidsteerSetup,
    planar_state,
    wheel_indices,
)
from sims.skidsteer.plant import (
    CONTROL_PERIOD,
    RADIUS,
    ROBOT,
    WHEEL_POSITIONS,
    Plant,
    Terrain,
    build,
)
from sims.terrain import ground_height

LIFT_THRESHOLD = 5.0
"""A wheel whose measured normal force is below this is counted as lifted [N]."""


@dataclass(frozen=True)
class SkidsteerParams:
    """Options of the skid-steer scenarios.

    Attributes:
        timestep: physics step [s]; the 12 ms control period must be a whole multiple.
        rate: reference yaw rate [rad/s]; None: the scenario's ``default_rate``.
        saturate: clip the ARC's virtual input to what the allocation bounds allow.
        mu_hat: friction coefficient the controllers assume (allocation bounds, lateral
            force estimate); None: the ground's (1.0 on the floor, ``friction`` on the field).
        ks: slip compensation gain of (40) (C3) [N m/(rad/s)].
        amplitude: peak-to-peak height of the rough field [m] (Set 2).
        correlation: bump size of the rough field [m] (Set 2).
        friction: ground friction coefficient of the rough field (Set 2; dirt rather than
            the floor's 1.0, so that 50 N m wheels can turn the robot on the spot).
        push: a constant external force [N] on the chassis along world x from
            ``push_time`` on (a disturbance; 0 for none).
        push_time: [s].
        form: the allocation QP as written by hand (``"matrix"``) or its cvxpy form
            compiled once (``"cvxpy"``); C2 and C3.
    """

    timestep: float = 0.002
    rate: float | None = None
    saturate: bool = True
    mu_hat: float | None = None
    ks: float = 2.0
    amplitude: float = 0.04
    correlation: float = 0.25
    friction: float = 0.6
    push: float = 0.0
    push_time: float = 0.0
    form: str = "matrix"


class SkidsteerScenario(Scenario):
    """What Set 1 and Set 2 share: plant, controllers, logging, metrics and plots."""

    controllers: ClassVar[tuple[str, ...]] = CONTROLLERS
    default_controller: ClassVar[str] = "C3"
    control_period: ClassVar[float] = CONTROL_PERIOD
    Params: ClassVar[type] = SkidsteerParams
    key_metrics: ClassVar[tuple[str, ...]] = (
        "rms_error_x", "rms_error_y", "rms_error_heading", "chattering_index", "peak_wheel_speed"
    )
    outcome: ClassVar[tuple[tuple[str, str], ...]] = (
        ("error[0]", "x error [m]"), ("error[1]", "y error [m]"),
        ("error[2]", "heading error [rad]"), ("velocity[2]", "yaw rate [rad/s]"),
    )
    rough: ClassVar[bool] = False
    settle_time: ClassVar[float] = 0.0
    default_rate: ClassVar[float]

    params: SkidsteerParams

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The skid-steer plant on flat ground or on a rough field drawn from the seed."""
        p = self.params
        terrain = (
            Terrain(amplitude=p.amplitude, correlation=p.correlation, friction=p.friction)
            if self.rough else None
        )
        physics = build(terrain, random_state)
        physics.model.opt.timestep = p.timestep
        return physics

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """Place the robot on the ground, let it settle, build the reference."""
        self.plant = Plant(physics)
        self.robot = robots.load(ROBOT)
        self.wheels = wheel_indices(self.robot)
        model, data = physics.model, physics.data
        if self.rough:
            xy = WHEEL_POSITIONS + data.qpos[:2]
            data.qpos[2] = max(ground_height(physics, *w) for w in xy) + RADIUS + 0.005
            mujoco.mj_forward(model, data)
        if self.settle_time:
            mujoco.mj_step(model, data, round(self.settle_time / physics.timestep))
            data.qvel[:] = 0.0
        data.time = 0.0
        start = planar_state(*self.robot.mj_to_pin(data.qpos, data.qvel), self.wheels)
        self.reference = self.make_reference((start.x, start.y), start.phi)
        self.start = np.array([start.x, start.y])

    def make_controller(self, name: str) -> SkidSteerController:
        """C1, C2 or C3 with the scenario's ``ks``, ``saturate`` and ``form``."""
        p = self.params
        return SkidSteerController(name, Gains(ks=p.ks), saturate=p.saturate, form=p.form)

    def observe(self, physics: Physics, t: float) -> Observation:
        """The chassis and wheels in Pinocchio's conventions and the reference at ``t``."""
        q, v = self.robot.mj_to_pin(physics.data.qpos, physics.data.qvel)
        self._obs = Observation(t, q, v, reference=self.reference(t))
        return self._obs

    def setup(
        self, physics: Physics, backends: solvers.BackendFactory, first: Observation
    ) -> SkidsteerSetup:
        """The robot model, its wheel inertias and torque limits, and ``mu_hat``."""
        base = super().setup(physics, backends, first)
        model = self.robot.model
        inertia = np.diag(pin.crba(model, model.createData(), self.robot.q0))[self.wheels]
        return SkidsteerSetup(
            base.scenario, base.control_period, backends, base.actuators, first, self.robot,
            self.params, wheel_inertia=inertia,
            torque_limit=np.asarray(self.robot.torque_limits, dtype=float), mu_hat=self.mu_hat,
        )

    @property
    def rate(self) -> float:
        """The reference yaw rate [rad/s]."""
        return self.default_rate if self.params.rate is None else self.params.rate

    @property
    def mu_hat(self) -> float:
        """The friction coefficient the controllers assume."""
        if self.params.mu_hat is not None:
            return self.params.mu_hat
        return self.params.friction if self.rough else FLOOR_FRICTION[0]

    @abstractmethod
    def make_reference(self, start: tuple[float, float], heading: float) -> ArcReference:
        """The scenario's reference, given the settled start pose."""

    def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
        """A constant push on the chassis along world x from ``push_time`` on."""
        if self.params.push and physics.data.time >= self.params.push_time:
            physics.data.xfrc_applied[1, 0] = self.params.push

    def after_step(
        self, physics: Physics, random_state: np.random.Generator, command: Command
    ) -> LogRow:
        """The tick's observed state and reference, and the wheel loads after the tick."""
        obs = self._obs
        st, ref = planar_state(obs.q, obs.v, self.wheels), obs.reference
        return {
            "pose": np.array([st.x, st.y, st.phi]),
            "velocity": np.array([st.vx, st.vy, st.omega]),
            "ref_pose": np.array([ref.p[0], ref.p[1], ref.phi]),
            "ref_omega": ref.omega,
            "error": np.array([st.x - ref.p[0], st.y - ref.p[1], wrap_angle(st.phi - ref.phi)]),
            "wheel_speed": st.wheel_speed,
            "normal": self.plant.normal_forces(physics),
        }

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """Tracking, chattering, wheel speed, wheel lift and allocation metrics.

        ``rms_error_*``/``max_error_*``: position of ``o_r`` and heading against the
        reference [m, rad]; ``rms_error_omega``: yaw rate [rad/s]; ``chattering_index``:
        total variation of the four wheel torques per second [N m/s];
        ``chattering_yaw_rate``: total variation of the yaw rate per second [rad/s^2];
        ``peak_wheel_speed`` [rad/s]; ``peak_wheel_slip``: largest
        ``|omega_ri - omega_di|`` [rad/s]; ``lift_fraction``: share of ticks with a wheel
        below 5 N; ``peak_wheel_speed_lifted``: largest wheel speed of a lifted wheel;
        ``max_alloc_residual``: largest violation of the equalities (37) over the ticks
        whose request the bounds allowed (C2, C3); ``saturated_fraction``:
        share of ticks whose request was clipped; ``max_drift``: largest distance from
        the start [m]. A metric of a controller internal (``wheel_speed_d``, ``u_request``,
        ``u_d``, ``alloc_residual`` of :class:`~sims.skidsteer.controllers.SkidSteerController`)
        is NaN for a controller that does not log it (C1's allocation, a user's).
        """
        err = columns["error"]
        dt, nan = self.control_period, float("nan")
        ws = columns["wheel_speed"]
        lifted = columns["normal"] < LIFT_THRESHOLD
        out = {
            "rms_error_x": rms(err[:, 0]),
            "rms_error_y": rms(err[:, 1]),
            "rms_error_heading": rms(err[:, 2]),
            "max_error_x": max_abs(err[:, 0]),
            "max_error_y": max_abs(err[:, 1]),
            "max_error_heading": max_abs(err[:, 2]),
            "rms_error_omega": rms(columns["velocity"][:, 2] - columns["ref_omega"]),
            "chattering_index": chattering_index(columns["ctrl"], dt),
            "chattering_yaw_rate": chattering_index(columns["velocity"][:, 2], dt),
            "peak_wheel_speed": max_abs(ws),
            "peak_wheel_slip": (max_abs(ws - columns["wheel_speed_d"])
                                if "wheel_speed_d" in columns else nan),
            "lift_fraction": float(np.mean(lifted.any(axis=1))),
            "peak_wheel_speed_lifted": float(np.max(np.abs(ws[lifted]))) if lifted.any() else 0.0,
            "max_drift": float(np.max(np.linalg.norm(columns["pose"][:, :2] - self.start, axis=1))),
        }
        if not {"u_request", "u_d", "alloc_residual"} <= columns.keys():
            out["max_alloc_residual"] = nan
            out["saturated_fraction"] = nan
        else:
            met = np.all(columns["u_request"] == columns["u_d"], axis=1)
            ok = met & (columns["qp_found"] > 0)
            res = columns["alloc_residual"][ok]
            out["max_alloc_residual"] = float(np.max(np.abs(res))) if res.size else float("nan")
            out["saturated_fraction"] = float(np.mean(~met))
        return out

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """One PNG with trajectory, errors, torques, wheel speeds and wheel loads."""
        from sims.skidsteer.plots import run_figure

        path = out / "run.png"
        run_figure(columns, f"{self.name} [{self.controller}, {self.backend}]", path)
        return [path]


class SkidsteerCircle(SkidsteerScenario):
    """Set 1: the circle (42) on flat ground."""

    name: ClassVar[str] = "skidsteer-circle"
    summary: ClassVar[str] = "003 Set 1: skid-steer tracks the circle (42) on flat ground"
    default_duration: ClassVar[float] = 2.0 * np.pi / 0.1
    default_rate: ClassVar[float] = 0.1

    def make_reference(self, start: tuple[float, float], heading: float) -> ArcReference:
        """(42), radius 1 m about (0, 1), at ``rate`` [rad/s] (0.1 in the document)."""
        return ArcReference((0.0, 1.0), 1.0, self.rate, -np.pi / 2, 0.0)


class SkidsteerRotate(SkidsteerScenario):
    """Set 2: rotation on the spot on a rough seeded heightfield."""

    name: ClassVar[str] = "skidsteer-rotate"
    summary: ClassVar[str] = "003 Set 2: skid-steer rotates on the spot on rough ground"
    default_duration: ClassVar[float] = 20.0
    rough: ClassVar[bool] = True
    settle_time: ClassVar[float] = 0.5
    default_rate: ClassVar[float] = 0.5

    def make_reference(self, start: tuple[float, float], heading: float) -> ArcReference:
        """Hold the settled position, turn at ``rate`` from the settled heading."""
        return ArcReference(start, 0.0, self.rate, 0.0, heading)
