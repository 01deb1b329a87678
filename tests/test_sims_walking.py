"""Preview-ZMP walking (001): ZMP (12), converter, short closed-loop runs with thresholds, each
also on a perturbed run (:data:`sims.PERTURBATIONS`)."""

from __future__ import annotations

import dataclasses
from functools import cache

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

import robots
import sims
import solvers
from formulations.laws.preview_control import cart_table
from sims.runner import run_scenario
from sims.walking.com_planner import ComPlanner, TerminalDcmQP, jerk_weight
from sims.walking.controller import (
    Gains,
    Swing,
    Tuning,
    WalkingController,
    WalkingQP,
    WalkingSetup,
    gait_schedule,
    make_plan,
    standing_pose,
    swing_point,
)
from sims.walking.kernels import (
    corner_targets,
    log3,
    quaternion_transpose,
    task_accelerations,
)
from sims.walking.plant import WALKERS, GroundFrame, dead_zone
from sims.walking.scenarios import KNEE_BEND, WalkingParams, support_margins
from sims.walking.servo_converter import AdaptiveTorqueConverter
from sims.walking.zmp_measure import PlantReadings, support_margin, zmp_eq12
from workbench.errors import ScenarioError


def test_eq12_puts_the_zmp_at_the_loaded_corner_and_at_the_centre_when_even():
    l1, l2 = 0.035, 0.025
    assert zmp_eq12(np.array([1.0, 1.0, 1.0, 1.0]), l1, l2) == (0.0, 0.0)
    # f2 front-left alone: (+l1, +l2); f3 rear-right alone: (-l1, -l2)
    assert zmp_eq12(np.array([0.0, 2.0, 0.0, 0.0]), l1, l2) == pytest.approx((l1, l2))
    assert zmp_eq12(np.array([0.0, 0.0, 3.0, 0.0]), l1, l2) == pytest.approx((-l1, -l2))
    # front pair 3:1 over the rear pair: px = l1 (3 - 1) / 4
    assert zmp_eq12(np.array([0.5, 1.5, 0.5, 1.5]), l1, l2) == pytest.approx((l1 / 2, 0.0))


@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_measured_zmps_match_the_plant_forces_summed_here(cone):
    """The compiled sums of the sole sensors (12) and of the contact CoP against the same
    points summed here from the sensor readings and ``mj_contactForce``, mid-walk (single
    and double support), on MuJoCo's pyramidal cones and on elliptic ones (the CoP's
    per-contact path)."""
    scenario = sims.SCENARIOS["humanoid-walk"](controller="lq", duration=0.8,
                                               robot="minihumanoid")
    plants = []

    def check(physics: sims.Physics) -> bool:
        model, data = physics.model, physics.data
        if cone == "elliptic":
            model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
            mujoco.mj_forward(model, data)
        sensors, cop = scenario.sensors, scenario.contact_zmp
        Rg = scenario.Rg
        # eq. (12) per sole, combined by the soles' forces
        f = data.sensordata[sensors.adr]
        total, point = 0.0, np.zeros(3)
        for k in range(sensors.n_feet):
            px, py = zmp_eq12(f[k], sensors.l1[k], sensors.l2[k])
            R = data.site_xmat[sensors.sole_sites[k]].reshape(3, 3)
            point += f[k].sum() * (data.site_xpos[sensors.sole_sites[k]] + R[:, :2] @ [px, py])
            total += f[k].sum()
        meas = sensors.measure(data)
        assert np.array_equal(meas.corners, f)  # the corner sensors read in the same pass
        np.testing.assert_allclose(meas.force, f.sum(axis=1), rtol=1e-12)
        np.testing.assert_allclose(meas.zmp, (Rg.T @ point / total)[:2], rtol=1e-9, atol=1e-12)
        # the CoP of the contacts on the robot's sole geoms
        f6, weight, moment = np.zeros(6), 0.0, np.zeros(3)
        for i in range(data.ncon):
            if not np.isin(data.contact.geom[i], cop.geoms).any():
                continue
            mujoco.mj_contactForce(model, data, i, f6)
            fz = abs(Rg[:, 2] @ (data.contact.frame[i].reshape(3, 3).T @ f6[:3]))
            weight += fz
            moment += fz * data.contact.pos[i]
        np.testing.assert_allclose(cop.measure(model, data), (Rg.T @ moment / weight)[:2],
                                   rtol=1e-9, atol=1e-12)
        plants.append(data.time)
        if cone == "elliptic":
            model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
            mujoco.mj_forward(model, data)
        return True

    def every_100(physics: sims.Physics) -> bool:
        return check(physics) if round(physics.data.time * 1000) % 100 == 0 else True

    result = run_scenario(scenario, on_tick=every_100)
    assert result.status == "ok" and len(plants) == 8


