"""Whole-body tasks: each gives an error, a Jacobian and a drift, weighted in one QP.

A task is a quantity ``y(q)`` (or, for momentum, ``y(q, v)``) whose rate is ``J v`` and
whose second derivative is ``J dv + drift`` (``drift = dJ v``). The QP of
:class:`formulations.wbc.WholeBodyQP` adds ``1/2 |J dv + drift - a*|^2_W`` with the desired
acceleration of a PD law around the task's reference::

    a* = a_ref - kp e - kd (J v - v_ref),   e = y - y_ref

(``-`` taken on the manifold for orientations and configurations). A user's task is one
subclass that fills :attr:`Task.jacobian`, :attr:`Task.drift`, :attr:`Task.error` and
:attr:`Task.rate` in :meth:`Task.compute` (``tests/test_wbc.py::HeadLevel`` keeps a head
level). The whole-body QP calls :meth:`Task.compute` after
:meth:`~formulations.wbc.WholeBodyQP.dynamics` on its ``data``, so ``data`` holds ``M``,
``nle``, the joint Jacobians and placements, the joints' velocities and accelerations at
``dv = 0`` (``data.a``), ``com``, ``vcom``, ``acom`` and ``Jcom``, and, if a task
:attr:`~Task.needs_all_terms` (a user's task by default), all of Pinocchio's
``computeAllTerms`` (``Ag``, ``hg`` ...): a task reads what it needs from there.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from formulations import _kernels
from formulations._checks import array, positive
from workbench.compiled import entry_point
from workbench.errors import ProblemError

_LWA, _LOCAL = pin.LOCAL_WORLD_ALIGNED, pin.LOCAL
# joints whose configuration is a vector space (pinocchio.difference is q1 - q0)
_VECTOR_JOINTS = {f"JointModel{k}" for k in ("RX", "RY", "RZ", "RevoluteUnaligned", "PX", "PY",
                                             "PZ", "PrismaticUnaligned", "Translation")}
TaskCall = Callable[[np.ndarray, np.ndarray], None]
# a task's vectors, the rows of one array (one argument of a compiled call)
_ROWS = ("reference", "velocity", "acceleration", "weight", "error", "rate", "drift")
_ROW_NAMES = frozenset(_ROWS)


class Task(ABC):
    """One weighted least-squares term on the accelerations.

    Args:
        dim: the task's dimension.
        weight: scalar or (dim,) weights ``W`` (diagonal).
        kp: stiffness [1/s^2] of the PD law on the error.
        kd: damping [1/s] of the PD law on the rate.
        name: a label.

    Attributes:
        jacobian: (dim, nv) ``J`` (filled by :meth:`compute`).
        drift: (dim,) ``dJ v``.
        error: (dim,) ``e = y - y_ref`` (built-in tasks fill it only with ``kp > 0``).
        rate: (dim,) ``J v`` (measured rate; :class:`FrameTask` only with ``kd > 0``).
        reference: (dim,) ``y_ref`` where the task has a vector reference.
        velocity: (dim,) ``v_ref``.
        acceleration: (dim,) ``a_ref`` (feedforward).

    The whole-body QP binds a task's arrays once (:meth:`attach`): an assignment to one of
    the seven vectors (``task.reference = ...``) writes into it, as :meth:`set_reference`
    does.
    """

    needs_all_terms = True
    """Whether :meth:`compute` reads ``data`` beyond the terms every update leaves there
    (module docstring); a built-in task that does not sets it False."""
    # the seven vectors, rows of one array (instance attributes, set by _link)
    _rows: np.ndarray
    reference: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    weight: np.ndarray
    error: np.ndarray
    rate: np.ndarray
    drift: np.ndarray

    def __init__(self, dim: int, weight: float | np.ndarray, kp: float = 0.0, kd: float = 0.0,
                 name: str = "") -> None:
        self.dim = int(dim)
        self.name = name or type(self).__name__
        self._link(np.zeros((len(_ROWS), self.dim)))
        self.weight[:] = np.broadcast_to(np.asarray(weight, dtype=float), (self.dim,))
        if not np.isfinite(self.weight).all() or (self.weight < 0).any():
            raise ProblemError(f"{self.name}: weights must be finite and >= 0", field="weight")
        self.kp = positive(f"{self.name} kp", kp, allow_zero=True)
        self.kd = positive(f"{self.name} kd", kd, allow_zero=True)
        self.jacobian = np.zeros((self.dim, 0))

    def _link(self, rows: np.ndarray) -> None:
        """``reference`` ... ``drift`` as the rows of ``rows`` (in the order of ``_ROWS``)."""
        self.__dict__.update(zip(_ROWS, rows, strict=True), _rows=rows)

    def __setattr__(self, name: str, value: object) -> None:
        """One of the seven vectors is written in place (compiled calls hold its array)."""
        if name in _ROW_NAMES and "_rows" in self.__dict__:
            self.__dict__[name][...] = value
        else:
            super().__setattr__(name, value)

    def __setstate__(self, state: dict) -> None:
        """A copy's state, its vectors one array again (a copied view is an array of its own)."""
        self.__dict__.update(state)
        self._link(np.array([state[name] for name in _ROWS]))

    def bind(self, model: pin.Model) -> None:
        """Allocate for ``model`` and check the task fits it (the QP calls this once)."""
        self.jacobian = np.zeros((self.dim, model.nv))

    def set_reference(self, position: object = None, velocity: object = None,
                      acceleration: object = None) -> None:
        """Set ``y_ref``, ``v_ref``, ``a_ref`` (those given), in place."""
        for name, value, out in (("position", position, self.reference),
                                 ("velocity", velocity, self.velocity),
                                 ("acceleration", acceleration, self.acceleration)):
            if value is not None:
                out[:] = array(f"{self.name} {name}", value, out.shape)

    @abstractmethod
    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """Fill ``jacobian``, ``drift``, ``error`` and ``rate`` at ``(q, v)`` (see module)."""

    def add_cost(self, P: np.ndarray, q: np.ndarray) -> None:
        """Add ``J' W J`` to ``P`` (nv, nv) and ``J' W (drift - a*)`` to ``q`` (nv,)."""
        _kernels.wb_task_cost(self.jacobian, self.weight, self.drift, self.error, self.rate,
                              self.velocity, self.acceleration, self.kp, self.kd, P, q)

    def attach(self, model: pin.Model, data: pin.Data, P: np.ndarray, q: np.ndarray) -> TaskCall:
        """The QP's call of this task at a state ``(q, v)``: :meth:`compute` on ``data``, then
        :meth:`add_cost` to ``P``, ``q`` (a built-in task returns one compiled call)."""

        def call(qs: np.ndarray, vs: np.ndarray) -> None:
            self.compute(model, data, qs, vs)
            self.add_cost(P, q)

        if type(self).add_cost is not Task.add_cost:
            return call
        # Task.add_cost through its kernel's entry point on the arrays bound now
        J, rows = self.jacobian, self._rows
        args = (rows[3], rows[6], rows[4], rows[5], rows[1], rows[2])  # w, drift, e, rate, v, a
        cost = entry_point(_kernels.wb_task_cost, J, *args, 0.0, 0.0, P, q)

        def fast(qs: np.ndarray, vs: np.ndarray) -> None:
            self.compute(model, data, qs, vs)
            if self.jacobian is not J or self._rows is not rows:  # bound again: by attribute
                return self.add_cost(P, q)
            cost(J, *args, self.kp, self.kd, P, q)
            return None

        return fast


