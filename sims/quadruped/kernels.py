"""The compiled loops of the quadruped family (numba, cached), where no library call does it.

- :func:`foot_contacts`: MuJoCo's contacts aggregated per foot in one pass over the
  contact arrays (normal force, friction-pyramid use, slip speed), with the formulas of
  ``mj_contactForce`` and ``mj_objectVelocity`` (tested against them per contact): calling
  those per contact from Python costs tens of microseconds a tick; :func:`foot_row`: it
  and the CoM's support margins, the quadruped scenarios' per-tick log;
- :func:`stance_joint_regressor`: the stance regressor's elimination of the trunk rows
  (:func:`sims.quadruped.controller.stance_regressor`), its products and its 6 x 6
  ``np.linalg.solve`` inlined (:func:`_tn_product`, :func:`_gesv6`);
- :func:`leg_frames`: the feet's LOCAL_WORLD_ALIGNED linear Jacobians from Pinocchio's
  joint Jacobians (``pin.getFrameJacobian`` allocates a 6 x nv array per foot and call);
  :func:`leg_ik_step`, :func:`leg_velocities` (all three: :func:`leg_step`): each leg's
  3 x 3 system (``np.linalg.solve``'s dgesv per leg, its operations inlined: :func:`_gesv3`)
  on a :class:`Legs`; :func:`trunk_reference`: the desired trunk's state and the feet's
  targets;
- :func:`trunk_error`: the trunk's rotation error matrix; :func:`task_law`: the crawl's PD
  law on (CoM, trunk orientation, joints) and the joint errors (5) of 000, one call
  instead of some thirty small numpy operations a tick; :func:`swing_targets`: the swing
  feet's PD accelerations;
- :func:`robust_terms`: the robust terms of 000 (:mod:`formulations.laws.robust_terms`'
  kernels) in one call; :func:`robust_command`: the stance regressor, those terms and the
  clipped torques in one call, into preallocated arrays (a returned array costs numba
  an unpickle of its type a call).

Everything else of the family calls Pinocchio, MuJoCo, numpy or scipy.

The inlined solves and products repeat OpenBLAS's operations in its order on these sizes
(its SKYLAKEX kernels, fused multiply-adds), so that the controller's torques are the bits
LAPACK and BLAS gave (tested against numba's ``np.linalg.solve`` and ``@``); on a CPU whose
OpenBLAS kernels sum otherwise they differ from those in the last bits (the same
solutions to rounding), and those tests say so.

The controller and the scenarios call these through their compiled entry points
(:func:`workbench.compiled.entry_point`): numba's dispatcher types every argument of every
call, named tuples in Python (2.8 of the 3.7 us of a :func:`task_law` call).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, cast

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from formulations.laws.robust_terms import disturbance_bound, terms_into
from sims.quadruped.gait import _stance_margins

_DBL_MIN = 2.2250738585072014e-308  # (getf2's test for dividing rather than scaling)


class Contacts(NamedTuple):
    """One step's MuJoCo contacts (``data.contact``'s arrays) and their forces.

    Attributes:
        geom: the two geoms of each contact (ncon, 2).
        efc_address: each contact's first row in ``efc_force`` (ncon,).
        dim: each contact's dimension (ncon,).
        frame: each contact's frame, rows normal, tangent, tangent (ncon, 9).
        pos: each contact's point (ncon, 3) [m].
        efc_force: ``data.efc_force`` (the forces of elliptic cones in contact frames).
        forces: ``mj_contactForce`` of each contact (ncon, 6) for pyramidal cones, else
            (0, 6) (read from ``efc_force``).
    """

    geom: np.ndarray
    efc_address: np.ndarray
    dim: np.ndarray
    frame: np.ndarray
    pos: np.ndarray
    efc_force: np.ndarray
    forces: np.ndarray


class Feet(NamedTuple):
    """The plant's feet (fixed per model).

    Attributes:
        leg_of: each geom's foot index, -1 for a geom that is no foot (ngeom,).
        geoms: each foot's geom id (nc,).
        geom_body: ``model.geom_bodyid``.
        body_root: ``model.body_rootid``.
    """

    leg_of: np.ndarray
    geoms: np.ndarray
    geom_body: np.ndarray
    body_root: np.ndarray


class Motion(NamedTuple):
    """The bodies' state that a contact point's velocity needs (``data``'s arrays).

    Attributes:
        cvel: ``data.cvel`` (nbody, 6).
        subtree_com: ``data.subtree_com`` (nbody, 3) [m].
        geom_xpos: ``data.geom_xpos`` (ngeom, 3) [m].
    """

    cvel: np.ndarray
    subtree_com: np.ndarray
    geom_xpos: np.ndarray


@njit(cache=True)
def foot_contacts(
    contacts: Contacts, feet: Feet, motion: Motion, elliptic: bool, mu: float, out: np.ndarray
) -> None:  # pragma: no cover - numba
    """Per foot: normal force [N], pyramid use, slip speed [m/s] (see
    :meth:`sims.quadruped.scenarios.QuadrupedScenario.foot_contacts`) into ``out`` (3, nc).

    The contact force in the contact frame is ``efc_force`` at the contact's address
    (``elliptic`` cones, as ``mj_contactForce``), or the rows of ``contacts.forces``. The
    foot's contact point velocity is ``mj_objectVelocity`` of the foot geom shifted to the
    contact point; ``mu`` is the plant's friction coefficient.
    """
    geom, efc_address, dim, frame = (contacts.geom, contacts.efc_address, contacts.dim,
                                     contacts.frame)
    pos, efc_force, forces = contacts.pos, contacts.efc_force, contacts.forces
    leg_of, foot_geoms, geom_body, body_root = (feet.leg_of, feet.geoms, feet.geom_body,
                                                feet.body_root)
    cvel, subtree_com, geom_xpos = motion.cvel, motion.subtree_com, motion.geom_xpos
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
def foot_row(
    geom: np.ndarray, efc_address: np.ndarray, dim: np.ndarray, frame: np.ndarray,
    pos: np.ndarray, efc_force: np.ndarray, forces: np.ndarray, stance: np.ndarray,
    q_des: np.ndarray, com: np.ndarray, out: np.ndarray, leg_of: np.ndarray,
    geoms: np.ndarray, geom_body: np.ndarray, body_root: np.ndarray, cvel: np.ndarray,
    subtree_com: np.ndarray, geom_xpos: np.ndarray, elliptic: bool, mu: float,
    threshold: float, qpos: np.ndarray, q_idx: np.ndarray, trunk: np.ndarray,
    rpy: np.ndarray,
) -> tuple[float, float, int, float]:  # pragma: no cover - numba
    """:func:`foot_contacts` into ``out[:3]``, 1.0 in ``out[3]`` for a foot loaded above
    ``threshold`` [N] (else 0.0), the CoM's support margins
    (:func:`sims.quadruped.gait.stance_margins` of ``com`` on the loaded feet), the joint
    error ``|q_des - qpos[q_idx]|`` (NaN for an empty ``q_des``; ``np.dot``'s BLAS call, as
    numpy's) and the roll, pitch, yaw of the ``trunk`` rotation into ``rpy``
    (:func:`_matrix_to_rpy`) in one call. The arrays that change with the step come first,
    then those fixed for an episode (the fields of :class:`Feet` and :class:`Motion` in
    order, passed flat: the dispatcher types a named tuple's fields in Python).

    Raises:
        ValueError: ``q_des`` and ``q_idx`` differ in length.
    """
    foot_contacts(Contacts(geom, efc_address, dim, frame, pos, efc_force, forces),
                  Feet(leg_of, geoms, geom_body, body_root),
                  Motion(cvel, subtree_com, geom_xpos), elliptic, mu, out[:3])
    loaded = out[0] > threshold
    for leg in range(out.shape[1]):
        out[3, leg] = 1.0 if loaded[leg] else 0.0
    planned, support, n_loaded = _stance_margins(com[0], com[1], geom_xpos[geoms], stance,
                                                 loaded)
    error = math.nan
    n = q_des.shape[0]
    if n:
        if n != q_idx.shape[0]:
            raise ValueError("q_des and the joints' positions differ in length")
        d = np.empty(n)
        for j in range(n):
            d[j] = q_des[j] - qpos[q_idx[j]]
        error = math.sqrt(np.dot(d, d))
    _matrix_to_rpy(trunk, rpy)
    return planned, support, n_loaded, error


@njit(cache=True)
def _matrix_to_rpy(R: np.ndarray, rpy: np.ndarray) -> None:  # pragma: no cover - numba
    """``pin.rpy.matrixToRpy(R)`` into ``rpy`` with its operations (Eigen's
    ``eulerAngles(2, 1, 0)`` reversed, then Pinocchio's shift of the pitch into
    [-pi/2, pi/2]): bit for bit, without a call into Pinocchio."""
    pi = math.pi
    yaw = math.atan2(R[1, 0], R[0, 0])
    c2 = math.sqrt(R[2, 2] * R[2, 2] + R[2, 1] * R[2, 1])
    if yaw < 0.0:
        yaw += pi
        pitch = math.atan2(-R[2, 0], -c2)
    else:
        pitch = math.atan2(-R[2, 0], c2)
    s1, c1 = math.sin(yaw), math.cos(yaw)
    roll = math.atan2(s1 * R[0, 2] - c1 * R[1, 2], c1 * R[1, 1] - s1 * R[0, 1])
    if pitch < -pi / 2:
        pitch += 2 * pi
    if pitch > pi / 2:
        pitch = pi - pitch
        roll = roll + pi if roll < 0.0 else roll - pi
        yaw -= pi
    rpy[0], rpy[1], rpy[2] = roll, pitch, yaw


@njit(cache=True)
def stance_joint_regressor(
    Yf: np.ndarray, scale: np.ndarray, Jc: np.ndarray, stance: np.ndarray
) -> np.ndarray:  # pragma: no cover - numba
    """``Y = Y_a - J_a' J_b (J_b' J_b + 1e-9 I)^-1 Y_b`` of ``Yf diag(scale)`` (a new
    (nv - 6, m) array).

    Args:
        Yf: the joint torque regressor (nv, m), trunk rows ``Y_b`` first.
        scale: the parameters' scale (m,).
        Jc: each foot's linear LOCAL_WORLD_ALIGNED Jacobian (nc, 3, nv), trunk columns
            ``J_b`` first.
        stance: (nc,) bool: the feet whose rows count (``Y_a`` alone for fewer than three).
    """
    Y = np.empty((Yf.shape[0] - 6, Yf.shape[1]))
    _joint_rows(Yf, scale, Jc, stance, Y)
    return Y


@njit(cache=True)
def _joint_rows(
    Yf: np.ndarray, scale: np.ndarray, Jc: np.ndarray, stance: np.ndarray, Y: np.ndarray
) -> None:  # pragma: no cover - numba
    """:func:`stance_joint_regressor` into ``Y`` (nv - 6, m)."""
    nv, m = Yf.shape
    for r in range(6, nv):  # Ys[6:], then minus X' Ys[:6]
        for c in range(m):
            Y[r - 6, c] = Yf[r, c] * scale[c]
    n = 0
    for k in range(stance.shape[0]):
        n += 1 if stance[k] else 0
    if n < 3:
        return
    Yb = np.empty((6, m))
    for r in range(6):
        for c in range(m):
            Yb[r, c] = Yf[r, c] * scale[c]
    Jb = np.empty((3 * n, 6))  # the stance feet's rows, trunk and joint columns
    Ja = np.empty((3 * n, nv - 6))
    row = 0
    for k in range(stance.shape[0]):
        if not stance[k]:
            continue
        for a in range(3):
            for c in range(6):
                Jb[row, c] = Jc[k, a, c]
            for c in range(6, nv):
                Ja[row, c - 6] = Jc[k, a, c]
            row += 1
    A, X = np.empty((6, 6)), np.empty((6, nv - 6))  # Jb' Jb + 1e-9 I, Jb' Ja
    _tn_product(Jb, Jb, A)
    _tn_product(Jb, Ja, X)
    for i in range(6):
        for j in range(6):
            A[i, j] += 1e-9 if i == j else 0.0  # (the sum with 1e-9 np.eye(6): the same bits)
    _gesv6(A, X)
    for r in range(nv - 6):  # Y -= X' Yb
        for c in range(m):
            s = 0.0
            for k in range(6):
                s = _fma(X[k, r], Yb[k, c], s)
            Y[r, c] -= s


@njit(cache=True)
def _tn_product(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out = A' B`` as numba's ``A.T @ B`` of these small shapes computes it (OpenBLAS's
    small-matrix dgemm: each entry a fused multiply-add chain over the rows in order, from
    zero; bit for bit on FMA hardware, tested)."""
    for i in range(A.shape[1]):
        for j in range(B.shape[1]):
            s = 0.0
            for k in range(A.shape[0]):
                s = _fma(A[k, i], B[k, j], s)
            out[i, j] = s


@njit(cache=True)
def _gesv6(A: np.ndarray, X: np.ndarray) -> None:  # pragma: no cover - numba
    """``X = A^-1 X`` for ``A`` (6, 6) (overwritten by its LU factors) and ``X`` (6, k):
    ``np.linalg.solve``'s OpenBLAS dgesv with its operations in its order on this size, bit
    for bit on FMA hardware (tested): getf2's left-looking LU with partial pivoting (the
    dots above the diagonal as the ddot kernel sums four terms, the columns below as the
    dgemv kernels sum their 4-row blocks and the rest, the pivot's reciprocal), getrs'
    row swaps and its trsm kernels' 4 + 2 row blocks (fused axpys inside a block, a fused
    dot between them, the diagonal's reciprocal).

    Raises:
        LinAlgError: a NaN or inf in ``A`` or ``X``, or a zero pivot (a singular ``A``).
    """
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(X))):
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    pivots = np.empty(6, dtype=np.int64)
    for j in range(6):
        for i in range(j):  # the previous rows' swaps on column j
            ip = pivots[i]
            if ip != i:
                A[i, j], A[ip, j] = A[ip, j], A[i, j]
        for i in range(1, j):  # above the diagonal: minus L's row i dot U's column
            if i == 4:  # (ddot's 4-term block: (m1 + m3) + (m2 + m4), m1 and m2 fused)
                t1 = _fma(A[4, 0], A[0, j], A[4, 2] * A[2, j])
                t2 = _fma(A[4, 1], A[1, j], A[4, 3] * A[3, j])
                A[4, j] -= (0.0 + t1) + (0.0 + t2)
            else:
                s = 0.0
                for k in range(i):
                    s = _fma(A[i, k], A[k, j], s)
                A[i, j] -= s
        for r in range(j, 6):  # below: minus L's row r dot U's column (dgemv)
            if j == 2 and r < j + 4:  # (its 4 x 2 kernel: the second product, then fused)
                A[r, j] = A[r, j] - _fma(A[r, 0], A[0, j], A[r, 1] * A[1, j])
            else:
                s = 0.0
                for k in range(j):
                    s = _fma(A[r, k], A[k, j], s)
                A[r, j] = A[r, j] - s
        jp, big = j, abs(A[j, j])  # the first largest magnitude (idamax)
        for r in range(j + 1, 6):
            if abs(A[r, j]) > big:
                jp, big = r, abs(A[r, j])
        pivots[j] = jp
        p = A[jp, j]
        if p == 0.0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        if jp != j:  # rows j and jp swapped on the columns so far
            for c in range(j + 1):
                A[j, c], A[jp, c] = A[jp, c], A[j, c]
        if abs(p) >= _DBL_MIN:
            inv = 1.0 / p
            for r in range(j + 1, 6):
                A[r, j] *= inv
        else:
            for r in range(j + 1, 6):
                A[r, j] /= p
    for i in range(6):  # getrs: the row swaps
        ip = pivots[i]
        if ip != i:
            for c in range(X.shape[1]):
                X[i, c], X[ip, c] = X[ip, c], X[i, c]
    inv_u = np.empty(6)
    for i in range(6):
        inv_u[i] = 1.0 / A[i, i]
    for c in range(X.shape[1]):  # L (unit): rows 0-3, then 4-5; U: rows 5-4, then 3-0
        _trsm_rows(A, X, c, 0, 4, False, inv_u)
        _trsm_gemm(A, X, c, 4, 6, 0, 4)
        _trsm_rows(A, X, c, 4, 6, False, inv_u)
        _trsm_rows(A, X, c, 4, 6, True, inv_u)
        _trsm_gemm(A, X, c, 0, 4, 4, 6)
        _trsm_rows(A, X, c, 0, 4, True, inv_u)


