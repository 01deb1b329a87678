"""The torque-controlled quadruped of 000_98b9b23efc42d050.txt: stand, push recovery, crawl.

Scenarios (robot ``solo12`` or ``go2``, 1 kHz control, MuJoCo plant with model error on
purpose, see :mod:`sims.quadruped.plant`):

- ``quadruped-stand``: stand and track trunk height, roll, pitch and yaw sinusoids, with or
  without the payload (option ``payload``, a fraction of the trunk mass);
- ``quadruped-push``: stand still and take an impulse on the trunk (options ``impulse``
  [N s], ``direction`` lateral/frontal); :func:`largest_impulse` bisects for the largest one
  survived;
- ``quadruped-crawl``: the statically stable crawl of :mod:`sims.quadruped.gait`
  (options ``direction`` forward/backward/sideways/turning, ``distance``, ``terrain``
  flat/rough).

Controllers: ``nominal`` (the whole-body QP alone, robust term off), ``discontinuous``
(10)-(11), ``continuous`` (24)-(25) and ``clf`` (the robust CLF-QP), all
:class:`sims.quadruped.controller.RobustWholeBody`; or a user's :class:`sims.Controller`
(``sims.run("quadruped-push", controller=MyController())``, ``examples/go2_stand.py``).

What a controller gets (:mod:`sims.quadruped.setup`): at reset a
:class:`~sims.quadruped.setup.QuadrupedSetup` (``robot``: the nominal
:class:`robots.Robot`, Pinocchio model ``robot.model``; ``feet`` / ``foot_ids``: the foot
frames; ``mass`` [kg]; ``torque_limits`` [N m]; ``mu`` and ``mu_pyramid``; ``bounds``
(``rho``, ``w`` of (2)-(4)); ``base0``, ``feet0``, ``stand_height``: the home pose;
``height_map``; ``backends()``: the run's QP backend); each tick an :class:`sims.Observation`
with ``q``, ``v`` in Pinocchio's conventions, ``sensors["foot_force"]`` (the plant's normal
force per foot [N]) and ``sensors["foot_contact"]``, and ``reference`` the tick's
:class:`~sims.quadruped.gait.BodyFootReference` (``base_pos``, ``base_vel``, ``rpy``,
``rpy_rate``: the trunk's targets, world frame; ``feet``, ``feet_vel``, ``feet_acc``: the
foot targets; ``stance``: which feet are down). It returns the joint torques
(``Command.ctrl``, the order of ``q[7:]``). The metrics of a controller that logs no
internals (``Command.info``) are NaN where they need them (``rms_u_rho``,
``clf_failures``, ``rms_joint_error``).

Friction: the plant's contacts are Coulomb's circular cone (MuJoCo's elliptic cone) of
``mu * friction_scale``; the controller assumes ``mu`` and plans its forces in the
pyramid of ``mu * friction_margin`` (option ``friction_margin``), whose corners lie
inside the cone of the lowest friction it is built for.

What the plant says about the feet: each tick, every foot's MuJoCo contact force (not the
controller's belief) is checked against the friction pyramid of the plant's own
coefficient, ``|f . t_x| <= mu f_n`` and ``|f . t_y| <= mu f_n`` with ``t_x``, ``t_y`` the
world x and y axes projected on the contact plane (000 section 2.1); a stance foot
whose contact point slides faster than ``SLIP_SPEED`` is counted as slipping.
"""

from __future__ import annotations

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
from sims.controller import Controller, Observation
from sims.metrics import chattering_index, max_abs, rms, wrap_angle
from sims.quadruped import kernels as _k
from sims.quadruped.controller import RobustMode, RobustWholeBody
from sims.quadruped.gait import BodyFootReference, CrawlGait, PoseSinusoids
from sims.quadruped.plant import ModelMismatch, build_plant
from sims.quadruped.plots import torque_figures, tracking_figure
from sims.quadruped.setup import CONTACT_FORCE, FOOT_CONTACT, FOOT_FORCE, QuadrupedSetup
from sims.quadruped.terrain import Terrain
from sims.scenario import Command, Physics, Scenario
from sims.terrain import ground_height
from workbench.compiled import entry_point
from workbench.errors import ScenarioError