class ComTask(Task):
    """The centre of mass [m] in the world frame: ``J = Jcom``, ``drift = acom(dv = 0)``."""

    needs_all_terms = False

    def __init__(self, weight: float | np.ndarray = 1.0, kp: float = 0.0, kd: float = 0.0) -> None:
        super().__init__(3, weight, kp, kd)
        self._data: pin.Data | None = None

    def __getstate__(self) -> dict:
        """The state without the views of the last ``data`` (a copy makes its own)."""
        return self.__dict__ | {"_data": None, "_views": ()}

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """From ``data``'s com, vcom, acom and Jcom."""
        if data is not self._data:  # views alias Data's memory (each access builds a new one)
            self._data = data
            self._views = (data.Jcom, data.com[0], data.vcom[0], data.acom[0])
        _kernels.wb_com_rows(*self._views, self.reference, self.jacobian, self.drift,
                             self.error, self.rate)

    def attach(self, model: pin.Model, data: pin.Data, P: np.ndarray, q: np.ndarray) -> TaskCall:
        """One compiled call (:func:`formulations._kernels.wb_com_task`, its entry point)."""
        J, rows = self.jacobian, self._rows
        args = (data.Jcom, data.com[0], data.vcom[0], data.acom[0], rows, J, P, q)
        kernel = entry_point(_kernels.wb_com_task, 0.0, 0.0, *args)
        generic = super().attach(model, data, P, q)

        def call(qs: np.ndarray, vs: np.ndarray) -> None:
            if self.jacobian is not J or self._rows is not rows:  # bound again: by attribute
                return generic(qs, vs)
            kernel(self.kp, self.kd, *args)
            return None

        return call


