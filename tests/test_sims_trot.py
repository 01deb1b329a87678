"""The trot of issue 19: schedule, footholds, swings; solo12 trots 3 s in closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

import robots
import sims
import solvers
from sims.quadruped.setup import QuadrupedSetup
from sims.quadruped.trot import TrotController
from sims.quadruped.trot_gait import GAITS, PAIRS, TrotGait, swing_point
from workbench.errors import ScenarioError, SolverNotFound

BASE = np.array([0.0, 0.0, 0.24])
FEET = np.array([[0.19, 0.15, 0.016], [0.19, -0.15, 0.016], [-0.19, 0.15, 0.016],
                 [-0.19, -0.15, 0.016]])


def gait(**kw: float) -> TrotGait:
    return TrotGait(BASE, FEET, (0.5, 0.0, 0.0), **kw)  # type: ignore[arg-type]


def test_schedule_alternates_diagonal_pairs() -> None:
    g = gait(phase_time=0.15, start_time=0.21)
    assert g.stance(0.1).all()
    assert np.array_equal(g.stance(0.21), PAIRS[0]) and np.array_equal(PAIRS[0], [1, 0, 0, 1])
    assert np.array_equal(g.stance(0.36), PAIRS[1])
    assert np.array_equal(g.stance(0.51), PAIRS[0])
    assert g.touchdown_time(0.40) == pytest.approx(0.51)
    assert g.phase(0.285) == pytest.approx(0.5)


def test_foothold_is_raibert_with_the_capture_point() -> None:
    g = gait(phase_time=0.15, start_time=0.0, ramp_time=0.0, capture_gain=1.0)
    v = np.array([0.4, 0.1])
    p = g.foothold(0, 0.05, 0.15, np.zeros(2), 0.0, v)
    k = math.sqrt(g.z0 / 9.81)
    hip = FEET[0, :2] + np.array([0.5, 0.0]) * 0.10  # the trunk moves on at v_des
    expected = hip + v * 0.15 / 2 + k * (v - np.array([0.5, 0.0]))
    assert p[:2] == pytest.approx(expected, abs=1e-12)
    assert p[2] == pytest.approx(FEET[0, 2])


def test_swing_starts_ends_and_clears() -> None:
    a, b = np.array([0.0, 0.0, 0.016]), np.array([0.1, 0.02, 0.036])
    start, end = swing_point(a, b, 0.06, 0.0, 0.15), swing_point(a, b, 0.06, 1.0, 0.15)
    mid = swing_point(a, b, 0.06, 0.5, 0.15)
    assert start.pos == pytest.approx(a) and end.pos == pytest.approx(b)
    assert np.abs(start.vel).max() == 0.0 and np.abs(end.vel).max() == 0.0
    assert mid.pos[2] == pytest.approx(0.5 * (a[2] + b[2]) + 0.06)
    h = 1e-6  # velocity is the derivative of the position
    d = (swing_point(a, b, 0.06, 0.3 + h, 0.15).pos - swing_point(a, b, 0.06, 0.3 - h, 0.15).pos)
    assert swing_point(a, b, 0.06, 0.3, 0.15).vel == pytest.approx(d / (2 * h) / 0.15, rel=1e-6)


def test_feet_go_down_early_and_late_as_measured() -> None:
    """A touch after half the swing ends it (held where it touched); a foot that has not
    touched at its scheduled touch-down reaches down at ``reach_speed``; lift-off lifts."""
    g = gait(phase_time=0.15, start_time=0.0, ramp_time=0.0)
    base, v = np.zeros(2), np.zeros(2)
    ref = g.step(0.0, FEET, base, 0.0, v, np.ones(4, bool))  # 1, 2 lift (still touching)
    assert np.array_equal(ref.stance, [1, 0, 0, 1])
    early = FEET + [0.0, 0.0, 0.01]
    ref = g.step(0.06, early, base, 0.0, v, np.array([1, 1, 0, 1], bool))  # tau 0.4: ignored
    assert np.array_equal(ref.stance, [1, 0, 0, 1])
    ref = g.step(0.09, early, base, 0.0, v, np.array([1, 1, 0, 1], bool))  # tau 0.6: down
    assert np.array_equal(ref.stance, [1, 1, 0, 1])
    assert ref.feet[1] == pytest.approx(early[1]) and np.abs(ref.feet_vel[1]).max() == 0.0
    target = g.target[2].copy()
    assert target[2] == pytest.approx(FEET[2, 2] - g.touch_depth)  # aimed below the ground
    ref = g.step(0.18, early, base, 0.0, v, np.array([1, 1, 0, 1], bool))  # next phase
    assert np.array_equal(ref.stance, [0, 1, 0, 0])  # 0, 3 lift; 2 is late
    assert ref.feet[2] == pytest.approx(target - [0.0, 0.0, g.reach_speed * 0.03])
    assert ref.feet_vel[2] == pytest.approx([0.0, 0.0, -g.reach_speed])
    ref = g.step(0.19, early, base, 0.0, v, np.array([0, 1, 1, 0], bool))
    assert np.array_equal(ref.stance, [0, 1, 1, 0]) and ref.feet[2] == pytest.approx(early[2])
    trusted = gait(phase_time=0.15, start_time=0.0, ramp_time=0.0)  # no measurement
    assert np.array_equal(trusted.step(0.09, early, base, 0.0, v).stance, [1, 0, 0, 1])


def test_trot_refuses_bad_options() -> None:
    with pytest.raises(ScenarioError, match="unknown push direction 'up'"):
        sims.scenario_class("quadruped-trot")(push_direction="up")
    with pytest.raises(SolverNotFound):
        sims.scenario_class("quadruped-trot")(mpc_backend="nope")
    with pytest.raises(ScenarioError, match="mpc_every and horizon must be >= 1"):
        sims.scenario_class("quadruped-trot")(mpc_every=0)
    with pytest.raises(ScenarioError, match="phase_time must be > 0"):
        gait(phase_time=0.0)
    with pytest.raises(ScenarioError, match=r"early_after must be in \[0, 1\]"):
        gait(early_after=1.5)
    with pytest.raises(ScenarioError, match="unknown gait 'gallop'; valid gaits: trot, pace, "
                                            "bound"):
        sims.scenario_class("quadruped-trot")(gait="gallop")
    robot = robots.load("solo12")
    obs = sims.Observation(0.0, robot.q0.copy(), np.zeros(robot.model.nv), {"other": np.ones(1)})
    setup = QuadrupedSetup.for_robot(robot, solvers.Backends("daqp"), obs, mu_pyramid=0.3)
    with pytest.raises(ScenarioError, match="contact detection needs the 'foot_contact' "
                                            "sensor; the observation has other"):
        TrotController(contact_detection=True).reset(setup)


@pytest.mark.parametrize(("seed", "offset"), [(0, (0.001, 0.0, 0.001)), (1, (0.0, -0.001, -0.001))])
def test_solo12_trots_at_half_a_metre_per_second(seed: int, offset: tuple[float, ...]) -> None:
    """3 s at 0.5 m/s: no fall, cycle-mean velocity within 0.03 m/s rms (measured 0.005),
    MuJoCo's contact forces inside the plant's pyramid (stance feet and feet down early),
    every MPC and whole-body QP solved."""
    res = sims.run("quadruped-trot", duration=3.0, seed=seed, start_offset=offset)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0
    assert m["rms_velocity_error"] < 0.03
    assert 0.47 < m["mean_speed"] < 0.53
    assert m["pyramid_violations"] == 0.0 and m["max_tangent_ratio"] < 0.45
    assert m["max_touch_tangent_ratio"] <= 0.45 * (1.0 + 1e-3)  # every loaded foot
    assert m["mpc_failures"] == 0.0 and m["fallbacks"] == 0.0
    assert m["touch_slip_ticks"] < 300  # measured 4 s: 180-192 of 4000 ticks (touch-downs)
    stance = res.log.columns["stance"]
    assert np.array_equal(stance[500], [1.0, 0.0, 0.0, 1.0]) or np.array_equal(
        stance[500], [0.0, 1.0, 1.0, 0.0]
    )


@pytest.fixture(scope="module")
def condensed_trot() -> sims.RunResult:
    """2 s at 0.5 m/s, the MPC condensed on daqp (the scenario's backend)."""
    return sims.run("quadruped-trot", duration=2.0)


@pytest.mark.parametrize("backend", ["osqp", "piqp_sparse"])
def test_the_sparse_mpc_on_a_sparse_backend_trots_as_the_condensed_one(
    condensed_trot: sims.RunResult, backend: str,
) -> None:
    """Issue 19's compare in the loop: the sparse shape on a sparse backend (at ``mid``) plans
    the condensed shape's forces (measured 2 s: within 1.9e-6 N on osqp, 8.3e-6 N on
    piqp_sparse, of forces up to 19 N) and the trunk takes the same path (2.5e-9 m)."""
    res = sims.run("quadruped-trot", duration=2.0, mpc_backend=backend)
    assert res.status == "ok" and res.metrics["mpc_failures"] == 0.0
    a, b = condensed_trot.log.columns, res.log.columns
    assert np.abs(a["f_mpc"]).max() > 10.0
    np.testing.assert_allclose(b["f_mpc"], a["f_mpc"], rtol=0, atol=1e-4)
    np.testing.assert_allclose(b["base_pos"], a["base_pos"], rtol=0, atol=1e-6)


@pytest.mark.parametrize("detection", [False, True])
def test_blind_trot_on_steps_finds_the_ground_with_its_feet(detection: bool) -> None:
    """Blind on the 2 cm steps (footholds planned on level ground), 2.5 s: with contact
    detection the scheduled stance feet are on the ground (unloaded stance foot-ticks
    measured 4 s: 16-22 against 249-261 trusting the schedule) and the trunk height is
    closer to its reference (measured 4 s, seed 0 and sims.PERTURBATIONS: 4.0 against
    7.2 mm rms)."""
    res = sims.run("quadruped-trot", duration=2.5, terrain="rough", blind=True,
                   contact_detection=detection)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["rms_velocity_error"] < 0.03
    if detection:
        assert m["unloaded_stance_ticks"] < 40 and m["rms_height_error"] < 0.0055
    else:
        assert m["unloaded_stance_ticks"] > 100 and m["rms_height_error"] > 0.0055
    cols = res.log.columns
    assert np.array_equal(cols["down"], cols["stance"]) != detection  # trusted: the schedule


def test_go2_late_feet_reach_the_ground_fast() -> None:
    """go2, 2.5 s at 0.5 m/s with contact detection: its feet land late, and reaching down at
    ``reach_speed`` 1 m/s keeps the trunk up (measured 2.5 s, seed 0 / timestep -1%: height
    error 4.2 / 4.6 mm, unloaded stance 196 / 219 foot-ticks; at 0.2 m/s 7.9 / 8.3 mm,
    433 / 476)."""
    res = sims.run("quadruped-trot", duration=2.5, robot="go2")
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["rms_velocity_error"] < 0.03 and m["pyramid_violations"] == 0.0
    assert m["rms_height_error"] < 0.006 and m["unloaded_stance_ticks"] < 330


PACE = {"gait": "pace", "phase_time": 0.06, "mpc_dt": 0.015, "mpc_every": 15,
        "swing_height": 0.04}
BOUND = {"gait": "bound", "phase_time": 0.05, "mpc_dt": 0.01, "mpc_every": 10, "horizon": 12,
         "swing_height": 0.03}


@pytest.mark.parametrize(("options", "error"), [(PACE, 0.05), (BOUND, 0.07)])
def test_solo12_paces_and_bounds(options: dict, error: float) -> None:
    """3 s at 0.3 m/s on lateral pairs (pace) or front / hind pairs (bound), short phases
    (measured 3 s, seed 0 and sims.PERTURBATIONS: velocity error 0.030-0.031 / 0.041-0.047
    m/s, mean speed 0.327 / 0.254 m/s): no fall, the gait's pairs in the schedule."""
    res = sims.run("quadruped-trot", duration=3.0, speed=0.3, **options)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["rms_velocity_error"] < error and m["pyramid_violations"] == 0.0
    stance = res.log.columns["stance"][200:] > 0.5
    pairs = {tuple(p) for p in GAITS[options["gait"]]}
    assert {tuple(s) for s in stance} == pairs


def test_commanded_pose_integrates_the_turn() -> None:
    """Half a circle at 0.5 m/s and 0.5 rad/s (no ramp): radius 1 m, yaw pi."""
    g = TrotGait(BASE, FEET, (0.5, 0.0, 0.5), start_time=0.0, ramp_time=0.0)
    g.pose(1.0)  # the integration goes on from the last call
    xy, yaw = g.pose(math.pi / 0.5)
    assert yaw == pytest.approx(math.pi)
    assert xy == pytest.approx([0.0, 2.0], abs=1e-5)
    assert g.pose(0.5)[0] == pytest.approx([math.sin(0.25) * 1.0, 1.0 - math.cos(0.25)], abs=1e-6)


def test_solo12_trot_survives_a_lateral_push() -> None:
    """1 N s sideways at 1.2 s while trotting (at 1.5 s: 2 N s survived, 2.5 N s falls,
    measured)."""
    res = sims.run("quadruped-trot", duration=2.5, impulse=1.0, push_time=1.2)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["pyramid_violations"] == 0.0
    assert 0.45 < m["mean_speed"] < 0.55


@pytest.mark.parametrize(("payload", "offset"), [(0.0, (0.0, 0.0, 0.0)),
                                                 (0.3, (0.001, -0.001, 0.001))])
def test_solo12_trots_with_the_robust_term(payload: float, offset: tuple[float, ...]) -> None:
    """``mpc+continuous`` ((24)-(25) on the whole-body torques) trots 2.5 s at 0.5 m/s, with
    and without the +30% payload (measured over 3 s: 0.005 / 0.013 m/s rms error)."""
    res = sims.run("quadruped-trot", controller="mpc+continuous", duration=2.5,
                   payload=payload, start_offset=offset)
    m = res.metrics
    assert res.status == "ok" and m["fell"] == 0.0 and m["fallbacks"] == 0.0
    assert m["rms_velocity_error"] < 0.03 and 0.45 < m["mean_speed"] < 0.55
    assert m["pyramid_violations"] == 0.0
    assert m["rms_u_rho"] > 1e-3  # the term acts


def test_the_whole_body_qp_is_projected_and_tracks_the_mpc_forces(
    condensed_trot: sims.RunResult,
) -> None:
    """The trot's whole-body QP in the projected formulation (nv - 6 variables, no equality)
    with ``track_forces``: its stance forces follow the MPC's (measured 2 s: median
    component error 0.12 N of forces up to 19 N; without the term the trot falls, 2.7 N)."""
    robot = robots.load("solo12")
    obs = sims.Observation(0.0, robot.q0.copy(), np.zeros(robot.model.nv), {})
    ctl = TrotController()
    ctl.reset(QuadrupedSetup.for_robot(robot, solvers.Backends("daqp"), obs, mu_pyramid=0.3))
    assert ctl.wb.projected and ctl.wb.problem.P.shape == (12, 12)
    assert ctl.wb.problem.A is None
    c = condensed_trot.log.columns
    late = c["t"] > 0.5
    err = np.abs(c["f_wbc"] - c["f_mpc"])[late]
    assert np.abs(c["f_mpc"]).max() > 10.0
    assert np.median(err) < 0.5
