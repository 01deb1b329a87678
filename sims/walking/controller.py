"""Preview-ZMP walking: footstep plan, CoM plan at T, whole-body inverse dynamics at 1 kHz.

The walker of 001_f61f3f659a58f28f.txt plans its CoM with preview ZMP control and
maps it to the joints by inverse kinematics (17)-(18); here the map is a whole-body
inverse-dynamics QP (:class:`formulations.wbc.WholeBodyQP`) that turns the CoM plan,
the swing-foot trajectories and a posture into joint torques, with soft sole-corner
contacts, friction pyramids and torque limits. Per control tick (1 ms):

1. every ``T`` (10 ms in 001, 5 ms for talos) the CoM planner
   (:class:`sims.walking.com_planner.ComPlanner`, LQ law (16) or constrained QP) reads
   the CoM state and the measured ZMP (12) and plans the next period;
2. the tasks: CoM acceleration = planned acceleration + PD on the planned position and
   velocity (height held at ``zc``); base upright in the world (on a slope, tilted in
   the ground frame); each swing-foot corner on a minimum-jerk step with a
   ``64 h s^3 (1 - s)^3`` lift (which fixes the foot's position and orientation); the
   standing posture, weakly; the centroidal angular momentum damped
   (:class:`SoleContactWBID`), so that the ZMP follows the CoM plan;
3. the QP, on the stance schedule of the plan, gives the torques; the joints' viscous
   damping of the plant is added (Pinocchio does not model it), in Pinocchio's joint
   order (MuJoCo orders talos' joints differently).

Each sole is four point contacts at its corners. Four rigid corners are 12 acceleration
rows of rank 6, which active-set solvers (DAQP, quadprog) report infeasible, so a stance
corner is soft (``soft_weight``: its acceleration pulled to zero, its force still in its
pyramid; the floating-base dynamics stay exact); a swing corner's acceleration slack
follows the swing trajectory. The angular-momentum task ``w_L |Ldot + k_L L|^2`` has
``w_L = w_com / (m zc)^2``: the ZMP is ``p = c - zc/g cdd - (Ldot_y, -Ldot_x)/(m g)``, so
a ZMP shift costs the same whether it comes from the CoM or from the momentum (on a
90 kg robot the swing leg's momentum moved the ZMP by several cm). Weights that carry
units of force are scaled by the robot's weight (see :data:`FORCE_WEIGHT`), so the same
tasks serve the 1.5 kg minihumanoid and the 90 kg talos. On the servo humanoid the torques
go through the position-to-torque converter (:mod:`sims.walking.servo_converter`).

Everything is expressed in the ground frame (:class:`sims.walking.plant.GroundFrame`):
on a slope the controller's Pinocchio model gets the tilted gravity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

import solvers
from formulations.laws.footstep_plan import ZmpPlan, footstep_plan
from formulations.wbc import (
    ComTask,
    FrameTask,
    MomentumTask,
    PointContact,
    PostureTask,
    SurfaceContact,
    TorqueLimits,
    WholeBodyQP,
)
from formulations.whole_body_id import TaskWeights
from robots import Robot
from sims.controller import Command, Controller, Observation, Setup
from sims.walking.com_planner import PLANNERS, CartState, ComPlanner
from sims.walking.kernels import corner_targets, damped_torques, task_accelerations
from sims.walking.plant import WalkerSpec
from sims.walking.servo_converter import AdaptiveTorqueConverter
from solvers.factory import BackendFactory
from workbench.compiled import entry_point
from workbench.errors import ScenarioError

_F64 = np.dtype(np.float64)


@dataclass(frozen=True)
class Gains:
    """PD gains of the whole-body tasks (stiffness [1/s^2], damping [1/s]).

    Attributes:
        com: CoM position/velocity around the plan.
        orientation: base orientation.
        swing: swing-foot corners.
        posture: joints toward the standing posture.
        momentum: damping of the centroidal angular momentum [1/s].
    """

    com: tuple[float, float] = (100.0, 20.0)
    orientation: tuple[float, float] = (200.0, 28.0)
    swing: tuple[float, float] = (900.0, 60.0)
    posture: tuple[float, float] = (50.0, 14.0)
    momentum: float = 10.0


class Swing(NamedTuple):
    """One single-support phase.

    Attributes:
        t0: lift-off [s].
        t1: touch-down [s].
        foot: the swinging foot (0 left, 1 right).
        start: (2,) its sole centre at lift-off [m] (ground frame).
        end: (2,) at touch-down [m].
    """

    t0: float
    t1: float
    foot: int
    start: np.ndarray
    end: np.ndarray


def gait_schedule(plan: ZmpPlan) -> list[Swing]:
    """The swing phases of a :func:`formulations.laws.footstep_plan.footstep_plan`.

    The j-th single-support run of the plan swings the foot placed at footstep ``j+2``
    (footsteps 0 and 1 are the initial right and left feet), from that foot's previous
    placement.
    """
    ss = plan.single_support.astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ss, [0]])))
    runs = edges.reshape(-1, 2)
    T = float(plan.t[1] - plan.t[0])
    steps = plan.footsteps
    swings = []
    for j, (a, b) in enumerate(runs):
        i = j + 2
        side = 0 if steps[i, 1] > 0 else 1
        prev = next(k for k in range(i - 1, -1, -1) if (steps[k, 1] > 0) == (side == 0))
        swings.append(Swing(float(plan.t[a]), float(plan.t[a] + (b - a) * T), side,
                            steps[prev].copy(), steps[i].copy()))
    return swings


def swing_point(sw: Swing, t: float, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sole-centre position, velocity, acceleration of a swing foot at ``t`` (ground frame)."""
    d = sw.t1 - sw.t0
    s = min(max((t - sw.t0) / d, 0.0), 1.0)
    # minimum jerk along the ground (plain floats: a handful of numbers)
    m = s**3 * (10 - 15 * s + 6 * s * s)
    md = (30 * s * s - 60 * s**3 + 30 * s**4) / d
    mdd = (60 * s - 180 * s * s + 120 * s**3) / (d * d)
    (x0, y0), (x1, y1) = sw.start.tolist(), sw.end.tolist()
    dx, dy = x1 - x0, y1 - y0
    # lift: 64 h s^3 (1-s)^3, zero velocity and acceleration at both ends
    p = np.array([x0 + m * dx, y0 + m * dy, 64 * height * s**3 * (1 - s) ** 3])
    v = np.array([md * dx, md * dy,
                  64 * height * (3 * s * s * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2) / d])
    a = np.array([mdd * dx, mdd * dy,
                  64 * height * (6 * s * (1 - s) ** 3 - 18 * s * s * (1 - s) ** 2
                                 + 6 * s**3 * (1 - s)) / (d * d)])
    return p, v, a


