"""Compiled per-tick arithmetic of the quadruped scenarios (numba, cached).

The quadruped's control tick is mostly small-vector arithmetic (3-vectors, 3 x 3 leg
Jacobians, a 6 x 6 least-squares system): in numpy each of these operations costs a
microsecond of call overhead for nanoseconds of work. These kernels do that arithmetic
in one call each, on preallocated arrays, with the same formulas (and where it matters
the same operation order) as the library calls they replace, so that the numbers agree
to rounding:

- :func:`quat_from_matrix`: Eigen's rotation-matrix-to-quaternion (what
  ``pin.Quaternion(R)`` does);
- :func:`ik_step`: one Newton step of every leg's inverse kinematics from Pinocchio's
  world-frame joint Jacobians (``data.J``) and the foot positions, and optionally the
  desired velocities;
- :func:`tasks`: the whole-body QP's task accelerations (CoM, trunk orientation through
  ``log3``, posture, swing feet) and the robust term's errors;
- :func:`regressor_y`: ``Y = Y_a - J_a' J_b (J_b' J_b)^-1 Y_b`` of
  :meth:`sims.quadruped.controller.QuadrupedController.regressor`;
- :func:`robust_torque`: (10)-(11) or (24)-(25) of 000_98b9b23efc42d050.txt and the
  clipped torque;
- :func:`mj_state`: MuJoCo ``(qpos, qvel)`` to Pinocchio ``(q, v)`` (as
  :meth:`robots.StateMap.mj_to_pin`);
- :func:`foot_contacts`: per foot, the plant's contact normal force, friction-pyramid
  use and slip speed (as ``mj_contactForce`` and ``mj_objectVelocity`` give them);
- :func:`support_margin`: :func:`sims.quadruped.gait.support_margin` on the feet a
  mask selects.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

LOG3_NEAR_PI = -1
"""Status of :func:`tasks`: the orientation error is near pi, use ``pin.log3`` instead."""


@njit(cache=True)
def quat_from_matrix(R: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """``out`` (4,) = the quaternion ``x y z w`` of the rotation ``R`` (Eigen's algorithm)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        out[3] = 0.5 * t
        t = 0.5 / t
        out[0] = (R[2, 1] - R[1, 2]) * t
        out[1] = (R[0, 2] - R[2, 0]) * t
        out[2] = (R[1, 0] - R[0, 1]) * t
    else:
        i = 0
        if R[1, 1] > R[0, 0]:
            i = 1
        if R[2, 2] > R[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = math.sqrt(R[i, i] - R[j, j] - R[k, k] + 1.0)
        out[i] = 0.5 * t
        t = 0.5 / t
        out[3] = (R[k, j] - R[j, k]) * t
        out[j] = (R[j, i] + R[i, j]) * t
        out[k] = (R[k, i] + R[i, k]) * t


@njit(cache=True)
def _quat_matrix(x: float, y: float, z: float, w: float, R: np.ndarray) -> None:  # pragma: no cover
    """``R`` = Eigen's ``Quaternion(w, x, y, z).toRotationMatrix()`` (not normalised)."""
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R[0, 0] = 1.0 - (tyy + tzz)
    R[0, 1] = txy - twz
    R[0, 2] = txz + twy
    R[1, 0] = txy + twz
    R[1, 1] = 1.0 - (txx + tzz)
    R[1, 2] = tyz - twx
    R[2, 0] = txz - twy
    R[2, 1] = tyz + twx
    R[2, 2] = 1.0 - (txx + tyy)


@njit(cache=True)
def _solve3(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover - numba
    """``x = A^-1 b`` for a 3 x 3 ``A`` (Gaussian elimination with partial pivoting)."""
    m = np.empty((3, 4))
    for r in range(3):
        for c in range(3):
            m[r, c] = A[r, c]
        m[r, 3] = b[r]
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(m[r, c]) > abs(m[p, c]):
                p = r
        if p != c:
            for k in range(4):
                m[c, k], m[p, k] = m[p, k], m[c, k]
        inv = 1.0 / m[c, c]
        for r in range(c + 1, 3):
            f = m[r, c] * inv
            for k in range(c + 1, 4):
                m[r, k] -= f * m[c, k]
    for r in range(2, -1, -1):
        s = m[r, 3]
        for k in range(r + 1, 3):
            s -= m[r, k] * x[k]
        x[r] = s / m[r, r]


@njit(cache=True)
def ik_step(
    q: np.ndarray, feet_ref: np.ndarray, feet: np.ndarray, J: np.ndarray, legs: np.ndarray,
    Jl: np.ndarray, Jb: np.ndarray, err: np.ndarray,
) -> None:  # pragma: no cover - numba
    """One Newton step of every leg's IK: ``q[legs + 1] += Jl^-1 (feet_ref - feet)``.

    Args:
        q: configuration (nq,), the legs' joints updated in place.
        feet_ref: foot targets (nc, 3) [m].
        feet: foot positions at ``q`` (nc, 3) [m].
        J: Pinocchio's world-frame joint Jacobians ``data.J`` (6, nv) at ``q``.
        legs: velocity indices of each leg's joints (nc, 3).
        Jl: out, each foot's linear LOCAL_WORLD_ALIGNED Jacobian on its leg (nc, 3, 3).
        Jb: out, the same on the base (nc, 3, 6).
        err: work (nc, 3).
    """
    nc = legs.shape[0]
    dq = np.empty(3)
    for i in range(nc):
        px, py, pz = feet[i, 0], feet[i, 1], feet[i, 2]
        for r in range(3):
            err[i, r] = feet_ref[i, r] - feet[i, r]
        for c in range(9):
            col = c if c < 6 else legs[i, c - 6]
            # linear velocity of the foot: v - p x w (Pinocchio's frame Jacobian shift)
            wx, wy, wz = J[3, col], J[4, col], J[5, col]
            lx = J[0, col] - (py * wz - pz * wy)
            ly = J[1, col] - (pz * wx - px * wz)
            lz = J[2, col] - (px * wy - py * wx)
            if c < 6:
                Jb[i, 0, c], Jb[i, 1, c], Jb[i, 2, c] = lx, ly, lz
            else:
                Jl[i, 0, c - 6], Jl[i, 1, c - 6], Jl[i, 2, c - 6] = lx, ly, lz
        _solve3(Jl[i], err[i], dq)
        for r in range(3):
            q[legs[i, r] + 1] += dq[r]


@njit(cache=True)
def desired_velocity(
    R: np.ndarray, rpy: np.ndarray, rpy_rate: np.ndarray, base_vel: np.ndarray,
    feet_vel: np.ndarray, Jl: np.ndarray, Jb: np.ndarray, legs: np.ndarray, v: np.ndarray,
    err: np.ndarray,
) -> None:  # pragma: no cover - numba
    """``v_d``: the trunk's twist (base frame) and the legs' ``Jl^-1 (feet_vel - Jb v_b)``."""
    p, y = rpy[1], rpy[2]
    cy, sy, cp, sp = math.cos(y), math.sin(y), math.cos(p), math.sin(p)
    r0, r1, r2 = rpy_rate[0], rpy_rate[1], rpy_rate[2]
    om0 = cy * cp * r0 + -sy * r1 + 0.0 * r2
    om1 = sy * cp * r0 + cy * r1 + 0.0 * r2
    om2 = -sp * r0 + 0.0 * r1 + 1.0 * r2
    for k in range(3):
        v[k] = R[0, k] * base_vel[0] + R[1, k] * base_vel[1] + R[2, k] * base_vel[2]
        v[3 + k] = R[0, k] * om0 + R[1, k] * om1 + R[2, k] * om2
    nc = legs.shape[0]
    dv = np.empty(3)
    for i in range(nc):
        for r in range(3):
            s = 0.0
            for c in range(6):
                s += Jb[i, r, c] * v[c]
            err[i, r] = feet_vel[i, r] - s
        _solve3(Jl[i], err[i], dv)
        for r in range(3):
            v[legs[i, r]] = dv[r]


_EPS = float(np.finfo(float).eps)
_LOG3_PREC = _EPS ** (1.0 / 3.0)  # Pinocchio's TaylorSeriesExpansion precision<2>


@njit(cache=True)
def _log3(M: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover - numba
    """``out = log3(M)`` as Pinocchio 3/4 computes it (renormalised ``M``), away from pi;
    False where ``cos(theta) < -1 + prec`` (Pinocchio's singular branch)."""
    eps, prec = _EPS, _LOG3_PREC
    # renormalize_rotation_matrix: c0, c1 normalised, c2 = c0 x c1, c0 = c1 x c2
    n0 = math.sqrt(M[0, 0] * M[0, 0] + M[1, 0] * M[1, 0] + M[2, 0] * M[2, 0])
    n1 = math.sqrt(M[0, 1] * M[0, 1] + M[1, 1] * M[1, 1] + M[2, 1] * M[2, 1])
    a0, a1, a2 = M[0, 0] / n0, M[1, 0] / n0, M[2, 0] / n0
    b0, b1, b2 = M[0, 1] / n1, M[1, 1] / n1, M[2, 1] / n1
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    a0, a1, a2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
    tr = a0 + b1 + c2
    cos_value = (tr - 1.0) / 2.0
    if cos_value < -1.0 + prec:
        return False
    acos_expansion = math.sqrt(2.0 * (1.0 - cos_value) + eps * eps)
    if tr <= 3.0 - prec:
        theta = math.acos(cos_value) if tr >= -1.0 + prec else math.pi - acos_expansion
    else:
        theta = acos_expansion
    # unSkew of the renormalised matrix (columns a, b, c)
    s0 = 0.5 * (b2 - c1)
    s1 = 0.5 * (c0 - a2)
    s2 = 0.5 * (a1 - b0)
    n2 = s0 * s0 + s1 * s1 + s2 * s2
    if theta >= prec:
        t = theta / math.sin(theta)
    else:
        t = 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
    out[0] = t * s0
    out[1] = t * s1
    out[2] = t * s2
    return True


@njit(cache=True)
def tasks(
    q: np.ndarray, v: np.ndarray, qd: np.ndarray, vd: np.ndarray, com_d: np.ndarray,
    vcom_d: np.ndarray, com: np.ndarray, vcom: np.ndarray, prev: np.ndarray, gains: np.ndarray,
    feet_ref: np.ndarray, feet_vel: np.ndarray, feet_acc: np.ndarray, stance: np.ndarray,
    swing_pos: np.ndarray, swing_vel: np.ndarray,
    a_com: np.ndarray, a_ori: np.ndarray, a_post: np.ndarray, swing: np.ndarray,
    errs: np.ndarray,
) -> int:  # pragma: no cover - numba
    """The task accelerations of the whole-body QP and the joint errors.

    Args:
        q, v: measured state (Pinocchio).
        qd, vd: desired state.
        com_d, vcom_d: CoM and its velocity at the desired state.
        com, vcom: at the measured state.
        prev: the last tick's ``(vd[6:], vcom_d, vd[3:6])`` (na + 6,) and a flag (set
            after the first tick) at its end; updated in place.
        gains: ``(kp_body, kd_body, kp_swing, kd_swing, kp_joint, kd_joint, Lambda, dt)``.
        feet_ref, feet_vel, feet_acc, stance: the plan's feet.
        swing_pos, swing_vel: measured positions and velocities of the swing feet (rows of
            stance feet are not read).
        a_com, a_ori, a_post, swing: out, the tasks.
        errs: out (4, na): ``e = qd - q``, ``e_dot``, the desired joint acceleration
            ``acc_j`` (backward difference), ``r = e_dot + Lambda e``.

    Returns:
        0, or :data:`LOG3_NEAR_PI` when ``a_ori`` lacks its ``log3`` term (``kp_body``
        times ``log3(R' Rd)`` is then for the caller to add).
    """
    na = qd.shape[0] - 7
    kp_b, kd_b, kp_s, kd_s = gains[0], gains[1], gains[2], gains[3]
    kp_j, kd_j, lam, dt = gains[4], gains[5], gains[6], gains[7]
    first = prev[na + 6] == 0.0
    # desired accelerations by backward differences (zero on the first tick)
    for k in range(3):
        if first:
            a_com[k] = 0.0
            a_ori[k] = 0.0
        else:
            a_com[k] = (vcom_d[k] - prev[na + k]) / dt
            a_ori[k] = (vd[3 + k] - prev[na + 3 + k]) / dt
    for j in range(na):
        errs[2, j] = 0.0 if first else (vd[6 + j] - prev[j]) / dt
        prev[j] = vd[6 + j]
    for k in range(3):
        prev[na + k] = vcom_d[k]
        prev[na + 3 + k] = vd[3 + k]
    prev[na + 6] = 1.0
    for k in range(3):
        a_com[k] = a_com[k] + kp_b * (com_d[k] - com[k]) + kd_b * (vcom_d[k] - vcom[k])
    R = np.empty((3, 3))
    Rd = np.empty((3, 3))
    _quat_matrix(q[3], q[4], q[5], q[6], R)
    _quat_matrix(qd[3], qd[4], qd[5], qd[6], Rd)
    M = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            M[r, c] = R[0, r] * Rd[0, c] + R[1, r] * Rd[1, c] + R[2, r] * Rd[2, c]
    w = np.empty(3)
    for r in range(3):
        w[r] = Rd[r, 0] * vd[3] + Rd[r, 1] * vd[4] + Rd[r, 2] * vd[5]
    lg = np.zeros(3)
    status = 0 if _log3(M, lg) else LOG3_NEAR_PI
    for k in range(3):
        rw = R[0, k] * w[0] + R[1, k] * w[1] + R[2, k] * w[2]
        a_ori[k] = a_ori[k] + kp_b * lg[k] + kd_b * (rw - v[3 + k])
    for j in range(na):
        e = qd[7 + j] - q[7 + j]
        ed = vd[6 + j] - v[6 + j]
        errs[0, j] = e
        errs[1, j] = ed
        a_post[j] = errs[2, j] + kp_j * e + kd_j * ed
        errs[3, j] = ed + lam * e
    for i in range(stance.shape[0]):
        for k in range(3):
            if stance[i]:
                swing[i, k] = 0.0
            else:
                swing[i, k] = (
                    feet_acc[i, k] + kp_s * (feet_ref[i, k] - swing_pos[i, k])
                    + kd_s * (feet_vel[i, k] - swing_vel[i, k])
                )
    return status


@njit(cache=True)
def regressor_y(
    Yf: np.ndarray, scale: np.ndarray, Jc: np.ndarray, stance: np.ndarray, Y: np.ndarray
) -> None:  # pragma: no cover - numba
    """``Y`` (na, m) = the joint rows of ``Yf diag(scale)`` minus the trunk rows carried by
    the stance feet, ``Ja' Jb (Jb' Jb + 1e-9 I)^-1 Yb`` (just the joint rows with fewer than
    three stance feet).

    Args:
        Yf: Pinocchio's joint torque regressor (nv, m).
        scale: parameter scaling (m,).
        Jc: each contact's linear LOCAL_WORLD_ALIGNED Jacobian (nc, 3, nv).
        stance: (nc,) bool.
        Y: out (nv - 6, m).
    """
    nv, m = Yf.shape
    na = nv - 6
    for i in range(na):
        for j in range(m):
            Y[i, j] = Yf[6 + i, j] * scale[j]
    n_down = 0
    for s in stance:
        if s:
            n_down += 1
    if n_down < 3:
        return
    # N = Jb' Jb + 1e-9 I (6 x 6), B = Jb' Ja (6 x na), over the stance rows
    N = np.zeros((6, 6))
    B = np.zeros((6, na))
    for i in range(stance.shape[0]):
        if not stance[i]:
            continue
        for r in range(3):
            for a in range(6):
                ja = Jc[i, r, a]
                for b in range(6):
                    N[a, b] += ja * Jc[i, r, b]
                for b in range(na):
                    B[a, b] += ja * Jc[i, r, 6 + b]
    for a in range(6):
        N[a, a] += 1e-9
    # Cholesky N = L L', then X = N^-1 B (6 x na): T = X'
    L = np.zeros((6, 6))
    for a in range(6):
        for b in range(a + 1):
            s = N[a, b]
            for k in range(b):
                s -= L[a, k] * L[b, k]
            L[a, b] = math.sqrt(s) if a == b else s / L[b, b]
    X = B.copy()
    for c in range(na):
        for a in range(6):
            s = X[a, c]
            for k in range(a):
                s -= L[a, k] * X[k, c]
            X[a, c] = s / L[a, a]
        for a in range(5, -1, -1):
            s = X[a, c]
            for k in range(a + 1, 6):
                s -= L[k, a] * X[k, c]
            X[a, c] = s / L[a, a]
    Yb = np.empty((6, m))
    for a in range(6):
        for j in range(m):
            Yb[a, j] = Yf[a, j] * scale[j]
    for i in range(na):
        for a in range(6):
            t = X[a, i]
            for j in range(m):
                Y[i, j] -= t * Yb[a, j]


@njit(cache=True)
def robust_torque(
    Y: np.ndarray, r: np.ndarray, rho: float, w: np.ndarray, qj: np.ndarray, vj: np.ndarray,
    eps: float, delta: float, continuous: bool, tau0: np.ndarray, limits: np.ndarray,
    u_rho: np.ndarray, u_d: np.ndarray, tau: np.ndarray,
) -> None:  # pragma: no cover - numba
    """The robust terms, (24)-(25) (``continuous``) or (10)-(11), and ``tau`` clipped.

    ``u_rho = rho Y Y'r / max(|Y'r|, eps)``, ``u_d = w'Q r / max(|r|, delta)`` with
    ``Q = (1, |q_j|, |v_j|)`` (:func:`formulations.laws.robust_terms.boundary_layer_terms`);
    the discontinuous law divides by the norms alone (zero where they are).
    """
    n, m = Y.shape
    Ytr = np.zeros(m)
    for i in range(n):
        ri = r[i]
        for j in range(m):
            Ytr[j] += Y[i, j] * ri
    nY = 0.0
    for j in range(m):
        nY += Ytr[j] * Ytr[j]
    nY = math.sqrt(nY)
    nr = 0.0
    for i in range(n):
        nr += r[i] * r[i]
    nr = math.sqrt(nr)
    nq = 0.0
    for x in qj:
        nq += x * x
    nvj = 0.0
    for x in vj:
        nvj += x * x
    wq = w[0] * 1.0 + w[1] * math.sqrt(nq) + w[2] * math.sqrt(nvj)
    den_y = max(nY, eps) if continuous else nY
    den_r = max(nr, delta) if continuous else nr
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += Y[i, j] * Ytr[j]
        u_rho[i] = rho * s / den_y if den_y > 0.0 else 0.0
        u_d[i] = wq * r[i] / den_r if den_r > 0.0 else 0.0
        t = tau0[i] + u_rho[i] + u_d[i]
        tau[i] = min(max(t, -limits[i]), limits[i])


@njit(cache=True)
def clip_torque(
    tau0: np.ndarray, u_rho: np.ndarray, u_d: np.ndarray, limits: np.ndarray, tau: np.ndarray
) -> None:  # pragma: no cover - numba
    """``tau = clip(tau0 + u_rho + u_d, -limits, limits)``."""
    for i in range(tau.shape[0]):
        tau[i] = min(max(tau0[i] + u_rho[i] + u_d[i], -limits[i]), limits[i])


@njit(cache=True)
def mj_state(
    qpos: np.ndarray, qvel: np.ndarray, q_idx: np.ndarray, v_idx: np.ndarray, q: np.ndarray,
    v: np.ndarray,
) -> None:  # pragma: no cover - numba
    """Floating-base MuJoCo ``(qpos, qvel)`` to Pinocchio ``(q, v)`` in place.

    The root quaternion ``w x y z`` -> ``x y z w``, the root linear velocity to the base
    frame (``R(quat / |quat|)' v``, ``R`` as ``mju_quat2Mat``); joints by index maps.
    """
    for k in range(3):
        q[k] = qpos[k]
    qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    q[3], q[4], q[5], q[6] = qx, qy, qz, qw
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    a, b, c, d = qw / n, qx / n, qy / n, qz / n
    R = np.empty((3, 3))
    if a == 1.0 and b == 0.0 and c == 0.0 and d == 0.0:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
    else:
        q00, q01, q02, q03 = a * a, a * b, a * c, a * d
        q11, q12, q13 = b * b, b * c, b * d
        q22, q23, q33 = c * c, c * d, d * d
        R[0, 0] = q00 + q11 - q22 - q33
        R[1, 1] = q00 - q11 + q22 - q33
        R[2, 2] = q00 - q11 - q22 + q33
        R[0, 1] = 2.0 * (q12 - q03)
        R[0, 2] = 2.0 * (q13 + q02)
        R[1, 0] = 2.0 * (q12 + q03)
        R[1, 2] = 2.0 * (q23 - q01)
        R[2, 0] = 2.0 * (q13 - q02)
        R[2, 1] = 2.0 * (q23 + q01)
    for k in range(3):
        v[k] = R[0, k] * qvel[0] + R[1, k] * qvel[1] + R[2, k] * qvel[2]
        v[3 + k] = qvel[3 + k]
    for i in range(q_idx.shape[0]):
        q[7 + i] = qpos[q_idx[i]]
    for i in range(v_idx.shape[0]):
        v[6 + i] = qvel[v_idx[i]]


@njit(cache=True)
def foot_contacts(
    geom: np.ndarray, efc_address: np.ndarray, dim: np.ndarray, frame: np.ndarray,
    pos: np.ndarray, efc_force: np.ndarray, forces: np.ndarray, elliptic: bool,
    leg_of: np.ndarray, foot_geoms: np.ndarray, geom_body: np.ndarray, body_root: np.ndarray,
    cvel: np.ndarray, subtree_com: np.ndarray, geom_xpos: np.ndarray, mu: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - numba
    """Per foot: normal force [N], pyramid use, slip speed [m/s] (see
    :meth:`sims.quadruped.scenarios.QuadrupedScenario.foot_contacts`) into ``out`` (3, nc).

    The contact force in the contact frame is ``efc_force`` at the contact's address
    (elliptic cones, as ``mj_contactForce``), or the rows of ``forces`` (ncon, 6) the
    caller filled with ``mj_contactForce`` (``elliptic`` False). The foot's contact point
    velocity is ``mj_objectVelocity`` of the foot geom shifted to the contact point.
    """
    nc = foot_geoms.shape[0]
    tx = np.zeros(nc)
    ty = np.zeros(nc)
    for leg in range(nc):
        out[0, leg] = 0.0
        out[2, leg] = 0.0
    f = np.zeros(3)
    for i in range(geom.shape[0]):
        g1, g2 = geom[i, 0], geom[i, 1]
        leg, sign = leg_of[g2], 1.0  # the normal points from geom1 to geom2
        if leg < 0:
            leg, sign = leg_of[g1], -1.0
        if leg < 0:
            continue
        if elliptic:
            f[0] = f[1] = f[2] = 0.0
            adr = efc_address[i]
            if adr >= 0:
                for k in range(min(dim[i], 3)):
                    f[k] = efc_force[adr + k]
        else:
            f[0], f[1], f[2] = forces[i, 0], forces[i, 1], forces[i, 2]
        # on the foot, world frame: sign * frame' f
        fx = sign * (frame[i, 0] * f[0] + frame[i, 3] * f[1] + frame[i, 6] * f[2])
        fy = sign * (frame[i, 1] * f[0] + frame[i, 4] * f[1] + frame[i, 7] * f[2])
        fz = sign * (frame[i, 2] * f[0] + frame[i, 5] * f[1] + frame[i, 8] * f[2])
        nx, ny, nz = sign * frame[i, 0], sign * frame[i, 1], sign * frame[i, 2]
        fdn = fx * nx + fy * ny + fz * nz
        # f along the world x and y axes projected on the contact plane
        tx[leg] += (fx - nx * fdn) / math.sqrt(max(1.0 - nx * nx, 1e-12))
        ty[leg] += (fy - ny * fdn) / math.sqrt(max(1.0 - ny * ny, 1e-12))
        out[0, leg] += f[0]
        g = foot_geoms[leg]
        b = geom_body[g]
        root = body_root[b]
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        dx = geom_xpos[g, 0] - subtree_com[root, 0]
        dy = geom_xpos[g, 1] - subtree_com[root, 1]
        dz = geom_xpos[g, 2] - subtree_com[root, 2]
        vx = cvel[b, 3] - (dy * wz - dz * wy)
        vy = cvel[b, 4] - (dz * wx - dx * wz)
        vz = cvel[b, 5] - (dx * wy - dy * wx)
        rx = pos[i, 0] - geom_xpos[g, 0]
        ry = pos[i, 1] - geom_xpos[g, 1]
        rz = pos[i, 2] - geom_xpos[g, 2]
        vx += wy * rz - wz * ry
        vy += wz * rx - wx * rz
        vz += wx * ry - wy * rx
        vn = vx * nx + vy * ny + vz * nz
        v_t = math.sqrt(max((vx * vx + vy * vy + vz * vz) - vn * vn, 0.0))
        out[2, leg] = max(out[2, leg], v_t)
    for leg in range(nc):
        fn = out[0, leg]
        ft = max(abs(tx[leg]), abs(ty[leg]))
        out[1, leg] = ft / (mu * max(fn, 1e-6)) if fn > 1e-6 else 0.0


@njit(cache=True)
def support_margin(
    px: float, py: float, xy: np.ndarray, mask: np.ndarray
) -> float:  # pragma: no cover - numba
    """:func:`sims.quadruped.gait.support_margin` of ``(px, py)`` in the polygon of the
    rows of ``xy`` (k, >= 2) that ``mask`` selects (NaN for fewer than three)."""
    n = 0
    for s in mask:
        if s:
            n += 1
    if n < 3:
        return math.nan
    x = np.empty(n)
    y = np.empty(n)
    j = 0
    for i in range(mask.shape[0]):
        if mask[i]:
            x[j], y[j] = xy[i, 0], xy[i, 1]
            j += 1
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += x[i]
        cy += y[i]
    cx /= n
    cy /= n
    ang = np.empty(n)
    for i in range(n):
        ang[i] = math.atan2(y[i] - cy, x[i] - cx)
    # stable insertion sort by angle (counter-clockwise), as list.sort
    for i in range(1, n):
        a, xi, yi = ang[i], x[i], y[i]
        k = i - 1
        while k >= 0 and ang[k] > a:
            ang[k + 1], x[k + 1], y[k + 1] = ang[k], x[k], y[k]
            k -= 1
        ang[k + 1], x[k + 1], y[k + 1] = a, xi, yi
    best = math.inf
    for i in range(n):
        x0, y0 = x[i], y[i]
        x1, y1 = x[(i + 1) % n], y[(i + 1) % n]
        ex, ey = x1 - x0, y1 - y0
        best = min(best, (ex * (py - y0) - ey * (px - x0)) / math.hypot(ex, ey))
    return best


@njit(cache=True)
def after_step_metrics(
    com: np.ndarray, geom_xpos: np.ndarray, foot_geoms: np.ndarray, stance: np.ndarray,
    fn: np.ndarray, q_des: np.ndarray, qpos: np.ndarray, q_idx: np.ndarray, out: np.ndarray,
) -> None:  # pragma: no cover - numba
    """A tick's plant-side margins into ``out`` (4,).

    ``out[0]``: the CoM's support margin among the stance feet carrying more than 0.5 N
    (NaN for fewer than three); ``out[1]``: among the planned stance feet when there are
    three (NaN otherwise); ``out[2]``: ``|q_des - qpos[q_idx]|``; ``out[3]``: the number
    of loaded stance feet.
    """
    nc = foot_geoms.shape[0]
    xy = np.empty((nc, 2))
    down = np.empty(nc, dtype=np.bool_)
    n_down = 0
    n_stance = 0
    for i in range(nc):
        g = foot_geoms[i]
        xy[i, 0], xy[i, 1] = geom_xpos[g, 0], geom_xpos[g, 1]
        down[i] = stance[i] and fn[i] > 0.5
        n_down += 1 if down[i] else 0
        n_stance += 1 if stance[i] else 0
    out[0] = support_margin(com[0], com[1], xy, down) if n_down >= 3 else math.nan
    out[1] = support_margin(com[0], com[1], xy, stance) if n_stance == 3 else math.nan
    s = 0.0
    for j in range(q_idx.shape[0]):
        d = q_des[j] - qpos[q_idx[j]]
        s += d * d
    out[2] = math.sqrt(s)
    out[3] = n_down
