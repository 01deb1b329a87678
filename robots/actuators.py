"""Actuator models written into a MuJoCo spec: torque motors, position servos, DC motors.

Every robot's default spec drives its actuated joints with torque motors (:func:`use_torque_motors`,
ctrl = joint torque [N m]). A scenario that needs another actuator model replaces them in a fresh
spec (``robot.mj_spec()``) before compiling; each function keeps one actuator per joint, named after
the joint, in the order the joints are given, so ``ctrl[i]`` drives ``joints[i]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from workbench.errors import ModelError

AX12_PROPORTIONAL_ZONE_DEG = 18.56
"""Position error [deg] over which the AX-12 torque grows linearly to saturation (001, Fig. 3)."""

AX12_DEAD_ZONE_DEG = 0.29
"""The AX-12 dead zone ("B zone") [deg] (001, Fig. 3); a scenario applies it to its command."""


def _actuated_joints(spec: mujoco.MjSpec, joints: Sequence[str] | None) -> list[str]:
    """The joints to (re)actuate: ``joints`` if given, else the targets of the spec's actuators."""
    if joints is not None:
        return list(joints)
    return [act.target for act in spec.actuators]


def _replace(spec: mujoco.MjSpec, joints: list[str]) -> list[mujoco.MjsActuator]:
    """Delete every actuator acting on ``joints`` and add a fresh one per joint, in order."""
    known = {joint.name for joint in spec.joints}
    missing = [name for name in joints if name not in known]
    if missing:
        raise ModelError(f"no such joints in the spec: {missing}")
    for act in list(spec.actuators):
        if act.target in joints:
            spec.delete(act)
    actuators = []
    for name in joints:
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuators.append(act)
    return actuators


def use_torque_motors(
    spec: mujoco.MjSpec, joints: Sequence[str], torque_limits: Sequence[float] | np.ndarray
) -> None:
    """Drive ``joints`` with ideal torque motors, ctrl = torque [N m], clamped to the limits.

    Args:
        spec: the spec to modify in place.
        joints: joint names, in control order.
        torque_limits: symmetric torque limit [N m] per joint.
    """
    limits = np.asarray(torque_limits, dtype=float)
    for act, limit in zip(_replace(spec, list(joints)), limits, strict=True):
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-limit, limit]


def kp_from_proportional_zone(
    torque_limit: float, zone_deg: float = AX12_PROPORTIONAL_ZONE_DEG
) -> float:
    """Proportional gain [N m/rad] of a servo whose torque saturates at ``zone_deg`` of error.

    The AX-12 torque profile (001, Fig. 3 and eq. (3), tau = f(u - q)) is linear in the position
    error over the AC zone (18.56 deg) and saturated beyond it.

    Args:
        torque_limit: the saturation torque [N m].
        zone_deg: the error [deg] at which the torque reaches ``torque_limit``.

    Returns:
        ``torque_limit / radians(zone_deg)``.
    """
    return torque_limit / np.radians(zone_deg)


def use_position_servos(
    spec: mujoco.MjSpec,
    kp: ArrayLike,
    torque_limits: ArrayLike,
    kv: ArrayLike = 0.0,
    joints: Sequence[str] | None = None,
) -> None:
    """Replace the actuators of ``joints`` by proportional position servos with saturation.

    torque = clip(kp (ctrl - q) - kv qdot, -limit, limit), ctrl = desired angle [rad]: the
    P-controlled servo of 001, eq. (3). The dead zone (:data:`AX12_DEAD_ZONE_DEG`) is applied by
    the scenario on the command; MuJoCo actuators have no dead zone.

    Args:
        spec: the spec to modify in place.
        kp: proportional gain [N m/rad], one or one per joint
            (see :func:`kp_from_proportional_zone`).
        torque_limits: saturation torque [N m], one or one per joint.
        kv: velocity gain [N m s/rad], one or one per joint.
        joints: the joints, in control order; default: those the spec actuates now.
    """
    names = _actuated_joints(spec, joints)
    n = len(names)
    kps, limits, kvs = (
        np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in (kp, torque_limits, kv)
    )
    for i, act in enumerate(_replace(spec, names)):
        act.set_to_position(kp=float(kps[i]), kv=float(kvs[i]))
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-limits[i], limits[i]]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def use_dc_motors(
    spec: mujoco.MjSpec,
    resistance: float | Sequence[float],
    motor_constant: float | Sequence[float],
    gear: float | Sequence[float] = 1.0,
    vmax: float = 12.0,
    imax: float | None = None,
    joints: Sequence[str] | None = None,
) -> None:
    """Replace the actuators of ``joints`` by voltage-driven DC motors, ctrl = voltage [V].

    The motor of (4.1) in 002, u = R i + k w, with motor torque k i, behind a gear of ratio n:
    w = n qdot and joint torque = n k i = n k/R u - n^2 k^2/R qdot. In MuJoCo this is a general
    actuator with gear n, gain k/R and velocity bias -k^2/R (the actuator velocity is n qdot).
    Table 4.4 of 002 gives k already multiplied by the reduction, for which ``gear=1``.

    Args:
        spec: the spec to modify in place.
        resistance: R [ohm], one or one per joint (Table 4.4: 1.700).
        motor_constant: k [N m/A], one or one per joint (Table 4.4: 2.853 hip, 2.140 non-rigid
            joints, 0.446 wheel).
        gear: reduction n between motor and joint, one or one per joint.
        vmax: voltage limit [V] (Table 4.4: 12).
        imax: current limit [A] (Table 4.4: 6.5); the motor torque is clamped to ``k * imax``.
        joints: the joints, in control order; default: those the spec actuates now.
    """
    names = _actuated_joints(spec, joints)
    n = len(names)
    rs, ks, gears = (
        np.broadcast_to(np.asarray(x, dtype=float), (n,))
        for x in (resistance, motor_constant, gear)
    )
    for i, act in enumerate(_replace(spec, names)):
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = ks[i] / rs[i]
        act.biasprm[0:3] = [0.0, 0.0, -(ks[i] ** 2) / rs[i]]
        act.gear[0] = gears[i]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-vmax, vmax]
        if imax is not None:
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-ks[i] * imax, ks[i] * imax]