@njit(cache=True)
def _trsm_rows(
    LU: np.ndarray, X: np.ndarray, c: int, lo: int, hi: int, upper: bool, inv_u: np.ndarray
) -> None:  # pragma: no cover - numba
    """One trsm block: rows ``lo:hi`` of column ``c`` solved with ``L`` (unit, forward) or,
    for ``upper``, ``U`` (backward, times the diagonal's reciprocal ``inv_u``), fused axpys."""
    if not upper:
        for i in range(lo, hi):
            b = X[i, c]
            for k in range(i + 1, hi):
                X[k, c] = _fma(-b, LU[k, i], X[k, c])
    else:
        for i in range(hi - 1, lo - 1, -1):
            b = X[i, c] * inv_u[i]
            X[i, c] = b
            for k in range(lo, i):
                X[k, c] = _fma(-b, LU[k, i], X[k, c])


@njit(cache=True)
def _trsm_gemm(
    LU: np.ndarray, X: np.ndarray, c: int, lo: int, hi: int, k0: int, k1: int
) -> None:  # pragma: no cover - numba
    """Between trsm blocks: rows ``lo:hi`` of column ``c`` minus ``LU[lo:hi, k0:k1]`` times
    the solved rows ``k0:k1`` (the gemm kernel's fused dot, then the difference)."""
    for r in range(lo, hi):
        s = 0.0
        for k in range(k0, k1):
            s = _fma(LU[r, k], X[k, c], s)
        X[r, c] = X[r, c] - s


