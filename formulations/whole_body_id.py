"""Whole-body inverse dynamics as a QP on a floating-base Pinocchio model.

Decision variables ``x = (vdot, f, s)``: joint accelerations (nv), one 3D force per
point contact (world frame) and, per contact, its linear acceleration ``s`` (world
frame). Per tick::

    minimise    w_com |J_com vdot + a_com_drift - a_com*|^2 + w_ori |vdot_ang - a_ori*|^2
                + w_post |vdot_j - a_post*|^2 + w_swing sum_swing |s_i - a_swing_i*|^2
                + reg |vdot|^2 + w_force |f|^2
    subject to  M_b vdot + h_b = J_b' f                    (the 6 unactuated rows)
                J_i vdot + Jdot_i v = s_i                   (every contact)
                s_i = 0, f_i in its friction pyramid        (stance contacts)
                f_i = 0, s_i free                           (swing contacts)
                tau_min <= M_a vdot + h_a - J_a' f <= tau_max   (actuated rows)

A contact switches between stance and swing by bounds only (``s_i`` fixed to zero
or free, ``f_i`` free in its pyramid or fixed to zero), so the shapes never change
and a backend keeps its structure. The pyramid is 000's linearised one
(section 2.1, :mod:`formulations.friction_pyramid`) on flat ground (normal +z).
``reg`` and ``w_force`` make ``P`` positive definite, as daqp and quadprog need.

The dynamics come from Pinocchio: ``computeAllTerms`` (M, h, joint Jacobians, CoM
Jacobian), ``forwardKinematics`` with zero acceleration and
``getFrameClassicalAcceleration`` for ``Jdot v``, ``centerOfMass`` at the acceleration
level for the CoM drift, ``getFrameJacobian`` in ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import qpsolvers

from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError


@dataclass(frozen=True)
class TaskWeights:
    """Weights of the least-squares tasks.

    Attributes:
        com: CoM acceleration task [1/(m/s^2)^2].
        orientation: base angular acceleration task.
        posture: joint acceleration task.
        swing: swing-foot acceleration task.
        reg: regularisation on every acceleration.
        force: regularisation on the forces [1/N^2].
    """

    com: float = 1.0
    orientation: float = 1.0
    posture: float = 1e-2
    swing: float = 10.0
    reg: float = 1e-6
    force: float = 1e-4


class Tasks(NamedTuple):
    """Desired accelerations for one tick (e.g. from PD laws, see :func:`pd_tasks`).

    Attributes:
        com: CoM acceleration (3,) [m/s^2] (world frame).
        orientation: base angular acceleration (3,) [rad/s^2] (base frame, Pinocchio's
            free-flyer convention).
        posture: joint accelerations (nv - 6,) [rad/s^2].
        swing: linear acceleration per contact (nc, 3) [m/s^2] (world frame), used for
            contacts in swing.
    """

    com: np.ndarray
    orientation: np.ndarray
    posture: np.ndarray
    swing: np.ndarray


class WholeBodyCommand(NamedTuple):
    """The QP's answer as a command.

    Attributes:
        tau: actuated joint torques (nv - 6,) [N m].
        vdot: generalised accelerations (nv,).
        forces: contact forces (nc, 3) [N] (world frame).
        contact_acc: contact linear accelerations (nc, 3) [m/s^2].
    """

    tau: np.ndarray
    vdot: np.ndarray
    forces: np.ndarray
    contact_acc: np.ndarray


def pd_tasks(
    wbid: WholeBodyID,
    q: np.ndarray,
    v: np.ndarray,
    com_ref: np.ndarray,
    base_rotation_ref: np.ndarray,
    posture_ref: np.ndarray,
    swing_ref: np.ndarray | None = None,
    kp: float = 100.0,
    kd: float = 20.0,
) -> Tasks:
    """PD references for the tasks around targets (zero feedforward).

    Uses the kinematics of the last :meth:`WholeBodyID.update` for the CoM and contact
    velocities, so call it after an update at the same ``(q, v)`` or before the first
    one with the previous tick's data. The swing reference is a PD on the contact
    positions toward ``swing_ref`` (nc, 3) [m].
    """
    data = wbid.data
    com = data.com[0]
    vcom = data.vcom[0]
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    err = pin.log3(R.T @ base_rotation_ref)
    a_com = kp * (com_ref - com) - kd * vcom
    a_ori = kp * err - kd * v[3:6]
    a_post = kp * pin.difference(wbid.model, q, posture_ref)[6:] - kd * v[6:]
    swing = np.zeros((wbid.n_contacts, 3))
    if swing_ref is not None:
        for i, fid in enumerate(wbid.frame_ids):
            p = data.oMf[fid].translation
            vel = pin.getFrameVelocity(wbid.model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            swing[i] = kp * (swing_ref[i] - p) - kd * vel
    return Tasks(a_com, a_ori, a_post, swing)


class WholeBodyID(Formulation):
    """Whole-body inverse dynamics QP (see the module docstring).

    Args:
        model: a Pinocchio model whose first joint is a free-flyer.
        contact_frames: names of the point-contact frames (e.g. solo12's
            ``FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT``).
        mu: friction coefficient of the pyramids [-].
        fz_min: minimum normal force of a stance contact [N].
        fz_max: maximum normal force [N].
        torque_limits: ``|tau| <= torque_limits`` (nv - 6,) [N m]; default the model's
            ``effortLimit`` of the actuated joints.
        weights: the task weights.

    Raises:
        ProblemError: no free-flyer, an unknown frame, or a value outside its range.
    """

    def __init__(
        self,
        model: pin.Model,
        contact_frames: Sequence[str],
        mu: float = 0.6,
        fz_min: float = 1.0,
        fz_max: float = 1e3,
        torque_limits: np.ndarray | None = None,
        weights: TaskWeights | None = None,
    ) -> None:
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ProblemError(
                "model's first joint must be a free-flyer (build it with "
                "pinocchio.JointModelFreeFlyer(), or load the robot with its floating base)",
                field="model",
            )
        self.model = model
        self.data = model.createData()
        self.frame_ids: list[int] = []
        for name in contact_frames:
            if not model.existFrame(name):
                names = [f.name for f in model.frames]
                raise ProblemError(
                    f"unknown contact frame {name!r}; model frames: {names}", field="contact_frames"
                )
            self.frame_ids.append(model.getFrameId(name))
        nc = self.n_contacts = len(self.frame_ids)
        if nc == 0:
            raise ProblemError(
                "contact_frames is empty; give at least one contact", field="contact_frames"
            )
        nv = self.nv = model.nv
        na = self.na = nv - 6
        self.mu = positive("mu", mu)
        self.fz_min, self.fz_max = (
            positive("fz_min", fz_min, allow_zero=True),
            positive("fz_max", fz_max),
        )
        lim = model.effortLimit[6:] if torque_limits is None else torque_limits
        self.torque_limits = array("torque_limits", lim, (na,)).copy()
        self.w = TaskWeights() if weights is None else weights
        nf = 3 * nc
        nx = self.nx = nv + 2 * nf
        self._iv, self._if, self._is = slice(0, nv), slice(nv, nv + nf), slice(nv + nf, nx)
        self._P = np.zeros((nx, nx))
        self._q = np.zeros(nx)
        ne = 6 + nf
        self._A = np.zeros((ne, nx))
        self._b = np.zeros(ne)
        ng = 2 * na + 4 * nc
        self._G = np.zeros((ng, nx))
        self._h = np.zeros(ng)
        self._lb = np.full(nx, -np.inf)
        self._ub = np.full(nx, np.inf)
        # constant parts: -I on the slacks, friction rows on the forces
        self._A[6:, self._is] = -np.eye(nf)
        for i in range(nc):
            r, c = 2 * na + 4 * i, nv + 3 * i
            self._G[r : r + 4, c : c + 3] = [
                [1, 0, -self.mu],
                [-1, 0, -self.mu],
                [0, 1, -self.mu],
                [0, -1, -self.mu],
            ]
        ps = self._P[self._is, self._is]
        ps[np.diag_indices(nf)] = self.w.swing
        pf = self._P[self._if, self._if]
        pf[np.diag_indices(nf)] = self.w.force
        self._Jc = np.zeros((nf, nv))
        self._drift = np.zeros(nf)
        self._M = np.zeros((nv, nv))
        self._h_nle = np.zeros(nv)
        self._stance = np.ones(nc, dtype=bool)
        self._zero = np.zeros(nv)
        self._tril = np.tril_indices(nv, -1)
        self._diag_v = np.full(nv, self.w.reg)
        self._diag_v[3:6] += self.w.orientation
        self._diag_v[6:] += self.w.posture
        self._problem = qpsolvers.Problem(
            self._P, self._q, self._G, self._h, self._A, self._b, self._lb, self._ub
        )
        self.update(pin.neutral(model), np.zeros(nv), self.zero_tasks(), np.ones(nc, dtype=bool))

    @property
    def problem(self) -> qpsolvers.Problem:
        """The whole-body QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def zero_tasks(self) -> Tasks:
        """Tasks asking for zero accelerations."""
        return Tasks(np.zeros(3), np.zeros(3), np.zeros(self.na), np.zeros((self.n_contacts, 3)))

    def update(
        self, q: np.ndarray, v: np.ndarray, tasks: Tasks, stance: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a state, task references and the contact schedule.

        Args:
            q: configuration (nq,) (Pinocchio's convention, base quaternion x, y, z, w).
            v: velocity (nv,).
            tasks: desired accelerations.
            stance: per contact, True for a stance (rigid) contact, False for swing.

        Returns:
            Every QP field (all change with the state).

        Raises:
            ProblemError: shapes that disagree.
        """
        model, data, w = self.model, self.data, self.w
        nv, na, nc = self.nv, self.na, self.n_contacts
        q = array("q", q, (model.nq,))
        v = array("v", v, (nv,))
        stance = np.asarray(stance, dtype=bool)
        if stance.shape != (nc,):
            raise ProblemError(
                f"stance has shape {stance.shape}; expected ({nc},), one per contact",
                field="stance",
            )
        pin.computeAllTerms(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, self._zero)
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
        M = self._M
        np.copyto(M, data.M)
        M[self._tril] = M.T[self._tril]  # crba fills the upper triangle
        np.copyto(self._h_nle, data.nle)
        Jc, drift = self._Jc, self._drift
        for i, fid in enumerate(self.frame_ids):
            Jc[3 * i : 3 * i + 3] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[
                :3
            ]
            drift[3 * i : 3 * i + 3] = pin.getFrameClassicalAcceleration(
                model, data, fid, pin.LOCAL_WORLD_ALIGNED
            ).linear
        Jcom = data.Jcom
        iv, if_ = self._iv, self._if
        # cost
        Pvv = self._P[iv, iv]
        np.matmul(Jcom.T, Jcom, out=Pvv)
        Pvv *= w.com
        Pvv[np.diag_indices(nv)] += self._diag_v
        self.set_tasks(tasks)
        # equalities: floating-base dynamics, contact accelerations
        A = self._A
        A[:6, iv] = M[:6]
        A[:6, if_] = -Jc[:, :6].T
        self._b[:6] = -self._h_nle[:6]
        A[6:, iv] = Jc
        self._b[6:] = -drift
        # inequalities: torque limits, friction pyramids
        G = self._G
        G[:na, iv] = M[6:]
        G[:na, if_] = -Jc[:, 6:].T
        G[na : 2 * na, iv] = -M[6:]
        G[na : 2 * na, if_] = Jc[:, 6:].T
        self._h[:na] = self.torque_limits - self._h_nle[6:]
        self._h[na : 2 * na] = self.torque_limits + self._h_nle[6:]
        # contact schedule through bounds only
        self._stance[:] = stance
        for i in range(nc):
            fs = slice(nv + 3 * i, nv + 3 * i + 3)
            ss = slice(nv + 3 * nc + 3 * i, nv + 3 * nc + 3 * i + 3)
            r = 2 * na + 4 * i
            if stance[i]:
                self._lb[fs] = (-np.inf, -np.inf, self.fz_min)
                self._ub[fs] = (np.inf, np.inf, self.fz_max)
                self._lb[ss] = 0.0
                self._ub[ss] = 0.0
                self._h[r : r + 4] = 0.0
            else:
                self._lb[fs] = 0.0
                self._ub[fs] = 0.0
                self._lb[ss] = -np.inf
                self._ub[ss] = np.inf
                self._h[r : r + 4] = 1.0  # relaxed: the force is fixed at zero by its bounds
        return {"P": self._P, "q": self._q, "G": self._G, "h": self._h, "A": self._A, "b": self._b,
                "lb": self._lb, "ub": self._ub}  # fmt: skip

    def set_tasks(self, tasks: Tasks) -> dict[str, np.ndarray]:
        """Refill only the cost's linear term for new task references at the last update's state.

        Lets a controller compute its task references from the kinematics of an
        :meth:`update` at the current state (``data.com``, ``data.oMf`` ...) without a
        second update.

        Returns:
            ``{"q": ...}``.
        """
        w, data = self.w, self.data
        qv = self._q[self._iv]
        np.matmul(data.Jcom.T, w.com * (data.acom[0] - tasks.com), out=qv)
        qv[3:6] -= w.orientation * np.asarray(tasks.orientation)
        qv[6:] -= w.posture * np.asarray(tasks.posture)
        self._q[self._is] = -w.swing * np.asarray(tasks.swing).reshape(-1)
        return {"q": self._q}

    def command(self, x: np.ndarray) -> WholeBodyCommand:
        """Torques, accelerations and forces of a QP solution."""
        vdot = np.array(x[self._iv])
        f = np.array(x[self._if])
        tau = self._M[6:] @ vdot + self._h_nle[6:] - self._Jc[:, 6:].T @ f
        return WholeBodyCommand(tau, vdot, f.reshape(-1, 3), np.array(x[self._is]).reshape(-1, 3))

    def cvxpy_form(self, tasks: Tasks) -> CvxpyForm:
        """The last update's QP in cvxpy, written with the dynamics' names.

        Parameters (values of the last :meth:`update`): ``M``, ``h`` (nonlinear
        effects), ``Jc``, ``drift`` (``Jdot v``), ``Jcom``, ``acom_drift``; the tasks
        are given as numbers.
        """
        import cvxpy as cp

        nv, nc, w = self.nv, self.n_contacts, self.w
        vdot = cp.Variable(nv, name="vdot")
        f = cp.Variable(3 * nc, name="f")
        s = cp.Variable(3 * nc, name="contact_acc")
        M = cp.Parameter((nv, nv), name="M", value=self._M.copy())
        h = cp.Parameter(nv, name="h", value=self._h_nle.copy())
        Jc = cp.Parameter((3 * nc, nv), name="Jc", value=self._Jc.copy())
        drift = cp.Parameter(3 * nc, name="drift", value=self._drift.copy())
        Jcom = cp.Parameter((3, nv), name="Jcom", value=self.data.Jcom.copy())
        acom0 = cp.Parameter(3, name="acom_drift", value=self.data.acom[0].copy())
        tau = M[6:] @ vdot + h[6:] - Jc[:, 6:].T @ f
        cost = (
            w.com * cp.sum_squares(Jcom @ vdot + acom0 - tasks.com)
            + w.orientation * cp.sum_squares(vdot[3:6] - tasks.orientation)
            + w.posture * cp.sum_squares(vdot[6:] - tasks.posture)
            + w.swing * cp.sum_squares(s - np.asarray(tasks.swing).reshape(-1))
            + w.reg * cp.sum_squares(vdot)
            + w.force * cp.sum_squares(f)
        )
        cons = [
            M[:6] @ vdot + h[:6] == Jc[:, :6].T @ f,  # unactuated floating-base rows
            Jc @ vdot + drift == s,  # contact accelerations
            cp.abs(tau) <= self.torque_limits,
        ]
        for i in range(nc):
            fi, si = f[3 * i : 3 * i + 3], s[3 * i : 3 * i + 3]
            if self._stance[i]:
                cons += [si == 0, cp.abs(fi[0]) <= self.mu * fi[2],
                         cp.abs(fi[1]) <= self.mu * fi[2],
                         fi[2] >= self.fz_min, fi[2] <= self.fz_max]  # fmt: skip
            else:
                cons += [fi == 0]
        params = {"M": M, "h": h, "Jc": Jc, "drift": drift, "Jcom": Jcom, "acom_drift": acom0}
        x = cp.hstack([vdot, f, s])
        return CvxpyForm(cp.Problem(cp.Minimize(0.5 * cost), cons), x, params)
