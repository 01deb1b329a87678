"""``quadruped-trot``: a dynamic trot, convex MPC over friction pyramids + whole-body QP.

Controller (:class:`TrotController`), per 1 kHz tick:

1. every ``mpc_every`` ticks, the convex MPC of :class:`formulations.convex_mpc.ConvexMpc`
   (Di Carlo et al. 2018, (12)-(16) and the QP of section IV) is refilled from the
   measured single-rigid-body state (trunk roll-pitch-yaw, CoM, world angular velocity,
   CoM velocity), a reference at the commanded velocity and yaw rate, the trot's contact
   schedule over the horizon and the feet (measured for stance feet, the Raibert
   footholds of :class:`sims.quadruped.trot_gait.TrotGait` for feet that will land) and
   solved on its own backend (condensed on dense backends, sparse on sparse ones);
2. the whole-body QP of :class:`formulations.wbc.WholeBodyQP` (its projected formulation,
   as the stand's and the crawl's) tracks the plan: the CoM
   and the trunk orientation along the MPC's predicted states (PD plus the plan's CoM
   acceleration ``sum f / m + g`` as feed-forward), the stance forces pulled to the
   MPC's forces (``1/2 w_f |f - f_mpc|^2``: the contacts' force regularisation
   ``1/2 w_f |f|^2`` plus :meth:`~formulations.wbc.WholeBodyQP.track_forces`'
   ``-w_f f_mpc'f``), the swing feet along their
   trajectories (the swing contacts' acceleration slacks), a posture task, the friction
   pyramids and the torque limits;
3. optionally (controllers ``mpc+continuous`` / ``mpc+discontinuous``) the robust term of
   000_98b9b23efc42d050.txt added to the whole-body torques as in the crawl
   (:mod:`sims.quadruped.controller`): ``tau = tau_0 + u_rho + u_d``, boundary-layer
   (24)-(25) or discontinuous (10)-(11), with the crawl's stance regressor and
   :func:`sims.quadruped.controller.robust_torque`. The
   desired joint trajectory is the one that realises the gait's planned feet with the
   trunk where it is measured: ``q_d`` one Newton step of the crawl's leg IK from the
   measured ``q`` to the planned feet, ``qd_d = J_l^-1 (v_foot,d - J_b v_b)`` (so for a
   stance foot ``e_dot`` is minus its slip mapped to the joints), and the regressor's
   joint acceleration the whole-body QP's plus ``Lambda e_dot``.

The feet are on the ground as scheduled, or (``contact_detection``, the scenario's default)
as the observation's ``foot_contact`` sensor finds them: a swing foot that touches down
early is a stance foot in both QPs from then on, a foot that has not touched at its
scheduled touch-down a swing foot reaching down (:class:`sims.quadruped.trot_gait.TrotGait`).
The pairs are the trot's diagonal ones or (``gait``) a pace's or a bound's.

The controller is a :class:`sims.Controller` (:class:`TrotController`, reset with a
:class:`sims.quadruped.setup.QuadrupedSetup`); the scenario's observation carries a
:class:`sims.quadruped.trot_gait.TrotReference` (the commanded velocity and trunk pose, the
contact schedule) as its reference, the rest as in :mod:`sims.quadruped.scenarios`.

The scenario is the quadruped family's (:class:`sims.quadruped.scenarios.QuadrupedScenario`): the
plant with model error, MuJoCo's contact forces checked against the plant's pyramid,
slip and falls; it adds the velocity tracking error and the MPC's and the whole-body QP's
solve times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np
import pinocchio as pin

import solvers
from formulations.convex_mpc import NX, ConvexMpc, MpcPlan
from formulations.wbc import (
    ComTask,
    FrameTask,
    PointContact,
    PostureTask,
    TorqueLimits,
    WholeBodyQP,
)
from sims.controller import Command, Controller, Observation, Setup
from sims.metrics import rms
from sims.quadruped.controller import (
    ControlOutput,
    RobustMode,
    boundary_layers,
    home_jacobians,
    internals,
    leg_columns,
    robust_torque,
    stance_regressor,
    trunk_rotation,
)
from sims.quadruped.gait import BodyFootReference
from sims.quadruped.kernels import Legs, leg_ik_step, leg_velocities
from sims.quadruped.scenarios import (
    PUSH_DIRECTIONS,
    SLIP_SPEED,
    QuadrupedParams,
    QuadrupedScenario,
)
from sims.quadruped.setup import CONTACT_FORCE, FOOT_CONTACT, QuadrupedSetup
from sims.quadruped.trot_gait import TrotGait, TrotReference, check_gait
from sims.scenario import Physics
from sims.terrain import ground_height
from workbench.errors import ScenarioError

MPC_Q = np.array([10.0, 10.0, 1.0, 5.0, 5.0, 50.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0]) * 100.0
"""Diagonal of the MPC's state weight ``Q`` (roll, pitch, yaw, p, omega, v)."""


