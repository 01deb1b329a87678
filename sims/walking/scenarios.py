"""Preview-ZMP walking experiments of 001_f61f3f659a58f28f.txt, section VII (minihumanoid, talos).

- ``humanoid-walk``: 12 steps on level ground (Fig. 6): the measured ZMP (12) against
  its reference, inside the support polygon, no fall.
- ``humanoid-slope``: the same on a slope (20 deg in 001, Fig. 7), ``slope_deg`` > 0
  uphill, < 0 downhill.
- ``humanoid-push``: a lateral push on the torso in single support; the LQ law (16)
  plans ZMPs outside the sole, the constrained QP keeps its plan inside.
- ``humanoid-servo``: the joints as AX-12 position servos (section III.C) driven
  through the position-to-torque converter (:mod:`sims.walking.servo_converter`), ``open``
  (datasheet gain) or ``adaptive``.

Robots: ``minihumanoid`` (001's scale: 1.5 kg, zc 0.165 m, T = 10 ms, 0.6 s steps of
4 cm) and ``talos`` (90 kg, zc 0.8 m, T = 5 ms, 0.8 s steps of 15 cm after a 1.2 s
stand, preview 1.2 s); the gait can be changed per run (``step_length``,
``step_duration``, ``double_support``, ``com_height``).

Controllers (:class:`sims.walking.controller.WalkingController`): the CoM planner,
``lq`` (16) or ``qp`` (constrained), for the first three; ``open`` / ``adaptive``
converters for ``humanoid-servo`` (its planner is an option). The whole-body QP runs at
1 kHz on the run's backend; the CoM plan every ``T``. A controller is built for a
:class:`sims.walking.controller.WalkingSetup` (the robot, the plan, gravity, the standing
pose, the servos' gain) and observes, in the ground frame
(:class:`sims.walking.plant.GroundFrame`), ``q`` and ``v`` and the sensors of the last
physics step (NaN before the first):

- ``zmp``: (2,) the measured ZMP (12) [m];
- ``corner_forces``: (2, 4) the sole-corner force sensors f1..f4 per foot [N];
- ``servo_torque``: (na,) the servos' output torques [N m] (``humanoid-servo``).

``Observation.reference`` is the tick's ZMP reference (2,) [m]. The scenario logs the
plant's quantities (ZMPs, support, corners, CoM, torques, tilt); the built-in controller
adds ``zmp_plan``, ``com_ref``, ``tau_d`` and ``plan_found``, and the metrics that need
them are NaN for a controller that does not log them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
import pinocchio as pin

import robots
import solvers
from robots.actuators import AX12_DEAD_ZONE_DEG, kp_from_proportional_zone
from sims.controller import Command, Controller, Observation
from sims.metrics import max_abs, rms
from sims.scenario import LogRow, Physics, Scenario
from sims.walking.com_planner import PLANNERS
from sims.walking.controller import (
    CONVERTERS,
    Gains,
    Tuning,
    WalkingController,
    WalkingQP,
    WalkingSetup,
    make_plan,
    standing_pose,
)
from sims.walking.plant import (
    WALKERS,
    GroundFrame,
    WalkerSpec,
    build_physics,
    dead_zone,
    ground_rotation,
    sole_sites,
    torque_sensor,
)
from sims.walking.zmp_measure import (
    ContactZmp,
    PlantReadings,
    SoleSensors,
    ZmpMeasurement,
    support_margins_kernel,
)
from workbench.errors import ScenarioError

FALL_HEIGHT = 0.6
"""The robot has fallen when its CoM is below this fraction of ``zc`` [-]."""

LOADED = 0.05
"""A foot carrying less than this fraction of the total normal force is not in the polygon."""

KNEE_BEND = {"minihumanoid": {"knee": 0.6, "hip_pitch": -0.3, "ankle_pitch": -0.3}}
"""Joint angles [rad] the standing-pose search starts from (knees bent), by robot."""


@dataclass(frozen=True)
class WalkingParams:
    """Options of the walking scenarios.

    Attributes:
        robot: ``minihumanoid`` or ``talos``.
        n_steps: forward steps.
        slope_deg: ground slope [deg], > 0 uphill along +x.
        friction: sliding friction of floor and soles; None: the description's (1.0).
        mu: friction coefficient the whole-body QP assumes.
        feedback: re-read the CoM state from the plant every planning tick (False: the
            plan runs open loop, Kajita's original scheme).
        zmp_margin: the QP planner keeps its ZMP this far inside the sole [m].
        push_force: lateral force on the torso [N] (0: none).
        push_time: start of the push [s].
        push_duration: [s].
        planner: CoM planner of ``humanoid-servo`` (``lq`` or ``qp``).
        posture_weight: posture task weight of the whole-body QP.
        orientation_weight: base orientation task weight.
        force_weight: regularisation of the contact forces [1/N^2]; None:
            ``sims.walking.controller.FORCE_WEIGHT / (m g)^2``, the same trade-off against
            the (mass-independent) acceleration tasks for every robot's weight.
        momentum_weight: the whole-body QP's angular-momentum task, relative to the CoM
            task in ZMP terms (0: off; :class:`sims.walking.controller.WalkingController`).
        contacts: ``"corners"`` (four soft point contacts per sole) or ``"soles"`` (one
            rigid 6-D contact per sole in its contact wrench cone).
        step_length: [m]; None: the walker's (:data:`sims.walking.plant.WALKERS`).
        step_duration: single plus double support [s]; None: the walker's.
        double_support: [s]; None: the walker's.
        com_height: ``zc`` above the sole plane (along its normal) [m]; None: the walker's.
    """

    robot: str = "minihumanoid"
    n_steps: int = 12
    slope_deg: float = 0.0
    friction: float | None = None
    mu: float = 0.6
    feedback: bool = True
    zmp_margin: float = 0.005
    push_force: float = 0.0
    push_time: float = 1.25
    push_duration: float = 0.1
    planner: str = "qp"
    posture_weight: float = 1e-4
    orientation_weight: float = 1.0
    force_weight: float | None = None
    momentum_weight: float = 1.0
    contacts: str = "corners"
    step_length: float | None = None
    step_duration: float | None = None
    double_support: float | None = None
    com_height: float | None = None

    def walker(self) -> WalkerSpec:
        """The robot's :class:`WalkerSpec` with this run's gait overrides."""
        gait = ("step_length", "step_duration", "double_support", "com_height")
        changes = {k: getattr(self, k) for k in gait if getattr(self, k) is not None}
        return dataclasses.replace(WALKERS[self.robot], **changes)

    def tuning(self) -> Tuning:
        """The walking controller's options of this run."""
        return Tuning(**{f.name: getattr(self, f.name) for f in dataclasses.fields(Tuning)})


class HumanoidWalk(Scenario):
    """Level walking (001, Fig. 6); the other walking scenarios change its defaults."""

    name: ClassVar[str] = "humanoid-walk"
    summary: ClassVar[str] = "001: preview-ZMP walking, 12 steps on level ground (Fig. 6)"
    controllers: ClassVar[tuple[str, ...]] = PLANNERS
    default_controller: ClassVar[str] = "qp"
    default_duration: ClassVar[float] = 9.4
    control_period: ClassVar[float] = 0.001
    Params: ClassVar[type] = WalkingParams
    key_metrics: ClassVar[tuple[str, ...]] = (
        "fell", "distance", "rms_zmp_error_x", "rms_zmp_error_y", "zmp_outside_fraction"
    )
    outcome: ClassVar[tuple[tuple[str, str], ...]] = (
        ("zmp[0]", "ZMP x [m]"), ("zmp[1]", "ZMP y [m]"), ("com[2]", "CoM height [m]"),
    )
    defaults: ClassVar[dict[str, object]] = {}
    robot_defaults: ClassVar[dict[str, dict[str, object]]] = {}
    """Per robot, defaults over ``defaults`` (options given to the run still win)."""
    servo: ClassVar[bool] = False

    params: WalkingParams

    def __init__(self, controller: str | Controller | None = None, backend: str = "daqp",
                 settings: object = "mid", duration: float | None = None,
                 **options: Any) -> None:
        robot = str(options.get("robot", WalkingParams.robot))
        merged = {**self.defaults, **self.robot_defaults.get(robot, {}), **options}
        super().__init__(controller, backend, settings, duration, **merged)
        p = self.params
        if p.robot not in WALKERS:
            raise ScenarioError(f"unknown walker {p.robot!r}; valid: {', '.join(WALKERS)}")
        if duration is None:  # the default is minihumanoid's; others take as much longer
            end = make_plan(p.walker(), p.n_steps).t[-1]
            self.duration += end - make_plan(WALKERS["minihumanoid"], p.n_steps).t[-1]
        if p.planner not in PLANNERS:
            raise ScenarioError(f"unknown planner {p.planner!r}; valid: {', '.join(PLANNERS)}")

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The robot on level or sloped ground, torque motors or position servos."""
        p = self.params
        self.robot = robots.load(p.robot)
        self.walker = p.walker()
        self.Rg = ground_rotation(p.slope_deg)
        kp = None
        if self.servo:
            kp = np.array([kp_from_proportional_zone(t) for t in self.robot.torque_limits])
        self.servo_kp = kp
        return build_physics(self.robot, self.walker, p.slope_deg, kp, p.friction)

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """Stand on both feet (knees bent, CoM at ``zc``), settled; the plan and the sensors."""
        p, r, w = self.params, self.robot, self.walker
        model, data = physics.model, physics.data
        gravity = self.Rg.T @ model.opt.gravity
        self.gravity = gravity
        offset = w.com_height * gravity[:2] / -gravity[2]
        q_init = r.q0.copy()
        for joint, angle in KNEE_BEND.get(p.robot, {}).items():
            for side in ("l", "r"):
                q_init[r.model.joints[r.model.getJointId(f"{side}_{joint}")].idx_q] = angle
        cmodel = pin.Model(r.model)
        cmodel.gravity = pin.Motion(gravity, np.zeros(3))
        self.pin_model, self.pin_data = cmodel, cmodel.createData()
        com0 = np.array([-offset[0], -offset[1], w.com_height])
        q_stand = self.q_stand = standing_pose(cmodel, w, q_init, com0, self.Rg.T)
        self.frame = GroundFrame(r, self.Rg)
        qpos, qvel = self.frame.to_mj(q_stand, np.zeros(r.model.nv))
        data.qpos[:] = qpos
        data.qvel[:] = qvel
        if self.servo:
            data.ctrl[:] = qpos[7:]
        mujoco.mj_forward(model, data)
        self.plan = make_plan(w, p.n_steps)
        self.sink = 0.0  # on servos the plant starts from the position commands, unsettled
        if not self.servo:  # the torques of the built-in whole-body QP holding the pose
            qp = WalkingQP(cmodel, r, w, q_stand, self.backends, p.tuning(), Gains())
            self.sink = settle(physics, qp.standing_torques(q_stand), self.Rg[:, 2])
        self.sensors = SoleSensors(model, sole_sites(w), w.corners, self.Rg)
        self.contact_zmp = ContactZmp(
            model, [r.mj_contact_geoms[c] for foot in w.corners for c in foot], self.Rg
        )
        self.corner_sites = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, c) for f in w.corners for c in f]
        )
        self.tau_adr = np.array([
            model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, torque_sensor(j))]
            for j in r.actuated_joints
        ])
        self.torso = int(model.jnt_bodyid[0])  # the free-floating base
        self.readings = None  # on level ground: the sensors, contacts, torques in one call
        if self.frame.level:
            self.readings = PlantReadings(model, self.sensors, self.contact_zmp, self.tau_adr,
                                          self.corner_sites)
        plan = self.plan  # per planning tick: the reference ZMP and the support interval
        self._zmp_ref = np.stack([plan.x_ref, plan.y_ref], axis=1)
        self._support = np.stack([plan.x_min, plan.x_max, plan.y_min, plan.y_max], axis=1)
        self.ratio = int(round(w.plan_period / self.control_period))
        # the sensors of the last physics step: none before the first
        na = r.model.nv - 6
        self.meas = ZmpMeasurement(np.full(2, np.nan), np.full((2, 2), np.nan),
                                   np.full(2, np.nan), np.full((2, 4), np.nan))
        self.tau = np.full(na, np.nan)
        self._dz = np.zeros(na)

    def make_controller(self, name: str) -> Controller:
        """The walking controller: planner ``name`` (on servos, converter ``name``)."""
        if self.servo:
            return WalkingController(self.params.planner, name, self.params.tuning())
        return WalkingController(name, None, self.params.tuning())

    def setup(
        self, physics: Physics, backends: solvers.BackendFactory, first: Observation
    ) -> WalkingSetup:
        """The robot, the plan, the ground frame's gravity, the standing pose, the servos."""
        base = super().setup(physics, backends, first)
        r = self.robot
        return WalkingSetup(
            **{f.name: getattr(base, f.name) for f in dataclasses.fields(base)} | {"robot": r},
            walker=self.walker, plan=self.plan, gravity=self.gravity.copy(),
            base_rotation=self.Rg.T.copy(), q_stand=self.q_stand.copy(),
            damping=physics.model.dof_damping[r.state_map.v_from_qvel].copy(),
            servo_kp=None if self.servo_kp is None else self.servo_kp.copy(),
        )

    def observe(self, physics: Physics, t: float) -> Observation:
        """Ground-frame ``q``, ``v``; the sole sensors (and servo torques) of the last step."""
        data = physics.data
        self.q, self.v = self.frame.to_pin(data.qpos, data.qvel)
        tick = int(round(t / self.control_period))
        self.k = min(tick // self.ratio, self.plan.t.shape[0] - 1)
        sensors = {"zmp": self.meas.zmp, "corner_forces": self.meas.corners}
        if self.servo:
            sensors["servo_torque"] = self.tau
        return Observation(t, self.q.copy(), self.v.copy(), sensors, self._zmp_ref[self.k].copy())

    def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The push on the torso; on servos, the dead zone of their position error."""
        p, data = self.params, physics.data
        data.xfrc_applied[self.torso, :3] = 0.0
        if p.push_force and p.push_time <= data.time < p.push_time + p.push_duration:
            data.xfrc_applied[self.torso, :3] = self.Rg @ np.array([0.0, p.push_force, 0.0])
        if self.servo:
            q = data.qpos[7:]
            data.ctrl[:] = q + dead_zone(data.ctrl - q, np.radians(AX12_DEAD_ZONE_DEG), self._dz)

    def after_step(
        self, physics: Physics, random_state: np.random.Generator, command: Command
    ) -> LogRow:
        """ZMPs (measured, plant check, reference), support, corners, CoM, torques, tilt.

        ``com`` is the CoM of the tick's observed configuration (Pinocchio).
        """
        data, k = physics.data, self.k
        if self.readings is not None:  # the ground frame is the world's (the products are exact)
            meas, check, tau, corners = self.readings.read(physics.model, data)
            self.meas, self.tau = meas, tau  # (new arrays, corner forces too)
            up = float(data.xmat[1, 8])
        else:
            meas = self.meas = self.sensors.measure(data)  # (new arrays, corner forces too)
            check = self.contact_zmp.measure(physics.model, data)
            tau = self.tau = data.sensordata[self.tau_adr]  # (a new array)
            corners = (data.site_xpos[self.corner_sites] @ self.Rg)[:, :2].reshape(-1)
            up = float((self.Rg @ data.xmat[1].reshape(3, 3))[2, 2])
        com = pin.centerOfMass(self.pin_model, self.pin_data, self.q)
        # (the log copies every value into its own columns: views are enough here)
        return {
            "zmp": meas.zmp,
            "zmp_contact": check,
            "zmp_ref": self._zmp_ref[k],
            "support": self._support[k],
            "corners": corners,
            "com": com,
            "foot_force": meas.force,
            "tau": tau,
            "tilt": math.acos(min(max(up, -1.0), 1.0)),
        }

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """ZMP tracking and support metrics, fall, torque tracking.

        ``rms/max_zmp_error_x/y``: measured ZMP (12) minus reference [m];
        ``rms_zmp_check``: eq. (12) against the plant's contact-force CoP [m];
        ``zmp_outside_fraction``: share of ticks with the measured ZMP more than 1 mm
        outside the loaded soles' convex hull; ``min_support_margin`` [m] (negative:
        outside); ``plan_outside_fraction``: share of planning ticks whose *planned*
        ZMP leaves the support interval by more than 1 mm; ``max_plan_excursion``: its
        largest distance outside [m]; ``fell``: 1 if the CoM dropped below 60 % of
        ``zc`` or the torso tilted past 45 deg; ``distance``: CoM travel along x [m];
        ``rms_torque_error``: servo output minus commanded torque [N m]. The plan metrics,
        ``rms_torque_error`` and ``plan_failures`` need the built-in controller's
        ``zmp_plan``, ``tau_d``, ``plan_found`` (NaN without them).
        """
        t = columns["t"]
        ok = (t >= 0.05) & np.all(np.isfinite(columns["zmp"]), axis=1)
        err = columns["zmp"][ok] - columns["zmp_ref"][ok]
        chk = columns["zmp"][ok] - columns["zmp_contact"][ok]
        chk = chk[np.all(np.isfinite(chk), axis=1)]
        margin = support_margins(columns["corners"][ok], columns["foot_force"][ok],
                                 columns["zmp"][ok])
        nan = float("nan")
        plan_outside = max_excursion = nan
        if "zmp_plan" in columns:
            plan, sup = columns["zmp_plan"], columns["support"]
            out_x = np.maximum(sup[:, 0] - plan[:, 0], plan[:, 0] - sup[:, 1])
            out_y = np.maximum(sup[:, 2] - plan[:, 1], plan[:, 1] - sup[:, 3])
            excursion = np.maximum(out_x, out_y)
            plan_outside = float(np.mean(excursion > 1e-3))
            max_excursion = float(max(excursion.max(), 0.0))
        zc = self.walker.com_height
        fell = bool(np.any(columns["com"][:, 2] < FALL_HEIGHT * zc) or np.any(
            columns["tilt"] > np.pi / 4))
        return {
            "rms_zmp_error_x": rms(err[:, 0]),
            "rms_zmp_error_y": rms(err[:, 1]),
            "max_zmp_error_x": max_abs(err[:, 0]),
            "max_zmp_error_y": max_abs(err[:, 1]),
            "rms_zmp_check": rms(np.linalg.norm(chk, axis=1)) if chk.size else nan,
            "zmp_outside_fraction": float(np.mean(margin < -1e-3)) if margin.size else 1.0,
            "min_support_margin": float(margin.min()) if margin.size else nan,
            "plan_outside_fraction": plan_outside,
            "max_plan_excursion": max_excursion,
            "fell": float(fell),
            "distance": float(columns["com"][-1, 0] - columns["com"][0, 0]),
            "rms_torque_error": (
                rms(columns["tau"] - columns["tau_d"]) if "tau_d" in columns else nan
            ),
            "plan_failures": (
                float(np.sum(columns["plan_found"] == 0)) if "plan_found" in columns else nan
            ),
        }

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """ZMP tracking on x and y (as Figs. 6 and 7 of 001) and, on servos, joint torques."""
        from sims.walking.plots import torque_figure, zmp_figure

        title = f"{self.name} [{self.controller}, {self.backend}] slope {self.params.slope_deg} deg"
        files = [zmp_figure(columns, title, out / "zmp.png")]
        if self.servo and "tau_d" in columns:
            files.append(torque_figure(columns, title, out / "torques.png"))
        return files


def settle(physics: Physics, ctrl: np.ndarray, normal: np.ndarray, iterations: int = 40) -> float:
    """Lower the robot along the ground normal until its soft contacts carry it; the depth [m].

    MuJoCo's contacts are soft: a robot placed with its soles just touching drops by the
    contacts' static penetration (about 1 mm for talos' 90 kg) in its first ~15 ms, an
    impact that shows in the measured ZMP and, through its summed error, in the LQ law
    (16). Here, with the standing torques ``ctrl`` applied, a bisection on the depth finds
    where ``mj_forward``'s contact forces along ``normal`` carry the robot's weight.

    Args:
        physics: the plant at the standing pose (``qpos`` written, velocities zero).
        ctrl: the actuators' command to hold while settling (left in ``data.ctrl``).
        normal: (3,) the ground normal in the world.
        iterations: bisection steps.
    """
    model, data = physics.model, physics.data
    data.ctrl[:] = ctrl
    base = data.qpos[0:3].copy()
    weight = float(np.sum(model.body_mass)) * abs(float(model.opt.gravity @ normal))
    f6 = np.zeros(6)

    def excess(depth: float) -> float:
        data.qpos[0:3] = base - depth * normal
        mujoco.mj_forward(model, data)
        total = 0.0
        for i in range(data.ncon):
            mujoco.mj_contactForce(model, data, i, f6)
            total += abs(float(normal @ (data.contact[i].frame.reshape(3, 3).T @ f6[:3])))
        return total - weight

    lo, hi = 0.0, 0.002
    while excess(hi) < 0.0 and hi < 0.02:
        hi *= 2.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if excess(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    excess(hi)
    return hi


def support_margins(corners: np.ndarray, force: np.ndarray, zmp: np.ndarray) -> np.ndarray:
    """Per tick, the ZMP's signed distance to the loaded soles' convex hull [m] (> 0 inside).

    Args:
        corners: (n, 16) the eight sole corners' (x, y) in the ground frame, left foot first.
        force: (n, 2) each foot's normal force [N]; a foot under 5 % of the total is unloaded.
        zmp: (n, 2) the measured ZMP.
    """
    out = np.empty(corners.shape[0])
    loaded = force > LOADED * force.sum(axis=1, keepdims=True)
    support_margins_kernel(np.ascontiguousarray(corners, dtype=float).reshape(-1, 2, 4, 2),
                           loaded, np.ascontiguousarray(zmp, dtype=float), out)
    return out[np.isfinite(out)]


class HumanoidSlope(HumanoidWalk):
    """Walking on a slope (001, Fig. 7): 20 deg uphill by default, negative for downhill."""

    name: ClassVar[str] = "humanoid-slope"
    summary: ClassVar[str] = "001: preview-ZMP walking on a 20 deg slope (Fig. 7)"
    defaults: ClassVar[dict[str, object]] = {"slope_deg": 20.0}
    # Upright in the world on a 20 deg slope, talos' CoM stands zc tan(20 deg) = 0.29 m
    # uphill of the ZMP: with 0.15 m steps at zc = 0.8 m the rear leg straightens (knee at
    # its 0 limit) before lift-off. 0.10 m steps at zc = 0.75 m keep both knees bent.
    robot_defaults: ClassVar[dict[str, dict[str, object]]] = {
        "talos": {"step_length": 0.10, "com_height": 0.75},
    }


class HumanoidPush(HumanoidWalk):
    """A lateral push in single support: LQ (16) against the constrained QP."""

    name: ClassVar[str] = "humanoid-push"
    summary: ClassVar[str] = "001: lateral push in single support, LQ preview vs constrained QP"
    default_duration: ClassVar[float] = 3.0
    defaults: ClassVar[dict[str, object]] = {"push_force": 1.5, "n_steps": 4}


class HumanoidServo(HumanoidWalk):
    """Walking on AX-12 position servos through the position-to-torque converter."""

    name: ClassVar[str] = "humanoid-servo"
    summary: ClassVar[str] = "001: walking on P-servos through the position-to-torque converter"
    controllers: ClassVar[tuple[str, ...]] = CONVERTERS
    default_controller: ClassVar[str] = "adaptive"
    servo: ClassVar[bool] = True