class Legs(NamedTuple):
    """Each foot's leg at one configuration (filled from Pinocchio, then solved here).

    Attributes:
        cols: the velocity indices of the three joints that move each foot (nc, 3).
        jac: each foot's LOCAL_WORLD_ALIGNED frame Jacobian (nc, 3, nv), or (nc, 6, nv)
            with the linear rows first (the angular ones unused).
        feet: the feet's positions (nc, 3) [m].
    """

    cols: np.ndarray
    jac: np.ndarray
    feet: np.ndarray


@njit(cache=True)
def _leg_solve(legs: Legs, i: int, rhs: np.ndarray) -> np.ndarray:  # pragma: no cover
    """``Jl^-1 rhs`` on leg ``i``'s three joints (a new array; :func:`_leg_solve_into`).

    Raises:
        LinAlgError: a NaN or inf in the system, or a singular ``Jl``.
    """
    x = np.empty(3)
    for r in range(3):
        x[r] = rhs[r]
    _leg_solve_into(legs, i, x, np.empty(9), np.empty(3, dtype=np.int64))
    return x


@njit(cache=True)
def _leg_solve_into(
    legs: Legs, i: int, x: np.ndarray, a: np.ndarray, pivots: np.ndarray
) -> None:  # pragma: no cover - numba
    """``x = Jl^-1 x`` on leg ``i``'s three joints, ``a`` (9,) and ``pivots`` (3,) work
    arrays: ``np.linalg.solve``'s answer (its dgesv's operations, :func:`_gesv3`: bit for
    bit) and its errors, without its copies, checks and LAPACK call.

    Raises:
        LinAlgError: a NaN or inf in the system, or a singular ``Jl``.
    """
    for r in range(3):  # Jl in column order
        for c in range(3):
            a[3 * c + r] = legs.jac[i, r, legs.cols[i, c]]
    for k in range(9):
        if not np.isfinite(a[k]) or (k < 3 and not np.isfinite(x[k])):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    _gesv3(a, x, pivots)


