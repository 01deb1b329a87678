"""The lwr experiments of 002 on the MuJoCo plant: low level, tracking, ward, CBF filter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robots
import sims
import solvers
from sims.api import scenario_class
from sims.controller import Command, Controller, Observation
from sims.lwr.controllers import JointStepControl, MotionControl
from sims.lwr.lowlevel import K_TUNED, NonRigidJointController, WheelPI
from sims.lwr.plant import LwrPlant, build
from sims.lwr.setup import LwrJoints, LwrSetup
from sims.lwr.tracking import Curve, Line, PathReference, SpeedProfile, circle_through
from sims.lwr.ward import LwrWardAvoid
from sims.lwr.ward_control import WardControl
from sims.lwr.ward_map import ward_path
from workbench.errors import ScenarioError

JOINTS = LwrJoints.from_model(robots.load("lwr").model)

PERTURBED = [(1e-3, 0.0, 0.0), (-1e-3, 0.0, 0.0), (0.0, 1e-3, 0.0), (0.0, 0.0, -1e-3)]
"""Start-pose perturbations (x [m], y [m], heading [rad]) far above floating-point noise:
a closed-loop outcome a test asserts must hold on each (another CPU's last bits are
amplified by these runs, issue 13)."""


def _perturbed(name: str, delta: tuple[float, float, float]) -> tuple[float, float, float]:
    base = scenario_class(name).Params().start
    return (base[0] + delta[0], base[1] + delta[1], base[2] + delta[2])


def test_speed_profile_is_4_13() -> None:
    prof = SpeedProfile(0.70, 0.20)
    assert prof(1.0, -0.20) == pytest.approx(0.70)
    assert prof(0.20, -0.20) == pytest.approx(0.70)
    assert prof(0.10, -0.20) == pytest.approx(0.45)
    assert prof(0.0, -0.20) == pytest.approx(0.20)


def test_circle_of_table_4_11_and_direction() -> None:
    c = circle_through(np.array([0.0, 0.0]), np.array([2.0, -0.5]), np.array([1.5, -2.5]))
    assert (c.xc, c.yc) == pytest.approx((0.75, -1.25), abs=0.02)
    curve = Curve((0.0, 0.0), (1.5, -2.5), (2.0, -0.5))
    assert curve.d_r == -1
    assert curve.circle.r == pytest.approx(1.458, abs=0.01)
    # the tangent at the target is Table 4.12's target angle
    from sims.lwr.plant import PlanarPose

    assert curve.errors(PlanarPose(1.5, -2.5, 0.0)).alpha == pytest.approx(-2.608, abs=0.01)


def test_line_errors_4_19_4_20() -> None:
    line = Line((0.0, 0.0), (3.0, 4.0))
    from sims.lwr.plant import PlanarPose

    err = line.errors(PlanarPose(-0.8, 0.6, 0.0))  # 1 m to the left of the line
    assert err.dist == pytest.approx(-1.0)
    assert err.alpha == pytest.approx(0.927, abs=1e-3)
    assert err.e_theta == pytest.approx(0.927, abs=1e-3)


def test_ward_path_is_continuous_and_37_m() -> None:
    path = ward_path()
    assert len(path) == 11
    for a, b in zip(path, path[1:], strict=False):
        assert np.allclose(a.target, b.start)
    assert sum(t.length for t in path) == pytest.approx(36.9, abs=0.2)


def test_bad_inputs_name_what_is_wrong() -> None:
    with pytest.raises(ScenarioError, match="collinear"):
        Curve((0, 0), (2, 0), (1, 0))
    with pytest.raises(ScenarioError, match="two distinct points"):
        Line((1, 1), (1, 1))
    with pytest.raises(ScenarioError, match="valid legs"):
        sims.run("lwr-joint-step", leg="xx", duration=0.1)
    with pytest.raises(ScenarioError, match="K\\[4\\] > 0"):
        NonRigidJointController(np.array([1.0, 0, 0, 0, 0]))


def test_wheel_pi_integrates_only_when_unsaturated() -> None:
    pi = WheelPI()
    pi(np.full(4, 100.0), np.zeros(4))  # saturated: no integration
    assert np.all(pi.integral == 0.0)
    pi(np.full(4, 1.0), np.zeros(4))
    assert np.all(pi.integral == 1.0)


def test_state_space_additional_dynamics_is_clamped() -> None:
    c = NonRigidJointController(K_TUNED, (1,))
    for _ in range(1000):
        u = c(np.ones(1) * 10.0, *(np.zeros(1),) * 4)
    assert c.x_a[0] == pytest.approx(24.0 / K_TUNED[4])
    assert u[0] == pytest.approx(12.0)


@pytest.mark.parametrize("step", [1.0, 0.99, 1.01])
def test_joint_step_overshoot_orders_the_two_gain_sets(step: float) -> None:
    """Section 4.6.1; the ordering holds for a step 1 % off as well."""
    tuned = sims.run("lwr-joint-step", controller="4.9", step=step).metrics
    pinto = sims.run("lwr-joint-step", controller="4.45", step=step).metrics
    assert 8.0 < pinto["overshoot"] < 20.0  # thesis: 14.7 %
    assert 0.0 < tuned["overshoot"] < 10.0  # thesis: 7.53 %
    assert tuned["overshoot"] < pinto["overshoot"]
    assert tuned["settling_time"] < pinto["settling_time"]
    assert abs(tuned["final_error"]) < 0.02


@pytest.mark.parametrize("delta", [(0.0, 0.0, 0.0), (1e-3, -1e-3, 1e-3), (-1e-3, 1e-3, -1e-3)])
@pytest.mark.parametrize("name", ["lwr-line", "lwr-curve"])
def test_line_and_curve_reach_the_target(name: str, delta: tuple[float, float, float]) -> None:
    """Tables 4.12-4.13, from the start and from starts 1 mm / 1 mrad off (final errors
    0.015-0.032 m on the line, 0.019-0.025 m on the curve over 7 starts)."""
    r = sims.run(name, duration=9.0, start=_perturbed(name, delta))
    m = r.metrics
    assert r.status == "ok"
    assert m["reached"] == 1.0
    assert m["final_e_dist"] < 0.05  # thesis: 0.009 (line), 0.012 (curve)
    assert abs(m["final_e_theta"]) < 0.05  # thesis: 0.015, 0.026
    assert abs(m["mean_dist"]) < 0.04  # thesis: 0.004, -0.025


@pytest.mark.parametrize("delta", [(0.0, 0.0, 0.0), (1e-3, 1e-3, 1e-3)])
def test_ward_path_followed_without_touching_a_wall(delta: tuple[float, float, float]) -> None:
    """Section 4.6.4.1, from the start and 1 mm / 1 mrad off: 52.3-53.0 s over 8 starts.
    Before the tracker returned to a target it had passed, 4 of 7 perturbed starts missed
    the 3 cm stop by millimetres, drove on and stayed against the block's wall."""
    r = sims.run("lwr-ward", duration=56.0, start=_perturbed("lwr-ward", delta))
    m = r.metrics
    assert m["reached"] == 1.0
    assert m["time_to_target"] < 60.0  # thesis: about 60 s
    assert m["final_e_dist"] < 0.05  # thesis: 0.005 m
    assert m["wall_contact_ticks"] == 0.0
    # the covering disc passes the reception desk's corner at 0.001-0.039 m over 8 starts
    # (a continuous spread, no branch); the disc is conservative, contacts are counted above
    assert m["min_clearance"] > -0.03


