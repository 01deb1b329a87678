"""Every robot of the catalogue: Pinocchio and MuJoCo agree, and the conversions round-trip.

Agreement is checked at 20 seeded random states per robot: total mass, CoM, mass matrix (with
armature), bias forces (gravity + Coriolis; MuJoCo's ``qfrc_bias`` and Pinocchio's RNEA both
leave out passive spring and damper forces), and the position, orientation and Jacobian of every
contact frame. MuJoCo quantities are in ``qvel`` coordinates and Pinocchio's in ``v``
coordinates; they are compared through ``T`` with ``v = T qvel`` (``StateMap.velocity_map``):
``M_mj = T' M_pin T``, ``J_mj = J_pin T``, and the bias ``b_mj = T' rnea(q, v, dT/dt qvel)``:
with the base linear velocity in the world frame, MuJoCo's zero acceleration is a Pinocchio
acceleration ``-omega x v`` of the base (``StateMap.qacc_to_pin``). Pinocchio's
``nonLinearEffects`` is checked against the same bias at zero base angular velocity, where the
two coincide.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from robots import actuators
from robots.plant import full_mass_matrix, lowest_point
from workbench.errors import ModelError

TOL = 1e-6
N_STATES = 20


def _relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest absolute difference, relative to the largest entry of ``b`` (at least 1e-12)."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


def random_mj_state(robot: robots.Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random MuJoCo state: random base pose, joints uniform in their range (or +-pi)."""
    m = robot.mj_model
    qpos = np.empty(m.nq)
    for j in range(m.njnt):
        adr = m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            qpos[adr : adr + 3] = rng.uniform(-1.0, 1.0, 3)
            quat = rng.normal(size=4)
            qpos[adr + 3 : adr + 7] = quat / np.linalg.norm(quat)
        else:
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            qpos[adr] = rng.uniform(lo, hi)
    qvel = rng.normal(size=m.nv)
    return qpos, qvel


@pytest.fixture(scope="module", params=robots.names())
def robot(request: pytest.FixtureRequest) -> robots.Robot:
    return robots.load(request.param)


def _states(robot: robots.Robot):
    rng = np.random.default_rng(20240611)
    for _ in range(N_STATES):
        yield random_mj_state(robot, rng)


def _pinocchio_quantities(robot: robots.Robot, qpos: np.ndarray, qvel: np.ndarray):
    model, data = robot.model, robot.data
    q, v = robot.mj_to_pin(qpos, qvel)
    mass_matrix = pin.crba(model, data, q)
    mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
    bias = pin.rnea(model, data, q, v, robot.state_map.qacc_to_pin(qpos, qvel, 0 * qvel)).copy()
    com = pin.centerOfMass(model, data, q).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return mass_matrix, bias, com


def test_mass_com_mass_matrix_and_bias_agree(robot: robots.Robot) -> None:
    m = robot.mj_model
    d = mujoco.MjData(m)
    assert robot.mass == pytest.approx(float(m.body_mass.sum()), rel=TOL)
    for qpos, qvel in _states(robot):
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        mj_mass = full_mass_matrix(m, d)
        t = robot.state_map.velocity_map(qpos)
        pin_mass, pin_bias, pin_com = _pinocchio_quantities(robot, qpos, qvel)
        assert _relative_error(pin_com, d.subtree_com[0]) < TOL
        assert _relative_error(t.T @ pin_mass @ t, mj_mass) < TOL
        assert _relative_error(t.T @ pin_bias, d.qfrc_bias) < TOL
        if robot.floating:
            d.qvel[3:6] = 0.0
            mujoco.mj_forward(m, d)
            q, v = robot.mj_to_pin(qpos, d.qvel)
            nle = pin.nonLinearEffects(robot.model, robot.data, q, v)
            assert _relative_error(t.T @ nle, d.qfrc_bias) < TOL


