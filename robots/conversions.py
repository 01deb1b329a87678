"""The map between a MuJoCo state (qpos, qvel) and a Pinocchio state (q, v) of the same robot.

Three conventions differ between the two libraries:

- joint order: Pinocchio orders joints depth first as its parser met them, MuJoCo in body
  order; the map pairs joints by name;
- quaternion order: MuJoCo's free joint stores ``w x y z``, Pinocchio's free flyer ``x y z w``;
- base linear velocity: MuJoCo's free-joint ``qvel[0:3]`` is the velocity of the body origin in
  the world frame, Pinocchio's ``v[0:3]`` is the same velocity in the body (local) frame. Both
  express the angular velocity in the body frame.

Only a free-flyer root and one-degree-of-freedom joints (hinge/revolute, slide/prismatic) are
mapped; anything else is refused by :meth:`StateMap.from_models`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from workbench.errors import ModelError

_MJ_TO_PIN_QUAT = np.array([1, 2, 3, 0])  # wxyz -> xyzw
_PIN_TO_MJ_QUAT = np.array([3, 0, 1, 2])  # xyzw -> wxyz


def _rotation_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (possibly unnormalised) MuJoCo quaternion ``w x y z``."""
    quat = np.asarray(quat_wxyz, dtype=float)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat / np.linalg.norm(quat))
    return mat.reshape(3, 3)


