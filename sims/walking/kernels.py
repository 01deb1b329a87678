"""The walking controller's per-tick task accelerations in one compiled call (numba).

:meth:`sims.walking.controller.WalkingQP.solve` wrote its CoM, base-orientation, posture
and contact targets with about fifteen Pinocchio and numpy calls a tick (40-50 us in the
loop, where each call meets cold caches). :func:`task_accelerations` does the same
arithmetic in the same order, bit for bit: the base rotation from the quaternion as
Eigen's ``toRotationMatrix``, its error as Pinocchio's ``log3`` (:func:`log3`), the
posture error as Pinocchio's ``difference`` for one-dof joints (``q1 - q0``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = float(np.finfo(float).eps)
_PREC = _EPS ** (1.0 / 3.0)
"""Pinocchio's ``TaylorSeriesExpansion<double>::precision<2>()``: ``eps^(1/3)``."""
_MINVAL = 1e-15
"""MuJoCo's ``mjMINVAL``."""


@njit(cache=True)
def log3(R: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover - numba
    """Pinocchio's ``log3`` of rotation ``R`` (3, 3) into ``out`` (3,), its operations in its
    order (``pinocchio/src/spatial/log.hxx``: renormalised columns, ``acos`` or its
    expansion near the identity, ``theta / sin(theta)`` or its series).

    Returns False (``out`` untouched) for an angle within ``eps^(1/3)`` of pi, the branch
    not ported: then call ``pinocchio.log3``.
    """
    n0 = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0] + R[2, 0] * R[2, 0])
    n1 = math.sqrt(R[0, 1] * R[0, 1] + R[1, 1] * R[1, 1] + R[2, 1] * R[2, 1])
    a0, a1, a2 = R[0, 0] / n0, R[1, 0] / n0, R[2, 0] / n0
    b0, b1, b2 = R[0, 1] / n1, R[1, 1] / n1, R[2, 1] / n1
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0  # col 2 = col 0 x col 1
    a0, a1, a2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0  # col 0 = col 1 x col 2
    tr = a0 + (b1 + c2)  # (Eigen's unrolled sum: first, then the other two)
    cos_value = (tr - 1.0) / 2.0
    if not cos_value >= -1.0 + _PREC:
        return False
    expansion = math.sqrt(2.0 * (1.0 - cos_value) + _EPS * _EPS)
    theta = math.acos(cos_value) if tr <= 3.0 - _PREC else expansion
    w0, w1, w2 = 0.5 * (b2 - c1), 0.5 * (c0 - a2), 0.5 * (a1 - b0)  # unSkew
    nsq = w0 * w0 + w1 * w1 + w2 * w2
    if theta >= _PREC:
        t = theta / math.sin(theta)
    else:
        t = 1.0 + nsq / 6.0 + nsq * nsq * 3.0 / 40.0
    out[0], out[1], out[2] = t * w0, t * w1, t * w2
    return True