def test_level_ground_skips_the_rotations_with_the_same_numbers():
    """On level ground the ground frame is the world's: the state conversion and both ZMPs
    skip their products with the identity and give the rotated path's numbers to the bit,
    mid-walk (double and single support)."""
    scenario = sims.SCENARIOS["humanoid-walk"](controller="lq", duration=0.8,
                                               robot="minihumanoid")
    checked = []

    def both_ways(physics: sims.Physics) -> bool:
        if round(physics.data.time * 1000) % 200:
            return True
        model, data = physics.model, physics.data
        frame, sensors, cop = scenario.frame, scenario.sensors, scenario.contact_zmp
        assert frame.level and sensors._level and cop._level
        level = [*frame.to_pin(data.qpos, data.qvel), sensors.measure(data).zmp,
                 cop.measure(model, data)]
        frame.level = sensors._level = cop._level = False
        try:
            rotated = [*frame.to_pin(data.qpos, data.qvel), sensors.measure(data).zmp,
                       cop.measure(model, data)]
        finally:
            frame.level = sensors._level = cop._level = True
        for a, b in zip(level, rotated, strict=True):
            assert np.array_equal(a, b, equal_nan=True)
        checked.append(data.time)
        return True

    result = run_scenario(scenario, on_tick=both_ways)
    assert result.status == "ok" and len(checked) == 4


@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_plant_readings_are_the_sensors_the_contacts_and_the_sites_to_the_bit(cone):
    """One compiled call (PlantReadings) reads what SoleSensors.measure, ContactZmp.measure,
    the torque sensors' and the corner sites' gathers read, to the bit, mid-walk on talos
    (double and single support, several contacts: MuJoCo's strided contact arrays), on
    pyramidal cones and on elliptic ones (the CoP's own per-contact path); a sloped
    ground is refused."""
    scenario = sims.SCENARIOS["humanoid-walk"](controller="qp", duration=2.1, robot="talos",
                                               n_steps=2)
    checked = []

    def both(physics: sims.Physics) -> bool:
        if round(physics.data.time * 1000) % 300:
            return True
        model, data = physics.model, physics.data
        if cone == "elliptic":
            model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
            mujoco.mj_forward(model, data)
        meas, check, tau, corners = scenario.readings.read(model, data)
        ref = scenario.sensors.measure(data)
        for a, b in zip(meas, ref, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(check, scenario.contact_zmp.measure(model, data))
        assert np.isfinite(check).all() and data.ncon >= 4
        assert np.array_equal(tau, data.sensordata[scenario.tau_adr])
        assert np.array_equal(corners, data.site_xpos[scenario.corner_sites, :2].reshape(-1))
        checked.append(data.time)
        if cone == "elliptic":
            model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
            mujoco.mj_forward(model, data)
        return True

    result = run_scenario(scenario, on_tick=both)
    assert result.status == "ok" and len(checked) == 7
    slope = sims.SCENARIOS["humanoid-slope"](controller="lq")
    rng = np.random.default_rng(0)
    plant = slope.build_physics(rng)
    slope.initialize_episode(plant, rng)
    assert slope.readings is None
    with pytest.raises(ScenarioError, match="level plants only"):
        PlantReadings(plant.model, slope.sensors, slope.contact_zmp, slope.tau_adr,
                      slope.corner_sites)


def test_level_ground_frame_converts_as_the_robots_state_map_to_the_bit():
    """On level ground GroundFrame.to_pin (one compiled call) gives robots' mj_to_pin
    (MuJoCo's quaternion functions) to the bit: random states with unnormalised, nearly
    unit and identity quaternions, zero root velocities; new arrays each call."""
    robot = robots.load("talos")
    frame = GroundFrame(robot, np.eye(3))
    rng = np.random.default_rng(3)
    nq, nv = robot.mj_model.nq, robot.mj_model.nv
    for i in range(400):
        qpos, qvel = rng.normal(size=nq), rng.normal(size=nv)
        quat = qpos[3:7]
        if i % 2:
            quat /= np.linalg.norm(quat)
            quat += rng.normal(size=4) * 1e-13 * (i % 3)
        if i % 5 == 0:
            quat[:] = (1.0, 0.0, 0.0, 0.0)
        if i % 7 == 0:
            qvel[:3] = 0.0
        q, v = frame.to_pin(qpos, qvel)
        q0, v0 = robot.mj_to_pin(qpos, qvel)
        assert np.array_equal(q, q0) and np.array_equal(v, v0)
        assert frame.to_pin(qpos, qvel)[0] is not q
    strided = np.repeat(qpos, 2)[::2]  # (numpy's path)
    assert np.array_equal(frame.to_pin(strided, qvel)[1], robot.mj_to_pin(qpos, qvel)[1])


def test_support_margin_of_a_rectangle():
    rect = np.array([[-0.035, -0.025], [0.035, -0.025], [0.035, 0.025], [-0.035, 0.025]])
    assert support_margin(rect, np.zeros(2)) == pytest.approx(0.025)
    assert support_margin(rect, np.array([0.045, 0.0])) == pytest.approx(-0.01)
    assert support_margin(rect, np.array([0.0, 0.02])) == pytest.approx(0.005)


def _hull_distance(points: np.ndarray, p: np.ndarray) -> float:
    """The signed distance of ``p`` to the convex hull of ``points`` from scipy's hull."""
    hull = points[ConvexHull(points).vertices]  # counter-clockwise
    e = np.roll(hull, -1, axis=0) - hull
    r = p - hull
    inside = (e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0]) / np.linalg.norm(e, axis=1)
    if np.all(inside >= 0.0):
        return float(inside.min())
    s = np.clip(np.sum(r * e, axis=1) / np.sum(e * e, axis=1), 0.0, 1.0)
    return -float(np.min(np.linalg.norm(r - s[:, None] * e, axis=1)))


