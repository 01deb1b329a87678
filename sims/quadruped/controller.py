"""The quadruped controller: whole-body inverse dynamics QP plus the robust term of 000.

Per tick (1 kHz):

1. the plan's trunk pose and footholds give the desired joint trajectory ``q_d(t)`` by
   inverse kinematics (Newton on each leg's three joints, trunk at its reference pose),
   ``qd_d`` from the foot and trunk velocities through the leg Jacobians, ``qdd_d`` by a
   backward difference;
2. the nominal command ``tau_0`` is the whole-body QP of
   :class:`formulations.wbc.WholeBodyQP` (friction pyramids, torque limits, stance/swing by
   bounds) with PD task accelerations plus feed-forward on the CoM, trunk orientation,
   swing feet and posture; it plays the role of ``Y K0 + K r`` in (8) of
   000_98b9b23efc42d050.txt: feed-forward from the nominal model and feedback;
3. the robust term of (9) is added on the joints, ``tau = tau_0 + u_rho + u_d``, with the
   errors (5) ``e = q_d - q``, ``r = e_dot + Lambda e``: discontinuous (10)-(11),
   continuous boundary-layer (24)-(25) (both :mod:`formulations.laws.robust_terms`, through
   :func:`robust_torque`), or the robust CLF-QP of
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

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

import solvers
from formulations import RobustClfQP, TaskWeights
from formulations.laws.robust_terms import RobustTerms
from formulations.wbc import (
    ComTask,
    FrameTask,
    PointContact,
    PostureTask,
    TorqueLimits,
    WholeBodyQP,
)
from sims.controller import Command, Controller, Observation, Setup
from sims.quadruped import kernels as _k
from sims.quadruped.gait import BodyFootReference
from sims.quadruped.plant import RobustBounds, nominal_parameters
from sims.quadruped.setup import QuadrupedSetup
from workbench.compiled import entry_point, preload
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


class JointErrors(NamedTuple):
    """The joint errors of (5) at one tick (na,) each.

    Attributes:
        e: ``q_d - q`` [rad].
        e_dot: ``qd_d - qd`` [rad/s].
        acc: the desired joint acceleration (backward difference of ``qd_d``) [rad/s^2].
        r: ``e_dot + Lambda e`` [rad/s].
    """

    e: np.ndarray
    e_dot: np.ndarray
    acc: np.ndarray
    r: np.ndarray


def stance_regressor(
    model: pin.Model, rdata: pin.Data, Jc: np.ndarray, scale: np.ndarray,
    q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: np.ndarray,
) -> np.ndarray:
    """``Y_s`` of (6) for the joints of a robot on its stance feet (module docstring).

    Scaled, ``Y_s = Y diag(scale)`` (:class:`sims.quadruped.plant.RobustBounds`):
    ``Y = Y_a - J_a' J_b (J_b' J_b + 1e-9 I)^-1 Y_b`` over the stance feet (just ``Y_a``
    with fewer than three); ``Jc`` (nc, 3, nv) the feet's linear LOCAL_WORLD_ALIGNED
    Jacobians at ``q`` (the whole-body QP's), ``rdata`` the regressor's work data.
    Returns a new array.
    """
    Yf = pin.computeJointTorqueRegressor(model, rdata, q, v, a)
    return _k.stance_joint_regressor(Yf, scale, Jc, np.asarray(stance, dtype=bool))


def leg_columns(model: pin.Model, q0: np.ndarray, fids: list[int]) -> np.ndarray:
    """The velocity indices (nc, 3) of the three joints that move each foot.

    Raises:
        ScenarioError: a foot moved by other than three joints.
    """
    data = model.createData()
    pin.computeJointJacobians(model, data, q0)
    cols = []
    for fid in fids:
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
        idx = np.flatnonzero(np.abs(J).sum(axis=0) > 1e-12) + 6
        if idx.size != 3:
            raise ScenarioError(f"foot frame {fid} is moved by {idx.size} joints, not 3")
        cols.append(idx)
    return np.array(cols)


def pinocchio_views(data: pin.Data, fids: list[int]) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Views of ``data.J`` and of the frames' positions in ``data.oMf`` (live: Pinocchio's
    calls refill them; valid while ``data`` lives), for
    :func:`sims.quadruped.kernels.leg_frames`.

    Raises:
        ScenarioError: this Pinocchio returns copies, not views.
    """
    J, feet = data.J, tuple(data.oMf[f].translation for f in fids)
    for k, view in enumerate((J, *feet)):
        saved = view.copy()
        view += 1.0
        live = bool(np.array_equal(data.J if k == 0 else data.oMf[fids[k - 1]].translation,
                                   view))
        view[...] = saved
        if not live:
            raise ScenarioError("this Pinocchio returns copies of data.J and data.oMf[i]'s "
                                "translation, not views")
    return J, feet


_WXYZ = np.array([6, 3, 4, 5])  # q's quaternion in MuJoCo's order w x y z


def trunk_rotation(q: np.ndarray) -> np.ndarray:
    """The floating base's rotation matrix of ``q`` (quaternion ``q[3:7]``, ``x y z w``)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q[_WXYZ])
    return mat.reshape(3, 3)


def home_jacobians(model: pin.Model, fids: list[int], q0: np.ndarray) -> np.ndarray:
    """Each foot's linear LOCAL_WORLD_ALIGNED Jacobian at ``q0`` (nc, 3, nv)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, q0)
    pin.updateFramePlacements(model, data)
    return np.array([pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                     for fid in fids])


def robust_torque(
    Y: np.ndarray, r: np.ndarray, bounds: RobustBounds, qj: np.ndarray, vj: np.ndarray,
    layers: tuple[float, float] | None,
) -> RobustTerms:
    """``u_rho``, ``u_d`` of 000: (24)-(25) with the boundary layers ``(eps, delta)``, or
    (10)-(11) for ``layers`` None (:mod:`formulations.laws.robust_terms`), with
    ``w'Q = w'(1, |q_j|, |v_j|)`` of (3)-(4)."""
    eps, delta = (0.0, 0.0) if layers is None else layers
    f64 = np.float64
    return RobustTerms(*_k.robust_terms(
        np.asarray(Y, dtype=f64), np.asarray(r, dtype=f64), np.asarray(bounds.w, dtype=f64),
        np.asarray(qj, dtype=f64), np.asarray(vj, dtype=f64), float(bounds.rho),
        float(eps), float(delta)))


def boundary_layers(
    y0: np.ndarray, bounds: RobustBounds, layer_gain: float, limits: np.ndarray
) -> tuple[float, float]:
    """``(eps, delta)`` of (24)-(25) from the regressor ``y0`` at the home pose
    (:attr:`Gains.layer_gain`)."""
    sigma = float(np.linalg.svd(y0, compute_uv=False)[0])
    gain = layer_gain * float(np.mean(limits))
    return max(bounds.rho * sigma**2 / gain, 1e-9), max(float(bounds.w[0]) / gain, 1e-9)


def internals(out: ControlOutput) -> dict[str, float | np.ndarray]:
    """The controller internals logged each tick (:attr:`sims.Command.info`)."""
    return {
        "tau_nominal": out.tau_nominal,
        "u_rho": math.sqrt(out.u_rho.dot(out.u_rho)),  # (np.dot's, a cheaper call)
        "u_d": math.sqrt(out.u_d.dot(out.u_d)),
        "q_des": out.q_des,
        "clf_failed": float(out.clf_failed),
    }


_NEW = tuple.__new__  # (a named tuple of all its fields without its constructor's call)


def _output(command: bool, out: ControlOutput) -> ControlOutput | Command:
    """``out``, or for ``command`` its :class:`sims.Command` (:func:`internals` its info)."""
    if not command:
        return out
    return Command(out.tau, out.found, out.status, out.iterations, out.solve_time,
                   out.primal_residual, out.dual_residual, info=internals(out))


class RobustWholeBody(Controller):
    """Whole-body QP + robust term (see the module docstring), a :class:`sims.Controller`.

    Reset with a :class:`sims.quadruped.setup.QuadrupedSetup` (robot, bounds, the
    pyramid's ``mu``, the control period, the backend factory) and stepped with the
    observation's ``q``, ``v`` and its :class:`~sims.quadruped.gait.BodyFootReference`.
    :attr:`Command.info` holds ``tau_nominal`` (na,), ``u_rho`` and ``u_d`` (their norms
    [N m]), ``q_des`` (na,) and ``clf_failed``.

    Args:
        mode: the robust term.
        gains: the gains.
        weights: the whole-body QP's task weights.
        form: the whole-body QP as written by hand (``"matrix"``) or its cvxpy form
            compiled (``"cvxpy"``, :class:`solvers.CvxpyModel`; one compile per stance).

    Raises:
        ScenarioError: an unknown robust mode or form (lists the valid ones).
    """

    def __init__(
        self,
        mode: str | RobustMode = RobustMode.CONTINUOUS,
        gains: Gains | None = None,
        weights: TaskWeights | None = None,
        form: str = "matrix",
    ) -> None:
        if form not in ("matrix", "cvxpy"):
            raise ScenarioError(f"unknown form {form!r}; valid forms: matrix, cvxpy")
        try:
            self.mode = RobustMode(mode)
        except ValueError:
            valid = ", ".join(m.value for m in RobustMode)
            raise ScenarioError(f"unknown robust mode {mode!r}; valid modes: {valid}") from None
        self.g = Gains() if gains is None else gains
        self.weights = weights
        self.form = form

    def reset(self, setup: Setup) -> None:
        """Build the whole-body QP, its backend, the IK and the robust term for ``setup``."""
        if not isinstance(setup, QuadrupedSetup) or setup.bounds is None:
            raise ScenarioError("the quadruped controller needs a QuadrupedSetup with bounds")
        robot, bounds, mu = setup.robot, setup.bounds, setup.mu_pyramid
        period = setup.control_period
        weights, form, backends = self.weights, self.form, setup.backends
        self.robot = robot
        model = self.model = robot.model
        self.bounds = bounds
        self.period = period
        w = weights or TaskWeights(posture=1e-2, swing=10.0)
        # the task accelerations come from _set_tasks (kp = kd = 0 in the tasks); a swing
        # foot's acceleration is its contact's slack target
        self._com_task, self._base_task = ComTask(w.com), FrameTask(model.frames[1].name,
                                                                     "orientation", w.orientation)
        self._post_task = PostureTask(w.posture)
        contacts = [PointContact(f, mu, fz_min=0.5, fz_max=1e3, swing_weight=w.swing,
                                 force_weight=w.force) for f in robot.contact_frames]
        self.wbid = WholeBodyQP(model, [self._com_task, self._base_task, self._post_task],
                                contacts, [TorqueLimits()], reg=w.reg,
                                formulation="projected" if form == "matrix" else "reduced")
        self.backend = backends()
        self.nv, self.na, self.nc = model.nv, model.nv - 6, len(robot.contact_frames)
        self._compiled: dict[bytes, tuple[solvers.CvxpyModel, object]] = {}
        self._stance_key = b""
        self._active = b""  # the stance flags last set on the whole-body QP (bytes)
        self.fids = [c.frame_id for c in contacts]
        if form == "matrix":
            self.backend.setup(solvers.QP(self.wbid.problem, check_psd=False))
        self.limits = np.asarray(robot.torque_limits, dtype=float)
        self._lower = -self.limits
        self.ikdata = model.createData()
        self.rdata = model.createData()
        cols = leg_columns(model, robot.q0, self.fids)
        self.legs = _k.Legs(cols, np.zeros((self.nc, 3, self.nv)), np.zeros((self.nc, 3)))
        self._Jc = self.wbid.Jc.reshape(self.nc, 3, self.nv)  # the QP's contact Jacobians
        self._feet_ref, self._feet_vel = np.zeros((self.nc, 3)), np.zeros((self.nc, 3))
        self._feet_acc = np.zeros((self.nc, 3))
        # the feet's positions in the QP's data (live views, refilled by
        # updateFramePlacement), their velocities; the swing feet of each stance
        self._swing_pos = pinocchio_views(self.wbid.data, self.fids)[1]
        self._swing_vel = np.zeros((self.nc, 3))
        self._swing_feet: dict[bytes, list[tuple[int, int]]] = {}
        self._targets = self.wbid.contact_targets.reshape(self.nc, 3)  # (a view)
        self._swing_gains = (float(self.g.kp_swing), float(self.g.kd_swing))
        self._swing_targets = entry_point(
            _k.swing_targets, self._targets, np.zeros((2, self.nc), dtype=bool)[:, 0],
            self._feet_acc, self._feet_ref, self._feet_vel, self._swing_pos, self._swing_vel,
            *self._swing_gains)
        self._warm = False
        self.q_des = robot.q0.copy()
        self.v_des = np.zeros(self.nv)
        self._ikJ, self._ikfeet = pinocchio_views(self.ikdata, self.fids)
        self._leg_step = entry_point(_k.leg_step, self._ikJ, self._ikfeet, self.legs,
                                     self._feet_ref, self._feet_vel, self.q_des, self.v_des,
                                     True)
        self.scale = bounds.scale
        self.K0 = nominal_parameters(model) / self.scale
        self._a = np.zeros(self.nv)  # the regressor's acceleration (its joints: the law's)
        g, n = self.g, self.nv  # the PD law on (CoM, trunk orientation, joints)
        self.law = _k.TaskLaw(
            kp=np.r_[np.full(6, g.kp_body), np.full(self.na, g.kp_joint)],
            kd=np.r_[np.full(6, g.kd_body), np.full(self.na, g.kd_joint)],
            Lambda=float(g.Lambda), period=float(period), prev=np.full(n, np.nan),
            e=np.zeros(n), e_dot=np.zeros(n), a_ff=np.zeros(n),
            acc_com=self._com_task.acceleration, acc_orientation=self._base_task.acceleration,
            acc_posture=self._post_task.acceleration, r=np.zeros(self.na),
            nu_dot=self._a[6:],  # (written into the regressor's acceleration)
        )
        # the task law's states: views of the CoM and CoM velocity in Pinocchio's data
        # (live: refilled by its calls), the measured (q, v) copied in each tick
        self._q, self._v = np.zeros(model.nq), np.zeros(self.nv)
        wd, ik = self.wbid.data, self.ikdata
        self._measured = _k.TrunkState(wd.com[0], wd.vcom[0], self._q, self._v)
        self._desired = _k.TrunkState(ik.com[0], ik.vcom[0], self.q_des, self.v_des)
        self._errors = JointErrors(self.law.e[6:], self.law.e_dot[6:], self.law.a_ff[6:],
                                   self.law.r)  # (views of the law's outputs)
        self._Rd = np.eye(3)  # the desired trunk rotation of the tick
        # the task law's entry point (its rotation arguments: log3's (3,), a 3 x 3 product)
        self._task_law: Callable[..., None] = entry_point(
            _k.task_law, self.law, self._measured, self._desired, np.zeros(3), np.eye(3))
        self._wxyz = np.zeros(4)  # its quaternion, MuJoCo's order
        rpy0 = np.zeros(3)  # (desired()'s kernel takes the plan's arrays: the dispatcher's
        feet = (self._feet_ref, self._feet_vel, self._feet_acc)
        preload(_k.trunk_reference, pin.rpy.rpyToMatrix(rpy0),  # checks, the gaits' types)
                pin.rpy.computeRpyJacobian(rpy0), self._wxyz, rpy0, rpy0, rpy0, *feet,
                self.q_des, self.v_des, *feet)
        # the measured trunk rotation (its matrix from MuJoCo's quaternion order), R' R_d
        self._mat, self._RtRd = np.zeros(9), np.zeros((3, 3))
        self._R = self._mat.reshape(3, 3)  # (a view)
        self._trunk_error = entry_point(_k.trunk_error, self._R, self._Rd, self._RtRd,
                                        *(np.zeros(2 * n)[::2],) * 2, self._q, self._v)
        self._zero_na = np.zeros(self.na)
        z = np.zeros(self.nv)
        y0 = stance_regressor(model, self.rdata, home_jacobians(model, self.fids, robot.q0),
                              self.scale, robot.q0, z, z, np.ones(self.nc, bool))
        self.layers = boundary_layers(y0, bounds, self.g.layer_gain, self.limits)
        flags = np.zeros((2, self.nc), dtype=bool)[:, 0]  # (any layout of the stance flags)
        yf = pin.computeJointTorqueRegressor(model, self.rdata, robot.q0, z, z)
        self._joint_regressor: Callable[..., np.ndarray] = entry_point(
            _k.stance_joint_regressor, yf, self.scale, self._Jc, flags)
        # the robust command's entry point (the joint states of any layout); (eps, delta) of
        # (24)-(25), zero for (10)-(11); its regressor's work array
        self._layers = self.layers if self.mode is RobustMode.CONTINUOUS else (0.0, 0.0)
        self._w, self._rho = np.asarray(bounds.w, dtype=float), float(bounds.rho)
        self._Y = np.empty_like(y0)
        self._norms = np.zeros(2)  # the robust command's |u_rho|, |u_d|
        joints = np.zeros(2 * self.na)[::2]  # (and the QP's torques: any layout)
        self._robust_command: Callable[..., None] = entry_point(
            _k.robust_command, yf, self.scale, self._Jc, flags, joints, self.law.r, self._w,
            joints, joints, self._rho, *self._layers, self.limits, self._Y,
            np.empty((3, self.na)), self._norms)
        self.clf: RobustClfQP | None = None
        if self.mode is RobustMode.CLF:
            pin.crba(model, self.rdata, robot.q0)
            m_diag = np.diag(self.rdata.M)[6:]
            lam = np.full(self.na, self.g.Lambda)
            self.clf = RobustClfQP(
                lam, self.g.kv * lam * m_diag, self.K0, bounds.rho, bounds.w,
                -self.limits, self.limits, decay=self.g.clf_decay,
            )
            self.clf_backend = backends()
            self.clf_backend.setup(solvers.QP(self.clf.problem, check_psd=False))

    def _cvxpy_fields(self, stance: np.ndarray) -> dict[str, np.ndarray]:
        """The compiled cvxpy form's changed fields at the whole-body QP's last update (a
        new stance: that stance's compiled form, and the backend set up on it)."""
        key = np.asarray(stance, dtype=bool).tobytes()
        if key != self._stance_key:
            if key not in self._compiled:
                form = self.wbid.cvxpy_form()
                self._compiled[key] = (solvers.CvxpyModel(form.problem, keep=form.x), form.x)
            self._stance_key = key
            self._model, self._xsel = self._compiled[key]
            fields = self._model.update(self.wbid.cvxpy_values())
            self.backend.setup(solvers.QP(self._model.problem, check_psd=False))
            return fields
        return self._model.update(self.wbid.cvxpy_values())

    def _x_of(self, x: np.ndarray) -> np.ndarray:
        """The matrix form's ``x`` from the compiled form's solution."""
        return self._model.value(self._xsel, x)

    # -- desired joint trajectory -----------------------------------------------------
    def desired(self, ref: BodyFootReference) -> tuple[np.ndarray, np.ndarray]:
        """``(q_d, v_d)`` (Pinocchio conventions) realising the plan's trunk pose and feet.

        One Newton step per tick on every leg at once (three on the first tick),
        warm-started from the last tick's solution (the plan moves by millimetres per tick,
        so the step converges it); ``v_d`` is the trunk's twist and, through the leg
        Jacobians before the step, the feet's velocities. The returned arrays are the
        controller's own, refilled every tick.
        """
        model, data, q, v, legs = self.model, self.ikdata, self.q_des, self.v_des, self.legs
        R = self._Rd = pin.rpy.rpyToMatrix(ref.rpy)
        mujoco.mju_euler2Quat(self._wxyz, ref.rpy, "XYZ")  # roll, pitch, yaw: R_z R_y R_x
        # q[:7], v[:6] (base frame), the feet's targets copied (for the entry points)
        _k.trunk_reference(R, pin.rpy.computeRpyJacobian(ref.rpy), self._wxyz, ref.base_pos,
                           ref.base_vel, ref.rpy_rate, ref.feet, ref.feet_vel, ref.feet_acc,
                           q, v, self._feet_ref, self._feet_vel, self._feet_acc)
        steps = 1 if self._warm else 3
        for i in range(steps):  # the velocities through the Jacobians before the last step
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            self._leg_step(self._ikJ, self._ikfeet, legs, self._feet_ref, self._feet_vel, q, v,
                           i == steps - 1)
        self._warm = True
        return q, v

    # -- the tick -----------------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        """The torques for the measured ``(q, v)`` and the reference of ``obs``: the
        :class:`sims.Command` of :meth:`control`'s output, :func:`internals` as its info."""
        return self._tick(obs.q, obs.v, obs.reference, True)  # type: ignore[return-value]

    def control(self, q: np.ndarray, v: np.ndarray, ref: BodyFootReference) -> ControlOutput:
        """The tick for the measured state ``(q, v)`` (Pinocchio conventions)."""
        return self._tick(q, v, ref, False)  # type: ignore[return-value]

    def _tick(
        self, q: np.ndarray, v: np.ndarray, ref: BodyFootReference, command: bool
    ) -> ControlOutput | Command:
        """:meth:`control`'s tick, as its :class:`ControlOutput` or, for ``command``, as
        :meth:`step`'s :class:`sims.Command` (the robust terms' tick builds that without
        the output: its stacked forces, a named tuple's constructor)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)  # (the entry points')
        qd, vd = self.desired(ref)
        pin.centerOfMass(self.model, self.ikdata, qd, vd)  # (self._desired's CoM)
        # the QP at this state first, then the tasks from its kinematics (CoM, feet)
        wb, stance = self.wbid, np.asarray(ref.stance, dtype=bool)
        active = stance.tobytes()
        if active != self._active:  # (the same flags again change nothing)
            wb.set_active(stance)
            self._active = active
        wb.dynamics(q, v)
        errors = self._set_tasks(q, v, stance, active)
        fields = wb.assemble()
        if self.form == "cvxpy":
            fields = self._cvxpy_fields(stance)
        self.backend.update(fields)
        sol = self.backend.solve()
        solve_time, iterations = sol.solve_time, max(sol.iterations, 0)
        if not sol.found:
            zero = self._zero_na
            return _output(command, ControlOutput(
                zero, zero, zero, zero, np.zeros((self.nc, 3)), qd[7:].copy(), False,
                sol.status.value, sol.iterations, solve_time, False,
                sol.primal_residual, sol.dual_residual,
            ))
        cmd = wb.command(sol.x if self.form == "matrix" else self._x_of(sol.x))
        tau0 = cmd.tau
        clf_failed = False
        rp, rd = sol.primal_residual, sol.dual_residual
        u_rho = u_d = self._zero_na
        if self.mode is not RobustMode.OFF:
            a = self._a
            a[:6] = cmd.dv[:6]  # (a[6:]: the law's nu_dot)
            if self.clf is None:  # the regressor, robust_torque's terms, their sum clipped
                out = np.empty((3, self.na))  # (tau, u_rho, u_d: new arrays each tick)
                self._robust_command(
                    pin.computeJointTorqueRegressor(self.model, self.rdata, q, v, a),
                    self.scale, self._Jc, stance, tau0, errors.r, self._w, q[7:], v[6:],
                    self._rho, *self._layers, self.limits, self._Y, out, self._norms)
                if command:  # (internals' row, in its order; the kernel's norms)
                    n_rho, n_d = self._norms.tolist()
                    return _NEW(Command, (out[0], True, sol.status.value, iterations,
                                          solve_time, rp, rd, {
                        "tau_nominal": tau0,
                        "u_rho": n_rho,
                        "u_d": n_d,
                        "q_des": qd[7:].copy(),
                        "clf_failed": 0.0,
                    }))
                return ControlOutput(out[0], tau0, out[1], out[2], np.array(cmd.forces),
                                     qd[7:].copy(), True, sol.status.value, iterations,
                                     solve_time, False, rp, rd)
            Y = self.regressor(q, v, a, stance)
            tau_f, ok, csol = self._clf(self.clf, tau0, errors.e, errors.e_dot, Y, q, v)
            solve_time += csol.solve_time
            iterations += max(csol.iterations, 0)
            rp, rd = max(rp, csol.primal_residual), max(rd, csol.dual_residual)
            clf_failed = not ok
            u_rho = tau_f - tau0
        tau = tau0 + u_rho + u_d
        np.minimum(np.maximum(tau, self._lower, out=tau), self.limits, out=tau)
        return _output(command, ControlOutput(
            tau, tau0, u_rho, u_d, np.array(cmd.forces), qd[7:].copy(), True,
            sol.status.value, iterations, solve_time, clf_failed, rp, rd))

    def _set_tasks(
        self, q: np.ndarray, v: np.ndarray, stance: np.ndarray, key: bytes
    ) -> JointErrors:
        """The task accelerations (PD plus feed-forward by backward differences of the
        desired velocities; zero on the first tick) and the joint errors (5), for the
        measured ``(q, v)``, after :meth:`desired` (the plan's feet copied) and the CoM of
        its ``(q_d, v_d)``; ``stance`` the plan's flags (bool), ``key`` their bytes."""
        data, model, law = self.wbid.data, self.model, self.law
        # one PD law on (CoM [m], trunk orientation [rad], joints [rad]): a = a_ff + kp e
        # + kd e_dot, the trunk's orientation error log3(R' R_d) and angular velocities in
        # its frame; a_ff the backward difference of the desired velocities
        RtRd = self._RtRd
        mujoco.mju_quat2Mat(self._mat, q[_WXYZ])  # (trunk_rotation's, without its copies)
        self._trunk_error(self._R, self._Rd, RtRd, q, v, self._q, self._v)
        self._task_law(law, self._measured, self._desired, pin.log3(RtRd), RtRd)  # fixed types
        # the swing feet's PD accelerations (the feet's targets as desired() copied them)
        lwa, vel = pin.LOCAL_WORLD_ALIGNED, self._swing_vel
        swing = self._swing_feet.get(key)
        if swing is None:
            swing = self._swing_feet[key] = [(i, f) for i, (f, down) in enumerate(
                zip(self.fids, stance.tolist(), strict=True)) if not down]
        for i, fid in swing:
            pin.updateFramePlacement(model, data, fid)  # (into the view self._swing_pos[i])
            vel[i] = pin.getFrameVelocity(model, data, fid, lwa).linear
        self._swing_targets(self._targets, stance, self._feet_acc, self._feet_ref,
                            self._feet_vel, self._swing_pos, vel, *self._swing_gains)
        return self._errors

    def regressor(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: np.ndarray
    ) -> np.ndarray:
        """``Y_s`` of (6) for the joints of a robot on its stance feet (module docstring).

        Scaled, ``Y_s = Y diag(scale)`` (:class:`sims.quadruped.plant.RobustBounds`); uses
        the contact Jacobians of the whole-body QP's last update. Returns a new array.
        """
        Yf = pin.computeJointTorqueRegressor(self.model, self.rdata, q, v, a)
        return self._joint_regressor(Yf, self.scale, self._Jc, np.asarray(stance, dtype=bool))

    def _clf(
        self, clf: RobustClfQP, tau0: np.ndarray, e: np.ndarray, ed: np.ndarray,
        Y: np.ndarray, q: np.ndarray, v: np.ndarray,
    ) -> tuple[np.ndarray, bool, solvers.Solution]:
        """The robust CLF-QP filter of ``tau0``: (torque, solved, the CLF-QP's solution)."""
        M = self.wbid.data.M
        Maa = np.triu(M[6:, 6:]) + np.triu(M[6:, 6:], 1).T
        fields = clf.update(tau0, e, ed, Maa, Y, q[7:], v[6:])
        self.clf_backend.update(fields)
        sol = self.clf_backend.solve()
        if not sol.found:
            return tau0, False, sol
        return clf.command(sol.x).tau, True, sol