@dataclass(frozen=True)
class TrotGains:
    """Weights and gains of the trot's MPC and whole-body QP.

    Attributes:
        horizon: MPC steps ``N``.
        mpc_dt: MPC step [s].
        mpc_every: MPC re-solve period in control ticks.
        force_weight: MPC ``R`` [1/N^2].
        fz_max: largest normal force per foot [N] as a multiple of the robot's weight.
        pos_clip: largest distance of the MPC's position reference from the measured
            CoM [m] (the commanded path pulls the robot back after a lag or a push).
        w_track: whole-body weight of the force tracking ``w_f`` [1/N^2].
        w_com, kp_com, kd_com: CoM task weight, stiffness [1/s^2], damping [1/s].
        w_ori, kp_ori, kd_ori: trunk orientation task.
        w_posture, kp_posture, kd_posture: posture task.
        w_swing, kp_swing, kd_swing: swing feet (their acceleration slacks).
        Lambda: ``Lambda`` of (5) on every joint [1/s] (robust term).
        layer_gain: the boundary layers of (24)-(25) (the crawl's
            :attr:`sims.quadruped.controller.Gains.layer_gain`).
    """

    horizon: int = 10
    mpc_dt: float = 0.03
    mpc_every: int = 30
    force_weight: float = 1e-4
    fz_max: float = 1.5
    pos_clip: float = 0.05
    w_track: float = 1.0
    w_com: float = 0.1
    kp_com: float = 50.0
    kd_com: float = 10.0
    w_ori: float = 1.0
    kp_ori: float = 100.0
    kd_ori: float = 20.0
    w_posture: float = 1e-3
    kp_posture: float = 20.0
    kd_posture: float = 5.0
    w_swing: float = 10.0
    kp_swing: float = 600.0
    kd_swing: float = 50.0
    Lambda: float = 10.0
    layer_gain: float = 0.1