def test_support_margins_match_scipy_hulls_and_skip_unloaded_ticks():
    """The compiled monotone chain against scipy's hull on random point sets (inside and
    outside, with repeated and collinear points); per tick only the loaded feet's corners,
    and no margin without a loaded foot or a finite ZMP."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        pts = np.round(rng.normal(size=(int(rng.integers(4, 9)), 2)) * 0.05, 2)
        pts = np.vstack([pts, pts[:1]])  # a repeated point
        if np.linalg.matrix_rank(pts - pts[0]) < 2:
            continue
        p = rng.normal(size=2) * 0.05
        assert support_margin(pts, p) == pytest.approx(_hull_distance(pts, p), abs=1e-12)
    left = np.array([[-0.035, 0.075], [0.035, 0.075], [-0.035, 0.025], [0.035, 0.025]])
    right = left - [0.0, 0.1]
    corners = np.tile(np.concatenate([left, right]).reshape(1, 16), (4, 1))
    force = np.array([[100.0, 100.0], [100.0, 1.0], [0.0, 0.0], [100.0, 100.0]])
    zmp = np.array([[0.0, 0.0], [0.0, 0.03], [0.0, 0.0], [np.nan, 0.0]])
    margins = support_margins(corners, force, zmp)
    # both feet: 0.035 to the soles' front and rear edges; the left alone: 0.005 inside
    np.testing.assert_allclose(margins, [0.035, 0.005], atol=1e-15)


def test_task_kernels_give_pinocchios_numbers_to_the_bit():
    """Eigen's quaternion matrix and Pinocchio's log3, as ported, on rotations from 1e-9
    rad to pi (unnormalised quaternions too); no answer within eps^(1/3) of pi."""
    rng = np.random.default_rng(5)
    out, Rt = np.empty(3), np.empty((3, 3))
    for scale in (1e-9, 3e-6, 1e-5, 1e-3, 0.1, 1.0, 3.0):
        for _ in range(400):
            axis = rng.normal(size=3)
            quat = pin.Quaternion(pin.exp3(axis * scale / np.linalg.norm(axis)))
            q = np.array([0.0, 0.0, 0.0, quat.x, quat.y, quat.z, quat.w]) * (1 + 1e-9)
            quaternion_transpose(q, Rt)
            R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
            assert np.array_equal(Rt, R.T)
            assert log3(Rt, out) and np.array_equal(out, pin.log3(Rt))
    assert not log3(pin.exp3(np.array([0.0, 0.0, np.pi])), out)
    # the PD laws: posture error q_stand - q on one-dof joints, stance rows zeroed
    q, v, q_stand = np.r_[np.zeros(6), 1.0, 0.2, -0.1], np.r_[np.zeros(6), 1.0, 2.0], np.zeros(9)
    acc = [np.zeros(3), np.zeros(3), np.zeros(2)]
    targets, stance = np.ones((3, 2)), np.array([True, False, True])
    ok = task_accelerations(np.zeros(3), np.zeros(3), np.zeros((2, 3)), 0.5, q, v, q_stand,
                            np.zeros((3, 3)), True, np.array([1.0, 0.0, 1.0, 0.0, 10.0, 1.0]),
                            *acc, targets, stance)
    assert ok and acc[0].tolist() == [0.0, 0.0, 0.5] and acc[1].tolist() == [0.0, 0.0, 0.0]
    assert acc[2].tolist() == [-2.0 - 1.0, 1.0 - 2.0]
    assert targets.tolist() == [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]


def test_corner_targets_give_pinocchios_frame_motion_to_the_bit():
    """The swing corners' targets from their joint's motion against the same PD law on
    Pinocchio's updateFramePlacement and getFrameVelocity (world-aligned), on random talos
    states."""
    robot = robots.load("talos")
    model = robot.model
    data = model.createData()
    fids = [model.getFrameId(c) for c in WALKERS["talos"].corners[1]]
    joint = model.frames[fids[0]].parentJoint
    placements = np.array([model.frames[f].placement.translation for f in fids])
    rng = np.random.default_rng(7)
    offsets, p, pv, pa = rng.normal(size=(4, 3)), *rng.normal(size=(3, 3))
    out = np.empty((4, 3))
    for _ in range(50):
        q = pin.randomConfiguration(model, -0.5 * np.ones(model.nq), 0.5 * np.ones(model.nq))
        pin.forwardKinematics(model, data, q, rng.normal(size=model.nv))
        lwa = pin.LOCAL_WORLD_ALIGNED
        pos = np.array([pin.updateFramePlacement(model, data, f).translation for f in fids])
        vel = np.array([pin.getFrameVelocity(model, data, f, lwa).linear for f in fids])
        M, v = data.oMi[joint], data.v[joint]
        corner_targets(M.rotation, M.translation, v.linear, v.angular, placements, offsets,
                       p, pv, pa, 900.0, 60.0, out)
        assert np.array_equal(out, pa + 900.0 * (p + offsets - pos) + 60.0 * (pv - vel))


def test_gait_schedule_alternates_feet_and_swing_ends_on_the_footstep():
    walker = WALKERS["minihumanoid"]
    plan = make_plan(walker, 4)
    swings = gait_schedule(plan)
    assert len(swings) == 5  # 4 steps and the closing step
    assert [s.foot for s in swings] == [0, 1, 0, 1, 0]
    for s in swings:
        p0, v0, _ = swing_point(s, s.t0, 0.02)
        p1, v1, _ = swing_point(s, s.t1, 0.02)
        pm, _, _ = swing_point(s, 0.5 * (s.t0 + s.t1), 0.02)
        np.testing.assert_allclose(p0[:2], s.start)
        np.testing.assert_allclose(p1[:2], s.end)
        assert p0[2] == p1[2] == 0.0 and pm[2] == pytest.approx(0.02)
        np.testing.assert_allclose(v0, 0.0, atol=1e-12)
        np.testing.assert_allclose(v1, 0.0, atol=1e-12)


def test_dead_zone():
    out = np.zeros(3)
    dead_zone(np.array([0.001, -0.01, 0.01]), 0.005, out)
    np.testing.assert_allclose(out, [0.0, -0.005, 0.005])


def test_converter_identifies_a_servo_with_back_emf_and_inverts_it():
    """Least squares (8) then adaptation (10) on a simulated servo tau = kp dz(u-q) - kv qd + b."""
    kp_true, kv_true, b_true = 4.0, 0.24, 0.02
    conv = AdaptiveTorqueConverter(np.array([4.63]), identify_time=0.5)
    rng = np.random.default_rng(0)
    dt = 1e-3
    for k in range(6000):
        t = k * dt
        q = np.array([0.3 * np.sin(3 * t)])
        qd = np.array([0.9 * np.cos(3 * t)])
        tau_d = np.array([0.3 * np.sin(5 * t) + 0.05 * rng.normal()])
        u = conv.command(tau_d, q, qd).copy()
        e = np.zeros(1)
        dead_zone(u - q, conv.dead, e)
        tau = kp_true * e - kv_true * qd + b_true
        conv.observe(t, tau, u, q, qd, dt)
    np.testing.assert_allclose(conv.theta[0], [kp_true, kv_true, b_true], rtol=0.02, atol=2e-3)
    # the inverted model gives the torque asked for
    q, qd, tau_d = np.array([0.1]), np.array([0.5]), np.array([0.2])
    u = conv.command(tau_d, q, qd)
    dead_zone(u - q, conv.dead, e)
    assert kp_true * e[0] - kv_true * qd[0] + b_true == pytest.approx(0.2, abs=0.01)


def test_unknown_walker_is_refused():
    with pytest.raises(ScenarioError, match="unknown walker 'asimo'; valid: minihumanoid, talos"):
        sims.scenario_class("humanoid-walk")(robot="asimo")


@cache
def run(scenario: str, perturbation: str = "", **options: object) -> sims.RunResult:
    """One run per configuration, ``perturbation`` a key of :data:`sims.PERTURBATIONS` (or "")."""
    return sims.run(scenario, **options, **sims.PERTURBATIONS.get(perturbation, {}))


# The walks are robust: over the seeded and four perturbed runs (start +-1 mm / +-1 mrad,
# timestep +-1%) the rms ZMP errors moved by up to 20%, the largest ones by up to 55% (the
# timestep -1% run most: its controller's clock is 1% off the plant's), every threshold
# below kept its margin; so each outcome is also asserted on one perturbed run.


@pytest.mark.parametrize(("planner", "perturbation"),
                         [("lq", ""), ("qp", ""), ("lq", "timestep -1%")])
def test_level_walk_tracks_the_zmp_reference_inside_the_support(planner, perturbation):
    res = run("humanoid-walk", perturbation, controller=planner, duration=2.0, n_steps=2)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["fell"] == 0.0
    assert m["rms_zmp_error_x"] < 0.01 and m["rms_zmp_error_y"] < 0.01
    assert m["max_zmp_error_y"] < 0.025
    assert m["zmp_outside_fraction"] == 0.0 and m["min_support_margin"] > 0.0
    assert m["rms_zmp_check"] < 1e-3  # eq. (12) agrees with the plant's contact forces
    assert m["fallbacks"] == 0.0
    assert m["distance"] > 0.03  # it walked forward


@pytest.mark.parametrize(("slope", "perturbation"),
                         [(20.0, "timestep -1%"), (-20.0, "start +1 mm, +1 mrad")])
def test_slope_walk_stands_up_on_the_sole_edge(slope, perturbation):
    """Fig. 7, two steps up or down 20 deg with the QP planner: no fall, and the measured ZMP
    reaches the sole's edge without leaving it (margin within 1e-16 m of 0 on every run)."""
    res = run("humanoid-slope", perturbation, controller="qp", slope_deg=slope, n_steps=2,
              duration=2.0)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["rms_zmp_error_x"] < 0.02 and m["rms_zmp_error_y"] < 0.01
    assert m["zmp_outside_fraction"] == 0.0 and abs(m["min_support_margin"]) < 1e-3
    assert m["distance"] > 0.05