def _fma_intrinsic(typingctx, a, b, c):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``a b + c`` rounded once (LLVM's ``fma``: the fused multiply-add of OpenBLAS's
    kernels), numba's intrinsic :data:`_fma`."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.fma(*args)

    return sig, codegen


_fma = cast(Callable[[float, float, float], float], intrinsic(_fma_intrinsic))


@njit(cache=True)
def _gesv3(a: np.ndarray, x: np.ndarray, pivots: np.ndarray) -> None:  # pragma: no cover
    """``x = A^-1 x`` for ``A`` (3, 3) in column order ``a`` (9,) (overwritten by its LU
    factors, ``pivots`` (3,) by the pivots): OpenBLAS's dgesv for one right-hand side with
    its operations in its order (getf2's left-looking LU with partial pivoting, its
    column updates as fused multiply-add dots, the pivot's reciprocal; getrs' row swaps,
    unit-lower and upper trsv as fused axpys, the diagonal's division), bit for bit its
    answer on FMA hardware (tested), without a LAPACK call's overhead (a third of a
    microsecond a solve).

    Raises:
        LinAlgError: a zero pivot (a singular ``A``), as dgesv's ``info > 0``.
    """
    for j in range(3):
        for i in range(j):  # the previous rows' swaps on column j
            ip = pivots[i]
            if ip != i:
                t = a[3 * j + i]
                a[3 * j + i] = a[3 * j + ip]
                a[3 * j + ip] = t
        for i in range(1, j):  # the rows above the diagonal: minus their dot with U
            s = 0.0
            for k in range(i):
                s += a[3 * k + i] * a[3 * j + k]
            a[3 * j + i] -= s
        for r in range(j, 3):  # the rest: minus the fused dot of L's row and U's column
            s = 0.0
            for k in range(j):
                s = _fma(a[3 * k + r], a[3 * j + k], s)
            a[3 * j + r] = a[3 * j + r] - s
        jp, big = j, abs(a[3 * j + j])  # the first largest magnitude (idamax)
        for r in range(j + 1, 3):
            if abs(a[3 * j + r]) > big:
                jp, big = r, abs(a[3 * j + r])
        pivots[j] = jp
        p = a[3 * j + jp]
        if p == 0.0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        if jp != j:  # rows j and jp swapped on the columns so far
            for c in range(j + 1):
                t = a[3 * c + j]
                a[3 * c + j] = a[3 * c + jp]
                a[3 * c + jp] = t
        if abs(p) >= _DBL_MIN:
            inv = 1.0 / p
            for r in range(j + 1, 3):
                a[3 * j + r] *= inv
        else:
            for r in range(j + 1, 3):
                a[3 * j + r] /= p
    for i in range(3):  # getrs: the swaps, then L (unit) and U, column by column
        ip = pivots[i]
        if ip != i:
            t = x[i]
            x[i] = x[ip]
            x[ip] = t
    for i in range(3):
        for r in range(i + 1, 3):
            x[r] = _fma(-x[i], a[3 * i + r], x[r])
    for i in range(2, -1, -1):
        x[i] = x[i] / a[3 * i + i]
        for r in range(i):
            x[r] = _fma(-x[i], a[3 * i + r], x[r])