class TrotController(Controller):
    """Convex MPC at ``1 / (mpc_every period)`` feeding the whole-body QP (module docstring).

    A :class:`sims.Controller`: reset with a :class:`sims.quadruped.setup.QuadrupedSetup`
    (robot, home feet, height map, the pyramid's ``mu``, bounds, backend factory), stepped
    with the observation's ``t``, ``q`` and ``v``; it plans the footholds of its own
    :class:`~sims.quadruped.trot_gait.TrotGait` (the schedule and commanded motion of the
    scenario's :class:`~sims.quadruped.trot_gait.TrotReference`). :attr:`Command.info`:
    the robust term's internals (:func:`sims.quadruped.controller.internals`), ``mpc_time``,
    ``mpc_tick`` [s], ``mpc_failed``, ``f_mpc`` and ``f_wbc`` (12,) [N], ``down`` (4,)
    (1.0 for a foot the controller has on the ground).

    Args:
        robust: the robust term added to the whole-body torques (off, continuous or
            discontinuous).
        gains: the weights and gains.
        mpc_backend: the MPC's backend name (``setup.backends(mpc_backend)``; empty: the
            run's backend); a dense one gets the condensed shape, a sparse one the sparse
            shape.
        velocity: commanded ``(vx, vy, yaw rate)`` [m/s, m/s, rad/s].
        phase_time: trot phase [s].
        swing_height: swing apex [m].
        capture_gain: foothold capture-point gain [-].
        contact_detection: take the feet down as the observation's
            :data:`~sims.quadruped.setup.FOOT_CONTACT` sensor finds them (early and late
            touch-downs, :class:`~sims.quadruped.trot_gait.TrotGait`) in both QPs; False:
            the schedule's (``quadruped-trot`` turns it on, option ``contact_detection``).
        blind: plan the footholds and the trunk height on level ground instead of the
            setup's height map (the terrain is found by the feet).
        gait: the two-beat gait, a name in :data:`sims.quadruped.trot_gait.GAITS`.

    Raises:
        ScenarioError: an unsupported robust mode.
    """

    def __init__(self, robust: RobustMode = RobustMode.OFF, gains: TrotGains | None = None,
                 mpc_backend: str = "", velocity: tuple[float, float, float] = (0.5, 0.0, 0.0),
                 phase_time: float = 0.15, swing_height: float = 0.06,
                 capture_gain: float = 1.0, contact_detection: bool = False,
                 blind: bool = False, gait: str = "trot") -> None:
        if robust not in (RobustMode.OFF, RobustMode.CONTINUOUS, RobustMode.DISCONTINUOUS):
            raise ScenarioError(f"the trot's robust term is off, continuous or "
                                f"discontinuous, not {robust.value!r}")
        self.robust = robust
        self.g = TrotGains() if gains is None else gains
        self.mpc_backend_name = mpc_backend
        self.velocity, self.phase_time = velocity, phase_time
        self.swing_height, self.capture_gain = swing_height, capture_gain
        self.contact_detection, self.blind = contact_detection, blind
        self.gait_name = check_gait(gait)

    def reset(self, setup: Setup) -> None:
        """Build the gait, the MPC, the whole-body QP and their backends for ``setup``."""
        if not isinstance(setup, QuadrupedSetup):
            raise ScenarioError("the trot controller needs a QuadrupedSetup")
        robot, period, mu = setup.robot, setup.control_period, setup.mu_pyramid
        bounds = setup.bounds
        if self.contact_detection and FOOT_CONTACT not in setup.observation.sensors:
            raise ScenarioError(f"contact detection needs the {FOOT_CONTACT!r} sensor; the "
                                f"observation has {', '.join(setup.observation.sensors)}")
        gait = TrotGait(setup.base0, setup.feet0, self.velocity, self.phase_time,
                        self.swing_height, capture_gain=self.capture_gain,
                        height_map=None if self.blind else setup.height_map,
                        gait=self.gait_name)
        robust, g = self.robust, self.g
        self.robot, self.gait, self.period = robot, gait, period
        model = self.model = robot.model
        data = model.createData()
        q0, nv = robot.q0, model.nv
        self.mass = float(pin.computeTotalMass(model))
        pin.ccrba(model, data, q0, np.zeros(nv))
        inertia = np.array(data.Ig.inertia)  # about the CoM, trunk level at home
        self.com_offset = pin.centerOfMass(model, data, q0) - q0[:3]
        self.mpc_backend = setup.backends(self.mpc_backend_name or None)
        shape = "condensed" if self.mpc_backend.capabilities.dense else "sparse"
        self.mpc = ConvexMpc(4, g.horizon, g.mpc_dt, self.mass, inertia, mu,
                             g.fz_max * self.mass * 9.81, MPC_Q, g.force_weight,
                             shape=shape)
        self._mpc_ready = False
        base = model.frames[1].name
        self.com_task = ComTask(g.w_com, g.kp_com, g.kd_com)
        self.ori_task = FrameTask(base, "orientation", g.w_ori, g.kp_ori, g.kd_ori)
        self.post_task = PostureTask(g.w_posture, g.kp_posture, g.kd_posture, q_ref=q0)
        contacts = [PointContact(f, mu, fz_min=0.0, fz_max=1e3, swing_weight=g.w_swing,
                                 force_weight=g.w_track) for f in robot.contact_frames]
        self.wb = WholeBodyQP(model, [self.com_task, self.ori_task, self.post_task], contacts,
                              [TorqueLimits()], formulation="projected")
        self.fids = [c.frame_id for c in contacts]
        self.backend = setup.backends()
        self.backend.setup(solvers.QP(self.wb.problem, check_psd=False))
        self.limits = np.asarray(robot.torque_limits, dtype=float)
        self._lower = -self.limits
        self.plan: MpcPlan | None = None
        self._x0 = np.zeros(NX)
        self._t_plan = 0.0
        self._tick = 0
        self._tick0 = round(gait.start_time / period)
        self._contacts = np.ones((g.horizon, 4), dtype=bool)  # the plan's schedule
        self._targets = self.wb.contact_targets.reshape(4, 3)
        self._zero = np.zeros(model.nv - 6)
        self._q0_joints = robot.q0[7:].copy()  # the joint error's reference in the log
        self.f_ref = np.zeros((4, 3))
        self.mpc_time = 0.0  # the last MPC solve's time [s], 0 on ticks without one
        self.mpc_tick = 0.0  # the MPC's whole work that tick (references, update, solve) [s]
        self.mpc_failed = False  # the tick's MPC solve failed
        self.ref: BodyFootReference = gait(0.0)
        if robust is not RobustMode.OFF and bounds is None:
            raise ScenarioError("the robust term needs the bounds rho, w")
        if bounds is not None and robust is not RobustMode.OFF:  # the robust term's data
            self._rdata = model.createData()
            self.bounds = bounds
            # the legs' Jacobians are the whole-body QP's contact Jacobians at the measured q
            self._Jc = self.wb.Jc.reshape(4, 3, nv)
            self._legs = Legs(leg_columns(model, q0, self.fids), self._Jc, np.zeros((4, 3)))
            z = np.zeros(nv)
            y0 = stance_regressor(model, self._rdata, home_jacobians(model, self.fids, q0),
                                  bounds.scale, q0, z, z, np.ones(4, bool))
            self.layers = boundary_layers(y0, bounds, g.layer_gain, self.limits)

    # -- measurements ------------------------------------------------------------------
    def _state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The single rigid body's state (12,) and the trunk rotation, from the QP's data."""
        data = self.wb.data
        R = trunk_rotation(q)
        x = np.empty(NX)
        x[0:3] = pin.rpy.matrixToRpy(R)
        x[3:6] = data.com[0]
        x[6:9] = R @ v[3:6]
        x[9:12] = data.vcom[0]
        return x, R

    # -- the MPC -----------------------------------------------------------------------
    def _solve_mpc(self, t: float, x0: np.ndarray, feet: np.ndarray, stance: np.ndarray,
                   base_xy: np.ndarray) -> None:
        """Schedule, reference and feet over the horizon; solve; keep the plan."""
        gait, N, dt = self.gait, self.g.horizon, self.g.mpc_dt
        ts = t + dt * (np.arange(N) + 0.5)  # the middle of each step
        contacts = np.array([gait.stance(float(s)) for s in ts])
        if t >= gait.start_time:  # a foot down early stands for the rest of its phase
            contacts[ts < gait.touchdown_time(t)] |= stance
        scheduled = gait.stance(t)
        x_ref = np.zeros((N, NX))
        cmd = gait.command(t)
        xy_plan, yaw_plan = gait.pose(t)
        k = np.arange(1, N + 1) * dt
        yaw = x0[2] + _wrap(yaw_plan - x0[2]) + cmd[2] * k
        c, s = np.cos(yaw), np.sin(yaw)
        x_ref[:, 2] = yaw
        vx, vy = c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]
        # the commanded path's CoM, at most ``pos_clip`` from the measured one
        c0, s0 = math.cos(yaw_plan), math.sin(yaw_plan)
        off = self.com_offset
        com_plan = xy_plan + np.array([c0 * off[0] - s0 * off[1], s0 * off[0] + c0 * off[1]])
        err = np.clip(com_plan - x0[3:5], -self.g.pos_clip, self.g.pos_clip)
        x_ref[:, 3] = x0[3] + np.cumsum(vx) * dt
        x_ref[:, 4] = x0[4] + np.cumsum(vy) * dt
        x_ref[:, 5] = self.ref.base_pos[2] + self.com_offset[2]
        x_ref[:, 8], x_ref[:, 9], x_ref[:, 10] = cmd[2], vx, vy
        v_xy = x0[9:11]
        world = np.empty((N, 4, 3))
        for i in range(4):
            # a stance foot stays where it is until it lifts; a late one lands where it reaches
            held = bool(stance[i] or scheduled[i])
            at = feet[i] if stance[i] else gait.feet[i]
            t_td = -1.0
            for j in range(N):
                if contacts[j, i] and held:
                    world[j, i] = at
                    continue
                held = False
                if contacts[j, i]:
                    if t_td < 0:
                        t_td = gait.touchdown_time(float(ts[j]) - dt)
                        p = gait.foothold(i, t, max(t_td, t), base_xy, float(x0[2]), v_xy)
                    world[j, i] = p
                else:
                    world[j, i] = at
                    t_td = -1.0
        rel = world - x_ref[:, None, 3:6]  # lever arms about the CoM moving as commanded
        x_ref[:, 3:5] += err
        fields = self.mpc.update(x0, x_ref, contacts, rel)
        b = self.mpc_backend
        if not self._mpc_ready:
            b.setup(solvers.QP(self.mpc.problem, check_psd=False))
            self._mpc_ready = True
        else:
            b.update(fields)
        sol = b.solve(warm_start=True)
        self.mpc_time = sol.solve_time
        if not sol.found:  # keep the last plan (shifted by the tick's time)
            self.mpc_failed = True
            return
        self.plan = self.mpc.plan(sol.x)
        self._contacts[:] = contacts
        self._x0[:] = x0
        self._t_plan = t

    def _plan_at(self, t: float, x: np.ndarray) -> tuple[np.ndarray, int]:
        """The MPC plan's state at ``t`` (linear between its steps; the measured ``x``
        before the first plan) and its step index."""
        plan = self.plan
        if plan is None:
            return x, 0
        s = (t - self._t_plan) / self.g.mpc_dt
        k = min(int(s), self.g.horizon - 1)
        a = min(s - k, 1.0)  # held at the horizon's end after failed re-solves
        prev = self._x0 if k == 0 else plan.states[k - 1]
        return prev + a * (plan.states[k] - prev), k

    # -- the tick ------------------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        """The torques at ``obs.t`` [s] for the measured ``(q, v)`` (Pinocchio conventions)."""
        touched = obs.sensors[FOOT_CONTACT] > 0.5 if self.contact_detection else None
        out = self.control(obs.t, obs.q, obs.v, touched)
        info = internals(out)
        info.update(mpc_time=self.mpc_time, mpc_tick=self.mpc_tick,
                    mpc_failed=float(self.mpc_failed), f_mpc=self.f_ref.reshape(-1),
                    f_wbc=out.forces.reshape(-1), down=self.ref.stance.astype(float))
        return Command(out.tau, out.found, out.status, out.iterations, out.solve_time,
                       out.primal_residual, out.dual_residual, info=info)

    def control(self, t: float, q: np.ndarray, v: np.ndarray,
                touched: np.ndarray | None = None) -> ControlOutput:
        """The tick at time ``t`` [s] for the measured ``(q, v)`` (Pinocchio conventions) and
        the measured foot contacts ``touched`` (4,) bool (None: the schedule is trusted)."""
        model, wb, g, gait = self.model, self.wb, self.g, self.gait
        wb.dynamics(q, v)
        data = wb.data
        feet = np.empty((4, 3))
        for i, fid in enumerate(self.fids):
            feet[i] = pin.updateFramePlacement(model, data, fid).translation
        x, R = self._state(q, v)
        ref = self.ref = gait.step(t, feet, q[:2], float(x[2]), x[9:11], touched)
        stance = ref.stance
        self.mpc_time = 0.0
        self.mpc_tick = 0.0
        self.mpc_failed = False
        if (self._tick - self._tick0) % g.mpc_every == 0:  # MPC steps on the phases' bounds
            t0 = time.perf_counter()
            self._solve_mpc(t, x, feet, stance, q[:2])
            self.mpc_tick = time.perf_counter() - t0
        self._tick += 1
        xs, k = self._plan_at(t, x)
        f = self.f_ref
        if self.plan is not None:  # a foot the plan's step has in swing: its next step's
            nxt = min(k + 1, g.horizon - 1)
            f[:] = np.where(self._contacts[k][:, None], self.plan.forces[k],
                            self.plan.forces[nxt])
        if self.plan is None:  # before the first plan: the weight shared by the stance feet
            f[:, 2] = self.mass * 9.81 / max(int(stance.sum()), 1)
        f[~stance] = 0.0
        com = self.com_task  # (the plan's numbers are finite: written without re-checks)
        com.reference[:], com.velocity[:] = xs[3:6], xs[9:12]
        np.divide(f.sum(axis=0), self.mass, out=com.acceleration)
        com.acceleration[2] -= 9.81
        self.ori_task.rotation_ref[...] = pin.rpy.rpyToMatrix(xs[0:3])
        self.ori_task.velocity[:] = R.T @ xs[6:9]
        lwa = pin.LOCAL_WORLD_ALIGNED
        for i in range(4):
            if stance[i]:
                self._targets[i] = 0.0
                continue
            vel = pin.getFrameVelocity(model, data, self.fids[i], lwa).linear
            self._targets[i] = (ref.feet_acc[i] + g.kp_swing * (ref.feet[i] - feet[i])
                                + g.kd_swing * (ref.feet_vel[i] - vel))
        wb.set_active(stance)
        wb.track_forces(f.reshape(-1), g.w_track)
        fields = wb.assemble()
        self.backend.update(fields)
        sol = self.backend.solve()
        if not sol.found:
            z = self._zero
            return ControlOutput(z, z, z, z, np.zeros((4, 3)), q[7:].copy(), False,
                                 sol.status.value, sol.iterations, sol.solve_time, False,
                                 sol.primal_residual, sol.dual_residual)
        cmd = wb.command(sol.x)
        if self.robust is RobustMode.OFF:
            tau = np.minimum(np.maximum(cmd.tau, self._lower), self.limits)
            u_rho = u_d = self._zero
            q_des = self._q0_joints
        else:
            tau, u_rho, u_d, q_des = self._robust(q, v, feet, ref, cmd.dv, cmd.tau)
        return ControlOutput(tau, cmd.tau, u_rho, u_d, np.array(cmd.forces),
                             q_des, True, sol.status.value,
                             max(sol.iterations, 0), sol.solve_time, False,
                             sol.primal_residual, sol.dual_residual)


    def _robust(self, q: np.ndarray, v: np.ndarray, feet: np.ndarray, ref: BodyFootReference,
                dv: np.ndarray, tau0: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(tau, u_rho, u_d, q_d[7:])``: the robust term on ``tau0`` (module docstring, 3.)."""
        legs, g = self._legs, self.g
        legs.feet[:] = feet
        qd, vd = q.copy(), v.copy()
        leg_ik_step(legs, ref.feet, qd)
        leg_velocities(legs, ref.feet_vel, vd)
        e = qd[7:] - q[7:]
        ed = vd[6:] - v[6:]
        r = ed + g.Lambda * e
        a = dv.copy()
        a[6:] += g.Lambda * ed
        Y = stance_regressor(self.model, self._rdata, self._Jc, self.bounds.scale, q, v, a,
                             ref.stance)
        layers = self.layers if self.robust is RobustMode.CONTINUOUS else None
        u_rho, u_d = robust_torque(Y, r, self.bounds, q[7:], v[6:], layers)
        tau = np.minimum(np.maximum(tau0 + u_rho + u_d, self._lower), self.limits)
        return tau, u_rho, u_d, qd[7:]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