CONTROLLERS = {
    "nominal": RobustMode.OFF,
    "discontinuous": RobustMode.DISCONTINUOUS,
    "continuous": RobustMode.CONTINUOUS,
    "clf": RobustMode.CLF,
}
"""Controller name -> robust term."""

ROBOTS = ("solo12", "go2")
"""The quadrupeds these scenarios run."""

SLIP_SPEED = 0.02
"""A stance foot whose contact point slides faster than this is slipping [m/s]."""

FALL_HEIGHT = 0.5
"""A trunk lower than this fraction of its standing height above the ground has fallen."""

FALL_TILT = 0.7
"""A trunk rolled or pitched more than this has fallen [rad]."""

DIRECTIONS = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "sideways": (0.0, 1.0, 0.0),
    "turning": (1.0, 0.0, 1.0),
}
"""Crawl direction -> (vx, vy, yaw rate) per unit ``speed`` (turning: yaw rate in rad/m)."""

PUSH_DIRECTIONS = {"frontal": np.array([1.0, 0.0, 0.0]), "lateral": np.array([0.0, 1.0, 0.0])}
"""Push direction -> unit force direction (world frame)."""


@dataclass(frozen=True)
class QuadrupedParams:
    """Options every quadruped scenario has.

    Attributes:
        robot: ``solo12`` or ``go2``.
        payload: payload as a fraction of the trunk mass (0 .. 0.3 in the issue).
        link_mass_error: largest relative error of every link's mass [-].
        friction_scale: plant foot friction / the controller's ``mu`` [-].
        mu: friction coefficient the controller assumes [-].
        friction_margin: the whole-body QP keeps the forces in the pyramid of
            ``mu * friction_margin`` [-]: the pyramid's corners (``sqrt(2)`` times its
            coefficient off the axes) then stay inside Coulomb's cone of ``0.71 mu``,
            friction 30 % lower than assumed (the plant has 25 % lower).
        bound_scale: multiplies the robust bounds rho and w computed from the mismatch.
        terrain: ``flat`` or ``rough``.
        step_height: block height of the rough terrain [m].
        form: the whole-body QP as written by hand (``"matrix"``) or its cvxpy form
            compiled once per stance (``"cvxpy"``).
    """

    robot: str = "solo12"
    payload: float = 0.0
    link_mass_error: float = 0.1
    friction_scale: float = 0.75
    mu: float = 0.6
    friction_margin: float = 0.5
    bound_scale: float = 1.0
    terrain: str = "flat"
    step_height: float = 0.02
    form: str = "matrix"


@dataclass(frozen=True)
class StandParams(QuadrupedParams):
    """Options of ``quadruped-stand``.

    Attributes:
        amplitude: (height [m], roll, pitch, yaw [rad]) of the sinusoids.
        frequency: their frequencies [Hz].
    """

    amplitude: tuple[float, float, float, float] = (0.02, 0.08, 0.08, 0.1)
    frequency: tuple[float, float, float, float] = (0.5, 0.7, 0.6, 0.4)


@dataclass(frozen=True)
class PushParams(QuadrupedParams):
    """Options of ``quadruped-push``.

    Attributes:
        impulse: the push [N s] (a constant force over ``push_duration``).
        direction: ``lateral`` (+y) or ``frontal`` (+x).
        push_time: when the push starts [s].
        push_duration: how long it lasts [s].
    """

    impulse: float = 1.0
    direction: str = "lateral"
    push_time: float = 0.3
    push_duration: float = 0.05


