"""The legged-wheeled robot of 002_af88d1007f7aae78.txt as a MuJoCo plant driven by voltages.

The robot is ``robots.load("lwr")`` (Table 4.1 bodies, Table 4.2 springs). This module
replaces its torque motors by the DC motors of (4.1) with the parameters of Table 4.4
(``robots.actuators.use_dc_motors``: R, k with the reduction folded in, gear 1, +-12 V,
6.5 A), and adds the motor's own viscous friction ``B_v`` and static friction ``T_q``
(Table 4.4; "in SimTwo, T_q is defined by the property f_C") as joint damping and friction
loss of the actuated joints. It gives the body and the leg links a collision class that
touches walls and obstacles but not the floor, so that a wall touched is a contact the
scenario can count, and a ``world`` hook lets a scenario add walls, obstacles or moving
people to the spec before it is compiled.

Wheeled mode. The thesis keeps joints 1 and 2 at -65 deg and 130 deg, the lowest height,
held by "cuboid shells" (section 4.2, 4.4.2.1). In this description (omni wheel on a bar
0.11 m along the last link L3, springs limited to +-0.35 rad) that pose tilts L3 by 65 deg,
which lifts the omni wheel off the floor and loads the lower spring by about 5 N m, beyond
its range (0.35 rad x 11.92 N m/rad = 4.2 N m). The wheeled experiments therefore run at
the description's home pose (legs straight, joints 1 and 2 at 0), which puts every driving
wheel under its hip axis, the assumption of the kinematic model (3.9)-(3.12); the
non-rigid joints' state-space controllers hold that pose (no shells), and their springs
stay in series with the wheels as in the thesis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

import robots
from robots.actuators import use_dc_motors
from sims.scenario import Physics

ROBOT = "lwr"
LEGS = ("fl", "fr", "rl", "rr")
"""Leg prefixes in control order (actuators ``<leg>_hip, _j1, _j2, _wheel`` per leg)."""
THESIS_LEG = {"fr": 0, "fl": 1, "rl": 2, "rr": 3}
"""Leg numbers of Table 3.1 (leg 0 at (a, -b): front right; 1 front left; 2, 3 rear)."""
CONTROL_PERIOD = 0.01
"""Low-level control period [s] (section 4.4.1: 10 ms)."""
MOTION_PERIOD = 0.04
"""Motion-control (high-level) period [s]: the UDP packets of Fig. 4.11 every 40 ms."""
WHEEL_RADIUS = 0.05
"""Driving wheel radius [m] (Table 4.1: 0.100 m diameter)."""
VMAX = 12.0
"""Motor voltage limit [V] (Table 4.4)."""
IMAX = 6.5
"""Motor current limit [A] (Table 4.4)."""
ROBOT_RADIUS = 0.45
"""Radius of the disc covering the robot whatever its hip angles [m]: hip at
|(0.25, 0.15)| = 0.29 m from the centre, plus the 0.11 m omni bar and the 0.05 m wheel."""


@dataclass(frozen=True)
class Motor:
    """One row of Table 4.4: the motor-gearbox model seen at the joint (gear ratio 1).

    Attributes:
        resistance: R [ohm].
        constant: k [N m/A], the reduction folded in.
        viscous: B_v [N m s/rad].
        static: T_q [N m] (SimTwo's f_C).
    """

    resistance: float
    constant: float
    viscous: float
    static: float


MOTORS: dict[str, Motor] = {
    "hip": Motor(1.700, 2.853, 0.0402, 0.262),
    "j1": Motor(1.700, 2.140, 0.0402, 0.197),
    "j2": Motor(1.700, 2.140, 0.0402, 0.197),
    "wheel": Motor(1.700, 0.446, 0.0402, 0.0410),
}
"""Table 4.4 per joint kind (joint 0 = hip, joints 1 and 2, wheel)."""

ROBOT_CLASS = 2
"""Collision bit of the body and leg links: they meet walls and obstacles, not the floor."""
WORLD_CONTYPE, WORLD_CONAFFINITY = 2, 3
"""Collision bits of walls and obstacles: they meet the wheels (bit 1) and the links (bit 2)."""


class PlanarPose(NamedTuple):
    """The robot pose of section 4.4.2.1 (GetRobotX, GetRobotY, GetRobotTheta).

    Attributes:
        x: body centre [m], world frame.
        y: [m].
        theta: heading (yaw) [rad].
    """

    x: float
    y: float
    theta: float


def world_geom(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, size: list[float],
               pos: list[float], rgba: list[float],
               kind: mujoco.mjtGeom = mujoco.mjtGeom.mjGEOM_BOX) -> mujoco.MjsGeom:
    """Add a wall, obstacle or person geom that the robot's wheels and links collide with.

    Args:
        spec: the spec being built (unused but for symmetry with the hooks).
        body: the body to attach to (``spec.worldbody`` for static geometry).
        name: geom name.
        size: MuJoCo size (half extents of a box; radius, half height of a cylinder) [m].
        pos: position in ``body`` [m].
        rgba: colour.
        kind: geom type.

    Returns:
        The geom.
    """
    return body.add_geom(
        name=name, type=kind, size=size, pos=pos, rgba=rgba,
        contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, group=0,
        friction=[1.0, 0.005, 0.0001],
    )


def build(world: Callable[[mujoco.MjSpec], None] | None = None, fixed_base: bool = False,
          base_height: float = 1.0, timestep: float = 0.001) -> Physics:
    """Compile the lwr plant with Table 4.4 DC motors.

    Args:
        world: adds walls, obstacles or people to the spec (None for the bare floor).
        fixed_base: weld the body in the air at ``base_height`` (section 4.6.1 keeps "the
            main body of the robot fixed" for the joint step).
        base_height: body height [m] when ``fixed_base``.
        timestep: physics step [s]; the 10 ms control period must be a whole multiple.

    Returns:
        The physics at the home pose (legs straight, wheels on the floor) or, with a fixed
        base, with the legs hanging free.
    """
    robot = robots.load(ROBOT)
    spec = robot.mj_spec()
    joints = list(robot.actuated_joints)
    kinds = [name.split("_", 1)[1] for name in joints]
    use_dc_motors(
        spec,
        resistance=[MOTORS[k].resistance for k in kinds],
        motor_constant=[MOTORS[k].constant for k in kinds],
        vmax=VMAX,
        imax=IMAX,
        joints=joints,
    )
    for name, kind in zip(joints, kinds, strict=True):
        spec.joint(name).damping = [MOTORS[kind].viscous, 0.0, 0.0]
        spec.joint(name).frictionloss = MOTORS[kind].static
    for geom in spec.geoms:
        if geom.contype == 0 and geom.conaffinity == 0 and geom.name != "floor":
            geom.contype, geom.conaffinity = ROBOT_CLASS, 0
    spec.option.timestep = timestep
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    if fixed_base:
        spec.delete(spec.joint("root"))
        spec.delete(spec.key(robots.HOME_KEY))
        spec.body("body").pos = [0.0, 0.0, base_height]
    if world is not None:
        world(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    if not fixed_base:
        mujoco.mj_resetDataKeyframe(model, data, model.key(robots.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    return Physics(model, data)


def wheel_positions() -> np.ndarray:
    """Driving-wheel contact points from the body centre at the home pose, (4, 2) [m].

    Read from the controller's model (Pinocchio forward kinematics of the contact frames
    ``<leg>_wheel_center``), in :data:`LEGS` order: the ``(x, y)`` of Table 3.1.
    """
    robot = robots.load(ROBOT)
    model = robot.model
    data = model.createData()
    q = robot.q0.copy()
    q[:7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]  # the body frame at the world origin
    pin.framesForwardKinematics(model, data, q)
    return np.array(
        [data.oMf[model.getFrameId(f"{leg}_wheel_center")].translation[:2] for leg in LEGS]
    )


class LwrPlant:
    """Read-outs of a compiled lwr plant: the state in Pinocchio's conventions, pose, contacts.

    Args:
        physics: a plant from :func:`build`.
    """

    def __init__(self, physics: Physics) -> None:
        model = physics.model
        robot = robots.load(ROBOT)
        self.floating = model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        self.state_map = robot.state_map
        names = [robot.model.names[j] for j in range(2, robot.model.njoints)]
        # by name: a welded body has no free joint, the Pinocchio model keeps its free flyer
        self._q_joints = np.array([int(model.joint(n).qposadr[0]) for n in names])
        self._v_joints = np.array([int(model.joint(n).dofadr[0]) for n in names])
        self.body_id = int(model.body("body").id)
        robot_bodies = {int(model.body(name).id) for name in _robot_body_names(model)}
        self.robot_geoms = np.array(
            [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in robot_bodies]
        )
        self._is_robot = np.zeros(model.ngeom, dtype=bool)
        self._is_robot[self.robot_geoms] = True
        floor = model.geom("floor").id
        self._is_world = np.zeros(model.ngeom, dtype=bool)
        self._is_world[[g for g in range(model.ngeom) if not self._is_robot[g] and g != floor]] = (
            True
        )

    def state(self, physics: Physics, base: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` in Pinocchio's conventions of ``robots.load("lwr")``.

        A welded body (:func:`build` with ``fixed_base``) is at its fixed pose, at rest.
        ``base=False`` reads the joints only (the floating base left at the origin, at
        rest), for the log's joint read-outs.
        """
        data = physics.data
        if self.floating and base:
            return self.state_map.mj_to_pin(data.qpos, data.qvel)
        q = np.zeros(self.state_map.nq)
        v = np.zeros(self.state_map.nv)
        if not self.floating:
            q[0:3] = physics.model.body_pos[self.body_id]
        q[6] = 1.0  # the quaternion (x, y, z, w) of no rotation
        q[7:] = data.qpos[self._q_joints]
        v[6:] = data.qvel[self._v_joints]
        return q, v

    def pose(self, physics: Physics) -> PlanarPose:
        """The body's planar pose in the world."""
        data = physics.data
        x, y = data.xpos[self.body_id, :2]
        R = data.xmat[self.body_id]
        return PlanarPose(float(x), float(y), float(np.arctan2(R[3], R[0])))

    def world_contacts(self, physics: Physics) -> int:
        """The number of contacts between the robot and walls, obstacles or people."""
        data = physics.data
        if data.ncon == 0:
            return 0
        g = data.contact.geom[: data.ncon]
        a, b = g[:, 0], g[:, 1]
        hit = (self._is_robot[a] & self._is_world[b]) | (self._is_robot[b] & self._is_world[a])
        return int(np.count_nonzero(hit))


def _robot_body_names(model: mujoco.MjModel) -> list[str]:
    """The names of the body ``body`` and every body below it."""
    root = int(model.body("body").id)
    names = []
    for b in range(model.nbody):
        k = b
        while k > 0 and k != root:
            k = int(model.body_parentid[k])
        if k == root:
            names.append(model.body(b).name)
    return names