@pytest.mark.parametrize("delta", [(0.0, 0.0, 0.0), (1e-3, -1e-3, 1e-3)])
def test_cbf_ward_run_reaches_the_goal_past_bed_trolley_and_people(
    delta: tuple[float, float, float]
) -> None:
    """Seed 4, and 1 mm / 1 mrad off: the path differs by up to 0.95 m round the people, the
    outcome not (66.2-67.5 s to the goal, clearance 0.185-0.194 m over 5 starts)."""
    r = sims.run("lwr-ward-avoid", duration=70.0, seed=4,
                 start=_perturbed("lwr-ward-avoid", delta))
    c, m = r.columns, r.metrics
    assert m["reached"] == 1.0  # within 3 cm of (0.710, 4.555)
    assert m["time_to_target"] < 70.0  # 67.2 s; 65-85 s on seeds 0-5
    assert m["fallbacks"] == 0.0
    assert m["wall_contact_ticks"] == 0.0
    assert m["filter_active_fraction"] > 0.05
    assert m["min_clearance"] > 0.10  # the margin, in the plant (0.145-0.194 on seeds 0-5)
    assert np.any(c["speed_scale"] < 1.0)  # the wheels' direction held the speed back
    assert np.min(c["height"]) > 0.5  # standing: the legs did not fold
    x, y = c["pose"][:, 0], c["pose"][:, 1]
    beside = (x > -1.10) & (x < -0.30) & (y < 0.36)  # beside the trolley, in the south leg
    assert beside.any()
    assert np.min(y[beside]) > -1.30 + 0.45  # round its north side (the south is too narrow)