def test_push_in_single_support_lq_plans_outside_the_sole_qp_keeps_inside():
    """Over the seeded and four perturbed runs: lq's plan outside on 19-21% of ticks, up to
    54-57 mm, rms y 16.7-17.7 mm; qp's never, 6.5 mm (not repeated here: suite time)."""
    runs = {
        planner: run("humanoid-push", controller=planner, duration=1.8, n_steps=2).metrics
        for planner in ("lq", "qp")
    }
    lq, qp = runs["lq"], runs["qp"]
    assert lq["plan_outside_fraction"] > 0.05 and lq["max_plan_excursion"] > 0.02
    assert qp["plan_outside_fraction"] == 0.0 and qp["max_plan_excursion"] == 0.0
    assert qp["rms_zmp_error_y"] < lq["rms_zmp_error_y"]
    assert qp["fell"] == 0.0


@pytest.mark.parametrize("perturbation", ["", "start -1 mm, -1 mrad"])
def test_talos_push_lq_plan_leaves_the_sole_qp_plan_stays_inside(perturbation):
    """150 N for 0.1 s on the torso of the 90 kg robot in its first single support; the
    perturbed run is the QP planner's (lq's plan left the sole on 27-29% of ticks over the
    seeded and four perturbed runs)."""
    push = {"robot": "talos", "push_force": 150.0, "push_time": 1.6, "duration": 2.4}
    lq = run("humanoid-push", controller="lq", **push).metrics
    qp = run("humanoid-push", perturbation, controller="qp", **push).metrics
    assert lq["plan_outside_fraction"] > 0.1 and lq["max_plan_excursion"] > 0.1
    assert qp["plan_outside_fraction"] == 0.0 and qp["zmp_outside_fraction"] == 0.0
    assert qp["fell"] == 0.0 and qp["rms_zmp_error_y"] < lq["rms_zmp_error_y"]