@dataclass(frozen=True)
class CrawlParams(QuadrupedParams):
    """Options of ``quadruped-crawl``.

    Attributes:
        direction: ``forward``, ``backward``, ``sideways`` or ``turning`` (an arc).
        speed: progress speed [m/s] (turning: also the yaw rate in rad/s per m/s).
        distance: planned path length [m] (the gait is planned for it; ``duration`` None
            runs the whole plan).
        shift_time: trunk shift phase [s].
        swing_time: swing phase [s].
        swing_height: foot clearance [m].
        margin: stability margin of the planned CoM in the support triangle [m].
        replan: re-plan each shift around the feet as measured when it starts
            (:meth:`sims.quadruped.gait.CrawlGait.anchor`); False keeps the open-loop plan.
    """

    direction: str = "forward"
    speed: float = 0.06
    distance: float = 2.0
    shift_time: float = 0.35
    swing_time: float = 0.3
    swing_height: float = 0.04
    margin: float = 0.03
    replan: bool = True


class QuadrupedScenario(Scenario):
    """What the three quadruped scenarios share: plant, controller, logging, metrics, plots."""

    controllers: ClassVar[tuple[str, ...]] = tuple(CONTROLLERS)
    default_controller: ClassVar[str] = "continuous"
    control_period: ClassVar[float] = 0.001
    Params: ClassVar[type] = QuadrupedParams
    key_metrics: ClassVar[tuple[str, ...]] = (
        "fell", "rms_height_error", "rms_xy_error", "pyramid_violations", "slip_ticks"
    )
    outcome: ClassVar[tuple[tuple[str, str], ...]] = (
        ("height", "trunk height [m]"), ("base_rpy[0]", "roll [rad]"),
        ("base_rpy[1]", "pitch [rad]"), ("base_pos[0]", "trunk x [m]"),
    )
    params: QuadrupedParams

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._reader: tuple[Any, Any] = (None, None)  # an episode's plant and its reader
        p = self.params
        if p.robot not in ROBOTS:
            raise ScenarioError(f"unknown robot {p.robot!r}; valid robots: {', '.join(ROBOTS)}")
        self.robot = robots.load(p.robot)
        self.mismatch = ModelMismatch(
            payload=p.payload, link_mass_error=p.link_mass_error, friction_scale=p.friction_scale
        )
        self.terrain = Terrain(kind=p.terrain, step_height=p.step_height)

    # -- hooks ------------------------------------------------------------------------
    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The robot with payload, scaled links, joint friction and lower foot friction."""
        model, self.mass_factors = build_plant(
            self.robot, self.mismatch, self.terrain, self.params.mu, random_state
        )
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key(robots.HOME_KEY).id)
        mujoco.mj_forward(model, data)
        return Physics(model, data)

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """Build the reference; index the plant's feet."""
        robot, p = self.robot, self.params
        model = physics.model
        self.foot_geoms = np.array(
            [model.geom(robot.mj_contact_geoms[f]).id for f in robot.contact_frames]
        )
        self._leg_of_geom = np.full(model.ngeom, -1, dtype=int)
        self._leg_of_geom[self.foot_geoms] = np.arange(len(self.foot_geoms))
        self.mu_plant = float(p.mu * p.friction_scale)  # (a float: the log kernel's type)
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.q0)
        self.feet0 = np.array(
            [data.oMf[robot.model.getFrameId(f)].translation for f in robot.contact_frames]
        )
        self.base0 = robot.q0[:3].copy()
        self.stand_height = float(self.base0[2] - self.feet0[:, 2].mean())
        self.reference = self.make_reference(physics)
        self._ref: Any = self.reference(0.0)
        self._force = np.zeros(6)
        self._q_idx = np.asarray(robot.state_map.q_from_qpos, dtype=np.int64)
        self._elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._feet = _k.Feet(self._leg_of_geom, self.foot_geoms,
                             np.asarray(model.geom_bodyid, dtype=np.int64),
                             np.asarray(model.body_rootid, dtype=np.int64))
        mj = physics.data  # (views of MjData's fixed buffers: valid for the episode)
        self._motion = _k.Motion(mj.cvel, mj.subtree_com, mj.geom_xpos)
        self._views = (mj.qpos, mj.xmat[1].reshape(3, 3), mj.subtree_com[1])  # trunk: body 1
        self._reader = (mj, robot.state_map.reader(mj.qpos, mj.qvel))  # (plant_state's)
        self._flat = model.nhfield == 0  # (ground_height's flat case)
        self._no_forces = np.zeros((0, 6))
        self._no_q = np.zeros(0)  # (the kernel's q_des where there is none)
        self._rpy = np.zeros(3)  # the trunk's roll, pitch, yaw (the kernel's, each tick)
        self._swing_margin = math.nan
        self._fn, self._fn_time = np.zeros(len(self.foot_geoms)), math.nan
        self._contact = np.zeros(len(self.foot_geoms))  # 1.0 for a foot in contact
        # MuJoCo keeps its contacts at the start of the data's arena (its efc arrays after
        # them, ``arenaAllocEfc``): the views of ``data.contact``'s fields for ``ncon``
        # contacts are the same every step with that many (efc_force is taken each step)
        self._contact_views: dict[int, tuple[np.ndarray, ...]] = {}
        # the log's kernel, as its entry point for MuJoCo's contact arrays and the stance
        # flags strided (MuJoCo's of more than one contact; contiguous ones are taken too),
        # and its arguments fixed for the episode
        self._row_fixed = (*self._feet, *self._motion, self._elliptic, self.mu_plant,
                           CONTACT_FORCE, mj.qpos, self._q_idx, self._views[1], self._rpy)
        con, nc = mj.contact, len(self.foot_geoms)
        self._foot_row_kernel = entry_point(
            _k.foot_row, *(_strided(a) for a in (con.geom, con.efc_address, con.dim,
                                                  con.frame, con.pos)),
            np.zeros(0), np.zeros((0, 6)), _strided(np.ones(nc, dtype=bool)),
            _strided(np.zeros(nc)), self._views[2], np.empty((4, nc)), *self._row_fixed)

    def plant_state(self, physics: Physics) -> tuple[np.ndarray, np.ndarray]:
        """The plant's state in Pinocchio's conventions (:meth:`robots.StateMap.mj_to_pin`;
        the episode's plant through its :meth:`~robots.StateMap.reader`)."""
        data = physics.data
        if data is self._reader[0]:
            return self._reader[1]()
        return self.robot.state_map.mj_to_pin(data.qpos, data.qvel)

    def make_controller(self, name: str) -> Controller:
        """The whole-body QP with the robust term ``name`` (:data:`CONTROLLERS`)."""
        ctl = RobustWholeBody(CONTROLLERS[name], form=self.params.form)
        ctl.name = name
        return ctl

    def setup(
        self, physics: Physics, backends: solvers.BackendFactory, first: Observation
    ) -> QuadrupedSetup:
        """The nominal robot, its feet and limits, the pyramid's ``mu``, the robust bounds."""
        p = self.params
        return QuadrupedSetup.for_robot(
            self.robot, backends, first, control_period=self.control_period, mu=p.mu,
            mu_pyramid=p.mu * p.friction_margin,
            bounds=self.mismatch.bounds(self.robot, p.bound_scale), scenario=self.name,
            params=p, height_map=lambda x, y: ground_height(physics, x, y),
        )

    def make_reference(self, physics: Physics) -> Any:
        """The body-pose and foot plan (a callable of time)."""
        return PoseSinusoids(self.base0, self.feet0, amplitude=(0.0, 0.0, 0.0, 0.0))

    def observe(self, physics: Physics, t: float) -> Observation:
        """``q``, ``v`` (Pinocchio), the feet's normal forces, the reference at ``t``."""
        q, v = self.plant_state(physics)
        if physics.data.time != self._fn_time:  # else after_step's (nothing moved since)
            fn = self.foot_contacts(physics)[0]
            self._fn, self._contact = fn, (fn > CONTACT_FORCE).astype(float)
        self._ref = self.reference_at(physics, t, q)
        sensors = {FOOT_FORCE: self._fn, FOOT_CONTACT: self._contact}
        return _NEW(Observation, (t, q, v, sensors, self._ref))  # (all its fields)

    def reference_at(self, physics: Physics, t: float, q: np.ndarray) -> Any:
        """The reference at ``t`` [s] for the measured configuration ``q``."""
        return self.reference(t)

    def after_step(
        self, physics: Physics, random_state: np.random.Generator, command: Command
    ) -> dict[str, float | np.ndarray]:
        """Trunk pose and reference, torques, robust terms, plant contact forces, CoM margin
        (a new dict: the subclasses add their columns to it)."""
        data, ref, info = physics.data, self._ref, command.info
        qpos, com = self._views[0], self._views[2]  # (MjData's fixed buffers)
        stance = np.asarray(ref.stance, dtype=bool)
        (fn, util, slip, self._contact), (planned, loaded, n_loaded, joint_error) = (
            self._foot_row(physics, com, stance, info.get("q_des"))
        )
        self._fn, self._fn_time = fn, data.time
        self._swing_margin = planned
        ground = 0.0 if self._flat else ground_height(physics, qpos[0], qpos[1])
        # (the log copies every value into its own columns: views are enough here)
        return {
            "base_pos": qpos[:3],
            "base_rpy": self._rpy,  # (_foot_row's)
            "ref_pos": ref.base_pos,
            "ref_rpy": ref.rpy,
            "height": float(qpos[2] - ground),
            "tau": command.ctrl,
            "joint_error": joint_error,
            "stance": stance,  # (logged as 0.0 / 1.0)
            "foot_fn": fn,
            "friction_use": util,
            "slip_speed": slip,
            "com": com,
            "support_margin": loaded,
            "n_stance": float(n_loaded),
        }

    def _foot_row(
        self, physics: Physics, com: np.ndarray, stance: np.ndarray,
        q_des: float | np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[float, float, int, float]]:
        """:meth:`foot_contacts` and the contact flags (1.0 above :data:`CONTACT_FORCE`) as
        (4, nc), :func:`~sims.quadruped.gait.stance_margins` of ``com`` on the loaded
        ``stance`` feet (:class:`~sims.quadruped.gait.StanceMargins`' fields) and the joint
        error ``|q_des - q_joints|`` (NaN without ``q_des``) in one compiled call
        (:func:`sims.quadruped.kernels.foot_row`), which also writes the trunk's roll, pitch,
        yaw (``pin.rpy.matrixToRpy``'s, bit for bit) into ``self._rpy``."""
        data = physics.data
        ncon = data.ncon
        contacts = self._contact_views.get(ncon)
        if contacts is None:
            contacts = self._contact_views[ncon] = _contact_fields(data)
        out = np.empty((4, self.foot_geoms.shape[0]))
        forces = self._no_forces if self._elliptic else self._forces(physics)
        error = None  # (a q_des of another type than the kernel's: computed here)
        if q_des is None:
            q_des = self._no_q
        elif not (isinstance(q_des, np.ndarray) and q_des.dtype is _F64 and q_des.ndim == 1):
            error = _norm(np.asarray(q_des, dtype=float) - self._views[0][self._q_idx])
            q_des = self._no_q
        planned, support, n_loaded, joint_error = self._foot_row_kernel(
            *contacts, data.efc_force, forces, stance, q_des, com, out, *self._row_fixed)
        return out, (planned, support, n_loaded, joint_error if error is None else error)

    def _forces(self, physics: Physics) -> np.ndarray:
        """``mj_contactForce`` of every contact for pyramidal cones, else (0, 6)."""
        if self._elliptic:
            return self._no_forces
        model, data = physics.model, physics.data
        forces = np.zeros((data.ncon, 6))
        for i in range(data.ncon):
            mujoco.mj_contactForce(model, data, i, forces[i])
        return forces

    def foot_contacts(self, physics: Physics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per foot, from MuJoCo's contacts: normal force [N], pyramid use, slip speed [m/s].

        Pyramid use is ``max(|f . t_x|, |f . t_y|) / (mu f_n)`` with the plant's ``mu``
        (> 1: outside the pyramid); slip is the speed of the contact point of the foot
        sphere along the ground (0 for a foot off the ground). One compiled pass over the
        contacts that involve a foot (:func:`sims.quadruped.kernels.foot_contacts`); the
        contact force is ``mj_contactForce``'s, the velocity ``mj_objectVelocity``'s.
        """
        data = physics.data
        con = data.contact
        out = np.empty((3, self.foot_geoms.shape[0]))  # the kernel writes every entry
        contacts = _k.Contacts(con.geom, con.efc_address, con.dim, con.frame, con.pos,
                               data.efc_force, self._forces(physics))
        _k.foot_contacts(contacts, self._feet, self._motion, self._elliptic, self.mu_plant, out)
        return out[0], out[1], out[2]

    # -- metrics ------------------------------------------------------------------------
    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """Tracking, falls, plant-side friction and slip, torques."""
        pos, ref = columns["base_pos"], columns["ref_pos"]
        rpy, rref = columns["base_rpy"], columns["ref_rpy"]
        err_rpy = wrap_angle(rpy - rref)
        stance = columns["stance"] > 0.5
        loaded = stance & (columns["foot_fn"] > 0.5)
        fell = bool(
            np.any(columns["height"] < FALL_HEIGHT * self.stand_height)
            or np.any(np.abs(rpy[:, :2]) > FALL_TILT)
        )
        tau = columns["tau"]
        return {
            "rms_height_error": rms(pos[:, 2] - ref[:, 2]),
            "rms_xy_error": rms(np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)),
            "rms_roll_error": rms(err_rpy[:, 0]),
            "rms_pitch_error": rms(err_rpy[:, 1]),
            "rms_yaw_error": rms(err_rpy[:, 2]),
            "max_height_error": max_abs(pos[:, 2] - ref[:, 2]),
            "rms_joint_error": rms(columns["joint_error"]),
            "fell": float(fell),
            "pyramid_violations": float(np.sum(loaded & (columns["friction_use"] > 1.0 + 1e-3))),
            "slip_ticks": float(np.sum(np.any(loaded & (columns["slip_speed"] > SLIP_SPEED), 1))),
            "max_friction_use": float(np.max(np.where(loaded, columns["friction_use"], 0.0))),
            "peak_torque_ratio": float(np.max(np.abs(tau) / self.robot.torque_limits)),
            "chattering_index": chattering_index(tau, self.control_period),
            "rms_u_rho": rms(columns["u_rho"]) if "u_rho" in columns else math.nan,
            "clf_failures": (
                float(np.sum(columns["clf_failed"])) if "clf_failed" in columns else math.nan
            ),
        }

    def plot(self, columns: Mapping[str, np.ndarray], out: Path) -> list[Path]:
        """Trunk tracking and Figs. 5-7 of 000 (torques per leg and joint, stance shaded)."""
        title = f"{self.name} {self.params.robot} [{self.controller}, {self.backend}]"
        joints = ("abduction (HAA)", "hip (HFE)", "knee (KFE)")
        return [tracking_figure(columns, title, out / "tracking.png"),
                *torque_figures(columns, title, joints, self.robot.torque_limits, out)]


class QuadrupedStand(QuadrupedScenario):
    """Stand and track trunk pose sinusoids (height, roll, pitch, yaw)."""

    name: ClassVar[str] = "quadruped-stand"
    summary: ClassVar[str] = "quadruped stands and tracks trunk pose sinusoids (000, robust term)"
    default_duration: ClassVar[float] = 6.0
    Params: ClassVar[type] = StandParams
    params: StandParams

    def make_reference(self, physics: Physics) -> PoseSinusoids:
        """The sinusoids around the home pose."""
        p = self.params
        return PoseSinusoids(self.base0, self.feet0, p.amplitude, p.frequency)


class QuadrupedPush(QuadrupedScenario):
    """Stand still and take an impulse on the trunk."""

    name: ClassVar[str] = "quadruped-push"
    summary: ClassVar[str] = "quadruped push recovery: an impulse on the trunk (000)"
    default_duration: ClassVar[float] = 1.5
    Params: ClassVar[type] = PushParams
    params: PushParams

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        if p.direction not in PUSH_DIRECTIONS:
            raise ScenarioError(
                f"unknown push direction {p.direction!r}; valid: {', '.join(PUSH_DIRECTIONS)}"
            )
        if not (p.impulse >= 0 and p.push_duration > 0):
            raise ScenarioError("impulse must be >= 0 N s and push_duration > 0 s")

    def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
        """A constant force ``impulse / push_duration`` on the trunk during the push."""
        p, data = self.params, physics.data
        on = p.push_time <= data.time < p.push_time + p.push_duration
        force = PUSH_DIRECTIONS[p.direction] * (p.impulse / p.push_duration) if on else 0.0
        data.xfrc_applied[1, :3] = force

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The shared metrics plus the largest trunk excursion and the final pose error."""
        out = super().metrics(columns)
        d = columns["base_pos"] - columns["ref_pos"]
        out["max_excursion"] = float(np.max(np.linalg.norm(d, axis=1)))
        out["final_error"] = float(np.linalg.norm(d[-1]))
        out["impulse"] = self.params.impulse
        return out


class QuadrupedCrawl(QuadrupedScenario):
    """The statically stable one-leg-at-a-time crawl, flat or rough ground."""

    name: ClassVar[str] = "quadruped-crawl"
    summary: ClassVar[str] = "quadruped statically stable crawl, omnidirectional, flat/rough (000)"
    default_duration: ClassVar[float] = math.inf
    Params: ClassVar[type] = CrawlParams
    params: CrawlParams

    def __init__(self, *args: Any, duration: float | None = None, **kwargs: Any) -> None:
        super().__init__(*args, duration=0.0 if duration is None else duration, **kwargs)
        p = self.params
        if p.direction not in DIRECTIONS:
            raise ScenarioError(
                f"unknown crawl direction {p.direction!r}; valid: {', '.join(DIRECTIONS)}"
            )
        if not (p.speed > 0 and p.distance > 0):
            raise ScenarioError("speed and distance must be > 0")
        cycle = 4.0 * (p.shift_time + p.swing_time)
        self.cycles = max(1, math.ceil(p.distance / (p.speed * cycle)))
        self.plan_duration = 0.3 + self.cycles * cycle + p.shift_time + 0.3
        if duration is None:
            self.duration = self.plan_duration

    def make_reference(self, physics: Physics) -> CrawlGait:
        """The crawl plan on the plant's ground."""
        p, robot = self.params, self.robot
        data = robot.model.createData()
        pin.centerOfMass(robot.model, data, robot.q0)
        com_offset = data.com[0][:2] - self.base0[:2]
        vx, vy, wz = DIRECTIONS[p.direction]
        return CrawlGait(
            self.base0, self.feet0, com_offset, (vx * p.speed, vy * p.speed, wz * p.speed),
            self.cycles, p.shift_time, p.swing_time, p.swing_height, p.margin,
            height_map=lambda x, y: ground_height(physics, x, y),
        )

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The shared set-up, and the phase tracker of the re-planning."""
        super().initialize_episode(physics, random_state)
        self._phase = -1
        self._fk = self.robot.model.createData()
        self._fids = [self.robot.model.getFrameId(f) for f in self.robot.contact_frames]

    def reference_at(self, physics: Physics, t: float, q: np.ndarray) -> BodyFootReference:
        """As a shift phase starts, re-plan it around the measured feet; then the plan at ``t``."""
        gait: CrawlGait = self.reference
        k = gait.phase_index(t)
        if k != self._phase and k >= 0 and gait.phases[k].leg < 0 and self.params.replan:
            model, fk = self.robot.model, self._fk
            pin.framesForwardKinematics(model, fk, q)
            gait.anchor(k, np.array([fk.oMf[f].translation for f in self._fids]))
        self._phase = k
        return gait(t)

    def after_step(
        self, physics: Physics, random_state: np.random.Generator, command: Command
    ) -> dict[str, float | np.ndarray]:
        """The shared row plus the plant CoM's margin in the triangle of the swing phase."""
        row = super().after_step(physics, random_state, command)
        row["swing_margin"] = self._swing_margin  # computed with the shared row
        return row

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The shared metrics plus distance walked and the CoM's support margin in the plant.

        ``min_swing_margin`` is the smallest margin [m] of the plant's CoM (MuJoCo's
        ``subtree_com`` of the trunk: payload and scaled links included) inside the
        triangle of the three stance feet where MuJoCo has them, over the ticks the plan
        swings one leg; ``swing_outside_ticks`` counts those ticks with the CoM outside;
        ``unloaded_stance_ticks`` those with a planned stance foot off the ground
        (normal force < 0.5 N). ``min_support_margin`` / ``com_outside_ticks`` take
        every tick with three loaded stance feet (also a four-foot shift with one foot
        unloaded).
        """
        out = super().metrics(columns)
        swing = columns["swing_margin"]
        swing = swing[np.isfinite(swing)]
        out["min_swing_margin"] = float(np.min(swing)) if swing.size else float("nan")
        out["swing_outside_ticks"] = float(np.sum(swing < 0.0))
        single = columns["stance"].sum(axis=1) == 3
        loaded = columns["foot_fn"] > 0.5
        stance = columns["stance"] > 0.5
        out["unloaded_stance_ticks"] = float(np.sum(single & np.any(stance & ~loaded, axis=1)))
        pos = columns["base_pos"]
        three = columns["n_stance"] == 3
        margin = columns["support_margin"][three]
        out["distance"] = float(np.linalg.norm(pos[-1, :2] - pos[0, :2]))
        out["path_length"] = float(np.sum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)))
        out["min_support_margin"] = float(np.min(margin)) if margin.size else float("nan")
        out["com_outside_ticks"] = float(np.sum(margin < 0.0))
        return out


def largest_impulse(
    direction: str = "lateral",
    controller: str = "continuous",
    backend: str = "daqp",
    low: float = 0.0,
    high: float = 10.0,
    iterations: int = 6,
    seed: int = 0,
    **options: Any,
) -> tuple[float, list[dict[str, float]]]:
    """The largest impulse [N s] the robot survives, by bisection on ``quadruped-push`` runs.

    Args:
        direction: ``lateral`` or ``frontal``.
        controller: the quadruped controller name.
        backend: QP backend.
        low: an impulse survived [N s] (not checked).
        high: the upper end of the search [N s] (returned if survived).
        iterations: bisection steps.
        seed: the runs' seed.
        **options: other ``quadruped-push`` options (robot, payload, ...).

    Returns:
        The largest impulse survived found, and one row per run (impulse, fell, excursion).
    """
    from sims.api import run

    rows: list[dict[str, float]] = []

    def survives(impulse: float) -> bool:
        res = run("quadruped-push", controller=controller, backend=backend, seed=seed,
                  impulse=impulse, direction=direction, **options)
        fell = res.status != "ok" or res.metrics["fell"] > 0
        rows.append({"impulse": impulse, "fell": float(fell),
                     "max_excursion": res.metrics.get("max_excursion", float("nan"))})
        return not fell

    if survives(high):
        return high, rows
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if survives(mid):
            low = mid
        else:
            high = mid
    return low, rows


_F64 = np.dtype(np.float64)
_NEW = tuple.__new__  # (a named tuple of all its fields without its constructor's call)


def _contact_fields(data: mujoco.MjData) -> tuple[np.ndarray, ...]:
    """``data.contact``'s geom, efc_address, dim, frame and pos (views of MjData's arena)."""
    con = data.contact
    return con.geom, con.efc_address, con.dim, con.frame, con.pos


def _strided(a: np.ndarray) -> np.ndarray:
    """An array of ``a``'s dtype and dimensions that is not contiguous (numba's layout 'A',
    as MuJoCo's contact arrays of more than one contact)."""
    return np.zeros((4, *a.shape[1:]), dtype=a.dtype)[::2]


def _norm(x: np.ndarray) -> float:
    """``|x|`` of a vector (``np.linalg.norm``'s value, without its checks; ``x.dot``: the
    BLAS dot of ``x @ x`` at half its call's cost)."""
    return math.sqrt(x.dot(x))
