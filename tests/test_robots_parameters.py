"""The project's own robots carry the numbers of their source documents, in both models."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from robots import actuators
from robots.plant import full_mass_matrix


def _mj_body(robot: robots.Robot, name: str) -> int:
    return mujoco.mj_name2id(robot.mj_model, mujoco.mjtObj.mjOBJ_BODY, name)


def _yaw_inertia_about_com(mass_matrix: np.ndarray, mass: float, com_local: np.ndarray) -> float:
    """Yaw inertia about the CoM from the base block of a floating-base mass matrix."""
    about_origin = mass_matrix[3:6, 3:6]
    shift = mass * (com_local @ com_local * np.eye(3) - np.outer(com_local, com_local))
    return float((about_origin - shift)[2, 2])


def test_skidsteer_mass_inertia_and_geometry() -> None:
    """003, Section IV: M = 120 kg, J = 5 kg m^2, w = 0.25 m, lf = lr = 0.2 m, r = 0.16 m."""
    robot = robots.load("skidsteer4wd")
    m = robot.mj_model
    assert robot.mass == pytest.approx(120.0, abs=1e-9)
    assert m.body_mass.sum() == pytest.approx(120.0, abs=1e-9)
    d = robot.make_mj_data()
    q, _ = robot.mj_to_pin(d.qpos, d.qvel)
    com_local = pin.centerOfMass(robot.model, robot.data, q) - q[0:3]
    pin_mass = pin.crba(robot.model, robot.data, q)
    pin_mass = np.triu(pin_mass) + np.triu(pin_mass, 1).T
    assert _yaw_inertia_about_com(pin_mass, robot.mass, com_local) == pytest.approx(5.0, abs=1e-9)
    mj_mass = full_mass_matrix(m, d)
    mj_com = d.subtree_com[_mj_body(robot, "chassis")] - d.qpos[0:3]
    assert _yaw_inertia_about_com(mj_mass, robot.mass, mj_com) == pytest.approx(5.0, abs=1e-9)
    for corner, (x, y) in {"fl": (0.2, 0.25), "fr": (0.2, -0.25), "rl": (-0.2, 0.25)}.items():
        wheel = m.geom(f"{corner}_wheel")
        assert wheel.size[0] == pytest.approx(0.16)
        np.testing.assert_allclose(m.body(f"{corner}_wheel").pos, [x, y, 0.0])
    assert d.qpos[2] == pytest.approx(0.16)


def test_minihumanoid_mass_com_height_and_soles() -> None:
    """001, Table I: m = 1.5 kg, zc = 0.18 m; soles 7 x 5 cm with sensors at the corners."""
    robot = robots.load("minihumanoid")
    assert robot.mass == pytest.approx(1.5, abs=1e-9)
    assert robot.mj_model.body_mass.sum() == pytest.approx(1.5, abs=1e-9)
    com = pin.centerOfMass(robot.model, robot.data, robot.q0)
    assert com[2] == pytest.approx(0.18, abs=1e-4)
    d = robot.make_mj_data()
    assert d.subtree_com[0][2] == pytest.approx(0.18, abs=1e-4)
    pin.framesForwardKinematics(robot.model, robot.data, robot.q0)
    for side in ("l", "r"):
        corners = np.array(
            [
                robot.data.oMf[robot.model.getFrameId(f"{side}_sole_f{i}")].translation
                for i in range(1, 5)
            ]
        )
        assert np.ptp(corners[:, 0]) == pytest.approx(0.07)
        assert np.ptp(corners[:, 1]) == pytest.approx(0.05)
        np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-12)


def test_minihumanoid_sole_sensors_weigh_the_robot() -> None:
    """The eight corner touch sensors of (12) carry the weight once the robot has settled."""
    robot = robots.load("minihumanoid")
    spec = robot.mj_spec()
    actuators.use_position_servos(spec, kp=2.0, torque_limits=1.5, kv=0.05)
    m = spec.compile()
    d = robot.make_mj_data(m)
    d.ctrl[:] = 0.0
    for _ in range(300):
        mujoco.mj_step(m, d)
    touch = d.sensordata[: m.nsensor]
    assert m.nsensor == 8
    assert touch.sum() == pytest.approx(robot.mass * 9.81, rel=0.02)
    assert np.all(touch > 0.0)


def test_lwr_parameters() -> None:
    """002, Tables 4.1, 4.2, 4.4 and Section 3.2.1."""
    robot = robots.load("lwr")
    m = robot.mj_model
    assert m.body("body").mass[0] == pytest.approx(5.0)
    for leg in ("fl", "fr", "rl", "rr"):
        for link in ("l1", "l2", "l3"):
            assert m.body(f"{leg}_{link}").mass[0] == pytest.approx(0.5)
        assert m.body(f"{leg}_wheel").mass[0] == pytest.approx(0.132)
        assert m.body(f"{leg}_omni").mass[0] == pytest.approx(0.175)
        assert m.geom(f"{leg}_wheel").size[0] == pytest.approx(0.05)
        assert m.geom(f"{leg}_omni").size[0] == pytest.approx(0.05)
        hip = robot.model.getJointId(f"{leg}_hip")
        idx = robot.model.joints[hip].idx_q
        assert robot.model.upperPositionLimit[idx] == pytest.approx(np.pi / 2)
        assert robot.model.lowerPositionLimit[idx] == pytest.approx(-np.pi / 2)
        for j in ("j1", "j2"):
            spring = m.joint(f"{leg}_{j}_spring")
            assert m.jnt_stiffness[spring.id] == pytest.approx(11.92)
            assert m.dof_damping[spring.dofadr[0]] == pytest.approx(0.477)
            assert m.dof_frictionloss[spring.dofadr[0]] == pytest.approx(0.010)
            assert f"{leg}_{j}_spring" not in robot.actuated_joints
        lengths = [m.body(f"{leg}_{b}").pos[2] for b in ("j1_link", "j2_link", "wheel")]
        np.testing.assert_allclose(lengths, [-0.186, -0.168, -0.130])
    torque = dict(zip(robot.actuated_joints, robot.torque_limits, strict=True))
    assert torque["fl_hip"] == pytest.approx(2.853 * 6.5, rel=1e-4)
    assert torque["fl_j1"] == pytest.approx(2.140 * 6.5, rel=1e-3)
    assert torque["fl_wheel"] == pytest.approx(0.446 * 6.5, rel=1e-3)


def test_dc_motor_torque_follows_table_4_4() -> None:
    """(4.1) of 002: joint torque = n k (u - k n qdot) / R, voltage clamped to +-12 V."""
    robot = robots.load("lwr")
    spec = robot.mj_spec()
    actuators.use_dc_motors(spec, resistance=1.7, motor_constant=2.140, gear=2.0, vmax=12.0)
    m = spec.compile()
    d = robot.make_mj_data(m)
    j1 = list(robot.actuated_joints).index("fl_j1")
    dof = m.joint("fl_j1").dofadr[0]
    d.qvel[dof] = 0.3
    d.ctrl[j1] = 20.0  # clamped to 12 V
    mujoco.mj_forward(m, d)
    expected = 2.0 * 2.140 * (12.0 - 2.140 * 2.0 * 0.3) / 1.7
    assert d.qfrc_actuator[dof] == pytest.approx(expected, rel=1e-12)


def test_position_servo_saturates() -> None:
    """001, eq. (3): torque proportional to the position error, saturated beyond the AC zone."""
    robot = robots.load("minihumanoid")
    kp = actuators.kp_from_proportional_zone(1.5)
    assert kp * np.radians(actuators.AX12_PROPORTIONAL_ZONE_DEG) == pytest.approx(1.5)
    spec = robot.mj_spec()
    actuators.use_position_servos(spec, kp=kp, torque_limits=1.5)
    m = spec.compile()
    d = robot.make_mj_data(m)
    knee = list(robot.actuated_joints).index("l_knee")
    dof = m.joint("l_knee").dofadr[0]
    d.ctrl[knee] = np.radians(10.0)
    mujoco.mj_forward(m, d)
    assert d.qfrc_actuator[dof] == pytest.approx(kp * np.radians(10.0), rel=1e-12)
    d.ctrl[knee] = np.radians(40.0)
    mujoco.mj_forward(m, d)
    assert d.qfrc_actuator[dof] == pytest.approx(1.5, rel=1e-12)