@njit(cache=True)
def leg_ik_step(legs: Legs, feet_ref: np.ndarray, q: np.ndarray) -> None:  # pragma: no cover
    """One Newton step of every leg's IK in place, ``q[cols + 1] += Jl^-1 (feet_ref - feet)``
    (revolute joints: a leg joint's ``q`` index is its ``v`` index plus one)."""
    x, a, pivots = np.empty(3), np.empty(9), np.empty(3, dtype=np.int64)
    for i in range(legs.cols.shape[0]):
        for r in range(3):
            x[r] = feet_ref[i, r] - legs.feet[i, r]
        _leg_solve_into(legs, i, x, a, pivots)
        for b in range(3):
            q[legs.cols[i, b] + 1] += x[b]


@njit(cache=True)
def leg_velocities(legs: Legs, feet_vel: np.ndarray, v: np.ndarray) -> None:  # pragma: no cover
    """The legs' joint velocities in place, ``v[cols] = Jl^-1 (feet_vel - Jb v[:6])``."""
    x, a, pivots = np.empty(3), np.empty(9), np.empty(3, dtype=np.int64)
    for i in range(legs.cols.shape[0]):
        for r in range(3):
            x[r] = feet_vel[i, r]
        for r in range(3):
            for b in range(6):
                x[r] -= legs.jac[i, r, b] * v[b]
        _leg_solve_into(legs, i, x, a, pivots)
        for b in range(3):
            v[legs.cols[i, b]] = x[b]