def test_contact_frames_agree(robot: robots.Robot) -> None:
    m = robot.mj_model
    d = mujoco.MjData(m)
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    assert robot.contact_frames
    for qpos, qvel in _states(robot):
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        q, v = robot.mj_to_pin(qpos, qvel)
        t = robot.state_map.velocity_map(qpos)
        _pinocchio_quantities(robot, qpos, qvel)
        for frame in robot.contact_frames:
            fid = robot.model.getFrameId(frame)
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, robot.mj_contact_sites[frame])
            placement = robot.data.oMf[fid]
            assert _relative_error(placement.translation, d.site_xpos[site]) < TOL
            assert _relative_error(placement.rotation, d.site_xmat[site].reshape(3, 3)) < TOL
            jac = pin.getFrameJacobian(
                robot.model, robot.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            assert _relative_error(jac[:3] @ t, jacp) < TOL
            assert _relative_error(jac[3:] @ t, jacr) < TOL
            assert _relative_error(jac @ v, np.concatenate([jacp @ qvel, jacr @ qvel])) < TOL


def test_conversions_round_trip(robot: robots.Robot) -> None:
    for qpos, qvel in _states(robot):
        q, v = robot.mj_to_pin(qpos, qvel)
        back_qpos, back_qvel = robot.pin_to_mj(q, v)
        np.testing.assert_allclose(back_qpos, qpos, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back_qvel, qvel, rtol=0, atol=1e-14)
        t = robot.state_map.velocity_map(qpos)
        np.testing.assert_allclose(t @ qvel, v, rtol=0, atol=1e-14)
        if robot.floating:
            assert q[3:7] == pytest.approx([qpos[4], qpos[5], qpos[6], qpos[3]], abs=0)


def test_home_pose_rests_on_the_floor(robot: robots.Robot) -> None:
    d = robot.make_mj_data()
    q, _ = robot.mj_to_pin(d.qpos, d.qvel)
    np.testing.assert_array_equal(q, robot.q0)
    geoms = robot.mj_contact_geoms.values()
    assert lowest_point(robot.mj_model, d.qpos, geoms) == pytest.approx(0.0, abs=1e-12)


def test_plant_stands_under_gravity(robot: robots.Robot) -> None:
    """0.5 s on the floor, actuated joints held at home by saturated position servos.

    Stiffness 10 m g h (h: home base height) per joint, critical damping from the mass matrix.
    """
    d0 = robot.make_mj_data()
    dof = [robot.mj_model.joint(j).dofadr[0] for j in robot.actuated_joints]
    qadr = [robot.mj_model.joint(j).qposadr[0] for j in robot.actuated_joints]
    weight = robot.mass * -robot.mj_model.opt.gravity[2]
    height0 = d0.qpos[2]
    kp = 10.0 * weight * height0
    kv = 2.0 * np.sqrt(kp * np.diag(full_mass_matrix(robot.mj_model, d0))[dof])
    spec = robot.mj_spec()
    actuators.use_position_servos(spec, kp, robot.torque_limits, kv=kv)
    m = spec.compile()
    d = robot.make_mj_data(m)
    d.ctrl[:] = d.qpos[qadr]
    steps = int(round(0.5 / m.opt.timestep))
    normal = []
    force = np.zeros(6)
    for step in range(steps):
        mujoco.mj_step(m, d)
        if step >= steps - 100:
            total = 0.0
            for i in range(d.ncon):
                mujoco.mj_contactForce(m, d, i, force)
                total += force[0] * d.contact[i].frame[2]
            normal.append(total)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert d.qpos[2] > 0.9 * height0
    assert np.mean(normal) == pytest.approx(weight, rel=0.25)


def test_mj_spec_is_fresh(robot: robots.Robot) -> None:
    spec = robot.mj_spec()
    spec.worldbody.add_body(name="obstacle").add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[1, 1, 1]
    )
    assert spec.compile().nbody == robot.mj_model.nbody + 1
    assert robot.mj_spec().compile().nbody == robot.mj_model.nbody


def test_actuators_are_torque_motors_in_joint_order(robot: robots.Robot) -> None:
    m = robot.mj_model
    assert m.nu == len(robot.actuated_joints) == robot.torque_limits.size
    for i, joint in enumerate(robot.actuated_joints):
        assert m.joint(int(m.actuator_trnid[i, 0])).name == joint
        assert m.actuator_gainprm[i, 0] == 1.0 and m.actuator_biastype[i] == 0
        np.testing.assert_array_equal(
            m.actuator_ctrlrange[i], [-robot.torque_limits[i], robot.torque_limits[i]]
        )
    s = robot.selection
    assert s.shape == (m.nu, robot.model.nv)
    np.testing.assert_array_equal(s.sum(axis=1), np.ones(m.nu))


def test_unknown_robot_lists_the_catalogue() -> None:
    with pytest.raises(ModelError) as err:
        robots.load("no_such_robot")
    assert str(err.value) == (
        "unknown robot 'no_such_robot'; the catalogue is: " + ", ".join(robots.names())
    )
    assert not isinstance(err.value, KeyError)


def test_catalogue_table() -> None:
    rows = robots.catalogue_table()
    assert [row["name"] for row in rows] == robots.names()
    for row in rows:
        robot = robots.load(row["name"])
        assert row["dof"] == robot.model.nv == robot.mj_model.nv
        assert row["mass"] == pytest.approx(float(robot.mj_model.body_mass.sum()))
        assert row["contact_frames"] == list(robot.contact_frames)


def test_reader_is_mj_to_pin(robot: robots.Robot) -> None:
    d = robot.make_mj_data()
    read = robot.state_map.reader(d.qpos, d.qvel)
    for qpos, qvel in _states(robot):
        d.qpos[:], d.qvel[:] = qpos, qvel
        q, v = read()
        q0, v0 = robot.mj_to_pin(qpos, qvel)
        np.testing.assert_array_equal(q, q0)  # bit for bit
        np.testing.assert_array_equal(v, v0)
        assert not np.shares_memory(q, d.qpos) and not np.shares_memory(v, d.qvel)
    with pytest.raises(ModelError, match="float64 qpos"):
        robot.state_map.reader(d.qpos[:-1], d.qvel)
