"""The closed-loop runner: configuration errors, faults, fallbacks, logs, backends, metrics."""

from __future__ import annotations

import json

import hypothesis.strategies as st
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings

import sims
import solvers
from sims import log as simlog
from sims.metrics import chattering_index, max_abs, rms, solver_metrics, wrap_angle
from sims.runner import _Health, run_scenario, substeps
from sims.scenario import Fallback, Physics
from sims.skidsteer.controllers import adapt
from sims.skidsteer.scenarios import SkidsteerCircle
from workbench.errors import ScenarioError, SolverNotFound

# -- configuration errors ---------------------------------------------------------------


def test_names_lists_the_registry() -> None:
    assert {"skidsteer-circle", "skidsteer-rotate"} <= set(sims.names())
    assert sims.names() == sorted(sims.SCENARIOS)


def test_unknown_scenario_message_lists_valid_names() -> None:
    with pytest.raises(ScenarioError) as err:
        sims.run("skidsteer-square")
    assert str(err.value) == (
        f"unknown scenario 'skidsteer-square'; valid scenarios: {', '.join(sims.names())}"
    )


def test_negative_duration_is_refused() -> None:
    with pytest.raises(ScenarioError) as err:
        sims.run("skidsteer-circle", duration=-1.0)
    assert str(err.value) == "duration must be a non-negative number of seconds, got -1.0"


def test_unknown_controller_message_lists_valid_ones() -> None:
    with pytest.raises(ScenarioError) as err:
        sims.run("skidsteer-rotate", controller="C4")
    assert str(err.value) == (
        "unknown controller 'C4' for scenario 'skidsteer-rotate'; valid controllers: C1, C2, C3, "
        "or a sims.Controller ('path/to/file.py:ClassName' from the command line)"
    )


def test_unknown_option_message_lists_valid_ones() -> None:
    with pytest.raises(ScenarioError, match=r"unknown option\(s\) gain for scenario "
                       r"'skidsteer-circle'; valid options: timestep, rate, saturate"):
        sims.run("skidsteer-circle", gain=3.0)


def test_unknown_backend_is_solver_not_found() -> None:
    with pytest.raises(SolverNotFound, match="unknown backend 'gurobi'"):
        sims.run("skidsteer-circle", backend="gurobi", duration=0.1)


def test_control_period_must_be_a_multiple_of_the_timestep() -> None:
    with pytest.raises(ScenarioError) as err:
        sims.run("skidsteer-circle", duration=0.1, timestep=0.005)
    assert str(err.value) == (
        "control period 0.012 s is not a whole multiple of the physics timestep 0.005 s"
    )
    assert substeps(0.012, 0.002) == 6
    assert substeps(0.012, 0.001) == 12


def test_zero_duration_runs_no_tick() -> None:
    result = sims.run("skidsteer-circle", duration=0.0)
    assert result.status == "ok"
    assert result.log.n == 0
    assert result.metrics["simulated_time"] == 0.0


# -- perturbations -------------------------------------------------------------------------


class Start(SkidsteerCircle):
    """Records the base's state where the controller was built (before the perturbation)."""

    def initialize_episode(self, physics: Physics, random_state: np.random.Generator) -> None:
        super().initialize_episode(physics, random_state)
        self.physics = physics
        self.start = physics.data.qpos[:7].copy()


