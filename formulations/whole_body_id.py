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
Jacobian, centroidal map; its forward pass leaves the joint accelerations at zero
``vdot`` in ``data.a``), ``getFrameClassicalAcceleration`` of those for ``Jdot v``,
``centerOfMass`` at the acceleration level for the CoM drift, ``getFrameJacobian`` in
``LOCAL_WORLD_ALIGNED``. The QP's blocks are then written in place by one compiled
kernel (:func:`formulations._kernels.wbid_update`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import qpsolvers

from formulations import _kernels
from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError

_LWA = pin.LOCAL_WORLD_ALIGNED
_ACC = pin.KinematicLevel.ACCELERATION
_ND, _F64, _BOOL = np.ndarray, np.dtype(np.float64), np.dtype(np.bool_)


def _f64(x: object) -> np.ndarray:
    """``x`` as a float array."""
    return np.asarray(x, dtype=float)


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
        ne = 6 + nf
        ng = 2 * na + 4 * nc
        # Every per-tick array is a view into one workspace: the update kernel then takes
        # one argument for all of them (formulations._kernels.wbid_layout).
        o = _kernels.wbid_layout(nv, nc)
        self._work = ws = np.zeros(o[-1])
        self._P = ws[o[0] : o[1]].reshape(nx, nx)
        self._q = np.zeros(nx)
        self._A = ws[o[1] : o[2]].reshape(ne, nx)
        self._b = ws[o[2] : o[3]]
        self._G = ws[o[3] : o[4]].reshape(ng, nx)
        self._h = ws[o[4] : o[5]]
        self._lb = ws[o[5] : o[6]]
        self._ub = ws[o[6] : o[7]]
        self._lb[:] = -np.inf
        self._ub[:] = np.inf
        self._h_nle = ws[o[8] : o[9]]
        self._drift = ws[o[9] : o[10]]
        self._JtJ = ws[o[10] : o[11]].reshape(nv, nv)
        self._Jframes = ws[o[11] : o[12]].reshape(nc, 6, nv)  # the frames' Jacobians
        self._acc = ws[o[12] : o[13]].reshape(nc, 3)  # their classical accelerations
        self._diag_v = ws[o[13] : o[14]]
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
        # the contact Jacobians live in A's contact rows, the mass matrix in A's first six
        # rows and G's first nv - 6 (the torque rows)
        self._Jc = self._A[6:, :nv]
        self._stance = np.ones(nc, dtype=bool)
        self._bounds_set = False  # the schedule's bounds are written on the first update
        self._frames = list(zip(self.frame_ids, self._Jframes, self._acc, strict=True))
        self._q_shape, self._v_shape = (model.nq,), (nv,)
        self._views_of: object = None  # the Data whose views _data_views cached
        self._diag_v[:] = self.w.reg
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
            The QP fields that changed: every field but ``lb``, ``ub`` changes with the
            state; those two change only with ``stance`` and are in the dict only then.

        Raises:
            ProblemError: shapes that disagree.
        """
        model, data = self.model, self.data
        if type(q) is not _ND or q.dtype is not _F64 or q.shape != self._q_shape:
            q = array("q", q, (model.nq,))
        if type(v) is not _ND or v.dtype is not _F64 or v.shape != self._v_shape:
            v = array("v", v, (self.nv,))
        if not _kernels.finite2(q, v):
            array("q", q, (model.nq,))
            array("v", v, (self.nv,))
            raise AssertionError("finite2 rejected a state that the validation accepts")
        if type(stance) is not _ND or stance.dtype is not _BOOL:
            stance = np.asarray(stance, dtype=bool)
        if stance.shape != self._stance.shape:
            raise ProblemError(
                f"stance has shape {stance.shape}; expected ({self.n_contacts},), one per contact",
                field="stance",
            )
        if data is not self._views_of:
            self._data_views()
        # computeAllTerms: M (upper triangle), nle, joint Jacobians, CoM, Jcom, centroidal
        # map; its forward pass leaves data.a at zero vdot, the drift of the accelerations.
        pin.computeAllTerms(model, data, q, v)
        pin.centerOfMass(model, data, _ACC, False)
        gj, ga, lwa = pin.getFrameJacobian, pin.getFrameClassicalAcceleration, _LWA
        for fid, J, a in self._frames:
            J[...] = gj(model, data, fid, lwa)
            a[...] = ga(model, data, fid, lwa).linear
        np.matmul(self._dJcomT, self._dJcom, out=self._JtJ)
        status = _kernels.wbid_update(
            self._dM, self._dnle, stance, self._stance, self._bounds_set, self.torque_limits,
            self.w.com, self.fz_min, self.fz_max, self._work,
        )
        if status < 0:
            raise RuntimeError(
                "WholeBodyID's workspace or torque_limits no longer match the model "
                f"(torque_limits must stay shape ({self.na},))"
            )
        self._bounds_set = True
        self.set_tasks(tasks)
        fields = {"P": self._P, "q": self._q, "G": self._G, "h": self._h, "A": self._A,
                  "b": self._b}
        if status & _kernels.STANCE_CHANGED:
            fields["lb"], fields["ub"] = self._lb, self._ub
        return fields

    def set_tasks(self, tasks: Tasks) -> dict[str, np.ndarray]:
        """Refill only the cost's linear term for new task references at the last update's state.

        Lets a controller compute its task references from the kinematics of an
        :meth:`update` at the current state (``data.com``, ``data.oMf`` ...) without a
        second update.

        Returns:
            ``{"q": ...}``.
        """
        w = self.w
        if self.data is not self._views_of:
            self._data_views()
        com, ori, post, swing = tasks.com, tasks.orientation, tasks.posture, tasks.swing
        if not (
            type(com) is _ND and com.dtype is _F64 and type(ori) is _ND and ori.dtype is _F64
            and type(post) is _ND and post.dtype is _F64 and type(swing) is _ND
            and swing.dtype is _F64
        ):
            com, ori, post, swing = _f64(com), _f64(ori), _f64(post), _f64(swing)
        status = _kernels.wbid_tasks(
            self._dJcom, self._dacom, com, ori, post, swing, w.com, w.orientation, w.posture,
            w.swing, self._q,
        )
        if status != _kernels.OK:
            raise ProblemError(
                f"task shapes com {com.shape}, orientation {ori.shape}, posture {post.shape}, "
                f"swing {swing.shape}; expected (3,), (3,), ({self.na},), "
                f"({self.n_contacts}, 3)",
                field="tasks",
            )
        self._tasks = tasks
        return {"q": self._q}

    def _data_views(self) -> None:
        """Numpy views of ``self.data``'s M, nle, Jcom and acom (they alias its memory, so
        they follow every Pinocchio call; each attribute access would build a new view).
        Refreshed whenever ``self.data`` is another object; the old one is kept alive."""
        data = self._views_of = self.data
        self._dM, self._dnle, self._dJcom = data.M, data.nle, data.Jcom
        self._dJcomT, self._dacom = self._dJcom.T, data.acom[0]

    def command(self, x: np.ndarray) -> WholeBodyCommand:
        """Torques, accelerations and forces of a QP solution."""
        vdot = np.array(x[self._iv])
        f = np.array(x[self._if])
        tau = self._G[: self.na, self._iv] @ vdot + self._h_nle[6:] - self._Jc[:, 6:].T @ f
        return WholeBodyCommand(tau, vdot, f.reshape(-1, 3), np.array(x[self._is]).reshape(-1, 3))

    def cvxpy_values(self, tasks: Tasks | None = None) -> dict[str, np.ndarray]:
        """The cvxpy form's Parameter values at the last :meth:`update`, by name, with
        ``tasks`` (None: those of the last :meth:`set_tasks`)."""
        if tasks is None:
            tasks = self._tasks
        values = {
            "M": np.vstack([self._A[:6, : self.nv], self._G[: self.na, : self.nv]]),
            "h": self._h_nle, "Jc": self._Jc, "drift": self._drift, "Jcom": self.data.Jcom,
            "acom_drift": self.data.acom[0],
            "com_task": _f64(tasks.com), "orientation_task": _f64(tasks.orientation),
            "posture_task": _f64(tasks.posture),
            "swing_task": _f64(tasks.swing).reshape(-1),
        }
        return values

    def cvxpy_form(self, tasks: Tasks) -> CvxpyForm:
        """The last update's QP in cvxpy, written with the dynamics' names.

        Parameters (values of the last :meth:`update` and ``tasks``,
        :meth:`cvxpy_values`): ``M``, ``h`` (nonlinear effects), ``Jc``, ``drift``
        (``Jdot v``), ``Jcom``, ``acom_drift`` and the tasks ``com_task``,
        ``orientation_task``, ``posture_task``, ``swing_task``. The stance is structure:
        a new stance is a new form.
        """
        import cvxpy as cp

        nv, nc, w = self.nv, self.n_contacts, self.w
        vdot = cp.Variable(nv, name="vdot")
        f = cp.Variable(3 * nc, name="f")
        s = cp.Variable(3 * nc, name="contact_acc")
        v = self.cvxpy_values(tasks)
        par = {k: cp.Parameter(np.shape(val), name=k, value=np.array(val)) for k, val in v.items()}
        M, h, Jc, drift = par["M"], par["h"], par["Jc"], par["drift"]  # M: the mass matrix
        Jcom, acom0 = par["Jcom"], par["acom_drift"]
        tau = M[6:] @ vdot + h[6:] - Jc[:, 6:].T @ f
        cost = (
            w.com * cp.sum_squares(Jcom @ vdot + acom0 - par["com_task"])
            + w.orientation * cp.sum_squares(vdot[3:6] - par["orientation_task"])
            + w.posture * cp.sum_squares(vdot[6:] - par["posture_task"])
            + w.swing * cp.sum_squares(s - par["swing_task"])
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
                         fi[2] >= self.fz_min, fi[2] <= self.fz_max]
            else:
                cons += [fi == 0]
        x = cp.hstack([vdot, f, s])
        return CvxpyForm(cp.Problem(cp.Minimize(0.5 * cost), cons), x, par)
