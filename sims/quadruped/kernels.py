"""The compiled loops of the quadruped family (numba, cached), where no library call does it.

- :func:`foot_contacts`: MuJoCo's contacts aggregated per foot in one pass over the
  contact arrays (normal force, friction-pyramid use, slip speed), with the formulas of
  ``mj_contactForce`` and ``mj_objectVelocity`` (tested against them per contact): calling
  those per contact from Python costs tens of microseconds a tick;
- :func:`stance_joint_regressor`: the stance regressor's elimination of the trunk rows
  (:func:`sims.quadruped.controller.stance_regressor`) around ``np.linalg.solve``;
- :func:`solve_legs`: each leg's 3 x 3 system, ``np.linalg.solve`` per leg.

Everything else of the family calls Pinocchio, MuJoCo, numpy or scipy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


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
def stance_joint_regressor(
    Yf: np.ndarray, Jc: np.ndarray, stance: np.ndarray
) -> np.ndarray:  # pragma: no cover - numba
    """``Y = Y_a - J_a' J_b (J_b' J_b + 1e-9 I)^-1 Y_b`` (a new (nv - 6, m) array).

    Args:
        Yf: the (scaled) joint torque regressor (nv, m), trunk rows ``Y_b`` first.
        Jc: each foot's linear LOCAL_WORLD_ALIGNED Jacobian (nc, 3, nv), trunk columns
            ``J_b`` first.
        stance: (nc,) bool: the feet whose rows count (``Y_a`` alone for fewer than three).
    """
    nv = Yf.shape[0]
    down = np.flatnonzero(stance)
    if down.size < 3:
        return Yf[6:].copy()
    J = np.empty((3 * down.size, nv))
    for k in range(down.size):
        J[3 * k : 3 * k + 3] = Jc[down[k]]
    Jb = np.ascontiguousarray(J[:, :6])
    Ja = np.ascontiguousarray(J[:, 6:])
    X = np.linalg.solve(Jb.T @ Jb + 1e-9 * np.eye(6), Jb.T @ Ja)
    return np.ascontiguousarray(Yf[6:]) - X.T @ np.ascontiguousarray(Yf[:6])


@njit(cache=True)
def solve_legs(A: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover - numba
    """``x[i] = A[i]^-1 b[i]`` for each leg's 3 x 3 system (A (nc, 3, 3), b (nc, 3))."""
    x = np.empty_like(b)
    for i in range(A.shape[0]):
        x[i] = np.linalg.solve(np.ascontiguousarray(A[i]), np.ascontiguousarray(b[i]))
    return x