def make_plan(walker: WalkerSpec, n_steps: int) -> ZmpPlan:
    """The walker's footstep plan of ``n_steps`` forward steps, sampled at its ``T``."""
    return footstep_plan(
        n_steps, walker.step_length, walker.step_width, walker.step_duration,
        walker.double_support, walker.plan_period, walker.foot_length, walker.foot_width,
        initial_time=walker.initial_time,
    )


def standing_pose(
    model: pin.Model,
    walker: WalkerSpec,
    q_init: np.ndarray,
    com: np.ndarray,
    base_rotation: np.ndarray,
    iterations: int = 100,
) -> np.ndarray:
    """A configuration with both soles flat on the ground at ``(0, +-step_width/2)``.

    Gauss-Newton on the soles' placements, the CoM and the base orientation, with a pull
    toward ``q_init`` in the null space (for robots with more joints than these targets).

    Args:
        model: the controller's model (ground frame).
        walker: sole frames and step width.
        q_init: the start of the iteration (e.g. the robot's ``q0``, knees bent).
        com: (3,) the CoM target [m].
        base_rotation: (3, 3) the base orientation target.
        iterations: Gauss-Newton iterations.

    Raises:
        ScenarioError: the targets are not reached to 0.1 mm / 1 mrad.
    """
    data = model.createData()
    fids = [model.getFrameId(f) for f in walker.sole_frames]
    targets = [pin.SE3(np.eye(3), np.array([0.0, s * walker.step_width / 2, 0.0]))
               for s in (1.0, -1.0)]
    base_target = pin.SE3(base_rotation, np.zeros(3))
    q = q_init.copy()
    for _ in range(iterations):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        res, jac = [], []
        for fid, target in zip(fids, targets, strict=True):
            err = pin.log6(target.actInv(data.oMf[fid])).vector
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            res.append(err)
            jac.append(pin.Jlog6(target.actInv(data.oMf[fid])) @ J)
        c = pin.centerOfMass(model, data, q)
        res.append(c - com)
        jac.append(pin.jacobianCenterOfMass(model, data, q))
        Rb = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        eb = pin.log3(base_target.rotation.T @ Rb)
        res.append(eb)
        Jb = np.zeros((3, model.nv))
        Jb[:, 3:6] = pin.Jlog3(base_target.rotation.T @ Rb)
        jac.append(Jb)
        r = np.concatenate(res)
        J = np.vstack(jac)
        if np.max(np.abs(r)) < 1e-7:
            break
        Jp = np.linalg.pinv(J, rcond=1e-6)
        dq_post = pin.difference(model, q, q_init)
        step = -Jp @ r + 0.1 * (dq_post - Jp @ (J @ dq_post))  # posture in the null space
        q = pin.integrate(model, q, step)
    if np.max(np.abs(r)) > 1e-4:
        raise ScenarioError(
            f"no standing pose with the CoM at {com.round(3).tolist()} (residual "
            f"{float(np.max(np.abs(r))):.2e}); lower com_height or change step_width"
        )
    return q