def test_perturbation_moves_the_start_and_scales_the_timestep(tmp_path) -> None:
    plain, moved = Start(duration=0.0), Start(duration=0.0, perturb_pose=(1e-3, 2e-3))
    run_scenario(plain)
    run_scenario(moved)
    np.testing.assert_array_equal(moved.start, plain.start)  # the controller saw the same start
    after = moved.physics.data.qpos[:7]
    np.testing.assert_allclose(after[:3] - moved.start[:3], [1e-3, 0.0, 0.0], atol=1e-15)
    turn = np.zeros(4)
    mujoco.mju_mulQuat(turn, after[3:], moved.start[3:] * [1, -1, -1, -1])  # after * start^-1
    np.testing.assert_allclose(turn, [np.cos(1e-3), 0.0, 0.0, np.sin(1e-3)], atol=1e-15)
    res = sims.run("skidsteer-circle", duration=0.12, timestep_scale=1.01, out=tmp_path)
    assert res.log.n == 10  # ticks of the nominal 12 ms ...
    np.testing.assert_allclose(np.diff(res.columns["t"]), 0.012 * 1.01, rtol=1e-12)  # ... longer
    assert res.metrics["simulated_time"] == pytest.approx(0.1212)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["timestep"] == pytest.approx(0.00202)
    assert summary["perturbation"] == {"pose": [0.0, 0.0], "timestep_scale": 1.01}


def test_bad_perturbations_are_refused() -> None:
    with pytest.raises(ScenarioError, match=r"perturb_pose must be \(dx \[m\], dyaw \[rad\]\)"):
        sims.run("skidsteer-circle", duration=0.0, perturb_pose=(1e-3,))
    with pytest.raises(ScenarioError, match=r"timestep_scale must be in \[0.5, 2.0\], got 3.0"):
        sims.run("skidsteer-circle", duration=0.0, timestep_scale=3.0)


# -- faults -------------------------------------------------------------------------------


class Blowup(SkidsteerCircle):
    """Set 1 with an absurd generalised force on the chassis from t = 0.1 s."""

    def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
        self.physics = physics
        if physics.data.time >= 0.1:
            physics.data.qfrc_applied[2] = 1e40


def test_divergence_ends_the_run_as_failed_without_reset() -> None:
    scenario = Blowup(controller="C1", duration=2.0)
    result = run_scenario(scenario)
    assert result.status == "failed"
    assert result.reason.startswith("MuJoCo warning BADQACC (also BADQVEL, BADQPOS")
    assert result.reason.endswith("at t = 0.120 s")
    ticks_before = int(np.ceil(0.1 / 0.012 - 1e-9))
    assert result.log.n == ticks_before  # the failed tick is not logged
    data = scenario.physics.data
    assert scenario.physics.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    # Not reset to the home keyframe: the clock went on past the push.
    assert data.time > 0.1


def test_nan_command_ends_the_run_as_failed() -> None:
    class NanTorque(SkidsteerCircle):
        def disturb(self, physics: Physics, random_state: np.random.Generator) -> None:
            if physics.data.time >= 0.05:
                physics.data.ctrl[0] = np.nan

    result = run_scenario(NanTorque(controller="C2", duration=1.0))
    assert result.status == "failed"
    assert result.reason.startswith("MuJoCo warning BADCTRL at t = 0.0")


def test_health_test_names_non_finite_states_and_passes_huge_finite_ones() -> None:
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    physics = Physics(model, mujoco.MjData(model))
    health = _Health(physics)
    assert health.fault() == ""
    physics.data.qpos[0] = 1e200  # qpos . qpos overflows: the exact test finds nothing
    assert health.fault() == ""
    physics.data.qvel[4] = np.inf
    assert health.fault().startswith("non-finite state (NaN or inf in qpos/qvel)")
    physics.data.qvel[4] = 0.0
    physics.data.qpos[2] = np.nan
    assert health.fault().startswith("non-finite state")
    physics.data.qpos[2] = 0.0
    physics.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1  # the view is live
    assert health.fault() == "MuJoCo warning BADQACC at t = 0.000 s"


