"""A robot: one description, its Pinocchio model for the controller and its MuJoCo plant."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots.conversions import StateMap
from robots.plant import lowest_point
from workbench.errors import ModelError

HOME_KEY = "home"
"""Name of the MuJoCo keyframe holding the standing configuration."""


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot as the controller (Pinocchio) and the world (MuJoCo) see it.

    Both models come from the one file at ``description_path``; the tests in
    ``tests/test_robots.py`` check that they agree on masses, CoM, mass matrix, bias forces and
    contact-frame kinematics.

    Attributes:
        name: the catalogue name.
        description_path: the URDF or MJCF file both models are built from (a URDF is first
            rewritten once by ``urdf_import.prepare_urdf`` and both read the rewritten text).
        model: Pinocchio model, free-flyer root if ``floating``; armature copied from MuJoCo.
        data: Pinocchio data for ``model``.
        mj_model: the compiled default plant: robot, flat floor, torque motors, home keyframe.
        state_map: the index and frame maps between MuJoCo and Pinocchio states.
        contact_frames: Pinocchio frame names of feet, wheels or sole corners.
        mj_contact_sites: MuJoCo site at each contact frame (same position and orientation).
        mj_contact_geoms: MuJoCo geom that touches the ground at each contact frame.
        actuated_joints: joint names in control order (``ctrl[i]`` drives joint ``i``).
        torque_limits: symmetric torque limit [N m] per actuated joint.
        q0: Pinocchio configuration of the home (standing) pose, resting on the floor.
        notes: what the import changed or dropped, one sentence each.
    """

    name: str
    description_path: Path
    model: pin.Model
    data: pin.Data
    mj_model: mujoco.MjModel
    state_map: StateMap
    contact_frames: tuple[str, ...]
    mj_contact_sites: Mapping[str, str]
    mj_contact_geoms: Mapping[str, str]
    actuated_joints: tuple[str, ...]
    torque_limits: np.ndarray
    q0: np.ndarray
    notes: tuple[str, ...]
    _spec_factory: Callable[[], mujoco.MjSpec] = field(repr=False)

    @property
    def floating(self) -> bool:
        """Whether the robot has a free-floating base."""
        return self.state_map.floating

    @property
    def mass(self) -> float:
        """Total mass [kg] (Pinocchio)."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def selection(self) -> np.ndarray:
        """Actuation matrix ``S`` (n_actuated x nv): Pinocchio joint torques ``tau = S.T @ u``."""
        s = np.zeros((len(self.actuated_joints), self.model.nv))
        for i, name in enumerate(self.actuated_joints):
            s[i, self.model.joints[self.model.getJointId(name)].idx_v] = 1.0
        return s

    def mj_spec(self) -> mujoco.MjSpec:
        """A fresh MuJoCo spec of the default plant, to be modified and compiled by a scenario.

        Returns:
            A new spec each call; changing it never changes ``mj_model`` or later specs.
        """
        return self._spec_factory()

    def make_mj_data(self, mj_model: mujoco.MjModel | None = None) -> mujoco.MjData:
        """MuJoCo data at the home pose, after ``mj_forward``.

        Args:
            mj_model: a plant compiled from :meth:`mj_spec`; default ``mj_model``.

        Returns:
            The data.
        """
        mj_model = self.mj_model if mj_model is None else mj_model
        data = mujoco.MjData(mj_model)
        mujoco.mj_resetDataKeyframe(mj_model, data, mj_model.key(HOME_KEY).id)
        mujoco.mj_forward(mj_model, data)
        return data

    def mj_to_pin(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo ``(qpos, qvel)`` to Pinocchio ``(q, v)``; see :class:`StateMap`."""
        return self.state_map.mj_to_pin(qpos, qvel)

    def pin_to_mj(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio ``(q, v)`` to MuJoCo ``(qpos, qvel)``; see :class:`StateMap`."""
        return self.state_map.pin_to_mj(q, v)


def assemble(
    name: str,
    path: Path,
    model: pin.Model,
    base_spec: Callable[[], mujoco.MjSpec],
    contact_frames: Mapping[str, str],
    home_joints: Mapping[str, float],
    notes: tuple[str, ...] = (),
) -> Robot:
    """Check a Pinocchio model against the plant of the same description and wrap both.

    Args:
        name: the catalogue name.
        path: the description file.
        model: the Pinocchio model; its root joint placement is set to identity (MuJoCo's free
            joint coordinates are the body pose in the world) and its armature to MuJoCo's.
        base_spec: builds the plant spec (robot, floor, contact sites and geoms, torque motors)
            without keyframe.
        contact_frames: contact frame name -> MuJoCo contact geom name; the MuJoCo site of each
            frame carries the frame's name.
        home_joints: joint angles [rad] of the home pose; the others are zero. The base is raised
            so the lowest contact geom touches the floor.
        notes: what the import changed or dropped.

    Returns:
        The robot.

    Raises:
        ModelError: if the models do not pair up (joints, sizes, frames, sites).
    """
    spec = base_spec()
    try:
        mj_model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"MuJoCo cannot compile the plant: {exc}", path=str(path)) from exc
    state_map = StateMap.from_models(model, mj_model, str(path))
    if state_map.floating:
        model.jointPlacements[1] = pin.SE3.Identity()
    v0 = model.nv - state_map.v_from_qvel.size
    if np.any(mj_model.dof_armature[:v0]):
        raise ModelError("armature on the free joint is not supported", path=str(path))
    armature = np.zeros(model.nv)
    armature[v0:] = mj_model.dof_armature[state_map.v_from_qvel]
    model.armature = armature

    for frame, geom in contact_frames.items():
        if not model.existFrame(frame):
            raise ModelError(f"contact frame {frame!r} is not a Pinocchio frame", path=str(path))
        for kind, obj in ((mujoco.mjtObj.mjOBJ_SITE, frame), (mujoco.mjtObj.mjOBJ_GEOM, geom)):
            if mujoco.mj_name2id(mj_model, kind, obj) < 0:
                raise ModelError(
                    f"MuJoCo plant has no {kind.name[6:].lower()} {obj!r}", path=str(path)
                )

    actuated = tuple(
        sorted(
            (mj_model.actuator(i).name for i in range(mj_model.nu)),
            key=lambda joint: model.joints[model.getJointId(joint)].idx_v,
        )
    )
    if list(actuated) != [mj_model.actuator(i).name for i in range(mj_model.nu)]:
        raise ModelError("plant actuators are not in Pinocchio joint order", path=str(path))
    limits = np.array([mj_model.actuator(j).ctrlrange[1] for j in actuated])
    effort = model.effortLimit.copy()
    for joint, limit in zip(actuated, limits, strict=True):
        effort[model.joints[model.getJointId(joint)].idx_v] = limit
    model.effortLimit = effort

    q0 = pin.neutral(model)
    for joint, angle in home_joints.items():
        q0[model.joints[model.getJointId(joint)].idx_q] = angle
    qpos0, _ = state_map.pin_to_mj(q0, np.zeros(model.nv))
    if state_map.floating:
        qpos0[2] -= lowest_point(mj_model, qpos0, contact_frames.values())
        q0[2] = qpos0[2]

    def spec_factory() -> mujoco.MjSpec:
        fresh = base_spec()
        fresh.add_key(name=HOME_KEY, qpos=qpos0.tolist())
        return fresh

    return Robot(
        name=name,
        description_path=path,
        model=model,
        data=model.createData(),
        mj_model=spec_factory().compile(),
        state_map=state_map,
        contact_frames=tuple(contact_frames),
        mj_contact_sites={frame: frame for frame in contact_frames},
        mj_contact_geoms=dict(contact_frames),
        actuated_joints=actuated,
        torque_limits=limits,
        q0=q0,
        notes=notes,
        _spec_factory=spec_factory,
    )