class FrameTask(Task):
    """A frame's position (world, [m]), orientation (local, [rad]) or both.

    The position error is ``p - p_ref`` with ``J`` the linear rows in
    ``LOCAL_WORLD_ALIGNED`` and the classical acceleration as drift; the orientation error
    is ``log3(R_ref' R)`` with ``J`` the angular rows in ``LOCAL`` (its rate is the
    frame's angular velocity, as in TSID, pink and mink: the error's derivative in the
    tangent space at ``R``). ``pose`` stacks position then orientation.

    Args:
        frame: the frame's name.
        mode: ``"position"``, ``"orientation"`` or ``"pose"``.
        weight, kp, kd: as :class:`Task`.

    Attributes:
        rotation_ref: (3, 3) ``R_ref``.
    """

    MODES = {"position": (0, 3), "orientation": (3, 6), "pose": (0, 6)}
    needs_all_terms = False  # data.J, oMi, v and a

    def __init__(self, frame: str, mode: str = "pose", weight: float | np.ndarray = 1.0,
                 kp: float = 0.0, kd: float = 0.0) -> None:
        if mode not in self.MODES:
            raise ProblemError(f"unknown FrameTask mode {mode!r}; valid: {', '.join(self.MODES)}",
                               field="mode")
        self.frame, self.mode = frame, mode
        self._r0, self._r1 = self.MODES[mode]
        super().__init__(self._r1 - self._r0, weight, kp, kd, name=f"FrameTask({frame})")
        self.rotation_ref = np.eye(3)
        self.frame_id = -1

    def bind(self, model: pin.Model) -> None:
        """Look the frame up."""
        if not model.existFrame(self.frame):
            raise ProblemError(f"unknown frame {self.frame!r} for {self.name}", field="frame")
        self.frame_id = model.getFrameId(self.frame)
        super().bind(model)

    def set_placement(self, placement: pin.SE3) -> None:
        """Position and orientation reference from one placement."""
        self.rotation_ref[...] = placement.rotation
        if self._r0 == 0:
            self.reference[:3] = placement.translation

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """``getFrameJacobian`` and ``getFrameClassicalAcceleration``: world aligned for the
        position, local for the orientation (whose angular acceleration is the same)."""
        fid = self.frame_id
        k = 0
        if self._r0 == 0:
            self.jacobian[:3] = pin.getFrameJacobian(model, data, fid, _LWA)[:3]
            self.drift[:3] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
            k = 3
        if self._r1 == 6:
            self.jacobian[k:] = pin.getFrameJacobian(model, data, fid, _LOCAL)[3:]
            self.drift[k:] = pin.getFrameAcceleration(model, data, fid, _LOCAL).angular
        if self.kp > 0.0:  # the error only feeds the PD law (Pinocchio's calls cost here)
            oMf = data.oMf[fid]
            if k:
                np.subtract(oMf.translation, self.reference[:3], out=self.error[:3])
            if self._r1 == 6:
                self.error[k:] = pin.log3(self.rotation_ref.T @ oMf.rotation)
        if self.kd > 0.0:
            np.matmul(self.jacobian, v, out=self.rate)


    def attach(self, model: pin.Model, data: pin.Data, P: np.ndarray, q: np.ndarray) -> TaskCall:
        """An orientation task of a frame at its joint's origin (the identity placement, as
        a free flyer's own frame), without PD gains: one compiled call
        (:func:`formulations._kernels.wb_orientation_task`, its entry point) on views of
        ``data``; otherwise, or with ``kp`` or ``kd`` set, :meth:`compute` then the cost."""
        generic = super().attach(model, data, P, q)
        frame = model.frames[self.frame_id]
        M = frame.placement
        if (self.mode != "orientation" or not np.array_equal(M.rotation, np.eye(3))
                or M.translation.any()):
            return generic
        jid = frame.parentJoint
        joints = model.joints
        cols = np.array([k for j in model.supports[jid] if j > 0
                         for k in range(joints[j].idx_v, joints[j].idx_v + joints[j].nv)],
                        dtype=np.int64)
        oMi, oMf = data.oMi[jid], data.oMf[self.frame_id]
        J, rows = self.jacobian, self._rows
        args = (oMi.rotation, oMi.translation, data.J, data.a[jid].angular, cols,
                oMf.rotation, oMf.translation, rows, J, P, q)
        kernel = entry_point(_kernels.wb_orientation_task, *args)

        def call(qs: np.ndarray, vs: np.ndarray) -> None:
            if self.kp or self.kd or self.jacobian is not J or self._rows is not rows:
                return generic(qs, vs)
            kernel(*args)
            return None

        return call