TROT_CONTROLLERS = {
    "mpc": RobustMode.OFF,
    "mpc+continuous": RobustMode.CONTINUOUS,
    "mpc+discontinuous": RobustMode.DISCONTINUOUS,
}
"""Controller name -> the robust term added to the whole-body torques."""


@dataclass(frozen=True)
class TrotParams(QuadrupedParams):
    """Options of ``quadruped-trot``.

    Attributes:
        speed: commanded forward speed [m/s].
        lateral_speed: commanded sideways speed [m/s].
        yaw_rate: commanded yaw rate [rad/s].
        phase_time: stance (= swing) time of a diagonal pair [s].
        swing_height: swing apex [m].
        capture_gain: the foothold's capture-point gain as a multiple of sqrt(z0/g) [-].
        mpc_backend: the MPC's QP backend (dense: condensed shape; sparse: sparse shape);
            empty: the whole-body QP's backend (so ``compare --backends`` swaps both).
        horizon: MPC steps.
        mpc_dt: MPC step [s].
        mpc_every: MPC re-solve period [control ticks].
        impulse: lateral push on the trunk [N s] (0: none).
        push_time: when it starts [s].
        push_duration: how long it lasts [s].
        push_direction: ``lateral`` or ``frontal``.
        start_offset: start pose offset (x [m], y [m], yaw [rad]) of the plant.
        contact_detection: feet down as the foot force sensors find them (early and late
            touch-downs), not as scheduled.
        blind: the controller plans on level ground, not on the terrain's height map.
        gait: ``trot`` (diagonal pairs), ``pace`` (lateral pairs) or ``bound`` (front and
            hind pairs).
    """

    speed: float = 0.5
    lateral_speed: float = 0.0
    yaw_rate: float = 0.0
    phase_time: float = 0.15
    swing_height: float = 0.06
    capture_gain: float = 1.0
    mpc_backend: str = ""
    horizon: int = 10
    mpc_dt: float = 0.03
    mpc_every: int = 30
    impulse: float = 0.0
    push_time: float = 1.5
    push_duration: float = 0.05
    push_direction: str = "lateral"
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    contact_detection: bool = True
    blind: bool = False
    gait: str = "trot"