@njit(cache=True)
def leg_frames(J: np.ndarray, feet: tuple[np.ndarray, ...], legs: Legs) -> None:  # pragma: no cover
    """``legs.jac``'s linear rows and ``legs.feet`` from Pinocchio's joint Jacobians.

    ``J`` is ``data.J`` after ``computeJointJacobians`` (6, nv, WORLD), ``feet`` each
    foot's position (``data.oMf[fid].translation`` after ``updateFramePlacements``): the
    foot's LOCAL_WORLD_ALIGNED linear Jacobian is ``J_lin - p x J_ang`` on the columns that
    move it (the floating base's and ``legs.cols``), as ``pin.getFrameJacobian`` computes it
    (the same operations: bit for bit); the other columns are left as they are (zero).
    """
    for i in range(legs.cols.shape[0]):
        p = feet[i]
        for k in range(9):
            c = k if k < 6 else legs.cols[i, k - 6]
            wx, wy, wz = J[3, c], J[4, c], J[5, c]
            legs.jac[i, 0, c] = J[0, c] - (p[1] * wz - p[2] * wy)
            legs.jac[i, 1, c] = J[1, c] - (p[2] * wx - p[0] * wz)
            legs.jac[i, 2, c] = J[2, c] - (p[0] * wy - p[1] * wx)
        for a in range(3):
            legs.feet[i, a] = p[a]


@njit(cache=True)
def leg_step(
    J: np.ndarray, feet: tuple[np.ndarray, ...], legs: Legs, feet_ref: np.ndarray,
    feet_vel: np.ndarray, q: np.ndarray, v: np.ndarray, velocities: bool,
) -> None:  # pragma: no cover - numba
    """:func:`leg_frames`, then :func:`leg_ik_step` and, for ``velocities``,
    :func:`leg_velocities` (through the Jacobians before the step) in one call."""
    leg_frames(J, feet, legs)
    leg_ik_step(legs, feet_ref, q)
    if velocities:
        leg_velocities(legs, feet_vel, v)