def test_hysteresis_keeps_a_lateral_wheel_from_swinging_round() -> None:
    from sims.lwr.drive import WheeledDrive
    from sims.lwr.tracking import BodyVelocity

    drive = WheeledDrive(JOINTS, hysteresis=True)
    drive.set_velocity(BodyVelocity(0.01, 0.3, 0.0))  # left, a little forward
    first = drive.low.hip_ref.copy()
    drive.set_velocity(BodyVelocity(-0.01, 0.3, 0.0))  # left, a little back
    assert np.allclose(drive.low.hip_ref, np.clip(first, -np.pi / 2, np.pi / 2), atol=0.1)
    assert np.all(np.abs(drive.low.hip_ref - first) < 0.1)  # not swung by pi
    thesis = WheeledDrive(JOINTS)
    thesis.set_velocity(BodyVelocity(0.01, 0.3, 0.0))
    thesis.set_velocity(BodyVelocity(-0.01, 0.3, 0.0))
    assert np.all(np.abs(thesis.low.hip_ref - first) > 3.0)  # the thesis's flip


def test_drive_bounds_the_wheel_reference_change() -> None:
    from sims.lwr.drive import WheeledDrive
    from sims.lwr.plant import LwrPlant, build
    from sims.lwr.tracking import BodyVelocity

    physics = build()
    drive = WheeledDrive(JOINTS, accel=1.5)
    drive.set_velocity(BodyVelocity(0.5, 0.0, 0.0))
    drive(*LwrPlant(physics).state(physics))
    assert np.allclose(drive.low.wheel_ref, 1.5 * 0.01 / 0.05)  # one 10 ms step


@pytest.fixture(scope="module")
def climb_nominal() -> sims.RunResult:
    return sims.run("lwr-climb", duration=5.5)


@pytest.mark.parametrize("delta", PERTURBED)
def test_climb_passes_4_cm_on_the_same_path_from_every_perturbed_start(
    climb_nominal: sims.RunResult, delta: tuple[float, float, float]
) -> None:
    """4.6.2 in wheeled mode: the 4 cm step is passed at the second try (the omni wheel
    rides up as the push folds the leg) at 4.83-4.87 s on 13 perturbed starts. From the
    line runs' start the robot met the step swinging across the line and 1e-9 m decided
    between climbing, looping back and tipping (issue 13)."""
    r = sims.run("lwr-climb", duration=5.5, start=_perturbed("lwr-climb", delta))
    m = r.metrics
    assert m["obstacle1_passed"] == 1.0
    assert 4.6 < m["obstacle1_time"] < 5.1
    assert m["obstacle1_max_roll"] < 0.02
    gap = np.hypot(*(r.columns["pose"][:, :2] - climb_nominal.columns["pose"][:, :2]).T)
    assert np.max(gap) < 0.05  # 0.003-0.026 m on 12 perturbed starts
    assert np.min(r.columns["height"]) > 0.5


def test_climb_wheeled_up_to_the_omni_wheel_radius() -> None:
    """Steps of 3 and 5 cm (at most the omni wheel's radius) both pass in wheeled mode."""
    r = sims.run("lwr-climb", heights=(0.03, 0.05))
    low = r.metrics
    assert low["obstacles_passed"] == 2.0
    assert low["time_past_obstacles"] < 10.8  # thesis: 10.8 s for 4 and 6 cm
    assert np.min(r.columns["height"]) > 0.5


@pytest.mark.parametrize("delta", [(0.0, 0.0, 0.0), (0.0, 1e-3, 1e-3)])
def test_hybrid_climb_passes_4_and_6_cm_without_tipping(delta: tuple[float, float, float]
                                                        ) -> None:
    """002 section 3's hybrid mode: the legs lift the leading wheels over each step (both
    passed at 15.86-15.98 s, roll <= 0.002 rad, pitch 0.126 rad over 7 starts)."""
    r = sims.run("lwr-climb", mode="hybrid", duration=16.5,
                 start=_perturbed("lwr-climb", delta))
    m = r.metrics
    assert m["obstacle1_passed"] == 1.0 and m["obstacle2_passed"] == 1.0
    assert m["obstacle2_time"] < 16.5  # thesis: 10.8 s
    for k in (1, 2):
        assert m[f"obstacle{k}_max_roll"] < 0.05
        assert m[f"obstacle{k}_max_pitch"] < 0.25  # 0.13 rad: the 6 cm step under one pair
    assert np.min(r.columns["height"]) > 0.45
    assert np.ptp(r.columns["pose"][:, 1]) < 0.05  # straight over the steps