def test_servo_walking_adaptive_converter_tracks_torque_better_than_the_datasheet_inverse():
    """Over the seeded and four perturbed runs: rms torque error 0.0064-0.0065 N m adaptive,
    0.078-0.084 open; ZMP y 5.2-5.4 mm adaptive (not repeated here to keep the suite short)."""
    runs = {
        c: run("humanoid-servo", controller=c, duration=2.0, n_steps=2).metrics
        for c in ("open", "adaptive")
    }
    assert runs["adaptive"]["fell"] == 0.0
    assert runs["adaptive"]["rms_torque_error"] < 0.05
    assert runs["adaptive"]["rms_torque_error"] < 0.5 * runs["open"]["rms_torque_error"]
    assert runs["adaptive"]["rms_zmp_error_y"] < 0.015


@pytest.mark.parametrize("kind", ["qp", "lq"])
def test_talos_cart_plan_stays_bounded_and_tracks_the_reference(kind):
    """Open loop at T = 5 ms, zc = 0.8 m: without the terminal DCM cost the QP's CoM diverged."""
    walker = WALKERS["talos"]
    T = walker.plan_period
    plan = make_plan(walker, 4)
    cp = ComPlanner(plan, kind, walker.com_height, np.array([0.0, 0.0, -9.81]), T,
                    int(round(walker.preview / T)), solvers.Backends("daqp"), margin=0.005,
                    feedback=False)
    x = np.zeros((2, 3))
    zmp, com = [], []
    for k in range(len(plan.t)):
        st = cp.step(k, x[:, 0], x[:, 1], np.full(2, np.nan))
        x = st.x.copy()
        zmp.append(st.zmp)
        com.append(x[:, 0])
    err = np.array(zmp) - np.c_[plan.x_ref, plan.y_ref]
    assert np.abs(err).max() < 0.025
    assert np.abs(np.array(com)[:, 1]).max() < 0.07  # between the feet (+-0.085 m)
    assert np.array(com)[-1, 0] == pytest.approx(plan.x_ref[-1], abs=0.01)


