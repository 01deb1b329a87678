"""The skid-steer experiments of 003_bb7750d12d53ccc7.txt: C1, C2, C3 on Set 1 and Set 2.

Short horizons (Set 1: 8 s of the 62.8 s circle; Set 2: 5 s of rotation) with thresholds
on the metrics and the document's three findings, each on the seeded run and on perturbed
ones (:data:`sims.PERTURBATIONS`), and the allocation (34)-(39) checked in
the loop against its equalities, its bounds and the Lagrange solution (38).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest

import robots
import sims
import solvers
from formulations.wheel_allocation import closed_form, nominal_normal_forces
from sims.controller import Command, Controller, Observation, Setup
from sims.skidsteer.controllers import (
    ArcReference,
    PlanarState,
    SkidSteerController,
    SkidsteerSetup,
    output,
    output_reference,
    planar_state,
    smooth_sign,
    wheel_indices,
    wheel_speeds,
)
from sims.skidsteer.plant import (
    CONTROL_PERIOD,
    HALF_WIDTH,
    LF,
    LR,
    MASS,
    RADIUS,
    WHEEL_COULOMB,
    WHEEL_DAMPING,
    WHEEL_POSITIONS,
)
from sims.skidsteer.report import RUNAWAY
from workbench.errors import ScenarioError

HORIZON = {"skidsteer-circle": 8.0, "skidsteer-rotate": 5.0}

PERTURBED = ["", "start +1 mm, +1 mrad", "timestep -1%"]
"""The seeded run and two of :data:`sims.PERTURBATIONS`: every outcome below holds on each.
Set 2 is chaotic (wheels lift and land): its limits allow the spread of perturbed runs."""


@cache
def result(scenario: str, controller: str, perturbation: str = "") -> sims.RunResult:
    """One short run per (scenario, controller, perturbation), shared by the tests below."""
    return sims.run(scenario, controller=controller, duration=HORIZON[scenario], seed=0,
                    **sims.PERTURBATIONS.get(perturbation, {}))


# -- thresholds per run ---------------------------------------------------------------------

SET1_LIMITS = {
    # rms x [m], rms y [m], max heading [rad], peak wheel speed [rad/s]
    "C1": (0.012, 0.012, 0.10, 25.0),
    "C2": (0.008, 0.010, 0.30, 120.0),
    "C3": (0.003, 0.003, 0.03, 20.0),
}


@pytest.mark.parametrize("perturbation", PERTURBED)
@pytest.mark.parametrize("controller", ["C1", "C2", "C3"])
def test_set1_circle_tracking(controller: str, perturbation: str) -> None:
    res = result("skidsteer-circle", controller, perturbation)
    m = res.metrics
    rx, ry, heading, speed = SET1_LIMITS[controller]
    scale = sims.PERTURBATIONS.get(perturbation, {}).get("timestep_scale", 1.0)
    assert res.status == "ok", res.reason
    assert m["simulated_time"] == pytest.approx(8.0 * scale, abs=0.012)
    assert m["fallbacks"] == 0
    assert m["rms_error_x"] < rx
    assert m["rms_error_y"] < ry
    assert m["max_error_heading"] < heading
    assert m["peak_wheel_speed"] < speed
    # The robot went a good part of the way round (eq. (42): 0.8 rad in 8 s).
    assert res.columns["ref_pose"][-1, 2] == pytest.approx(0.8 * scale, abs=0.012)
    assert res.columns["pose"][-1, 2] == pytest.approx(0.8 * scale, abs=heading)


SET2_LIMITS = {
    # rms yaw rate error [rad/s], largest distance from the start [m]; C2's drift was
    # 0.03-0.22 m over the seeded and perturbed runs (chaotic: its wheels spin up)
    "C1": (0.45, 0.35),
    "C2": (2.50, 0.60),
    "C3": (0.50, 0.35),
}


@pytest.mark.parametrize("perturbation", PERTURBED)
@pytest.mark.parametrize("controller", ["C1", "C2", "C3"])
def test_set2_rotation_on_rough_ground(controller: str, perturbation: str) -> None:
    res = result("skidsteer-rotate", controller, perturbation)
    m = res.metrics
    omega_err, drift = SET2_LIMITS[controller]
    assert res.status == "ok", res.reason
    assert m["fallbacks"] == 0
    assert m["rms_error_omega"] < omega_err
    assert m["max_drift"] < drift
    # The rigid chassis cannot keep four wheels on the field: wheels lose contact.
    assert m["lift_fraction"] > 0.5
    assert (res.columns["normal"] < 1.0).any(axis=0).sum() >= 2


@pytest.mark.parametrize("perturbation", PERTURBED)
def test_set2_rotation_turns_the_robot(perturbation: str) -> None:
    """C1 and C3 turn at least half the commanded 2.5 rad in 5 s."""
    for controller in ("C1", "C3"):
        yaw = np.unwrap(result("skidsteer-rotate", controller, perturbation).columns["pose"][:, 2])
        assert yaw[-1] - yaw[0] > 1.25


# -- the document's findings ---------------------------------------------------------------


@pytest.mark.parametrize("perturbation", PERTURBED)
def test_finding_c3_tracks_set1_best(perturbation: str) -> None:
    """Figs. 6-7: C3 has the smallest x and y error on the circle."""
    m = {c: result("skidsteer-circle", c, perturbation).metrics for c in ("C1", "C2", "C3")}
    for other in ("C1", "C2"):
        assert m["C3"]["rms_error_x"] < m[other]["rms_error_x"]
        assert m["C3"]["rms_error_y"] < m[other]["rms_error_y"]


@pytest.mark.parametrize("perturbation", PERTURBED)
def test_finding_c2_wheel_speed_runs_away_on_rough_ground(perturbation: str) -> None:
    """Fig. 14: without the compensation (40)-(41) unloaded wheels spin up; with it they do not
    (C2 184-256 rad/s, C3 29-32 over the seeded and perturbed 5 s runs)."""
    c2 = result("skidsteer-rotate", "C2", perturbation).metrics["peak_wheel_speed"]
    c3 = result("skidsteer-rotate", "C3", perturbation).metrics["peak_wheel_speed"]
    assert c2 > 100.0
    assert c2 > RUNAWAY * c3


@pytest.mark.parametrize("perturbation", PERTURBED)
@pytest.mark.parametrize("scenario", list(HORIZON))
def test_finding_c1_chatters_more_than_c3(scenario: str, perturbation: str) -> None:
    """Figs. 9 and 13: the wheel-speed PI loops of C1 vary the torques far more than C3."""
    c1 = result(scenario, "C1", perturbation).metrics["chattering_index"]
    c3 = result(scenario, "C3", perturbation).metrics["chattering_index"]
    assert c1 > 3.0 * c3


# -- the allocation in the loop -------------------------------------------------------------


@pytest.mark.parametrize("scenario", list(HORIZON))
@pytest.mark.parametrize("controller", ["C2", "C3"])
def test_allocation_equalities_hold_whenever_the_bounds_allow(
    scenario: str, controller: str
) -> None:
    """(37) on every tick whose request fits the bounds; the clipped request on the others."""
    cols = result(scenario, controller).columns
    fx, fy, u_d, u_req = cols["fx"], cols["fy"], cols["u_d"], cols["u_request"]
    within = np.all(u_req == u_d, axis=1)
    assert within.any()
    sum_fx = fx.sum(axis=1)
    moment = HALF_WIDTH * (-fx[:, 0] + fx[:, 1] - fx[:, 2] + fx[:, 3]) + fy @ WHEEL_POSITIONS[:, 0]
    np.testing.assert_allclose(sum_fx[within], u_req[within, 0], atol=1e-6)
    np.testing.assert_allclose(moment[within], u_req[within, 1], atol=1e-6)
    # Where the request was clipped, the QP still meets the clipped one exactly.
    np.testing.assert_allclose(sum_fx, u_d[:, 0], atol=1e-6)
    np.testing.assert_allclose(moment, u_d[:, 1], atol=1e-6)
    # Friction bounds |Fx_i| <= mu N_i with the nominal loads (35), mu = the ground's.
    mu = 1.0 if scenario == "skidsteer-circle" else 0.6
    assert np.all(np.abs(fx) <= mu * nominal_normal_forces(MASS, LF, LR) + 1e-6)
    if scenario == "skidsteer-rotate":
        assert (~within).any()  # the bounds were reached and the request clipped


def test_allocation_in_the_loop_is_the_lagrange_solution() -> None:
    """(38): inside its bounds the QP's forces equal the closed-form multiplier solution."""
    cols = result("skidsteer-circle", "C3").columns
    normal = nominal_normal_forces(MASS, LF, LR)
    bound = normal * 1.0
    checked = 0
    for k in range(0, len(cols["t"]), 25):
        request = np.array([cols["u_d"][k, 0], 0.0, cols["u_d"][k, 1]])
        fx_cf, _ = closed_form(WHEEL_POSITIONS, request, normal, np.ones(4),
                               lateral_forces=cols["fy"][k])
        if np.all(np.abs(fx_cf) < bound - 1.0):
            np.testing.assert_allclose(cols["fx"][k], fx_cf, atol=1e-5)
            checked += 1
    assert checked > 10