def test_climb_mode_is_checked() -> None:
    with pytest.raises(ScenarioError, match="valid modes: wheeled, hybrid"):
        sims.run("lwr-climb", mode="legged", duration=0.1)


def test_leg_pose_places_the_wheel() -> None:
    from sims.lwr.hybrid import L2, L3, crouch, leg_height, leg_pose

    for dx, phi in [(0.0, -0.8), (0.05, 0.12), (-0.02, 0.3)]:
        j1, j2 = leg_pose(dx, phi)
        assert j1 + j2 == pytest.approx(phi)
        assert -L2 * np.sin(j1) - L3 * np.sin(phi) == pytest.approx(dx)
    j1, j2 = crouch(0.25, front=True)
    assert leg_height(j1, j2) == pytest.approx(0.25)
    assert j1 + j2 < 0  # the front leg's omni wheel goes up


def test_joint_step_refuses_a_run_that_ends_before_the_step() -> None:
    with pytest.raises(ScenarioError, match="ends before the step at step_time = 0.1 s"):
        sims.run("lwr-joint-step", duration=0.05)


def test_hybrid_climb_defaults_to_a_duration_that_covers_both_steps() -> None:
    climb = scenario_class("lwr-climb")
    assert climb(mode="hybrid").duration == 18.0 > 16.0  # the second step at 15.9-16.0 s
    assert climb().duration == 14.0 and climb(mode="hybrid", duration=5.0).duration == 5.0


def _observation(sensors: dict[str, np.ndarray], reference: object) -> Observation:
    """The lwr at rest at its home pose (Pinocchio's q0), hand-made: no physics."""
    robot = robots.load("lwr")
    return Observation(0.0, robot.q0.copy(), np.zeros(robot.model.nv), sensors, reference)


def _setup(obs: Observation) -> LwrSetup:
    return LwrSetup("hand-made", 0.01, solvers.Backends("daqp"), (), obs, robots.load("lwr"))


def test_plant_state_is_pinocchio_q_v_with_the_joints_where_the_map_says() -> None:
    physics = build()
    physics.data.qpos[7:] = np.arange(32) * 0.01  # the fl_hip is MuJoCo's qpos[7]
    physics.data.qvel[6:] = np.arange(32) * 0.1
    q, v = LwrPlant(physics).state(physics)
    assert q.shape == (39,) and v.shape == (38,)
    np.testing.assert_allclose(q[3:7], [0.0, 0.0, 0.0, 1.0])  # x y z w
    np.testing.assert_allclose(JOINTS.hip_angles(q), [0.0, 0.08, 0.16, 0.24])
    np.testing.assert_allclose(JOINTS.wheel_rates(v), [0.5, 1.3, 2.1, 2.9])
    th_rel, _, th_abs, _ = JOINTS.nonrigid_state(q, v)
    np.testing.assert_allclose(th_abs[0], [0.01 + 0.02, 0.03 + 0.04])  # motor plus spring
    np.testing.assert_allclose(th_rel[0], [0.01, 0.03])
    fixed = build(fixed_base=True)
    q, v = LwrPlant(fixed).state(fixed)
    np.testing.assert_allclose(q[:7], [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])  # welded at 1 m
    assert np.all(v[:6] == 0.0)


def test_motion_control_steps_with_a_hand_made_observation() -> None:
    """3 m from the target the tracker asks v_nom = 0.7 m/s straight on: 14 rad/s at every
    wheel, whose first PI output is (Kf + Kp + Ki) 14 = 11.06 V (Table 4.6)."""
    obs = _observation({"pose": np.zeros(3)}, PathReference((Line((0.0, 0.0), (3.0, 0.0)),)))
    ctrl = MotionControl()
    ctrl.reset(_setup(obs))
    cmd = ctrl.step(obs)
    np.testing.assert_allclose(cmd.info["command"], [0.7, 0.0, 0.0])
    np.testing.assert_allclose(cmd.info["wheel_ref"], 14.0)
    np.testing.assert_allclose(cmd.ctrl[3::4], 0.79 * 14.0)
    np.testing.assert_allclose(cmd.ctrl[0::4], 0.0, atol=1e-12)  # hips straight already
    ctrl.reset(_setup(obs))
    with pytest.raises(ScenarioError, match="needs the 'pose' sensor"):
        ctrl.step(_observation({}, obs.reference))


