"""The quadruped controller: whole-body inverse dynamics QP plus the robust term of 000.

Per tick (1 kHz):

1. the plan's trunk pose and footholds give the desired joint trajectory ``q_d(t)`` by
   inverse kinematics (Newton on each leg's three joints, trunk at its reference pose),
   ``qd_d`` from the foot and trunk velocities through the leg Jacobians, ``qdd_d`` by a
   backward difference;
2. the nominal command ``tau_0`` is the whole-body QP of
   :class:`formulations.WholeBodyID` (friction pyramids, torque limits, stance/swing by
   bounds) with PD task accelerations plus feed-forward on the CoM, trunk orientation,
   swing feet and posture; it plays the role of ``Y K0 + K r`` in (8) of
   000_98b9b23efc42d050.txt: feed-forward from the nominal model and feedback;
3. the robust term of (9) is added on the joints, ``tau = tau_0 + u_rho + u_d``, with the
   errors (5) ``e = q_d - q``, ``r = e_dot + Lambda e``: discontinuous (10)-(11),
   continuous boundary-layer (24)-(25), or the robust CLF-QP of
   :class:`formulations.RobustClfQP` that filters ``tau_0`` (selectable, or off).

The regressor ``Y`` of (6) for a robot standing on its feet: Pinocchio's joint torque
regressor ``Y_full(q, v, a)`` (nv x 10 nb, ``Y_full K = M a + h``) is split into its
trunk rows ``Y_b`` and joint rows ``Y_a``; the trunk rows are carried by the stance-foot
forces of least norm, ``f = J_b (J_b' J_b)^-1 Y_b K``, so the joint torques are
``tau = Y K`` with ``Y = Y_a - J_a' J_b (J_b' J_b)^-1 Y_b`` (``J_b``, ``J_a``: trunk and
joint columns of the stacked stance-foot Jacobians). This ``Y`` is linear in ``K`` as (6)
asks, and carries a trunk payload into the leg joints, which ``Y_a`` alone does not. 000
writes ``Y(q, qd, nu, nu_dot)`` (Slotine-Li); here the velocity argument is the measured
``v`` (``C(q, v) v`` instead of ``C(q, v) nu``) and the acceleration is the QP's trunk
acceleration with ``nu_dot = qdd_d + Lambda e_dot`` on the joints: the extracted text of
(6)-(7) is garbled, the form is the standard Spong-style one.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np
import pinocchio as pin

import solvers
from formulations import RobustClfQP, Tasks, TaskWeights, WholeBodyID
from formulations.robust_terms import boundary_layer_terms, discontinuous_terms, uncertainty_basis
from robots import Robot
from sims.quadruped_gait import BodyFootReference
from sims.quadruped_plant import RobustBounds, nominal_parameters
from workbench.errors import ScenarioError


class RobustMode(StrEnum):
    """Which robust term is added to the nominal command.

    Attributes:
        OFF: none (the nominal whole-body QP alone).
        DISCONTINUOUS: (10)-(11).
        CONTINUOUS: the boundary-layer law (24)-(25).
        CLF: the robust CLF-QP on the bounds (2)-(4).
    """

    OFF = "off"
    DISCONTINUOUS = "discontinuous"
    CONTINUOUS = "continuous"
    CLF = "clf"


@dataclass(frozen=True)
class Gains:
    """Gains of the task PD laws and of the robust term.

    Attributes:
        kp_body: CoM and trunk orientation stiffness [1/s^2].
        kd_body: [1/s].
        kp_swing: swing foot stiffness [1/s^2].
        kd_swing: [1/s].
        kp_joint: posture stiffness [1/s^2].
        kd_joint: [1/s].
        Lambda: ``Lambda`` of (5) on every joint [1/s].
        layer_gain: sets the boundary layers of (24)-(25): inside them the terms are linear
            in ``r``, with gain ``rho sigma^2 / eps`` and ``w'Q / delta`` (``sigma`` the
            largest singular value of ``Y`` at the home pose); both gains are made
            ``layer_gain`` times the mean torque limit [N m] per rad/s.
        clf_decay: decay rate ``c`` of the CLF-QP [1/s].
        kv: ``K`` of (12) as a multiple of ``Lambda`` times the joint inertia diagonal.
    """

    kp_body: float = 100.0
    kd_body: float = 20.0
    kp_swing: float = 600.0
    kd_swing: float = 50.0
    kp_joint: float = 100.0
    kd_joint: float = 20.0
    Lambda: float = 10.0
    layer_gain: float = 0.1
    clf_decay: float = 5.0
    kv: float = 1.0


class ControlOutput(NamedTuple):
    """One tick of the controller.

    Attributes:
        tau: joint torques sent to the motors (na,) [N m] (clipped to the limits).
        tau_nominal: the whole-body QP's torques (na,) [N m].
        u_rho: parametric robust term (na,) [N m] (zero when off; ``tau - tau_nominal``
            for the CLF-QP).
        u_d: unstructured robust term (na,) [N m].
        forces: the QP's contact forces (nc, 3) [N], world frame.
        q_des: desired joint positions (na,) [rad].
        found: the whole-body QP was solved (residual-checked).
        status: its status name.
        iterations: the backend's iterations (sum over the tick's QPs).
        solve_time: the backends' solve time (sum over the tick's QPs) [s].
        clf_failed: the CLF-QP failed and the nominal command was kept.
        primal_residual: the workbench's primal residual of the tick's QPs (the larger of
            the whole-body QP's and the CLF-QP's).
        dual_residual: their dual residual (the larger).
    """

    tau: np.ndarray
    tau_nominal: np.ndarray
    u_rho: np.ndarray
    u_d: np.ndarray
    forces: np.ndarray
    q_des: np.ndarray
    found: bool
    status: str
    iterations: int
    solve_time: float
    clf_failed: bool
    primal_residual: float = float("nan")
    dual_residual: float = float("nan")


class QuadrupedController:
    """Whole-body QP + robust term (see the module docstring).

    Args:
        robot: the nominal robot (its Pinocchio model is the controller's model).
        backend: QP backend name.
        settings: solver preset or Settings.
        mode: the robust term.
        bounds: ``rho`` and ``w`` of (2)-(4).
        mu: friction coefficient the controller assumes [-].
        period: control period [s].
        gains: the gains.
        weights: the whole-body QP's task weights.

    Raises:
        ScenarioError: an unknown robust mode (lists the valid ones).
        SolverNotFound: an unknown backend.
    """

    def __init__(
        self,
        robot: Robot,
        backend: str,
        settings: object,
        mode: str | RobustMode,
        bounds: RobustBounds,
        mu: float,
        period: float,
        gains: Gains | None = None,
        weights: TaskWeights | None = None,
    ) -> None:
        try:
            self.mode = RobustMode(mode)
        except ValueError:
            valid = ", ".join(m.value for m in RobustMode)
            raise ScenarioError(f"unknown robust mode {mode!r}; valid modes: {valid}") from None
        self.robot = robot
        model = self.model = robot.model
        self.g = Gains() if gains is None else gains
        self.bounds = bounds
        self.period = period
        self.mu = mu
        self.wbid = WholeBodyID(
            model, robot.contact_frames, mu=mu, fz_min=0.5,
            weights=weights or TaskWeights(posture=1e-2, swing=10.0),
        )
        self.backend = solvers.get_backend(backend, settings=settings)
        self.nv, self.na, self.nc = model.nv, model.nv - 6, len(robot.contact_frames)
        self.backend.setup(solvers.QP(self.wbid.problem, check_psd=False))
        self.fids = list(self.wbid.frame_ids)
        self.limits = np.asarray(robot.torque_limits, dtype=float)
        self.ikdata = model.createData()
        self.rdata = model.createData()
        self.legs = self._leg_columns()
        self._v_legs = np.concatenate(self.legs)
        self._q_legs = self._v_legs + 1  # revolute joints: q index = v index + 1
        self._Jl = np.zeros((self.nc, 3, 3))
        self._Jb = np.zeros((self.nc, 3, 6))
        self._err = np.zeros((self.nc, 3))
        self._v_des = np.zeros(self.nv)
        self._warm = False
        self.q_des = robot.q0.copy()
        self.scale = bounds.scale
        self.K0 = nominal_parameters(model) / self.scale
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._a = np.zeros(self.nv)
        self._zero_na = np.zeros(self.na)
        self._zero_tasks = self.wbid.zero_tasks()
        self._swing = np.zeros((self.nc, 3))
        pin.computeAllTerms(model, self.wbid.data, robot.q0, np.zeros(self.nv))
        y0 = self.regressor(robot.q0, np.zeros(self.nv), np.zeros(self.nv), np.ones(self.nc, bool))
        sigma = float(np.linalg.svd(y0, compute_uv=False)[0])
        gain = self.g.layer_gain * float(np.mean(self.limits))
        self.eps = max(bounds.rho * sigma**2 / gain, 1e-9)
        self.delta = max(float(bounds.w[0]) / gain, 1e-9)
        self.clf: RobustClfQP | None = None
        if self.mode is RobustMode.CLF:
            pin.crba(model, self.rdata, robot.q0)
            m_diag = np.diag(self.rdata.M)[6:]
            lam = np.full(self.na, self.g.Lambda)
            self.clf = RobustClfQP(
                lam, self.g.kv * lam * m_diag, self.K0, bounds.rho, bounds.w,
                -self.limits, self.limits, decay=self.g.clf_decay,
            )
            self.clf_backend = solvers.get_backend(backend, settings=settings)
            self.clf_backend.setup(solvers.QP(self.clf.problem, check_psd=False))

    def _leg_columns(self) -> list[np.ndarray]:
        """The velocity indices of the joints that move each foot."""
        data = self.ikdata
        pin.computeJointJacobians(self.model, data, self.robot.q0)
        cols = []
        for fid in self.fids:
            J = pin.getFrameJacobian(self.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
            idx = np.flatnonzero(np.abs(J).sum(axis=0) > 1e-12) + 6
            if idx.size != 3:
                raise ScenarioError(f"foot frame {fid} is moved by {idx.size} joints, not 3")
            cols.append(idx)
        return cols

    # -- desired joint trajectory -----------------------------------------------------
    def desired(self, ref: BodyFootReference) -> tuple[np.ndarray, np.ndarray]:
        """``(q_d, v_d)`` (Pinocchio conventions) realising the plan's trunk pose and feet.

        One Newton step per tick on every leg at once (three on the first tick),
        warm-started from the last tick's solution (the plan moves by millimetres per tick,
        so the step converges it).
        """
        model, data, q = self.model, self.ikdata, self.q_des
        R = pin.rpy.rpyToMatrix(*ref.rpy)
        q[:3] = ref.base_pos
        q[3:7] = pin.Quaternion(R).coeffs()
        Jl, err, Jb = self._Jl, self._err, self._Jb
        for _ in range(1 if self._warm else 3):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            for i, fid in enumerate(self.fids):
                err[i] = ref.feet[i] - data.oMf[fid].translation
                J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                Jl[i] = J[:, self.legs[i]]
                Jb[i] = J[:, :6]
            q[self._q_legs] += np.linalg.solve(Jl, err[..., None])[..., 0].ravel()
        # v_d through the Jacobians before the step (it moves q_d by milliradians at most)
        omega_world = _euler_rate_matrix(ref.rpy) @ ref.rpy_rate
        v = self._v_des
        v[:3] = R.T @ ref.base_vel
        v[3:6] = R.T @ omega_world
        err[:] = ref.feet_vel - Jb @ v[:6]
        v[self._v_legs] = np.linalg.solve(Jl, err[..., None])[..., 0].ravel()
        self._warm = True
        return q, v

    # -- the tick -----------------------------------------------------------------------
    def __call__(self, q: np.ndarray, v: np.ndarray, ref: BodyFootReference) -> ControlOutput:
        """The command for the measured state ``(q, v)`` (Pinocchio conventions)."""
        model, g, dt = self.model, self.g, self.period
        qd, vd = self.desired(ref)
        pin.centerOfMass(model, self.ikdata, qd, vd)
        com_d, vcom_d = self.ikdata.com[0].copy(), self.ikdata.vcom[0].copy()
        if self._prev is None:
            acc_j, a_com_d, a_ang_d = np.zeros(self.na), np.zeros(3), np.zeros(3)
        else:
            pv, pvcom, pw = self._prev
            acc_j = (vd[6:] - pv[6:]) / dt
            a_com_d = (vcom_d - pvcom) / dt
            a_ang_d = (vd[3:6] - pw) / dt
        self._prev = (vd.copy(), vcom_d, vd[3:6].copy())

        # the QP at this state first, then the tasks from its kinematics (CoM, feet)
        wb = self.wbid
        data = wb.data
        fields = wb.update(q, v, self._zero_tasks, ref.stance)
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        Rd = pin.Quaternion(qd[6], qd[3], qd[4], qd[5]).toRotationMatrix()
        e_j = qd[7:] - q[7:]
        ed_j = vd[6:] - v[6:]
        a_com = a_com_d + g.kp_body * (com_d - data.com[0]) + g.kd_body * (vcom_d - data.vcom[0])
        a_ori = (
            a_ang_d + g.kp_body * pin.log3(R.T @ Rd)
            + g.kd_body * (R.T @ (Rd @ vd[3:6]) - v[3:6])
        )
        a_post = acc_j + g.kp_joint * e_j + g.kd_joint * ed_j
        swing = self._swing
        swing[:] = 0.0
        for i, fid in enumerate(self.fids):
            if not ref.stance[i]:
                p = pin.updateFramePlacement(model, data, fid).translation
                vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
                swing[i] = (
                    ref.feet_acc[i] + g.kp_swing * (ref.feet[i] - p)
                    + g.kd_swing * (ref.feet_vel[i] - vel)
                )
        wb.set_tasks(Tasks(a_com, a_ori, a_post, swing))  # refills fields["q"] in place
        self.backend.update(**fields)
        sol = self.backend.solve()
        solve_time, iterations = sol.solve_time, max(sol.iterations, 0)
        if not sol.found:
            zero = self._zero_na
            return ControlOutput(
                zero, zero, zero, zero, np.zeros((self.nc, 3)), qd[7:].copy(), False,
                sol.status.value, sol.iterations, solve_time, False,
                sol.primal_residual, sol.dual_residual,
            )
        cmd = wb.command(sol.x)
        tau0 = cmd.tau
        u_rho = u_d = self._zero_na
        clf_failed = False
        rp, rd = sol.primal_residual, sol.dual_residual
        if self.mode is not RobustMode.OFF:
            r = ed_j + g.Lambda * e_j
            self._a[:6] = cmd.vdot[:6]
            self._a[6:] = acc_j + g.Lambda * ed_j
            Y = self.regressor(q, v, self._a, ref.stance)
            wq = float(self.bounds.w @ uncertainty_basis(q[7:], v[6:]))
            if self.mode is RobustMode.DISCONTINUOUS:
                u_rho, u_d = discontinuous_terms(Y, r, self.bounds.rho, wq)
            elif self.mode is RobustMode.CONTINUOUS:
                u_rho, u_d = boundary_layer_terms(Y, r, self.bounds.rho, wq, self.eps, self.delta)
            elif self.clf is not None:
                tau_f, ok, csol = self._clf(self.clf, tau0, e_j, ed_j, Y, q, v)
                solve_time += csol.solve_time
                iterations += max(csol.iterations, 0)
                rp, rd = max(rp, csol.primal_residual), max(rd, csol.dual_residual)
                clf_failed = not ok
                u_rho = tau_f - tau0
        tau = np.clip(tau0 + u_rho + u_d, -self.limits, self.limits)
        return ControlOutput(tau, tau0, np.asarray(u_rho), np.asarray(u_d), cmd.forces,
                             qd[7:].copy(), True, sol.status.value, iterations, solve_time,
                             clf_failed, rp, rd)  # fmt: skip

    def regressor(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: np.ndarray
    ) -> np.ndarray:
        """``Y_s`` of (6) for the joints of a robot on its stance feet (module docstring).

        Scaled, ``Y_s = Y diag(scale)`` (:class:`sims.quadruped_plant.RobustBounds`); uses
        the contact Jacobians of the whole-body QP's last update.
        """
        model, data = self.model, self.wbid.data
        Yf = pin.computeJointTorqueRegressor(model, self.rdata, q, v, a) * self.scale
        Ya, Yb = Yf[6:], Yf[:6]
        rows = [
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            for fid, down in zip(self.fids, stance, strict=True) if down
        ]
        if len(rows) < 3:
            return Ya
        Jc = np.vstack(rows)
        Jb, Ja = Jc[:, :6], Jc[:, 6:]
        T = np.linalg.solve(Jb.T @ Jb + 1e-9 * np.eye(6), Jb.T @ Ja).T  # Ja' Jb (Jb'Jb)^-1
        return Ya - T @ Yb

    def _clf(
        self, clf: RobustClfQP, tau0: np.ndarray, e: np.ndarray, ed: np.ndarray,
        Y: np.ndarray, q: np.ndarray, v: np.ndarray,
    ) -> tuple[np.ndarray, bool, solvers.Solution]:
        """The robust CLF-QP filter of ``tau0``: (torque, solved, the CLF-QP's solution)."""
        M = self.wbid.data.M
        Maa = np.triu(M[6:, 6:]) + np.triu(M[6:, 6:], 1).T
        fields = clf.update(tau0, e, ed, Maa, Y, q[7:], v[6:])
        self.clf_backend.update(**fields)
        sol = self.clf_backend.solve()
        if not sol.found:
            return tau0, False, sol
        return clf.command(sol.x).tau, True, sol


def _euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """``E`` with ``omega_world = E d(rpy)/dt`` for ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    _, p, y = rpy
    cy, sy, cp, sp = np.cos(y), np.sin(y), np.cos(p), np.sin(p)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])