@pytest.mark.parametrize(("controller", "ks"), [("C2", 0.0), ("C3", 2.0)])
def test_wheel_torques_are_eq39_plus_eq40(controller: str, ks: float) -> None:
    """(39)-(41): tau_i = r Fx_i + J_ri omega_di' + c_ri omega_di + A_fi S_f(omega_di)
    - k_s (omega_ri - omega_di), on every tick the motor limit does not clip."""
    cols = result("skidsteer-rotate", controller).columns
    wd = cols["wheel_speed_d"]
    dwd = np.vstack([np.zeros((1, 4)), np.diff(wd, axis=0) / CONTROL_PERIOD])
    ff = 0.0356 * dwd + np.asarray(WHEEL_DAMPING) * wd + np.asarray(WHEEL_COULOMB) * smooth_sign(wd)
    tau = RADIUS * cols["fx"] + ff - ks * (cols["wheel_speed"] - wd)
    unclipped = np.all(np.abs(tau) < 50.0, axis=1)
    assert unclipped.mean() > 0.5
    np.testing.assert_allclose(cols["ctrl"][unclipped], tau[unclipped], atol=1e-9)
    np.testing.assert_allclose(cols["ctrl"][~unclipped], np.clip(tau[~unclipped], -50, 50),
                               atol=1e-9)