@pytest.mark.parametrize("perturbation", ["", "start -1 mm, -1 mrad", "timestep +1%"])
def test_failed_qp_triggers_the_hold_fallback_and_is_counted(perturbation: str) -> None:
    # Friction bounds of 0.2 * N_i without clipping the request: many ticks ask for more
    # than the wheels can give, so the allocation QP is infeasible there (on perturbed runs too).
    result = sims.run("skidsteer-circle", controller="C2", duration=3.0, saturate=False,
                      mu_hat=0.2, **sims.PERTURBATIONS.get(perturbation, {}))
    cols = result.columns
    failed = cols["qp_found"] == 0
    assert result.status == "ok"
    assert 0 < failed.sum() < result.log.n
    assert result.metrics["fallbacks"] == failed.sum()
    assert set(cols["qp_status"][failed]) == {"infeasible"}
    assert set(cols["qp_status"][~failed]) == {"solved"}
    assert SkidsteerCircle.fallback is Fallback.HOLD
    held = np.flatnonzero(failed)
    held = held[held > 0]
    np.testing.assert_array_equal(cols["ctrl"][held], cols["ctrl"][held - 1])
    if failed[0]:
        np.testing.assert_array_equal(cols["ctrl"][0], np.zeros(4))


@pytest.mark.parametrize("perturbation", ["", "start -1 mm, -1 mrad", "timestep +1%"])
def test_saturated_request_keeps_the_qp_feasible(perturbation: str) -> None:
    result = sims.run("skidsteer-circle", controller="C2", duration=3.0, mu_hat=0.2,
                      **sims.PERTURBATIONS.get(perturbation, {}))
    assert result.metrics["fallbacks"] == 0
    assert result.metrics["saturated_fraction"] > 0


# -- logs, summary, plots, video --------------------------------------------------------


def test_outputs_are_written_and_read_back(tmp_path) -> None:
    result = sims.run("skidsteer-circle", controller="C3", duration=0.6, seed=3, out=tmp_path,
                      plot=True, video=True)
    names = {p.name for p in result.files}
    assert {"summary.json", "run.png", "video.mp4", "log.parquet"} <= names
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenario"] == "skidsteer-circle"
    assert summary["controller"] == "C3"
    assert summary["backend"] == "daqp"
    assert summary["seed"] == 3
    assert summary["status"] == "ok"
    for key in ("rms_error_x", "max_error_heading", "solve_time_p95", "chattering_index",
                "peak_wheel_speed", "deadline_misses", "fallbacks"):
        assert summary["metrics"][key] == pytest.approx(result.metrics[key])
    log_file = next(p for p in result.files if p.stem == "log")
    back = simlog.load(log_file)
    np.testing.assert_allclose(back["t"], result.columns["t"])
    np.testing.assert_allclose(back["pose[2]"], result.columns["pose"][:, 2])
    assert list(back["qp_status"]) == list(result.columns["qp_status"])


def test_csv_log_round_trip(tmp_path) -> None:
    log = simlog.Log(3)
    for k in range(3):
        log.append({"t": 0.1 * k, "v": np.array([k, -k]), "status": "solved"})
    path = log.save(tmp_path, fmt="csv")
    assert path.suffix == ".csv"
    back = simlog.load(path)
    np.testing.assert_allclose(back["v[1]"], [0, -1, -2])
    assert list(back["status"]) == ["solved"] * 3


def test_log_rows_of_one_tick_are_one_merged_row() -> None:
    """Log.append(a, b, c) stores what Log.append({**a, **b, **c}) does: the first tick's
    columns in the merged order, a later row's value of a name over an earlier one's."""
    merged, rows = simlog.Log(2), simlog.Log(2)
    for k in range(2):
        runner = {"t": 0.1 * k, "ctrl": np.array([k, 2.0 * k]), "status": "solved"}
        info = {"u": float(k), "t": -1.0}  # (a name of the runner's: the later row wins)
        scenario = {"pos": np.arange(3.0) + k, "u": 5.0 + k}
        merged.append({**runner, **info, **scenario})
        rows.append(runner, info, scenario)
    assert list(rows.columns) == ["t", "ctrl", "status", "u", "pos"]
    for key, col in merged.columns.items():
        np.testing.assert_array_equal(rows.columns[key], col)
    np.testing.assert_array_equal(rows.columns["t"], [-1.0, -1.0])
    np.testing.assert_array_equal(rows.columns["u"], [5.0, 6.0])


