"""The quadruped plant with model error on purpose, and the robust bounds set from that error.

The controller's Pinocchio model is the nominal robot. The MuJoCo plant differs from it as
a real robot does (000_98b9b23efc42d050.txt, (1)-(4)):

- a payload on the trunk (a box, ``payload`` times the trunk mass, at ``payload_offset``
  in the trunk frame), a parametric error;
- every link's mass and inertia scaled by a factor drawn from ``1 +- link_mass_error``
  (one factor per Pinocchio body, i.e. per group of MuJoCo bodies fused into one joint
  body), a parametric error;
- joint stick-slip friction the controller does not model (Coulomb ``joint_friction``,
  viscous ``joint_damping``, both relative to each joint's torque limit), the
  unstructured ``F(q, qd, t)`` / ``tau_d`` of (1), (3);
- foot friction ``friction_scale`` times the coefficient the controller assumes, as
  Coulomb's circular cone (MuJoCo's elliptic cone: the default pyramidal cone with
  ``condim`` 3 is the diamond ``|f_x| + |f_y| <= mu f_n``, which holds only ``0.71 mu``
  diagonally, and its soft-constraint creep let loaded feet slide by centimetres in a
  sideways crawl).

:meth:`ModelMismatch.bounds` turns these into the bounds of the robust term: ``rho`` of
(2) on ``|K - K0|`` (the payload's inertial parameters plus ``link_mass_error`` times
every body's) and ``w = (w1, w2, w3)`` of (3) (``w1`` the norm of the Coulomb friction
torques over the joints, ``w3`` the largest viscous coefficient).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

from robots import Robot
from sims.quadruped.terrain import Terrain
from workbench.errors import ScenarioError

PAYLOAD_BODY = "payload"
"""Name of the payload body in the plant."""

FOOT_SOLREF = (0.004, 1.0)
"""MuJoCo contact time constant [s] and damping ratio of the feet: stiffer than the default
(0.02, 1), whose soft contact lets a loaded foot creep by centimetres per second."""


class RobustBounds(NamedTuple):
    """The uncertainty bounds of (2)-(4), on scaled parameters.

    (2) bounds ``|K - K0|`` by one number although ``K`` mixes masses [kg], first moments
    [kg m] and inertias [kg m^2]; the bound is therefore put on the scaled parameters
    ``K_s = K / scale`` (``scale`` the size of each parameter: its nominal magnitude plus
    the payload's), ``|K_s - K0_s| <= rho``, with the regressor ``Y_s = Y diag(scale)`` so
    that ``Y_s K_s = Y K``.

    Attributes:
        rho: bound on ``|K_s - K0_s|`` of (2) [-].
        w: ``(w1, w2, w3)`` of (3) [N m, N m/rad, N m s/rad].
        scale: the parameter scale (10 nb,) [kg, kg m, kg m^2].
    """

    rho: float
    w: np.ndarray
    scale: np.ndarray


@dataclass(frozen=True)
class ModelMismatch:
    """How the plant differs from the controller's model.

    Attributes:
        payload: payload mass as a fraction of the trunk mass [-] (0 for none, up to 0.3).
        payload_offset: payload position in the trunk frame, as fractions of the trunk's
            half-extents along x, y, z (the half-extents are taken from the foot spread).
        link_mass_error: largest relative error of each link's mass and inertia [-].
        friction_scale: plant foot friction / assumed friction [-] (<= 1: lower in the plant).
        joint_friction: Coulomb friction of each plant joint as a fraction of its torque
            limit [-] (unmodelled).
        joint_damping: viscous friction of each plant joint, its torque limit times this
            [1/(rad/s)] (unmodelled).
    """

    payload: float = 0.0
    payload_offset: tuple[float, float, float] = (0.3, 0.2, 0.1)
    link_mass_error: float = 0.1
    friction_scale: float = 0.75
    joint_friction: float = 0.004
    joint_damping: float = 0.001

    def __post_init__(self) -> None:
        checks = {
            "payload": (self.payload, 0.0, 1.0),
            "link_mass_error": (self.link_mass_error, 0.0, 0.5),
            "friction_scale": (self.friction_scale, 1e-3, 2.0),
            "joint_friction": (self.joint_friction, 0.0, np.inf),
            "joint_damping": (self.joint_damping, 0.0, np.inf),
        }
        for name, (value, lo, hi) in checks.items():
            if not lo <= value <= hi:
                raise ScenarioError(f"{name} = {value}; valid range [{lo}, {hi}]")

    def payload_mass(self, robot: Robot) -> float:
        """The payload mass [kg]."""
        return self.payload * float(robot.model.inertias[1].mass)

    def payload_position(self, robot: Robot) -> np.ndarray:
        """The payload position in the trunk frame [m]."""
        return np.asarray(self.payload_offset) * trunk_half_extents(robot)

    def bounds(self, robot: Robot, scale: float = 1.0) -> RobustBounds:
        """``rho`` of (2) and ``w`` of (3) that cover this mismatch.

        ``rho = |dK_payload / scale| + link_mass_error |K0 / scale|`` (triangle inequality
        over the payload, a point mass ``m_p`` at ``c`` on the trunk, ``dK = m_p (1, c,
        [c]x'[c]x)`` in Pinocchio's parameter order, and the scaled bodies), with
        ``scale = |K0| + |dK_payload|`` (floored at 1e-6),
        ``w1 = |joint_friction tau_max|``, ``w2 = 0``, ``w3 = max(joint_damping tau_max)``
        (the viscous torque's norm is at most ``w3 |qd|``).

        Args:
            robot: the nominal robot.
            scale: multiplies both bounds (1 is the mismatch itself; > 1 is conservative).
        """
        m = self.payload_mass(robot)
        c = self.payload_position(robot)
        inertia = m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        k0 = nominal_parameters(robot.model)
        dk = np.zeros_like(k0)
        dk[:10] = [m, *(m * c), inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                   inertia[1, 2], inertia[2, 2]]
        size = np.maximum(np.abs(k0) + np.abs(dk), 1e-6)
        rho = float(
            np.linalg.norm(dk / size) + self.link_mass_error * np.linalg.norm(k0 / size)
        )
        lim = np.asarray(robot.torque_limits, dtype=float)
        w = np.array([
            float(np.linalg.norm(self.joint_friction * lim)), 0.0,
            float(np.max(self.joint_damping * lim)),
        ])
        return RobustBounds(scale * rho, scale * w, size)


def nominal_parameters(model: pin.Model) -> np.ndarray:
    """``K0`` of (2): the 10 dynamic parameters of every body, stacked (10 (njoints - 1),)."""
    return np.concatenate(
        [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    )


def trunk_half_extents(robot: Robot) -> np.ndarray:
    """Half-extents of the trunk box [m], estimated from the feet at the home pose."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    feet = np.array([data.oMf[robot.model.getFrameId(f)].translation for f in robot.contact_frames])
    hx = 0.5 * (feet[:, 0].max() - feet[:, 0].min())
    hy = 0.25 * (feet[:, 1].max() - feet[:, 1].min())
    return np.array([hx, hy, 0.25 * hy])


def _joint_body_of(mj_model: mujoco.MjModel) -> dict[int, str]:
    """MuJoCo body id -> name of the joint that moves it (its own or its nearest ancestor's)."""
    out: dict[int, str] = {}
    for b in range(1, mj_model.nbody):
        a = b
        while mj_model.body_jntnum[a] == 0 and a > 0:
            a = int(mj_model.body_parentid[a])
        if a > 0:
            out[b] = mj_model.joint(int(mj_model.body_jntadr[a])).name
    return out


def build_plant(
    robot: Robot,
    mismatch: ModelMismatch,
    terrain: Terrain,
    mu: float,
    random_state: np.random.Generator,
) -> tuple[mujoco.MjModel, np.ndarray]:
    """Compile the plant: robot spec, terrain, payload, scaled links, friction.

    Args:
        robot: the nominal robot.
        mismatch: how the plant differs from the model.
        terrain: the ground.
        mu: the friction coefficient the controller assumes; the feet get
            ``mu * friction_scale`` (and contact priority, so the ground's does not count).
        random_state: draws the link mass factors and the terrain.

    Returns:
        The compiled model and the link mass factors drawn (one per Pinocchio body after the
        trunk, in Pinocchio joint order).
    """
    spec = robot.mj_spec()
    joint_of = _joint_body_of(robot.mj_model)
    pin_names = [robot.model.names[j] for j in range(2, robot.model.njoints)]
    e = mismatch.link_mass_error
    factors = 1.0 + random_state.uniform(-e, e, size=len(pin_names))
    factor_of = dict(zip(pin_names, factors, strict=True))
    for b, joint in joint_of.items():
        f = factor_of.get(joint)
        if f is None:
            continue
        body = spec.body(robot.mj_model.body(b).name)
        if body.mass <= 0.0:
            continue
        body.mass = body.mass * f
        body.inertia = np.asarray(body.inertia) * f
        body.fullinertia = np.asarray(body.fullinertia) * f
    for joint, lim in zip(robot.actuated_joints, robot.torque_limits, strict=True):
        spec.joint(joint).frictionloss = mismatch.joint_friction * lim
        spec.joint(joint).damping = [mismatch.joint_damping * lim, 0.0, 0.0]
    if mismatch.payload > 0.0:
        trunk = spec.body(robot.mj_model.body(1).name)
        size = 0.25 * trunk_half_extents(robot)
        load = trunk.add_body(name=PAYLOAD_BODY, pos=mismatch.payload_position(robot).tolist())
        m = mismatch.payload_mass(robot)
        load.explicitinertial = True
        load.mass = m
        load.inertia = (m / 3.0 * (size @ size - size**2)).tolist()  # a solid box
        load.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=size.tolist(), contype=0, conaffinity=0,
            rgba=[0.9, 0.5, 0.1, 1.0],
        )
    for frame in robot.contact_frames:
        geom = spec.geom(robot.mj_contact_geoms[frame])
        geom.friction = [mu * mismatch.friction_scale, 0.005, 0.0001]
        geom.priority = 2
        geom.solref = list(FOOT_SOLREF)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    terrain.add_to(spec, random_state)
    return spec.compile(), factors