# -- kinematics of the controllers ---------------------------------------------------------


def test_reference_derivatives_match_finite_differences() -> None:
    ref = ArcReference((0.0, 1.0), 1.0, 0.1, -np.pi / 2, 0.0)
    h = 1e-5
    for t in (0.0, 7.3, 40.0):
        r0, rp, rm = ref(t), ref(t + h), ref(t - h)
        np.testing.assert_allclose(r0.dp, (rp.p - rm.p) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(r0.ddp, (rp.dp - rm.dp) / (2 * h), atol=1e-8)
        assert (rp.phi - rm.phi) / (2 * h) == pytest.approx(r0.omega, abs=1e-8)
        z0, zp, zm = (output_reference(r, 0.2) for r in (r0, rp, rm))
        np.testing.assert_allclose(z0.dz, (zp.z - zm.z) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(z0.ddz, (zp.dz - zm.dz) / (2 * h), atol=1e-8)
    # (42) at t = 0: the robot's start, heading along +x.
    np.testing.assert_allclose(ref(0.0).p, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ref(5 * np.pi).p, [1.0, 1.0], atol=1e-12)


def test_output_velocity_is_the_derivative_of_the_output() -> None:
    """(7)-(9): z' = T v + A_2 v_y with A_2 = (-sin phi, cos phi)."""
    rng = np.random.default_rng(4)
    for _ in range(5):
        x, y, phi, vx, vy, w = rng.normal(size=6)
        L, h = 0.2, 1e-6
        s0 = PlanarState(x, y, phi, vx, vy, w, np.zeros(4))
        c, s = np.cos(phi), np.sin(phi)
        xdot, ydot = c * vx - s * vy, s * vx + c * vy
        s1 = PlanarState(x + h * xdot, y + h * ydot, phi + h * w, vx, vy, w, np.zeros(4))
        z0 = np.array(output(s0, L)[:2])
        z1 = np.array(output(s1, L)[:2])
        dz = np.array(output(s0, L)[2:])
        np.testing.assert_allclose(dz, (z1 - z0) / h, atol=1e-5)
        T = np.array([[c, -L * s], [s, L * c]])
        np.testing.assert_allclose(dz, T @ [vx, w] + vy * np.array([-s, c]))


def test_wheel_speeds_of_eq24() -> None:
    np.testing.assert_allclose(wheel_speeds(np.array([0.16, 0.0])), np.ones(4))
    w = wheel_speeds(np.array([0.0, 1.0]))
    np.testing.assert_allclose(w, np.array([-1, 1, -1, 1]) * HALF_WIDTH / RADIUS)


@pytest.mark.parametrize("perturbation", PERTURBED)
def test_push_disturbance_is_rejected_best_by_c3(perturbation: str) -> None:
    """A constant 150 N push along world x from t = 1 s on Set 1: C3's ARC absorbs it."""
    m = {c: sims.run("skidsteer-circle", controller=c, duration=5.0, push=150.0, push_time=1.0,
                     **sims.PERTURBATIONS.get(perturbation, {})).metrics for c in ("C1", "C3")}
    calm = result("skidsteer-circle", "C3").metrics
    assert m["C3"]["rms_error_x"] > 3.0 * calm["rms_error_x"]  # the push is felt
    assert m["C3"]["max_error_x"] < 0.06
    assert m["C3"]["max_error_y"] < 0.06
    assert m["C3"]["rms_error_x"] < m["C1"]["rms_error_x"]


def test_findings_hold_only_if_they_hold_on_every_set2_run() -> None:
    """The demo's verdicts on Set 2 are over all its runs: one run against a claim is a no."""
    from sims.log import Log
    from sims.skidsteer.report import findings, spread_table

    def runs(**per: dict[str, float]) -> dict[str, sims.RunResult]:
        base = {"rms_error_x": 1.0, "rms_error_y": 1.0, "chattering_index": 1.0,
                "chattering_yaw_rate": 1.0, "peak_wheel_speed": 10.0, "lift_fraction": 0.5,
                "rms_error_omega": 0.1, "rms_error_heading": 0.1, "max_drift": 0.1}
        return {c: sims.RunResult("skidsteer-rotate", c, "daqp", 0, "ok", "",
                                  {**base, **per.get(c, {})}, None, Log(0))
                for c in ("C1", "C2", "C3")}

    set1 = runs(C1={"chattering_index": 4.0}, C3={"rms_error_x": 0.5, "rms_error_y": 0.5})
    away = runs(C1={"chattering_index": 5.0}, C2={"peak_wheel_speed": 200.0})
    tame = runs(C1={"chattering_index": 5.0}, C2={"peak_wheel_speed": 25.0})
    held = findings(set1, [away, away])
    assert held[0].startswith("- Set 1, C3 tracks with smaller x and y error than C1 and C2: yes")
    assert ": yes on 2 of 2 runs (peak wheel speed [rad/s]: C1 10, C2 200, C3 10; C2/C3 20.0x" \
        in held[1]
    assert "C1 chatters more than C3: yes (" in held[2] and ": yes on 2 of 2 runs" in held[3]
    mixed = findings(set1, [away, tame])[1]
    assert ": no on 1 of 2 runs (peak wheel speed [rad/s]: C1 10, C2 25-200, C3 10" in mixed
    assert "| C2 | 0.10 | 100 | 1 | 25-200 | 0.10 |" in spread_table([away, tame])


# -- the controller alone: stepped with observations, no physics -----------------------------


def test_planar_state_of_a_pinocchio_state() -> None:
    """Chassis yawed by 0.5 rad, rolled by 0.1 rad: heading, heading-frame velocity, yaw rate."""
    robot = robots.load("skidsteer4wd")
    rot = pin.rpy.rpyToMatrix(0.1, 0.0, 0.5)
    q = robot.q0.copy()
    q[:3] = [1.0, 2.0, 0.16]
    q[3:7] = pin.Quaternion(rot).coeffs()
    v = np.zeros(robot.model.nv)
    v[:3] = rot.T @ [np.cos(0.5) * 0.3 - np.sin(0.5) * 0.05, np.sin(0.5) * 0.3 + np.cos(0.5) * 0.05,
                     0.0]  # world velocity 0.3 m/s forward, 0.05 m/s left of the heading
    v[3:6] = rot.T @ [0.0, 0.0, 0.7]  # turning about the world vertical at 0.7 rad/s
    v[6:] = [1.0, 2.0, 3.0, 4.0]
    st = planar_state(q, v, wheel_indices(robot))
    np.testing.assert_allclose([st.x, st.y, st.phi, st.vx, st.vy, st.omega],
                               [1.0, 2.0, 0.5, 0.3, 0.05, 0.7], atol=1e-12)
    np.testing.assert_array_equal(st.wheel_speed, [1.0, 2.0, 3.0, 4.0])


def hand_made(x: float, t: float = 0.0) -> tuple[SkidsteerSetup, Observation]:
    """The robot at rest at ``(x, 0)``, heading +x, and the circle (42) at ``t``."""
    robot = robots.load("skidsteer4wd")
    q = robot.q0.copy()
    q[0] = x
    obs = Observation(t, q, np.zeros(robot.model.nv),
                      reference=ArcReference((0.0, 1.0), 1.0, 0.1, -np.pi / 2, 0.0)(t))
    setup = SkidsteerSetup("hand-made", CONTROL_PERIOD, solvers.Backends("daqp"),
                           robot.actuated_joints, obs, robot, None,
                           wheel_inertia=np.full(4, 0.0356), torque_limit=np.full(4, 50.0),
                           mu_hat=1.0)
    return setup, obs


def test_c3_steps_on_a_hand_made_observation() -> None:
    """5 cm behind the start of (42): (20)-(24) by hand, (37) met, (39)-(41) as the torques."""
    setup, obs = hand_made(-0.05)
    ctl = SkidSteerController("C3")
    ctl.reset(setup)
    cmd = ctl.step(obs)
    assert cmd.qp_found and cmd.qp_status == "solved"
    info = cmd.info
    assert set(info) == {"wheel_speed_d", "u_request", "u_d", "fx", "fy", "alloc_residual"}
    # (20)-(21) at rest with d_k_hat = 0: u_v = z_d' - K_k e = (0.1 + 10 * 0.05, 0.1 L), and
    # at heading 0 v_d = (u_v1, u_v2 / L) = (0.6 m/s, 0.1 rad/s); (24) the wheel speeds.
    side = np.array([-1.0, 1.0, -1.0, 1.0])
    np.testing.assert_allclose(info["wheel_speed_d"], (0.6 + side * 0.1 * HALF_WIDTH) / RADIUS,
                               atol=1e-12)
    u_d, fx, fy = (np.asarray(info[k]) for k in ("u_d", "fx", "fy"))
    assert u_d[0] > 0.0  # behind the reference: push forward
    np.testing.assert_allclose(fy, 0.0, atol=1e-12)  # no slip at rest
    assert fx.sum() == pytest.approx(u_d[0], abs=1e-9)  # (37)
    assert HALF_WIDTH * (side @ fx) == pytest.approx(u_d[1], abs=1e-9)
    # (39)-(41) on the first tick (omega_d' = 0, wheels at rest):
    # tau = r Fx + c w_d + A S_f(w_d) + k_s w_d.
    wd = np.asarray(info["wheel_speed_d"])
    tau = (RADIUS * fx + np.asarray(WHEEL_DAMPING) * wd
           + np.asarray(WHEEL_COULOMB) * smooth_sign(wd) + 2.0 * wd)
    np.testing.assert_allclose(cmd.ctrl, tau, atol=1e-9)
    # A second tick at the same state: the adaptation moved, the derivative of omega_d is zero.
    again = ctl.step(hand_made(-0.05, CONTROL_PERIOD)[1])
    assert again.qp_found and np.all(np.isfinite(again.ctrl))
    # reset starts afresh: the first command again.
    ctl.reset(setup)
    np.testing.assert_allclose(ctl.step(obs).ctrl, cmd.ctrl, atol=1e-12)


def test_a_skidsteer_controller_refuses_another_setup() -> None:
    setup, _ = hand_made(0.0)
    plain = Setup("hand-made", CONTROL_PERIOD, solvers.Backends("daqp"), (), setup.observation)
    with pytest.raises(ScenarioError, match="a skid-steer controller needs a SkidsteerSetup with "
                       "the robot model, got Setup"):
        SkidSteerController("C2").reset(plain)
    with pytest.raises(ScenarioError,
                       match="unknown skid-steer controller 'C4'; valid: C1, C2, C3"):
        SkidSteerController("C4")


class Coast(Controller):
    """A user's controller: the same small forward torque on every wheel, no internals."""

    def step(self, obs: Observation) -> Command:
        return Command(np.full(4, 2.0))


def test_metrics_of_a_controller_without_internals() -> None:
    """The allocation and slip metrics are NaN, the tracking ones computed."""
    res = sims.run("skidsteer-circle", controller=Coast(), duration=0.5)
    m = res.metrics
    assert res.status == "ok" and res.controller == "Coast"
    assert np.isnan(m["max_alloc_residual"]) and np.isnan(m["saturated_fraction"])
    assert np.isnan(m["peak_wheel_slip"])
    assert np.isfinite(m["rms_error_x"]) and m["peak_wheel_speed"] > 0.0
    np.testing.assert_array_equal(res.columns["ctrl"], 2.0)