def test_plot_without_out_is_refused() -> None:
    with pytest.raises(ScenarioError, match="plot and video need an output folder"):
        sims.run("skidsteer-circle", duration=0.1, plot=True)


# -- reproducibility and backends -------------------------------------------------------


def test_same_seed_same_run_other_seed_other_terrain() -> None:
    a = sims.run("skidsteer-rotate", controller="C3", duration=0.5, seed=1)
    b = sims.run("skidsteer-rotate", controller="C3", duration=0.5, seed=1)
    c = sims.run("skidsteer-rotate", controller="C3", duration=0.5, seed=2)
    np.testing.assert_array_equal(a.columns["pose"], b.columns["pose"])
    assert np.abs(a.columns["normal"] - c.columns["normal"]).max() > 1.0


OTHER_BACKENDS = [b for b in solvers.installed_backends() if b != "daqp"]


@pytest.fixture(scope="module")
def daqp_circle() -> sims.RunResult:
    return sims.run("skidsteer-circle", controller="C3", duration=2.0, backend="daqp")


@pytest.mark.parametrize("backend", OTHER_BACKENDS)
def test_backends_give_the_same_trajectory(backend: str, daqp_circle: sims.RunResult) -> None:
    """C3 on Set 1 for 2 s: every backend at the 'mid' preset follows daqp's trajectory."""
    other = sims.run("skidsteer-circle", controller="C3", duration=2.0, backend=backend)
    assert other.metrics["fallbacks"] == 0
    np.testing.assert_allclose(other.columns["pose"], daqp_circle.columns["pose"], atol=1e-6)
    np.testing.assert_allclose(other.columns["ctrl"], daqp_circle.columns["ctrl"], atol=1e-3)


# -- metrics ------------------------------------------------------------------------------


def test_metric_functions_on_known_signals() -> None:
    assert rms(np.array([3.0, -3.0, 3.0, -3.0])) == pytest.approx(3.0)
    assert max_abs(np.array([1.0, -4.0, 2.0])) == 4.0
    np.testing.assert_allclose(wrap_angle(np.array([3 * np.pi / 2, -3 * np.pi / 2])),
                               [-np.pi / 2, np.pi / 2])
    # A square wave of amplitude 1 switching every tick: variation 2 per tick per channel.
    u = np.tile(np.array([[1.0, -1.0], [-1.0, 1.0]]), (5, 1))
    assert chattering_index(u, 0.01) == pytest.approx(2 * 2 / 0.01)
    assert chattering_index(np.ones((10, 3)), 0.01) == 0.0
    cols = {
        "solve_time": np.array([1e-5, 2e-5, np.nan, 3e-5]),
        "compute_time": np.array([1e-3, 2e-2, 1e-3, 1e-3]),
        "fallback": np.array([0.0, 1.0, 0.0, 1.0]),
    }
    m = solver_metrics(cols, 0.012)
    assert m["solve_time_median"] == pytest.approx(2e-5)
    assert m["deadline_misses"] == 1.0
    assert m["fallbacks"] == 2.0


@settings(max_examples=200, deadline=None)
@given(
    theta=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    rate=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
)
def test_adaptation_step_stays_in_omega(theta, rate) -> None:
    """(15)-(17): a projected Euler step stays in [theta_min, theta_max]; inside, it is Euler."""
    lo, hi = -np.ones(4), np.ones(4)
    th = np.array(theta)
    before = th.copy()
    adapt(th, np.array(rate), lo, hi, 0.012)
    assert np.all(th >= lo) and np.all(th <= hi)
    free = np.abs(before + 0.012 * np.array(rate)) < 1.0
    np.testing.assert_allclose(th[free], (before + 0.012 * np.array(rate))[free])
    stuck_hi = (before >= 1.0) & (np.array(rate) > 0)
    np.testing.assert_array_equal(th[stuck_hi], 1.0)