def test_terminal_dcm_qp_plans_the_same_jerk_in_either_variables():
    """The planner's QP in the ZMPs (bounds) and in the jerks (rows): one optimum."""
    walker = WALKERS["talos"]
    T, N = walker.plan_period, int(round(walker.preview / walker.plan_period))
    model = cart_table(walker.com_height, 9.81, T)
    qps = [TerminalDcmQP(model, N, R=jerk_weight(T), variables=v) for v in ("jerk", "zmp")]
    ref = 0.05 * np.sin(np.arange(N) * T * 2 * np.pi)  # the upper bound active on the peaks
    sols = []
    for qp in qps:
        qp.update(np.array([0.01, 0.05, 0.2]), 0.3, ref, ref - 0.03, np.minimum(ref, 0.03))
        b = solvers.get_backend("daqp", settings="mid")
        b.setup(qp.problem)
        sols.append(b.solve())
        assert sols[-1].found
    jerks = [qp.first_jerk(s.x) for qp, s in zip(qps, sols, strict=True)]
    assert jerks[1] == pytest.approx(jerks[0], rel=1e-8)
    np.testing.assert_allclose(qps[1].jerks(sols[1].x), sols[0].x, rtol=1e-6, atol=1e-6)
    # "auto": talos' zmp form is the better conditioned, the minihumanoid's is not (1e11)
    mini = WALKERS["minihumanoid"]
    assert TerminalDcmQP(model, N, R=jerk_weight(T)).variables == "zmp"
    assert TerminalDcmQP(cart_table(mini.com_height, 9.81, mini.plan_period),
                         int(round(mini.preview / mini.plan_period)),
                         R=jerk_weight(mini.plan_period)).variables == "jerk"