class QuadrupedTrot(QuadrupedScenario):
    """Trot at a commanded velocity and yaw rate: convex MPC + whole-body QP."""

    name: ClassVar[str] = "quadruped-trot"
    summary: ClassVar[str] = "quadruped trot: convex MPC over friction pyramids + whole-body QP"
    controllers: ClassVar[tuple[str, ...]] = tuple(TROT_CONTROLLERS)
    default_controller: ClassVar[str] = "mpc"
    default_duration: ClassVar[float] = 3.0
    Params: ClassVar[type] = TrotParams
    key_metrics: ClassVar[tuple[str, ...]] = (
        "fell", "rms_velocity_error", "max_tangent_ratio", "slip_ticks", "mpc_solve_median"
    )
    params: TrotParams

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        if p.push_direction not in PUSH_DIRECTIONS:
            raise ScenarioError(f"unknown push direction {p.push_direction!r}; valid: "
                                f"{', '.join(PUSH_DIRECTIONS)}")
        if not (p.mpc_every >= 1 and p.horizon >= 1 and p.mpc_dt > 0 and p.push_duration > 0
                and p.impulse >= 0):
            raise ScenarioError("mpc_every and horizon must be >= 1, mpc_dt and push_duration "
                                "> 0, impulse >= 0")
        check_gait(p.gait)
        if p.mpc_backend:
            solvers.Backends(p.mpc_backend, self.settings)  # SolverNotFound before any work

    def build_physics(self, random_state: np.random.Generator) -> Physics:
        """The quadruped plant, moved by ``start_offset``."""
        physics = super().build_physics(random_state)
        dx, dy, dyaw = self.params.start_offset
        qpos = physics.data.qpos
        qpos[0] += dx
        qpos[1] += dy
        turn = np.array([math.cos(0.5 * dyaw), 0.0, 0.0, math.sin(0.5 * dyaw)])
        mujoco.mju_mulQuat(qpos[3:7], turn, qpos[3:7].copy())
        mujoco.mj_forward(physics.model, physics.data)
        return physics

    def make_controller(self, name: str) -> Controller:
        """The MPC + whole-body controller with the robust term ``name`` adds."""
        p = self.params
        ctl = TrotController(
            TROT_CONTROLLERS[name],
            TrotGains(horizon=p.horizon, mpc_dt=p.mpc_dt, mpc_every=p.mpc_every),
            p.mpc_backend, (p.speed, p.lateral_speed, p.yaw_rate), p.phase_time,
            p.swing_height, p.capture_gain, p.contact_detection, p.blind, p.gait,
        )
        ctl.name = name
        return ctl

    def make_reference(self, physics: Physics) -> TrotGait:
        """The trot gait: its schedule and commanded motion are the reference."""
        p = self.params
        return TrotGait(
            self.base0, self.feet0, (p.speed, p.lateral_speed, p.yaw_rate), p.phase_time,
            p.swing_height, capture_gain=p.capture_gain,
            height_map=lambda x, y: ground_height(physics, x, y), gait=p.gait,
        )

    def reference_at(self, physics: Physics, t: float, q: np.ndarray) -> TrotReference:
        """The commanded motion and the contact schedule at ``t``."""
        return self.reference.commanded(t)

    def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
        """The push: ``impulse / push_duration`` on the trunk during the push."""
        p, data = self.params, physics.data
        on = p.impulse > 0 and p.push_time <= data.time < p.push_time + p.push_duration
        force = PUSH_DIRECTIONS[p.push_direction] * (p.impulse / p.push_duration) if on else 0.0
        data.xfrc_applied[1, :3] = force

    def after_step(self, physics: Physics, random_state: np.random.Generator,
                   command: Command) -> dict[str, float | np.ndarray]:
        """The family's row plus trunk velocity, command, MPC solve time."""
        row = super().after_step(physics, random_state, command)
        data = physics.data
        yaw = float(np.asarray(row["base_rpy"])[2])
        c, s = math.cos(yaw), math.sin(yaw)
        vw = data.qvel[:2]
        row["v_heading"] = np.array([c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1]])
        row["yaw_rate"] = float(data.qvel[5])  # world z angular velocity of the free joint
        row["command"] = self.reference.command(data.time)  # at the plant's time, as v_heading
        return row

    def metrics(self, columns: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The family's metrics plus velocity tracking and the two QPs' solve times.

        ``rms_velocity_error`` [m/s]: RMS over the ticks after the ramp of the heading-frame
        x-y velocity's error, the velocity averaged over one gait cycle (two phases; the
        trot's within-cycle oscillation is not an error); ``rms_yaw_rate_error`` [rad/s]
        likewise; ``mpc_solve_median`` / ``mpc_solve_max`` [s] the MPC backend's solve,
        ``mpc_tick_median`` [s] the MPC's whole work on its ticks (schedule, footholds,
        ``ConvexMpc.update``, solve); ``max_tangent_ratio``: the largest
        ``max(|f_tx|, |f_ty|) / f_n`` of a
        loaded stance foot's MuJoCo contact force. The same over every loaded foot,
        scheduled in stance or not: ``touch_slip_ticks`` (ticks with one sliding faster
        than the family's slip speed), ``max_touch_tangent_ratio``; against the schedule
        (foot-ticks, the plant's contacts): ``early_contact_ticks`` (loaded, scheduled in
        swing), ``unloaded_stance_ticks`` (scheduled in stance, off the ground).
        """
        out = super().metrics(columns)
        p = self.params
        t = columns["t"]
        n = max(1, int(round(2 * p.phase_time / self.control_period)))
        kernel = np.ones(n) / n
        vh = columns["v_heading"]
        v = np.column_stack([np.convolve(vh[:, j], kernel, "valid") for j in range(2)])
        wz = np.convolve(columns["yaw_rate"], kernel, "valid")
        cmd = columns["command"][n - 1 :]
        gait = self.reference
        steady = t[n - 1 :] >= gait.start_time + gait.ramp_time + 2 * p.phase_time
        if steady.any():
            err = np.linalg.norm(v[steady] - cmd[steady, :2], axis=1)
            out["rms_velocity_error"] = rms(err)
            out["mean_speed"] = float(np.mean(v[steady, 0]))
            out["rms_yaw_rate_error"] = rms(wz[steady] - cmd[steady, 2])
        else:
            out["rms_velocity_error"] = out["mean_speed"] = out["rms_yaw_rate_error"] = math.nan
        out["max_tangent_ratio"] = out["max_friction_use"] * self.mu_plant
        loaded = columns["foot_fn"] > CONTACT_FORCE
        stance = columns["stance"] > 0.5
        out["touch_slip_ticks"] = float(np.sum(np.any(loaded & (columns["slip_speed"]
                                                                > SLIP_SPEED), 1)))
        out["max_touch_tangent_ratio"] = float(
            np.max(np.where(loaded, columns["friction_use"], 0.0))) * self.mu_plant
        out["early_contact_ticks"] = float(np.sum(loaded & ~stance))
        out["unloaded_stance_ticks"] = float(np.sum(~loaded & stance))
        none = np.zeros(0)
        mpc = columns.get("mpc_time", none)
        mpc = mpc[mpc > 0]
        out["mpc_solve_median"] = float(np.median(mpc)) if mpc.size else math.nan
        out["mpc_solve_max"] = float(np.max(mpc)) if mpc.size else math.nan
        work = columns.get("mpc_tick", none)
        work = work[work > 0]
        out["mpc_tick_median"] = float(np.median(work)) if work.size else math.nan
        out["wbc_solve_median"] = float(np.nanmedian(columns["solve_time"]))
        failed = columns.get("mpc_failed")
        out["mpc_failures"] = math.nan if failed is None else float(np.sum(failed))
        return out
