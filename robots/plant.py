"""What every MuJoCo plant gets besides the robot: floor, light, solver options, home keyframe."""

from __future__ import annotations

from collections.abc import Iterable

import mujoco
import numpy as np

TIMESTEP = 0.001
"""Physics step [s] of every plant; a control period is a whole multiple of it."""

FLOOR_FRICTION = (1.0, 0.005, 0.0001)
"""Sliding, torsional and rolling friction of the floor (MuJoCo takes the max over the pair)."""


def add_world(spec: mujoco.MjSpec) -> None:
    """Add a flat floor at z = 0, a light, and the common solver options to ``spec``.

    Args:
        spec: the spec to modify in place.
    """
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        friction=list(FLOOR_FRICTION),
        contype=1,
        conaffinity=1,
        group=0,
        rgba=[0.8, 0.8, 0.8, 1.0],
    )
    spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0])


def lowest_point(mj_model: mujoco.MjModel, qpos: np.ndarray, geoms: Iterable[str]) -> float:
    """The lowest world z [m] of the given sphere, cylinder or box geoms at ``qpos``.

    Args:
        mj_model: the compiled plant.
        qpos: the configuration.
        geoms: names of the contact geoms.

    Returns:
        The minimum over the geoms of their lowest point.
    """
    data = mujoco.MjData(mj_model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(mj_model, data)
    lowest = np.inf
    for name in geoms:
        gid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, name)
        size = mj_model.geom_size[gid]
        rot = data.geom_xmat[gid].reshape(3, 3)
        kind = mj_model.geom_type[gid]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            reach = size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            axis_z = rot[2, 2]
            reach = size[0] * np.sqrt(max(0.0, 1.0 - axis_z**2)) + size[1] * abs(axis_z)
        else:
            reach = float(np.abs(rot[2, :]) @ size)
        lowest = min(lowest, data.geom_xpos[gid][2] - reach)
    return float(lowest)


def full_mass_matrix(mj_model: mujoco.MjModel, mj_data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's dense mass matrix (armature included) after ``mj_forward``, in ``qvel`` coordinates.

    Args:
        mj_model: the plant.
        mj_data: its data, after at least ``mj_forward`` (or ``mj_crb``).

    Returns:
        The ``(nv, nv)`` matrix. Works with ``mj_fullM(m, dst, qM)`` (MuJoCo 3) and
        ``mj_fullM(m, d, dst)`` (MuJoCo 4).
    """
    dst = np.zeros((mj_model.nv, mj_model.nv))
    if hasattr(mj_data, "qM"):
        mujoco.mj_fullM(mj_model, dst, mj_data.qM)
    else:
        mujoco.mj_fullM(mj_model, mj_data, dst)
    return dst