def test_a_failed_planning_tick_holds_the_last_plan_shifted():
    """The QP planner's fallback: a failed solve applies the last found plan's next jerk
    (its jerks formed from the zmp form's solution only then), one more each failed tick."""
    walker = WALKERS["talos"]
    T = walker.plan_period
    cp = ComPlanner(make_plan(walker, 2), "qp", walker.com_height, np.array([0.0, 0.0, -9.81]),
                    T, int(round(walker.preview / T)), solvers.Backends("daqp"))
    assert cp.qp[0].variables == "zmp"
    com, vcom, nan = np.array([0.02, 0.01]), np.array([0.05, -0.03]), np.full(2, np.nan)
    first = cp.step(0, com, vcom, nan)
    assert first.qp_found
    backends = [solvers.get_backend("daqp") for _ in range(2)]
    plans = []
    for qp, b in zip(cp.qp, backends, strict=True):  # tick 0's QPs solved again: its plans
        b.setup(qp.problem)
        plans.append(qp.jerks(b.solve().x))
    np.testing.assert_allclose([u[0] for u in plans], first.jerk, rtol=1e-9)
    for a in range(2):  # OSQP stopped after one iteration: its answer fails the check
        cp.backends[a] = solvers.get_backend("osqp", max_iter=1)
        cp.backends[a].setup(cp.qp[a].problem)
    for k in (1, 2):
        st = cp.step(k, com, vcom, nan)
        assert not st.qp_found and cp.failures == 2 * k
        np.testing.assert_allclose(st.jerk, [u[k] for u in plans], rtol=1e-9)


def test_jerk_weight_keeps_the_documents_trade_off_at_other_periods():
    assert jerk_weight(0.01) == pytest.approx(1e-6)
    assert jerk_weight(0.005) == pytest.approx(4e-6)


@pytest.mark.parametrize(("planner", "perturbation"),
                         [("qp", ""), ("lq", ""), ("qp", "timestep -1%")])
def test_talos_walks_two_steps_tracking_the_zmp_inside_the_support(planner, perturbation):
    """90 kg talos at T = 5 ms: 1.2 s stand, then two 0.8 s steps of 0.15 m (3.6 s)."""
    res = run("humanoid-walk", perturbation, controller=planner, duration=3.6, robot="talos",
              n_steps=2)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["fell"] == 0.0
    assert m["rms_zmp_error_x"] < 0.01 and m["rms_zmp_error_y"] < 0.015
    assert m["max_zmp_error_x"] < 0.04 and m["max_zmp_error_y"] < 0.04
    assert m["zmp_outside_fraction"] == 0.0 and m["min_support_margin"] > 0.02
    assert m["rms_zmp_check"] < 1e-3
    assert m["fallbacks"] == 0.0
    assert m["distance"] > 0.15


def minihumanoid_setup(servo_kp: np.ndarray | None = None) -> WalkingSetup:
    """A WalkingSetup of the minihumanoid standing on level ground, built without a plant."""
    robot = robots.load("minihumanoid")
    walker = WALKERS["minihumanoid"]
    q_init = robot.q0.copy()
    for joint, angle in KNEE_BEND["minihumanoid"].items():
        for side in ("l", "r"):
            q_init[robot.model.joints[robot.model.getJointId(f"{side}_{joint}")].idx_q] = angle
    q_stand = standing_pose(robot.model, walker, q_init, np.array([0.0, 0.0, walker.com_height]),
                            np.eye(3))
    nv = robot.model.nv
    return WalkingSetup(
        "humanoid-walk", 0.001, solvers.Backends("daqp"), robot.actuated_joints,
        sims.Observation(0.0, q_stand, np.zeros(nv)), robot, None,
        walker=walker, plan=make_plan(walker, 2), gravity=np.array([0.0, 0.0, -9.81]),
        base_rotation=np.eye(3), q_stand=q_stand, damping=np.zeros(nv - 6), servo_kp=servo_kp,
    )