@njit(cache=True)
def quaternion_transpose(q: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """The transpose of the rotation of the free flyer's quaternion ``q[3:7]`` (x, y, z, w)
    into ``out`` (3, 3): Eigen's ``toRotationMatrix``, transposed."""
    x, y, z, w = q[3], q[4], q[5], q[6]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    out[0, 0] = 1.0 - (tyy + tzz)
    out[1, 0] = txy - twz
    out[2, 0] = txz + twy
    out[0, 1] = txy + twz
    out[1, 1] = 1.0 - (txx + tzz)
    out[2, 1] = tyz - twx
    out[0, 2] = txz - twy
    out[1, 2] = tyz + twx
    out[2, 2] = 1.0 - (txx + tyy)


@njit(cache=True)
def task_accelerations(
    com: np.ndarray, vcom: np.ndarray, ref: np.ndarray, zc: float, q: np.ndarray,
    v: np.ndarray, q_stand: np.ndarray, Re: np.ndarray, level: bool, gains: np.ndarray,
    acc_com: np.ndarray, acc_base: np.ndarray, acc_post: np.ndarray,
    targets: np.ndarray, stance: np.ndarray,
) -> bool:  # pragma: no cover - numba
    """The tasks' accelerations of :meth:`sims.walking.controller.WalkingQP.solve` (PD laws).

    Args:
        com, vcom: (3,) the CoM and its velocity; ``ref`` (2, 3) the planned ``(c, cd, cdd)``
            of x and y; ``zc`` the height held.
        q, v, q_stand: configuration, velocity, posture target (one-dof joints after the
            free flyer).
        Re: (3, 3) the base's rotation error; with ``level``, written here as the transpose
            of ``q``'s rotation, else given (``R' R_target``).
        gains: (6,) ``kp, kd`` of the CoM, the orientation and the posture.
        acc_com, acc_base, acc_post: the tasks' accelerations, written.
        targets: (n_contacts, k) the contacts' slack targets; the rows of ``stance`` zeroed.

    Returns:
        False where :func:`log3` does not cover ``Re`` (``acc_base`` untouched).
    """
    kp, kd = gains[0], gains[1]
    acc_com[0] = ref[0, 2] + kp * (ref[0, 0] - com[0]) + kd * (ref[0, 1] - vcom[0])
    acc_com[1] = ref[1, 2] + kp * (ref[1, 0] - com[1]) + kd * (ref[1, 1] - vcom[1])
    acc_com[2] = kp * (zc - com[2]) - kd * vcom[2]
    if level:
        quaternion_transpose(q, Re)
    e = np.empty(3)
    ok = log3(Re, e)
    if ok:
        kp, kd = gains[2], gains[3]
        for i in range(3):
            acc_base[i] = kp * e[i] - kd * v[3 + i]
    kp, kd = gains[4], gains[5]
    for i in range(acc_post.shape[0]):
        acc_post[i] = (q_stand[7 + i] - q[7 + i]) * kp
        acc_post[i] = acc_post[i] - kd * v[6 + i]
    for i in range(stance.shape[0]):
        if stance[i]:
            targets[i, :] = 0.0
    return ok


@njit(cache=True)
def _rotate(R: np.ndarray, x0: float, x1: float, x2: float, out: np.ndarray) -> None:
    """``out = R x`` as Eigen sums a fixed 3 x 3 product on SSE2 (``pinocchio`` as built):
    rows 0 and 1 as a packet, ``(a0 + a1) + a2``, row 2 alone, ``a0 + (a1 + a2)``."""
    out[0] = (R[0, 0] * x0 + R[0, 1] * x1) + R[0, 2] * x2
    out[1] = (R[1, 0] * x0 + R[1, 1] * x1) + R[1, 2] * x2
    out[2] = R[2, 0] * x0 + (R[2, 1] * x1 + R[2, 2] * x2)


@njit(cache=True)
def corner_targets(
    R: np.ndarray, t: np.ndarray, v_lin: np.ndarray, v_ang: np.ndarray, placements: np.ndarray,
    offsets: np.ndarray, p: np.ndarray, pv: np.ndarray, pa: np.ndarray, kp: float, kd: float,
    targets: np.ndarray,
) -> None:  # pragma: no cover - numba
    """The swing corners' PD targets ``pa + kp (p + offset - pos) + kd (pv - vel)`` into
    ``targets`` (4, 3).

    ``pos`` and ``vel`` (world-aligned) of each corner from its parent joint's placement
    ``(R, t)`` and velocity ``(v_lin, v_ang)`` (local) and the corner's offset
    ``placements[i]`` in the joint frame: Pinocchio's ``updateFramePlacement``
    (``t + R p``) and ``getFrameVelocity(LOCAL_WORLD_ALIGNED)`` (``R (v + w x p)``), bit
    for bit.
    """
    pos, vel = np.empty(3), np.empty(3)
    for i in range(4):
        x0, x1, x2 = placements[i, 0], placements[i, 1], placements[i, 2]
        _rotate(R, x0, x1, x2, pos)
        for j in range(3):
            pos[j] = t[j] + pos[j]
        w0, w1, w2 = v_ang[0], v_ang[1], v_ang[2]
        _rotate(R, v_lin[0] + (w1 * x2 - w2 * x1), v_lin[1] + (w2 * x0 - w0 * x2),
                v_lin[2] + (w0 * x1 - w1 * x0), vel)
        for j in range(3):
            targets[i, j] = (pa[j] + kp * ((p[j] + offsets[i, j]) - pos[j])
                             + kd * (pv[j] - vel[j]))


@njit(cache=True)
def mj_to_pin_floating(qpos: np.ndarray, qvel: np.ndarray, gather_q: np.ndarray,
                       gather_v: np.ndarray, q: np.ndarray, v: np.ndarray
                       ) -> None:  # pragma: no cover - numba
    """:meth:`robots.StateMap.mj_to_pin` of a free-flyer robot in one call, bit for bit:
    ``q = qpos[gather_q]``, ``v = qvel[gather_v]``, then the root's linear velocity into
    its frame by the normalised conjugate of its quaternion, MuJoCo's ``mju_negQuat``,
    ``mju_normalize4`` and ``mju_rotVecQuat`` in their order (``engine_util_blas.c``,
    ``engine_util_spatial.c``: pairwise norm, no scaling within ``mjMINVAL`` of 1)."""
    for i in range(gather_q.shape[0]):
        q[i] = qpos[gather_q[i]]
    for i in range(gather_v.shape[0]):
        v[i] = qvel[gather_v[i]]
    c0, c1, c2, c3 = qpos[3], -qpos[4], -qpos[5], -qpos[6]
    norm = math.sqrt((c0 * c0 + c1 * c1) + (c2 * c2 + c3 * c3))
    if norm < _MINVAL:
        c0, c1, c2, c3 = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1.0) > _MINVAL:
        inv = 1.0 / norm
        c0, c1, c2, c3 = c0 * inv, c1 * inv, c2 * inv, c3 * inv
    x0, x1, x2 = qvel[0], qvel[1], qvel[2]
    if x0 == 0.0 and x1 == 0.0 and x2 == 0.0:
        v[0], v[1], v[2] = 0.0, 0.0, 0.0
    elif c0 == 1.0 and c1 == 0.0 and c2 == 0.0 and c3 == 0.0:
        v[0], v[1], v[2] = x0, x1, x2
    else:
        t0 = c0 * x0 + c2 * x2 - c3 * x1
        t1 = c0 * x1 + c3 * x0 - c1 * x2
        t2 = c0 * x2 + c1 * x1 - c2 * x0
        v[0] = x0 + 2.0 * (c2 * t2 - c3 * t1)
        v[1] = x1 + 2.0 * (c3 * t0 - c1 * t2)
        v[2] = x2 + 2.0 * (c1 * t1 - c2 * t0)


@njit(cache=True)
def damped_torques(tau: np.ndarray, damping: np.ndarray, v: np.ndarray, out: np.ndarray,
                   kept: np.ndarray) -> None:  # pragma: no cover - numba
    """``tau + damping * v[6:]`` (the joints' viscous damping added to the QP's torques,
    numpy's operations) into ``out`` and ``kept``."""
    for i in range(tau.shape[0]):
        x = tau[i] + damping[i] * v[6 + i]
        out[i] = x
        kept[i] = x