class PostureTask(Task):
    """The actuated joints: ``e = q ominus q_ref`` on the joints, ``J = [0 I]``, no drift.

    Its cost is diagonal (:func:`formulations._kernels.wb_posture_cost`), not ``J'WJ``.

    Attributes:
        q_ref: (nq,) the reference configuration (its base part is ignored).
    """

    needs_all_terms = False

    def __init__(self, weight: float | np.ndarray = 1e-2, kp: float = 0.0, kd: float = 0.0,
                 q_ref: np.ndarray | None = None) -> None:
        self._w0, self._kp0, self._kd0 = weight, kp, kd
        self.q_ref = None if q_ref is None else np.asarray(q_ref, dtype=float).copy()
        super().__init__(1, 0.0, kp, kd, name="PostureTask")

    def bind(self, model: pin.Model) -> None:
        """Size the task to the model's joints."""
        Task.__init__(self, model.nv - 6, self._w0, self._kp0, self._kd0, name="PostureTask")
        super().bind(model)
        self.jacobian[:, 6:] = np.eye(model.nv - 6)
        if self.q_ref is None:
            self.q_ref = pin.neutral(model)
        self.q_ref = array("PostureTask q_ref", self.q_ref, (model.nq,)).copy()

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """The joint error by ``pinocchio.difference`` (joints of any kind; with ``kp > 0``)."""
        if self.kp > 0.0:
            self.error[:] = pin.difference(model, self.q_ref, q)[6:]
        self.rate[:] = v[6:]

    def add_cost(self, P: np.ndarray, q: np.ndarray) -> None:
        """Diagonal: ``W`` on the joints' block of ``P``, ``-W a*`` in ``q``."""
        _kernels.wb_posture_cost(self.weight, self.error, self.rate, self.velocity,
                                 self.acceleration, self.kp, self.kd, 6, P, q)

    def attach(self, model: pin.Model, data: pin.Data, P: np.ndarray, q: np.ndarray) -> TaskCall:
        """One compiled call (:func:`formulations._kernels.wb_posture_task`, its entry point;
        the error in it where every joint but the free-flyer is a vector space, else by
        ``pinocchio.difference`` first)."""
        vector = all(j.shortname() in _VECTOR_JOINTS for j in model.joints[2:])
        q_ref, rows = self.q_ref, self._rows
        args = (q_ref, rows, P, q)
        z = np.zeros(model.nq), np.zeros(model.nv)
        kernel = entry_point(_kernels.wb_posture_task, 0.0, 0.0, *z, vector, *args)
        generic = super().attach(model, data, P, q)

        def call(qs: np.ndarray, vs: np.ndarray) -> None:
            if self._rows is not rows or self.q_ref is not q_ref:  # bound again: by attribute
                return generic(qs, vs)
            if not vector and self.kp > 0.0:
                self.error[:] = pin.difference(model, self.q_ref, qs)[6:]
            kernel(self.kp, self.kd, qs, vs, vector, *args)
            return None

        return call