@pytest.mark.parametrize("planner", ["lq", "qp"])
def test_walking_controller_runs_on_observations_only(planner):
    """No plant: standing still at t = 0..4 ms (double support; the preview of the first
    step, 0.5 s ahead, starts the CoM's jerk: lq's torques move by 0.5% a tick, qp's by
    0.04%), the command is the standing torques (the whole-body QP with zero tasks) to 5%
    and the planned ZMP between the feet."""
    setup = minihumanoid_setup()
    ctl = WalkingController(planner)
    ctl.reset(setup)
    robot, q, nv = setup.robot, setup.q_stand, setup.robot.model.nv
    model = robot.model.copy()
    qp = WalkingQP(model, robot, setup.walker, q, solvers.Backends("daqp"), Tuning(), Gains())
    standing = qp.standing_torques(q)
    assert np.abs(standing).max() > 0.05  # the knees carry the weight
    for k in range(5):
        obs = sims.Observation(k * 0.001, q, np.zeros(nv), {"zmp": np.zeros(2)})
        cmd = ctl.step(obs)
        assert cmd.qp_found
        np.testing.assert_allclose(cmd.ctrl, standing, atol=0.05 * np.abs(standing).max())
        assert np.all(np.abs(cmd.ctrl) <= robot.torque_limits + 1e-9)
    assert set(cmd.info) == {"zmp_plan", "com_ref", "tau_d", "plan_found"}
    np.testing.assert_allclose(cmd.info["zmp_plan"], 0.0, atol=1e-3)
    np.testing.assert_array_equal(cmd.info["tau_d"], cmd.ctrl)


def test_walking_qp_switches_the_contacts_of_the_swinging_foot():
    """Double support, a left swing, a right swing, double support again, and the standing
    solve in between: each tick's contact flags are its own (the QP switches them only when
    the swinging foot changes)."""
    setup = minihumanoid_setup()
    robot, q, nv = setup.robot, setup.q_stand, setup.robot.model.nv
    qp = WalkingQP(robot.model.copy(), robot, setup.walker, q, solvers.Backends("daqp"),
                   Tuning(), Gains())
    swing = {foot: Swing(0.0, 1.0, foot, np.zeros(2), np.zeros(2)) for foot in (0, 1)}

    def flags() -> list[bool]:
        return [c.active for c in qp.wbid.contacts]

    for sw, left, right in [(None, True, True), (swing[0], False, True), (swing[0], False, True),
                            (swing[1], True, False), (None, True, True)]:
        qp.dynamics(q, np.zeros(nv), sw)
        assert flags() == [left] * 4 + [right] * 4
    qp.dynamics(q, np.zeros(nv), swing[1])
    qp.standing_torques(q)  # both feet down
    assert flags() == [True] * 8
    qp.dynamics(q, np.zeros(nv), swing[1])
    assert flags() == [True] * 4 + [False] * 4


def test_walking_controller_refuses_what_it_cannot_run():
    with pytest.raises(ScenarioError, match="unknown CoM planner 'mpc'; valid: lq, qp"):
        WalkingController("mpc")
    with pytest.raises(ScenarioError, match="unknown converter 'pid'; valid: open, adaptive"):
        WalkingController("qp", "pid")
    with pytest.raises(ScenarioError, match="converter 'adaptive' needs position servos"):
        WalkingController("qp", "adaptive").reset(minihumanoid_setup())
    short = dataclasses.replace(minihumanoid_setup(), damping=np.zeros(3))
    with pytest.raises(ScenarioError, match=r"damping has shape \(3,\); expected \(12,\)"):
        WalkingController("qp").reset(short)


def test_servo_controller_sends_positions_that_give_the_torques():
    """On servos the command is the position whose datasheet inverse gives the QP's torques."""
    kp = np.full(12, 4.63)
    ctl = WalkingController("qp", "open")
    setup = minihumanoid_setup(kp)
    ctl.reset(setup)
    q = setup.q_stand
    cmd = ctl.step(sims.Observation(0.0, q, np.zeros(setup.robot.model.nv), {}))
    tau = cmd.info["tau_d"]
    assert np.abs(tau).max() > 0.05
    np.testing.assert_allclose(kp * (cmd.ctrl - q[7:]), tau, rtol=1e-12, atol=1e-12)


def test_walking_scenario_options_are_the_controllers_defaults():
    assert WalkingParams().tuning() == Tuning()


class Quiet(WalkingController):
    """The built-in controller logging no internals (as a user's controller would not)."""

    def step(self, obs: sims.Observation) -> sims.Command:
        return super().step(obs)._replace(info={})


def test_metrics_and_plots_of_a_controller_that_logs_no_internals(tmp_path):
    res = sims.run("humanoid-walk", controller=Quiet("qp"), duration=0.3, n_steps=2,
                   out=tmp_path, plot=True)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["fell"] == 0.0 and m["rms_zmp_error_y"] < 0.01
    for name in ("plan_outside_fraction", "max_plan_excursion", "rms_torque_error",
                 "plan_failures"):
        assert np.isnan(m[name]), name
    assert (tmp_path / "zmp.png").is_file()