FORCE_WEIGHT = 0.0216
"""Force regularisation times the squared robot weight [-]: 1e-4 /N^2 on the 1.5 kg minihumanoid.

A fixed weight in 1/N^2 does not scale: on 90 kg talos 1e-4 /N^2 made even corner forces
(the CoP at the sole centre) cheaper than the CoM acceleration the plan asks for, so the
measured ZMP stuck to the sole centres whatever the plan said."""


@dataclass(frozen=True)
class Tuning:
    """The walking controller's options (the walking scenarios' options of the same names).

    Attributes:
        mu: friction coefficient of the whole-body QP's pyramids.
        zmp_margin: the QP planner keeps the ZMP this far inside the soles [m].
        feedback: re-read the CoM state every planning tick.
        posture_weight: posture task weight.
        orientation_weight: base orientation task weight.
        force_weight: regularisation of the contact forces [1/N^2]; None:
            :data:`FORCE_WEIGHT` ``/ (m g)^2``.
        momentum_weight: the angular-momentum task's weight scaled to ZMP terms,
            ``w_L = momentum_weight w_com / (m zc)^2`` (module docstring; 0: off).
        contacts: ``"corners"`` or ``"soles"``: one rigid :class:`SurfaceContact` per sole
            (its wrench in the contact wrench cone of the corners' rectangle; in swing its
            6-D acceleration follows the sole's trajectory, kept flat).
    """

    mu: float = 0.6
    zmp_margin: float = 0.005
    feedback: bool = True
    posture_weight: float = 1e-4
    orientation_weight: float = 1.0
    force_weight: float | None = None
    momentum_weight: float = 1.0
    contacts: str = "corners"

    def weights(self, mass: float, gravity: np.ndarray) -> TaskWeights:
        """The task weights for a robot of ``mass`` [kg] under ``gravity`` [m/s^2]."""
        force = self.force_weight
        if force is None:
            force = FORCE_WEIGHT / (mass * float(np.linalg.norm(gravity))) ** 2
        return TaskWeights(orientation=self.orientation_weight, posture=self.posture_weight,
                           force=force)