class MomentumTask(Task):
    """Centroidal momentum ``h = Ag v`` (Orin and Goswami): ``dh = Ag dv + dAg v``.

    A rate task: ``a* = dh_ref - kd (h - h_ref)`` (``kp`` acts on no position). ``part``
    picks ``"linear"`` [N s], ``"angular"`` [N m s] (about the CoM) or ``"both"``. The
    drift comes from ``computeCentroidalMomentumTimeVariation`` on the QP's data after its
    forward pass at ``dv = 0``.
    """

    PARTS = {"linear": (0, 3), "angular": (3, 6), "both": (0, 6)}

    def __init__(self, part: str = "angular", weight: float | np.ndarray = 1.0,
                 kd: float = 0.0) -> None:
        if part not in self.PARTS:
            raise ProblemError(f"unknown MomentumTask part {part!r}; valid: "
                               f"{', '.join(self.PARTS)}", field="part")
        self.part = part
        self._r0, self._r1 = self.PARTS[part]
        super().__init__(self._r1 - self._r0, weight, 0.0, kd, name=f"MomentumTask({part})")

    def compute(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> None:
        """``Ag`` and ``hg`` from ``computeAllTerms``; ``dAg v`` from Pinocchio."""
        r0, r1 = self._r0, self._r1
        dh = pin.computeCentroidalMomentumTimeVariation(model, data)
        self.jacobian[...] = data.Ag[r0:r1]
        self.rate[:] = data.hg.vector[r0:r1]
        self.drift[:] = dh.vector[r0:r1]
        self.error[:] = 0.0

    def attach(self, model: pin.Model, data: pin.Data, P: np.ndarray, q: np.ndarray) -> TaskCall:
        """Pinocchio's ``computeCentroidalMomentumTimeVariation``, then one compiled call
        (:func:`formulations._kernels.wb_momentum_task`, its entry point) on views of
        ``data.Ag``, ``data.hg`` and ``data.dhg``."""
        J, rows = self.jacobian, self._rows
        args = (data.Ag, data.hg.vector, data.dhg.vector, rows, J, P, q)
        kernel = entry_point(_kernels.wb_momentum_task, 0, 0, 0.0, 0.0, *args)
        generic = super().attach(model, data, P, q)
        moments = pin.computeCentroidalMomentumTimeVariation

        def call(qs: np.ndarray, vs: np.ndarray) -> None:
            if self.jacobian is not J or self._rows is not rows:  # bound again: by attribute
                return generic(qs, vs)
            moments(model, data)
            kernel(self._r0, self._r1, self.kp, self.kd, *args)
            return None

        return call
