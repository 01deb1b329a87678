"""The lwr experiments of 002 on the MuJoCo plant: low level, tracking, ward, CBF filter."""

from __future__ import annotations

import numpy as np
import pytest

import sims
from sims.lwr_lowlevel import K_TUNED, NonRigidJointController, WheelPI
from sims.lwr_tracking import Curve, Line, SpeedProfile, circle_through
from sims.lwr_ward_map import ward_path
from workbench.errors import ScenarioError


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
    from sims.lwr_plant import PlanarPose

    assert curve.errors(PlanarPose(1.5, -2.5, 0.0)).alpha == pytest.approx(-2.608, abs=0.01)


def test_line_errors_4_19_4_20() -> None:
    line = Line((0.0, 0.0), (3.0, 4.0))
    from sims.lwr_plant import PlanarPose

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


def test_joint_step_overshoot_orders_the_two_gain_sets() -> None:
    tuned = sims.run("lwr-joint-step", controller="4.9").metrics
    pinto = sims.run("lwr-joint-step", controller="4.45").metrics
    assert 8.0 < pinto["overshoot"] < 20.0  # thesis: 14.7 %
    assert 0.0 < tuned["overshoot"] < 10.0  # thesis: 7.53 %
    assert tuned["overshoot"] < pinto["overshoot"]
    assert tuned["settling_time"] < pinto["settling_time"]
    assert abs(tuned["final_error"]) < 0.02


@pytest.mark.parametrize("name", ["lwr-line", "lwr-curve"])
def test_line_and_curve_reach_the_target(name: str) -> None:
    r = sims.run(name, duration=9.0)
    m = r.metrics
    assert r.status == "ok"
    assert m["reached"] == 1.0
    assert m["final_e_dist"] < 0.05  # thesis: 0.009 (line), 0.012 (curve)
    assert abs(m["final_e_theta"]) < 0.05  # thesis: 0.015, 0.026
    assert abs(m["mean_dist"]) < 0.04  # thesis: 0.004, -0.025


def test_ward_path_followed_without_touching_a_wall() -> None:
    r = sims.run("lwr-ward", duration=56.0)
    m = r.metrics
    assert m["reached"] == 1.0
    assert m["time_to_target"] < 60.0  # thesis: about 60 s
    assert m["final_e_dist"] < 0.05  # thesis: 0.005 m
    assert m["wall_contact_ticks"] == 0.0
    assert m["min_clearance"] > 0.0


def test_cbf_ward_run_reaches_the_goal_past_bed_trolley_and_people() -> None:
    r = sims.run("lwr-ward-avoid", duration=70.0, seed=4)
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
    from sims.lwr_drive import WheeledDrive
    from sims.lwr_plant import LwrPlant, build
    from sims.lwr_tracking import BodyVelocity

    drive = WheeledDrive(LwrPlant(build()), hysteresis=True)
    drive.set_velocity(BodyVelocity(0.01, 0.3, 0.0))  # left, a little forward
    first = drive.low.hip_ref.copy()
    drive.set_velocity(BodyVelocity(-0.01, 0.3, 0.0))  # left, a little back
    assert np.allclose(drive.low.hip_ref, np.clip(first, -np.pi / 2, np.pi / 2), atol=0.1)
    assert np.all(np.abs(drive.low.hip_ref - first) < 0.1)  # not swung by pi
    thesis = WheeledDrive(LwrPlant(build()))
    thesis.set_velocity(BodyVelocity(0.01, 0.3, 0.0))
    thesis.set_velocity(BodyVelocity(-0.01, 0.3, 0.0))
    assert np.all(np.abs(thesis.low.hip_ref - first) > 3.0)  # the thesis's flip


def test_drive_bounds_the_wheel_reference_change() -> None:
    from sims.lwr_drive import WheeledDrive
    from sims.lwr_plant import LwrPlant, build
    from sims.lwr_tracking import BodyVelocity

    physics = build()
    drive = WheeledDrive(LwrPlant(physics), accel=1.5)
    drive.set_velocity(BodyVelocity(0.5, 0.0, 0.0))
    drive(physics)
    assert np.allclose(drive.low.wheel_ref, 1.5 * 0.01 / 0.05)  # one 10 ms step


def test_climb_passes_4_cm_not_6_cm() -> None:
    """4.6.2: the passive omni wheel (radius 5 cm) leads each front leg; over a 6 cm step
    its contact is above its axle, so no push lifts it (the thesis climbs both)."""
    m = sims.run("lwr-climb").metrics
    assert m["first_obstacle_passed"] == 1.0  # 4 cm
    assert m["second_obstacle_passed"] == 0.0  # 6 cm
    r = sims.run("lwr-climb", heights=(0.03, 0.05))
    low = r.metrics
    assert low["obstacles_passed"] == 2.0  # up to the omni wheel's radius both pass
    assert low["time_past_obstacles"] < 10.8  # thesis: 10.8 s for 4 and 6 cm
    assert np.min(r.columns["height"]) > 0.5