def test_joint_step_control_follows_the_reference_it_is_given() -> None:
    ref = np.zeros((4, 2))
    ref[1, 0] = 1.0  # joint 1 of fr
    obs = _observation({}, ref)
    ctrl = JointStepControl("4.45", leg=1)
    ctrl.reset(_setup(obs))
    cmd = ctrl.step(obs)
    # at rest at 0: u = K[4] x_a with x_a = 1 after one period (Listing 4.5)
    assert cmd.ctrl[4 * 1 + 1] == pytest.approx(K_TUNED[4])
    assert cmd.info["x_a"] == 1.0
    assert np.count_nonzero(cmd.ctrl) == 1


def test_cbf_control_slows_for_a_person_ahead_from_sensors_alone() -> None:
    """A person 1 m ahead: h = 1 - 0.25 - 0.45 - (0.10 + 0.05) = 0.15 m, so the filter caps
    the speed towards them at alpha h = 0.15 m/s; ``none`` drives on at 0.7 m/s."""
    sensors = {"pose": np.zeros(3), "people": np.array([[1.0, 0.0, 0.25]]),
               "people_velocity": np.zeros((1, 2)), "segments": np.zeros((0, 4)),
               "segment_offsets": np.zeros(0)}
    obs = _observation(sensors, PathReference((Line((0.0, 0.0), (5.0, 0.0)),)))
    params = LwrWardAvoid.Params()
    cbf = WardControl(params, filtered=True)
    cbf.reset(_setup(obs))
    cmd = cbf.step(obs)
    assert cmd.qp_found and cmd.qp_status
    assert cmd.info["filter_active"] == 1.0
    v, v_n, _ = np.asarray(cmd.info["command"])
    assert 0.0 < v <= 0.15 + 1e-6
    assert abs(v_n) > 0.05  # turned along the person (_go_round)
    plain = WardControl(params, filtered=False)
    plain.reset(_setup(obs))
    out = plain.step(obs)
    assert out.qp_status == "" and np.asarray(out.info["command"])[0] == pytest.approx(0.7)


class _Still(Controller):
    """A user's controller without internals: zero volts."""

    def step(self, obs: Observation) -> Command:
        return Command(np.zeros(16))


def test_ward_metrics_hold_for_a_controller_that_logs_nothing() -> None:
    r = sims.run("lwr-ward-avoid", controller=_Still(), duration=0.2)
    m = r.metrics
    assert r.status == "ok" and r.controller == "_Still"
    assert np.isnan(m["filter_active_fraction"]) and np.isnan(m["side_flips"])
    assert m["reached"] == 0.0 and m["final_e_dist"] > 4.0
    assert r.columns["people"].shape == (20, 9)
    walked = np.ptp(r.columns["people"], axis=0).reshape(3, 3)[:, :2]
    assert np.all(np.hypot(*walked.T) > 0.02)  # 0.3-0.6 m/s: the people walk on


def test_ward_avoid_filter_backend_comes_from_the_factory(tmp_path: Path) -> None:
    """Recording wraps the run's factory: the filter QP of every 40 ms period is recorded."""
    from workbench import api
    from workbench.recorded import sequences

    files = api.record("lwr-ward-avoid", tmp_path, duration=1.0)
    (seq,) = list(sequences(tmp_path))
    assert len(files) == 1 and seq.backend == "daqp"
    assert len(seq.problems) == 25  # 1 s of 40 ms motion periods
    assert seq.problems[0].P.shape == (3, 3)  # (v, v_n, omega)


def test_ward_avoid_none_bounds_the_lateral_pull_and_solves_no_qp() -> None:
    """Controller ``none``: the tracker's command with ``v_n`` clipped to ``vn_max``
    (0.25 m/s, reached as the P law (4.17) asks for more), no filter QP, no speed scaling."""
    c = sims.run("lwr-ward-avoid", controller="none", duration=2.0, seed=1).columns
    assert set(c["qp_status"]) == {""}
    assert np.all(c["filter_active"] == 0.0) and np.all(c["speed_scale"] == 1.0)
    assert np.max(np.abs(c["command"][:, 1])) == pytest.approx(0.25)