@njit(cache=True)
def trunk_reference(
    R: np.ndarray, Jrpy: np.ndarray, wxyz: np.ndarray, base_pos: np.ndarray,
    base_vel: np.ndarray, rpy_rate: np.ndarray, feet: np.ndarray, feet_vel: np.ndarray,
    feet_acc: np.ndarray, q: np.ndarray, v: np.ndarray, feet_ref: np.ndarray,
    feet_vel_ref: np.ndarray, feet_acc_ref: np.ndarray,
) -> None:  # pragma: no cover - numba
    """The desired trunk's ``q[:7]`` (``base_pos``, the quaternion ``wxyz`` as ``x y z w``),
    ``v[:6]`` (``R' base_vel``, ``Jrpy rpy_rate``: the plan's twist in the trunk frame,
    ``R``, ``Jrpy`` Pinocchio's rotation and rpy Jacobian of the plan's rpy) and copies of
    the plan's feet, their velocities and accelerations, in one call. The products sum as
    OpenBLAS's dgemv kernels do for numpy's ``@`` on these (C-ordered) 3 x 3 matrices: bit
    for bit on FMA hardware, tested."""
    b0, b1, b2 = base_vel[0], base_vel[1], base_vel[2]
    r0, r1, r2 = rpy_rate[0], rpy_rate[1], rpy_rate[2]
    for i in range(3):
        q[i] = base_pos[i]
    q[3], q[4], q[5], q[6] = wxyz[1], wxyz[2], wxyz[3], wxyz[0]
    for i in range(3):  # R' b: a fused chain; Jrpy r: the second product, then fused
        v[i] = _fma(R[2, i], b2, _fma(R[1, i], b1, _fma(R[0, i], b0, 0.0)))
        v[3 + i] = _fma(Jrpy[i, 2], r2, _fma(Jrpy[i, 0], r0, Jrpy[i, 1] * r1))
    for k in range(feet.shape[0]):
        for a in range(3):
            feet_ref[k, a] = feet[k, a]
            feet_vel_ref[k, a] = feet_vel[k, a]
            feet_acc_ref[k, a] = feet_acc[k, a]


@njit(cache=True)
def trunk_error(
    R: np.ndarray, Rd: np.ndarray, RtRd: np.ndarray, q: np.ndarray, v: np.ndarray,
    q_out: np.ndarray, v_out: np.ndarray,
) -> None:  # pragma: no cover - numba
    """``RtRd = R' Rd`` (:func:`_tn_product`: numpy's ``@`` bit for bit on FMA hardware,
    tested) and copies of the measured ``(q, v)`` into ``q_out``, ``v_out``, in one call."""
    _tn_product(R, Rd, RtRd)
    for i in range(q.shape[0]):
        q_out[i] = q[i]
    for i in range(v.shape[0]):
        v_out[i] = v[i]


class TaskLaw(NamedTuple):
    """The PD law ``a = a_ff + kp e + kd e_dot`` on (CoM, trunk orientation, joints), n = 6 + na,
    written into the three tasks' acceleration arrays.

    Attributes:
        kp: stiffnesses (n,) [1/s^2].
        kd: dampings (n,) [1/s].
        Lambda: ``Lambda`` of (5) [1/s].
        period: the control period [s] (``a_ff`` is the backward difference over it).
        prev: the last tick's desired velocities (n,), NaN before the first tick.
        e: out: the errors (CoM [m], orientation [rad], joints [rad]) (n,).
        e_dot: out: their rates (n,).
        a_ff: out: the feed-forward accelerations (n,), zero on the first tick.
        acc_com: out: the CoM task's acceleration (3,) [m/s^2].
        acc_orientation: out: the trunk orientation task's (3,) [rad/s^2].
        acc_posture: out: the posture task's (na,) [rad/s^2].
        r: out: ``e_dot + Lambda e`` of (5) on the joints (na,).
        nu_dot: out: ``a_ff + Lambda e_dot`` on the joints (na,).
    """

    kp: np.ndarray
    kd: np.ndarray
    Lambda: float
    period: float
    prev: np.ndarray
    e: np.ndarray
    e_dot: np.ndarray
    a_ff: np.ndarray
    acc_com: np.ndarray
    acc_orientation: np.ndarray
    acc_posture: np.ndarray
    r: np.ndarray
    nu_dot: np.ndarray


class TrunkState(NamedTuple):
    """The CoM and the configuration (Pinocchio's conventions), measured or desired.

    Attributes:
        com: CoM position (3,) [m].
        vcom: CoM velocity (3,) [m/s].
        q: configuration (nq,).
        v: velocity (nv,), trunk angular velocity in its frame.
    """

    com: np.ndarray
    vcom: np.ndarray
    q: np.ndarray
    v: np.ndarray


