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
units of force are scaled by the robot's weight (see :data:`sims.walking.scenarios.FORCE_WEIGHT`),
so the same tasks serve the 1.5 kg minihumanoid and the 90 kg talos.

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
from sims.walking.com_planner import CartState, ComPlanner
from sims.walking.plant import WalkerSpec
from workbench.errors import ScenarioError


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
    # minimum jerk along the ground
    m = s**3 * (10 - 15 * s + 6 * s * s)
    md = (30 * s * s - 60 * s**3 + 30 * s**4) / d
    mdd = (60 * s - 180 * s * s + 120 * s**3) / (d * d)
    delta = sw.end - sw.start
    p = np.zeros(3)
    v = np.zeros(3)
    a = np.zeros(3)
    p[:2] = sw.start + m * delta
    v[:2] = md * delta
    a[:2] = mdd * delta
    # lift: 64 h s^3 (1-s)^3, zero velocity and acceleration at both ends
    p[2] = 64 * height * s**3 * (1 - s) ** 3
    v[2] = 64 * height * (3 * s * s * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2) / d
    a[2] = 64 * height * (6 * s * (1 - s) ** 3 - 18 * s * s * (1 - s) ** 2
                          + 6 * s**3 * (1 - s)) / (d * d)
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


class WalkingController:
    """The walking controller (see the module docstring).

    Args:
        robot: the robot.
        walker: its walking parameters.
        plan: the ZMP plan (:func:`make_plan`).
        planner: ``"lq"`` or ``"qp"``.
        gravity: (3,) gravity in the ground frame [m/s^2].
        base_rotation: (3, 3) upright base orientation in the ground frame.
        q_stand: the standing configuration (ground frame).
        damping: (na,) the plant's joint viscous damping [N m s/rad] to compensate.
        backend: QP backend of both QPs (CoM plan and whole-body).
        settings: accuracy preset.
        mu: friction coefficient of the whole-body QP's pyramids.
        horizon: preview steps (default the walker's ``preview``).
        zmp_margin: the QP planner keeps the ZMP this far inside the soles [m].
        gains: task gains.
        weights: task weights.
        control_period: whole-body period [s].
        feedback: re-read the CoM state every planning tick.
        momentum_weight: the angular-momentum task's weight scaled to ZMP terms,
            ``w_L = momentum_weight w_com / (m zc)^2`` (module docstring; 0: off).
        contact_weight: weight of a stance corner's acceleration [1/(m/s^2)^2].
        contacts: ``"corners"`` or ``"soles"``: one rigid :class:`SurfaceContact` per sole
            (its wrench in the contact wrench cone of the corners' rectangle; in swing its
            6-D acceleration follows the sole's trajectory, kept flat).

    Raises:
        ScenarioError: an unknown ``contacts`` or a plan period that is not a multiple
            of the control period.
    """

    def __init__(
        self,
        robot: Robot,
        walker: WalkerSpec,
        plan: ZmpPlan,
        planner: str,
        gravity: np.ndarray,
        base_rotation: np.ndarray,
        q_stand: np.ndarray,
        damping: np.ndarray,
        backend: str = "daqp",
        settings: str = "mid",
        mu: float = 0.6,
        horizon: int | None = None,
        zmp_margin: float = 0.005,
        gains: Gains | None = None,
        weights: TaskWeights | None = None,
        control_period: float = 0.001,
        feedback: bool = True,
        momentum_weight: float = 1.0,
        contact_weight: float = 1e3,
        contacts: str = "corners",
    ) -> None:
        self.robot = robot
        self.walker = walker
        self.plan = plan
        self.model = pin.Model(robot.model)
        self.model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        self.gains = Gains() if gains is None else gains
        T = walker.plan_period
        self.ratio = int(round(T / control_period))
        if abs(self.ratio * control_period - T) > 1e-9:
            raise ScenarioError(f"the plan period {T} s is not a multiple of {control_period} s")
        self.dt = control_period
        horizon = int(round(walker.preview / T)) if horizon is None else horizon
        self.com_planner = ComPlanner(plan, planner, walker.com_height, gravity, T, horizon,
                                      backend, settings, zmp_margin, feedback)
        corners = [c for foot in walker.corners for c in foot]
        w = TaskWeights() if weights is None else weights
        w_l = momentum_weight * w.com / (robot.mass * walker.com_height) ** 2
        # the tasks' accelerations are written every tick (kp = kd = 0: the PD laws are
        # below, on the plan); contacts soft in stance, tracking the swing in swing
        self.com_task = ComTask(w.com)
        self.base_task = FrameTask(self.model.frames[1].name, "orientation", w.orientation)
        self.posture_task = PostureTask(w.posture)
        tasks = [self.com_task, self.base_task, self.posture_task]
        if w_l > 0.0:
            tasks.append(MomentumTask("angular", w_l, kd=self.gains.momentum))
        if contacts not in ("corners", "soles"):
            raise ScenarioError(f"unknown contacts {contacts!r}; valid: corners, soles")
        self.soles = contacts == "soles"
        # corner offsets in the sole frame (flat soles)
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q_stand)
        self.offsets = np.zeros((2, 4, 3))
        for k, foot in enumerate(walker.corners):
            sole = data.oMf[self.model.getFrameId(walker.sole_frames[k])]
            for i, c in enumerate(foot):
                self.offsets[k, i] = sole.actInv(data.oMf[self.model.getFrameId(c)].translation)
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
                                force_weight=w.force) for c in corners]
        self.wbid = WholeBodyQP(self.model, tasks, cts, [TorqueLimits(robot.torque_limits)],
                                reg=w.reg)
        self.contact_ids = [c.frame_id for c in cts]
        # P = J'J + diag > 0 by construction: skip the per-tick eigenvalue check
        self.backend = solvers.get_backend(backend, settings=settings, check_psd=False)
        self.backend.setup(self.wbid.problem)
        self.swings = gait_schedule(plan)
        self.base_rotation = np.asarray(base_rotation, dtype=float)
        self.q_stand = q_stand.copy()
        self.damping = np.asarray(damping, dtype=float)
        self.stance = np.ones(8, dtype=bool)
        self.com_ref = np.zeros((2, 3))
        self.cart = CartState(np.zeros((2, 3)), np.zeros(2), np.zeros(2), True)
        self.swing_index = 0
        self.k = 0
        self.tau = np.zeros(self.wbid.na)

    def standing_torques(self, q: np.ndarray) -> np.ndarray:
        """Joint torques holding configuration ``q`` at rest on both feet (zero tasks).

        Solves the whole-body QP once on the controller's backend; the planner's state is
        left alone. Zeros when the QP fails.
        """
        wb = self.wbid
        for t in wb.tasks:
            t.acceleration[:] = 0.0
        for c in wb.contacts:
            c.acceleration[:] = 0.0
        fields = wb.update(q, np.zeros(self.model.nv), active=np.ones(len(wb.contacts), bool))
        self.backend.update(**fields)
        sol = self.backend.solve()
        return wb.command(sol.x).tau if sol.found else np.zeros(wb.na)

    def _swing_now(self, t: float) -> Swing | None:
        while self.swing_index < len(self.swings) and t >= self.swings[self.swing_index].t1:
            self.swing_index += 1
        if self.swing_index < len(self.swings) and t >= self.swings[self.swing_index].t0:
            return self.swings[self.swing_index]
        return None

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

    def step(
        self, tick: int, t: float, q: np.ndarray, v: np.ndarray, zmp_measured: np.ndarray
    ) -> tuple[np.ndarray, solvers.Solution]:
        """One 1 kHz tick: plan (every ``T``), tasks, whole-body QP.

        Args:
            tick: control tick index (the CoM plan runs when it is a multiple of T/dt).
            t: time [s].
            q: configuration (ground frame, Pinocchio convention).
            v: velocity.
            zmp_measured: (2,) the measured ZMP (12) [m].

        Returns:
            ``(tau, solution)``: the joint torques [N m] (the last good ones when the QP
            failed) and the whole-body QP's solution.
        """
        g = self.gains
        wb = self.wbid
        sw = self._swing_now(t)
        self.stance[:] = True
        if sw is not None:
            self.stance[4 * sw.foot : 4 * sw.foot + 4] = False
        wb.set_active(self.stance[::4] if self.soles else self.stance)
        wb.dynamics(q, v)
        data = wb.data
        com, vcom = data.com[0], data.vcom[0]
        if tick % self.ratio == 0:
            self.k = min(tick // self.ratio, self.plan.t.shape[0] - 1)
            self.cart = self.com_planner.step(self.k, com[:2], vcom[:2], zmp_measured)
        tau_in = (tick % self.ratio + 1) * self.dt
        ref = self.com_planner.com_reference(tau_in, self.com_ref)
        a_com = self.com_task.acceleration
        kp, kd = g.com
        a_com[:2] = ref[:, 2] + kp * (ref[:, 0] - com[:2]) + kd * (ref[:, 1] - vcom[:2])
        a_com[2] = kp * (self.walker.com_height - com[2]) - kd * vcom[2]
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        kp, kd = g.orientation
        self.base_task.acceleration[:] = kp * pin.log3(R.T @ self.base_rotation) - kd * v[3:6]
        kp, kd = g.posture
        post = self.posture_task.acceleration
        np.multiply(pin.difference(self.model, q, self.q_stand)[6:], kp, out=post)
        post -= kd * v[6:]
        active = self.stance[::4] if self.soles else self.stance
        for contact, stance in zip(wb.contacts, active, strict=True):
            if stance:
                contact.acceleration[:] = 0.0
        if sw is not None:
            p, pv, pa = swing_point(sw, t + self.dt, self.walker.swing_height)
            kp, kd = g.swing
            lwa = pin.LOCAL_WORLD_ALIGNED
            if self.soles:
                self._sole_swing(sw.foot, p, pv, pa, kp, kd)
            for i in range(0 if self.soles else 4):
                c = 4 * sw.foot + i
                fid = self.contact_ids[c]
                pos = pin.updateFramePlacement(self.model, data, fid).translation
                vel = pin.getFrameVelocity(self.model, data, fid, lwa).linear
                target = pa + kp * (p + self.offsets[sw.foot, i] - pos) + kd * (pv - vel)
                wb.contacts[c].acceleration[:] = target
        fields = wb.assemble()
        self.backend.update(**fields)
        sol = self.backend.solve()
        if sol.found:
            cmd = wb.command(sol.x)
            self.tau[:] = cmd.tau + self.damping * v[6:]
        return self.tau, sol