@dataclass(frozen=True, kw_only=True)
class WalkingSetup(Setup):
    """What the walking controller is built for: :class:`sims.Setup` plus the walk's model data.

    ``robot`` is the :class:`robots.Robot` (its Pinocchio model); everything is in the
    ground frame (:class:`sims.walking.plant.GroundFrame`).

    Attributes:
        walker: the walking parameters (soles, gait, ``zc``, ``T``).
        plan: the ZMP reference and support intervals (:func:`make_plan`), every ``T``.
        gravity: (3,) gravity in the ground frame [m/s^2] (tilted on a slope).
        base_rotation: (3, 3) the upright base orientation in the ground frame.
        q_stand: the standing configuration the episode starts from.
        damping: (na,) the joints' viscous damping [N m s/rad] (Pinocchio's joint order).
        servo_kp: (na,) the position servos' datasheet gain [N m/rad]; None: torque motors.
    """

    walker: WalkerSpec
    plan: ZmpPlan
    gravity: np.ndarray
    base_rotation: np.ndarray
    q_stand: np.ndarray
    damping: np.ndarray
    servo_kp: np.ndarray | None = None


class WalkingQP:
    """The walker's whole-body inverse-dynamics QP (module docstring, steps 2-3).

    Args:
        model: the controller's Pinocchio model (ground frame, its gravity set).
        robot: the robot (mass, torque limits).
        walker: its walking parameters.
        q_stand: the standing configuration (the corners' offsets in the sole frames).
        backends: the factory of its backend.
        tuning: friction, weights, contact model.
        gains: task gains.
        contact_weight: weight of a stance corner's acceleration [1/(m/s^2)^2].

    Raises:
        ScenarioError: an unknown ``tuning.contacts``.
    """

    def __init__(
        self,
        model: pin.Model,
        robot: Robot,
        walker: WalkerSpec,
        q_stand: np.ndarray,
        backends: BackendFactory,
        tuning: Tuning,
        gains: Gains,
        contact_weight: float = 1e3,
    ) -> None:
        if tuning.contacts not in ("corners", "soles"):
            raise ScenarioError(f"unknown contacts {tuning.contacts!r}; valid: corners, soles")
        self.model = model
        self.walker = walker
        self.gains = gains
        self.soles = tuning.contacts == "soles"
        mu = tuning.mu
        w = tuning.weights(robot.mass, model.gravity.linear)
        w_l = tuning.momentum_weight * w.com / (robot.mass * walker.com_height) ** 2
        # the tasks' accelerations are written every tick (kp = kd = 0: the PD laws are
        # in solve, on the plan); contacts soft in stance, tracking the swing in swing
        self.com_task = ComTask(w.com)
        self.base_task = FrameTask(model.frames[1].name, "orientation", w.orientation)
        self.posture_task = PostureTask(w.posture)
        tasks = [self.com_task, self.base_task, self.posture_task]
        if w_l > 0.0:
            tasks.append(MomentumTask("angular", w_l, kd=gains.momentum))
        # corner offsets in the sole frame (flat soles)
        data = model.createData()
        pin.framesForwardKinematics(model, data, q_stand)
        self.offsets = np.zeros((2, 4, 3))
        for k, foot in enumerate(walker.corners):
            sole = data.oMf[model.getFrameId(walker.sole_frames[k])]
            for i, c in enumerate(foot):
                self.offsets[k, i] = sole.actInv(data.oMf[model.getFrameId(c)].translation)
        if self.soles:  # the largest rectangle about the sole frame inside the corners
            X, Y = np.abs(self.offsets[0, :, :2]).min(axis=0)
            cts: list[PointContact | SurfaceContact] = [
                SurfaceContact(f, X, Y, mu, fz_min=0.08 * robot.mass, fz_max=4e3,
                               swing_weight=w.swing, force_weight=w.force)
                for f in walker.sole_frames
            ]
        else:
            cts = [PointContact(c, mu, fz_min=0.02 * robot.mass, fz_max=1e3,
                                soft_weight=contact_weight, swing_weight=w.swing,
                                force_weight=w.force)
                   for foot in walker.corners for c in foot]
        self.wbid = WholeBodyQP(model, tasks, cts, [TorqueLimits(robot.torque_limits)],
                                reg=w.reg, formulation="projected")
        self.contact_ids = [c.frame_id for c in cts]
        # P = J'J + diag > 0 by construction: skip the per-tick eigenvalue check
        self.backend = backends(check_psd=False)
        self.backend.setup(self.wbid.problem)
        self.stance = np.ones(8, dtype=bool)
        self._active = np.ones(2 if self.soles else 8, dtype=bool)  # the contacts in stance
        self._swinging: int | None = -1  # the swing foot of the stance last set (-1: none set)
        # the tasks' PD laws in one compiled call (sims.walking.kernels), whose posture
        # error is Pinocchio's difference for one-dof joints
        if any(j.nq != 1 or j.nv != 1 for j in model.joints[2:]) or model.joints[1].nq != 7:
            raise ScenarioError("the walking controller needs a free-flyer base and one-dof "
                                "joints (revolute or prismatic)")
        self._Re = np.zeros((3, 3))  # the base's rotation error
        self._gains = np.array([*gains.com, *gains.orientation, *gains.posture], dtype=float)
        # each sole's corners in their joint's frame (one joint per sole)
        frames = [[model.frames[fid] for fid in self.contact_ids[4 * k : 4 * k + 4]]
                  for k in range(2)] if not self.soles else []
        if any(len({f.parentJoint for f in foot}) != 1 for foot in frames):
            raise ScenarioError("the corners of each sole must be on one joint's body")
        self._ankles = [foot[0].parentJoint for foot in frames]
        self._placements = np.array([[f.placement.translation for f in foot]
                                     for foot in frames]).reshape(-1, 4, 3)
        # the kernels' entry points (compiled or loaded now, not at a run's first swing
        # tick) on the arrays they write every tick: Data's CoM views, the tasks' and the
        # contacts' targets, and per foot its ankle's placement and velocity (views of
        # Data's fixed vectors)
        d = self.wbid.data
        targets = self.wbid.contact_targets.reshape(len(self.wbid.contacts), -1)
        self._task_out = (self._gains, self.com_task.acceleration,
                          self.base_task.acceleration, self.posture_task.acceleration,
                          targets, self._active)
        self._com = (d.com[0], d.vcom[0])
        self._qv = ((model.nq,), (model.nv,))
        self._tasks = entry_point(task_accelerations, *self._com, np.zeros((2, 3)), 0.0,
                                  q_stand, np.zeros(model.nv), q_stand, self._Re, True,
                                  *self._task_out)
        self._swing_args = [
            (d.oMi[j].rotation, d.oMi[j].translation, d.v[j].linear, d.v[j].angular,
             self._placements[k], self.offsets[k], targets[4 * k : 4 * k + 4])
            for k, j in enumerate(self._ankles)
        ]
        self._swing_gains = tuple(float(g) for g in gains.swing)
        if not self.soles:
            R, t, vl, va, pl, off, tg = self._swing_args[0]
            self._corners = entry_point(corner_targets, R, t, vl, va, pl, off,
                                        *np.zeros((3, 3)), 0.0, 0.0, tg)

    def standing_torques(self, q: np.ndarray) -> np.ndarray:
        """Joint torques holding configuration ``q`` at rest on both feet (zero tasks).

        Solves the QP once; zeros when it fails.
        """
        wb = self.wbid
        for t in wb.tasks:
            t.acceleration[:] = 0.0
        for c in wb.contacts:
            c.acceleration[:] = 0.0
        fields = wb.update(q, np.zeros(self.model.nv), active=np.ones(len(wb.contacts), bool))
        self._swinging = -1
        self.backend.update(fields)
        sol = self.backend.solve()
        return wb.command(sol.x).tau if sol.found else np.zeros(wb.na)

    def dynamics(self, q: np.ndarray, v: np.ndarray, sw: Swing | None) -> pin.Data:
        """The tick's stance (both feet but the swinging one) and dynamics; the model's data.

        The contacts are switched only when the swinging foot changes (the flags of the
        other ticks are those set)."""
        foot = None if sw is None else sw.foot
        if foot != self._swinging:
            self.stance[:] = True
            if foot is not None:
                self.stance[4 * foot : 4 * foot + 4] = False
            self._active[:] = self.stance[::4] if self.soles else self.stance
            self.wbid.set_active(self._active)
            self._swinging = foot
        self.wbid.dynamics(q, v)
        return self.wbid.data

    def _sole_swing(self, foot: int, p: np.ndarray, pv: np.ndarray, pa: np.ndarray, kp: float,
                    kd: float) -> None:
        """A swing sole's 6-D target (its slack is its local spatial acceleration): the
        centre on the trajectory, the sole flat in the ground frame (PD, ``kp``, ``kd``)."""
        model, data, fid = self.model, self.wbid.data, self.contact_ids[foot]
        oMf = pin.updateFramePlacement(model, data, fid)
        R = oMf.rotation
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL)
        v_l, w_l = vel.linear, vel.angular
        a_w = pa + kp * (p - oMf.translation) + kd * (pv - R @ v_l)
        target = self.wbid.contacts[foot].acceleration
        target[:3] = R.T @ a_w - np.cross(w_l, v_l)  # classical -> spatial
        target[3:] = kp * pin.log3(R.T) - kd * w_l

    def solve(
        self,
        q: np.ndarray,
        v: np.ndarray,
        com_ref: np.ndarray,
        base_rotation: np.ndarray | None,
        q_stand: np.ndarray,
        swing: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None,
    ) -> solvers.Solution:
        """The tasks' accelerations (PD laws on their targets) and the QP; after :meth:`dynamics`.

        Args:
            q: configuration (ground frame, Pinocchio convention).
            v: velocity.
            com_ref: (2, 3) the planned CoM ``(c, cd, cdd)`` per axis (height held at ``zc``).
            base_rotation: (3, 3) the base's target orientation; None: the identity (level
                ground; its product skipped, which is exact).
            q_stand: the posture target.
            swing: ``(foot, p, pv, pa)``: the swinging foot and its sole centre's target
                position, velocity, acceleration; None in double support.
        """
        g, wb = self.gains, self.wbid
        Re, level = self._Re, base_rotation is None
        if not level:  # (numpy's product, as before: BLAS may round otherwise)
            Re[:] = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix().T @ base_rotation
        tasks, (sq, sv) = self._tasks, self._qv
        if not (_vector(q, sq) and _vector(v, sv) and _vector(q_stand, sq)
                and _vector(com_ref, (2, 3))):  # the entry point's types, or numba's dispatcher
            tasks = task_accelerations
        if not tasks(*self._com, com_ref, self.walker.com_height, q, v, q_stand, Re, level,
                     *self._task_out):  # a rotation error near pi
            kp, kd = g.orientation
            self.base_task.acceleration[:] = kp * pin.log3(Re) - kd * v[3:6]
        if swing is not None:
            foot, p, pv, pa = swing
            kp, kd = g.swing
            if self.soles:
                self._sole_swing(foot, p, pv, pa, kp, kd)
            else:  # the swing foot's four corners at once, from their joint's motion
                R, t, vl, va, pl, off, tg = self._swing_args[foot]
                corners = self._corners
                if not (_vector(p, (3,)) and _vector(pv, (3,)) and _vector(pa, (3,))):
                    corners = corner_targets
                corners(R, t, vl, va, pl, off, p, pv, pa, *self._swing_gains, tg)
        fields = wb.assemble()
        self.backend.update(fields)
        return self.backend.solve()