@njit(cache=True)
def task_law(
    law: TaskLaw, measured: TrunkState, desired: TrunkState, rot_error: np.ndarray,
    RtRd: np.ndarray,
) -> None:  # pragma: no cover - numba
    """Fill the outputs of ``law`` (see :class:`TaskLaw`).

    ``e = (com_d - com, rot_error, q_d - q)`` (joints), ``e_dot = (vcom_d - vcom,
    RtRd omega_d - omega, v_d - v)``; ``a_ff`` the backward difference of the desired
    ``(vcom_d, omega_d, v_d)``; ``rot_error`` is ``log3(R' R_d)`` and ``RtRd`` ``R' R_d``.
    """
    e, e_dot, a_ff, prev = law.e, law.e_dot, law.a_ff, law.prev
    n = e.shape[0]
    wd = desired.v[3:6]
    for i in range(3):
        e[i] = desired.com[i] - measured.com[i]
        e[3 + i] = rot_error[i]
        e_dot[i] = desired.vcom[i] - measured.vcom[i]
        e_dot[3 + i] = (RtRd[i, 0] * wd[0] + RtRd[i, 1] * wd[1] + RtRd[i, 2] * wd[2]
                        - measured.v[3 + i])
    for i in range(6, n):
        e[i] = desired.q[i + 1] - measured.q[i + 1]
        e_dot[i] = desired.v[i] - measured.v[i]
    first = np.isnan(prev[0])
    for i in range(n):
        now = desired.vcom[i] if i < 3 else desired.v[i]
        a_ff[i] = 0.0 if first else (now - prev[i]) / law.period
        prev[i] = now
        acc = a_ff[i] + law.kp[i] * e[i] + law.kd[i] * e_dot[i]
        if i < 3:
            law.acc_com[i] = acc
        elif i < 6:
            law.acc_orientation[i - 3] = acc
        else:
            law.acc_posture[i - 6] = acc
    for j in range(n - 6):
        law.r[j] = e_dot[6 + j] + law.Lambda * e[6 + j]
        law.nu_dot[j] = a_ff[6 + j] + law.Lambda * e_dot[6 + j]


@njit(cache=True)
def robust_terms(
    Y: np.ndarray, r: np.ndarray, w: np.ndarray, qj: np.ndarray, vj: np.ndarray, rho: float,
    eps: float, delta: float,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - numba
    """``(u_rho, u_d)`` of (24)-(25) of 000 (``eps = delta = 0``: (10)-(11)) with
    ``w'Q = w'(1, |q_j|, |v_j|)`` of (3)-(4): :mod:`formulations.laws.robust_terms`'
    kernels in one call."""
    u_rho, u_d = np.empty(Y.shape[0]), np.empty(Y.shape[0])
    terms_into(Y, r, rho, disturbance_bound(w, qj, vj), eps, delta, u_rho, u_d)
    return u_rho, u_d


@njit(cache=True)
def robust_command(
    Yf: np.ndarray, scale: np.ndarray, Jc: np.ndarray, stance: np.ndarray, tau0: np.ndarray,
    r: np.ndarray, w: np.ndarray, qj: np.ndarray, vj: np.ndarray, rho: float, eps: float,
    delta: float, limits: np.ndarray, Y: np.ndarray, out: np.ndarray, norms: np.ndarray,
) -> None:  # pragma: no cover - numba
    """The stance regressor ``Y`` of ``Yf`` (:func:`stance_joint_regressor`, into ``Y``),
    :func:`robust_terms` of it and ``tau = tau0 + u_rho + u_d`` of (9) clipped to
    ``[-limits, limits]`` (a NaN stays NaN, as ``np.clip``), into the rows of ``out``
    (3, na): ``tau``, ``u_rho``, ``u_d``; the norms of ``u_rho`` and ``u_d`` into ``norms``
    (2,) (``np.dot``'s BLAS call, as numpy's ``x.dot(x)``: bit for bit, tested)."""
    _joint_rows(Yf, scale, Jc, stance, Y)
    tau, u_rho, u_d = out[0], out[1], out[2]
    terms_into(Y, r, rho, disturbance_bound(w, qj, vj), eps, delta, u_rho, u_d)
    norms[0] = math.sqrt(np.dot(u_rho, u_rho))
    norms[1] = math.sqrt(np.dot(u_d, u_d))
    for i in range(tau0.shape[0]):
        x = tau0[i] + u_rho[i] + u_d[i]
        lo, hi = -limits[i], limits[i]
        if x < lo:
            x = lo
        if x > hi:
            x = hi
        tau[i] = x


@njit(cache=True)
def swing_targets(
    targets: np.ndarray, stance: np.ndarray, acc: np.ndarray, feet: np.ndarray,
    feet_vel: np.ndarray, pos: np.ndarray | tuple[np.ndarray, ...], vel: np.ndarray, kp: float,
    kd: float,
) -> None:  # pragma: no cover - numba
    """The swing feet's accelerations ``acc + kp (feet - pos) + kd (feet_vel - vel)`` into
    ``targets`` (nc, 3), zero for the stance feet (``pos``, ``vel``: the feet's measured
    positions and LOCAL_WORLD_ALIGNED velocities, read on the swing feet only; ``pos`` an
    (nc, 3) array or a tuple of nc (3,) arrays)."""
    for i in range(targets.shape[0]):
        for a in range(3):
            if stance[i]:
                targets[i, a] = 0.0
            else:
                targets[i, a] = (acc[i, a] + kp * (feet[i, a] - pos[i][a])
                                 + kd * (feet_vel[i, a] - vel[i, a]))