@dataclass(frozen=True)
class StateMap:
    """Index maps between MuJoCo ``qpos/qvel`` and Pinocchio ``q/v``.

    Attributes:
        floating: whether both models have a free root (MuJoCo free joint, Pinocchio free flyer)
            occupying ``qpos[0:7]``/``qvel[0:6]`` and ``q[0:7]``/``v[0:6]``.
        q_from_qpos: for each Pinocchio joint coordinate after the root, the ``qpos`` index.
        v_from_qvel: for each Pinocchio velocity coordinate after the root, the ``qvel`` index.
        nq: size of ``q`` and of ``qpos``.
        nv: size of ``v`` and of ``qvel``.
    """

    floating: bool
    q_from_qpos: np.ndarray
    v_from_qvel: np.ndarray
    nq: int
    nv: int
    _q_gather: np.ndarray = field(init=False, repr=False, compare=False)
    _v_gather: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # q = qpos[_q_gather], v = qvel[_v_gather] (the root's linear velocity then rotated)
        root_q = [0, 1, 2, 4, 5, 6, 3] if self.floating else []  # w x y z -> x y z w
        root_v = list(range(6)) if self.floating else []
        gather_q = np.array([*root_q, *self.q_from_qpos], dtype=np.intp)
        gather_v = np.array([*root_v, *self.v_from_qvel], dtype=np.intp)
        object.__setattr__(self, "_q_gather", gather_q)
        object.__setattr__(self, "_v_gather", gather_v)

    @classmethod
    def from_models(cls, model: pin.Model, mj_model: mujoco.MjModel, path: str) -> StateMap:
        """Pair the joints of the two models by name.

        Args:
            model: the Pinocchio model (free-flyer root if the robot floats).
            mj_model: the compiled MuJoCo model of the same description.
            path: the description's path, for error messages.

        Returns:
            The map.

        Raises:
            ModelError: if the models disagree on the root, on the joint names or on sizes, or a
                joint is neither the root nor a one-degree-of-freedom joint.
        """
        floating = model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
        mj_free = mj_model.njnt > 0 and mj_model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        if floating != mj_free:
            raise ModelError(
                f"Pinocchio root is {'free' if floating else 'fixed'} but MuJoCo's first joint "
                f"is {'free' if mj_free else 'not free'}",
                path=path,
            )
        if model.nq != mj_model.nq or model.nv != mj_model.nv:
            raise ModelError(
                f"sizes differ: Pinocchio nq={model.nq} nv={model.nv}, "
                f"MuJoCo nq={mj_model.nq} nv={mj_model.nv}",
                path=path,
            )
        first = 2 if floating else 1
        q_idx: list[int] = []
        v_idx: list[int] = []
        for jid in range(first, model.njoints):
            name = model.names[jid]
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise ModelError(
                    f"joint {name!r} is a {joint.shortname()}; only 1-DoF joints are mapped",
                    path=path,
                )
            mj_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise ModelError(f"joint {name!r} is in Pinocchio but not in MuJoCo", path=path)
            q_idx.append(int(mj_model.jnt_qposadr[mj_id]))
            v_idx.append(int(mj_model.jnt_dofadr[mj_id]))
        return cls(
            floating=floating,
            q_from_qpos=np.array(q_idx, dtype=int),
            v_from_qvel=np.array(v_idx, dtype=int),
            nq=model.nq,
            nv=model.nv,
        )

    @property
    def _q0(self) -> int:
        return 7 if self.floating else 0

    @property
    def _v0(self) -> int:
        return 6 if self.floating else 0

    def mj_to_pin(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert a MuJoCo state to Pinocchio's conventions.

        Args:
            qpos: MuJoCo positions, shape ``(nq,)``; the root quaternion ``w x y z``.
            qvel: MuJoCo velocities, shape ``(nv,)``; root linear velocity in the world frame.

        Returns:
            ``(q, v)``: the root quaternion ``x y z w``, root linear velocity in the base frame.
        """
        qpos = np.asarray(qpos, dtype=float)
        qvel = np.asarray(qvel, dtype=float)
        q = qpos[self._q_gather]
        v = qvel[self._v_gather]
        if self.floating:  # world -> base frame: the normalised quaternion's conjugate
            conj = np.empty(4)
            mujoco.mju_negQuat(conj, qpos[3:7])
            mujoco.mju_normalize4(conj)
            mujoco.mju_rotVecQuat(v[0:3], qvel[0:3], conj)
        return q, v

    @property
    def gathers(self) -> tuple[np.ndarray, np.ndarray]:
        """The indices of :meth:`mj_to_pin`'s ``q = qpos[gq]``, ``v = qvel[gv]`` (root first,
        its quaternion reordered; the root's linear velocity is then rotated)."""
        return self._q_gather, self._v_gather

    def reader(
        self, qpos: np.ndarray, qvel: np.ndarray
    ) -> Callable[[], tuple[np.ndarray, np.ndarray]]:
        """:meth:`mj_to_pin` of two fixed float64 buffers (MjData's ``qpos``, ``qvel``) as a
        function of no argument, their views bound once (the same operations: bit for bit;
        a control loop's reading of the plant a tick, a microsecond less).

        Raises:
            ModelError: the buffers are not float64 arrays of sizes ``nq`` and ``nv``.
        """
        if not (isinstance(qpos, np.ndarray) and isinstance(qvel, np.ndarray)
                and qpos.dtype == np.float64 and qvel.dtype == np.float64
                and qpos.shape == (self.nq,) and qvel.shape == (self.nv,)):
            raise ModelError(f"reader needs float64 qpos ({self.nq},) and qvel ({self.nv},) "
                             "arrays")
        gq, gv = self._q_gather, self._v_gather
        if not self.floating:
            return lambda: (qpos[gq], qvel[gv])
        quat, lin, empty = qpos[3:7], qvel[0:3], np.empty
        neg, unit, rotate = mujoco.mju_negQuat, mujoco.mju_normalize4, mujoco.mju_rotVecQuat

        def read() -> tuple[np.ndarray, np.ndarray]:
            q, v = qpos[gq], qvel[gv]
            conj = empty(4)
            neg(conj, quat)
            unit(conj)
            rotate(v[0:3], lin, conj)
            return q, v

        return read

    def pin_to_mj(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert a Pinocchio state to MuJoCo's conventions; the inverse of :meth:`mj_to_pin`.

        Args:
            q: Pinocchio configuration, shape ``(nq,)``; the root quaternion ``x y z w``.
            v: Pinocchio velocity, shape ``(nv,)``; root linear velocity in the base frame.

        Returns:
            ``(qpos, qvel)`` in MuJoCo's conventions.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        qpos = np.empty(self.nq)
        qvel = np.empty(self.nv)
        if self.floating:
            qpos[0:3] = q[0:3]
            qpos[3:7] = q[3:7][_PIN_TO_MJ_QUAT]
            qvel[0:3] = _rotation_wxyz(qpos[3:7]) @ v[0:3]
            qvel[3:6] = v[3:6]
        qpos[self.q_from_qpos] = q[self._q0 :]
        qvel[self.v_from_qvel] = v[self._v0 :]
        return qpos, qvel

    def qacc_to_pin(self, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> np.ndarray:
        """Convert a MuJoCo acceleration to Pinocchio's ``a = dv/dt``.

        With ``v = T(q) qvel``, ``a = T qacc + dT/dt qvel``; for the root, ``dT/dt qvel`` is
        ``-omega x v_linear`` (both in the base frame). Hence MuJoCo's bias force ``qfrc_bias``
        (``qacc = 0``) is ``T.T @ rnea(q, v, qacc_to_pin(qpos, qvel, 0))``, not ``T.T @ nle``.

        Args:
            qpos: MuJoCo positions.
            qvel: MuJoCo velocities.
            qacc: MuJoCo accelerations (free-joint linear part in the world frame).

        Returns:
            ``a``, shape ``(nv,)``.
        """
        qvel = np.asarray(qvel, dtype=float)
        a = self.velocity_map(qpos) @ np.asarray(qacc, dtype=float)
        if self.floating:
            _, v = self.mj_to_pin(qpos, qvel)
            a[0:3] -= np.cross(v[3:6], v[0:3])
        return a

    def velocity_map(self, qpos: np.ndarray) -> np.ndarray:
        """The matrix ``T`` with ``v = T @ qvel`` at the configuration ``qpos``.

        Quantities transform with it as: Jacobians ``J_mj = J_pin @ T``, mass matrices
        ``M_mj = T.T @ M_pin @ T``, generalised forces ``f_mj = T.T @ f_pin``.

        Args:
            qpos: MuJoCo positions, shape ``(nq,)``.

        Returns:
            ``T``, shape ``(nv, nv)``: a permutation, with the base rotation's transpose in the
            root's linear block.
        """
        t = np.zeros((self.nv, self.nv))
        if self.floating:
            t[0:3, 0:3] = _rotation_wxyz(np.asarray(qpos, dtype=float)[3:7]).T
            t[3:6, 3:6] = np.eye(3)
        t[np.arange(self._v0, self.nv), self.v_from_qvel] = 1.0
        return t