def _vector(a: np.ndarray, shape: tuple[int, ...]) -> bool:
    """``a`` is a C-contiguous float64 array of ``shape`` (the kernels' entry points' type)."""
    return (type(a) is np.ndarray and a.dtype is _F64 and a.shape == shape
            and a.flags.c_contiguous)


CONVERTERS = ("open", "adaptive")
"""The position-to-torque converters of the servo humanoid."""


class WalkingController(Controller):
    """The walking controller (module docstring): CoM planner, whole-body QP, servo converter.

    Stepped with the walking scenarios' observations: ``q``, ``v`` in the ground frame;
    ``sensors["zmp"]``, the measured ZMP (12) (NaN or absent: ``lq`` uses its own plan's);
    on servos ``sensors["servo_torque"]``, the servos' output torques over the last tick.
    Built for a :class:`WalkingSetup`. Its clock is ``Observation.t``: the CoM plan runs
    on the ticks that are multiples of ``T``, the swing feet follow the plan's timing.

    Args:
        planner: ``"lq"`` (16) or ``"qp"`` (constrained; its backends from the setup's
            factory).
        converter: None for torque motors; ``"open"`` or ``"adaptive"``
            (:class:`sims.walking.servo_converter.AdaptiveTorqueConverter`) on servos.
        tuning: friction, weights, contact model, planner margin and feedback.
        gains: task gains.
        horizon: preview steps (default the walker's ``preview``).
        contact_weight: weight of a stance corner's acceleration [1/(m/s^2)^2].

    Raises:
        ScenarioError: an unknown planner or converter; at :meth:`reset`, a setup that is not
            a :class:`WalkingSetup`, a converter without servos, a plan period that is
            not a multiple of the control period or a damping not of one entry per
            actuated joint.
    """

    def __init__(
        self,
        planner: str = "qp",
        converter: str | None = None,
        tuning: Tuning | None = None,
        gains: Gains | None = None,
        horizon: int | None = None,
        contact_weight: float = 1e3,
    ) -> None:
        if planner not in PLANNERS:
            raise ScenarioError(f"unknown CoM planner {planner!r}; valid: {', '.join(PLANNERS)}")
        if converter is not None and converter not in CONVERTERS:
            raise ScenarioError(
                f"unknown converter {converter!r}; valid: {', '.join(CONVERTERS)}"
            )
        self.planner = planner
        self.converter_kind = converter
        self.name = planner if converter is None else converter
        self.tuning = Tuning() if tuning is None else tuning
        self.gains = Gains() if gains is None else gains
        self.horizon = horizon
        self.contact_weight = contact_weight

    def reset(self, setup: Setup) -> None:
        """Build the planner, the whole-body QP and the converter for the episode."""
        if not isinstance(setup, WalkingSetup):
            raise ScenarioError(
                f"the walking controller needs a WalkingSetup, got {type(setup).__name__}"
            )
        robot, walker, plan = setup.robot, setup.walker, setup.plan
        self.walker, self.plan = walker, plan
        self.model = pin.Model(robot.model)
        self.model.gravity = pin.Motion(np.asarray(setup.gravity, dtype=float), np.zeros(3))
        T = walker.plan_period
        dt = setup.control_period
        self.ratio = int(round(T / dt))
        if abs(self.ratio * dt - T) > 1e-9:
            raise ScenarioError(f"the plan period {T} s is not a multiple of {dt} s")
        self.dt = dt
        horizon = int(round(walker.preview / T)) if self.horizon is None else self.horizon
        self.com_planner = ComPlanner(plan, self.planner, walker.com_height, setup.gravity, T,
                                      horizon, setup.backends, self.tuning.zmp_margin,
                                      self.tuning.feedback)
        self.qp = WalkingQP(self.model, robot, walker, setup.q_stand, setup.backends,
                            self.tuning, self.gains, self.contact_weight)
        self.swings = gait_schedule(plan)
        self.base_rotation = np.asarray(setup.base_rotation, dtype=float)
        upright = np.array_equal(self.base_rotation, np.eye(3))
        self._base_target = None if upright else self.base_rotation
        self.q_stand = setup.q_stand.copy()
        self.damping = np.ascontiguousarray(setup.damping, dtype=float)
        self.com_ref = np.zeros((2, 3))
        self.cart = CartState(np.zeros((2, 3)), np.zeros(2), np.zeros(2), True)
        self.swing_index = 0
        self.tau = np.zeros(self.qp.wbid.na)
        if self.damping.shape != self.tau.shape:
            raise ScenarioError(f"damping has shape {self.damping.shape}; expected "
                                f"{self.tau.shape}, one per actuated joint")
        self._tau_qp = np.zeros_like(self.tau)
        self._v_shape = (self.model.nv,)
        self._damped = entry_point(damped_torques, self._tau_qp, self.damping,
                                   np.zeros(self.model.nv), self._tau_qp, self.tau)
        self.converter: AdaptiveTorqueConverter | None = None
        if self.converter_kind is not None:
            if setup.servo_kp is None:
                raise ScenarioError(
                    f"converter {self.converter_kind!r} needs position servos (servo_kp)"
                )
            self.converter = AdaptiveTorqueConverter(
                setup.servo_kp, adaptive=self.converter_kind == "adaptive"
            )
        self._sent: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _swing_now(self, t: float) -> Swing | None:
        while self.swing_index < len(self.swings) and t >= self.swings[self.swing_index].t1:
            self.swing_index += 1
        if self.swing_index < len(self.swings) and t >= self.swings[self.swing_index].t0:
            return self.swings[self.swing_index]
        return None

    def step(self, obs: Observation) -> Command:
        """One tick: plan (every ``T``), tasks, whole-body QP, and on servos the positions (9).

        The command is the joint torques [N m] (the last good ones when the QP failed), or
        on servos the position commands [rad]; ``info`` logs ``zmp_plan`` (the planned ZMP
        ``C x``), ``com_ref`` (the planned CoM), ``tau_d`` (the torques) and ``plan_found``.
        """
        q, v, t = obs.q, obs.v, obs.t
        conv = self.converter
        if conv is not None and self._sent is not None:
            if "servo_torque" not in obs.sensors:
                raise ScenarioError("the servo converter needs sensors['servo_torque']")
            conv.observe(t, obs.sensors["servo_torque"], *self._sent, self.dt)
        tick = int(round(t / self.dt))
        sw = self._swing_now(t)
        data = self.qp.dynamics(q, v, sw)
        if tick % self.ratio == 0:
            k = min(tick // self.ratio, self.plan.t.shape[0] - 1)
            zmp = obs.sensors.get("zmp")
            if zmp is None:
                zmp = np.full(2, np.nan)
            self.cart = self.com_planner.step(k, data.com[0][:2], data.vcom[0][:2], zmp)
        ref = self.com_planner.com_reference((tick % self.ratio + 1) * self.dt, self.com_ref)
        swing = None
        if sw is not None:
            p, pv, pa = swing_point(sw, t + self.dt, self.walker.swing_height)
            swing = (sw.foot, p, pv, pa)
        sol = self.qp.solve(q, v, ref, self._base_target, self.q_stand, swing)
        if sol.found:  # the QP's torques and the joints' damping, into a new array and tau
            tau_d = np.empty(self.tau.shape[0])
            damped = self._damped if _vector(v, self._v_shape) else damped_torques
            damped(self.qp.wbid.torques(sol.x, self._tau_qp), self.damping, v, tau_d, self.tau)
        else:
            tau_d = self.tau.copy()
        ctrl = tau_d
        if conv is not None:
            ctrl = conv.command(self.tau, q[7:], v[6:]).copy()
            self._sent = (ctrl, q[7:].copy(), v[6:].copy())
        info: dict[str, float | np.ndarray] = {
            "zmp_plan": self.cart.zmp,
            "com_ref": ref[:, 0].copy(),
            "tau_d": tau_d,
            "plan_found": float(self.cart.qp_found),
        }
        return Command.from_solution(ctrl, sol, info)
