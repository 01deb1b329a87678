"""The workbench command: listings, bench output files and one-line errors."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import pytest
from conftest import needs_program

from workbench.cli import main


def test_list_backends_shows_versions_and_capabilities(capsys):
    assert main(["list", "backends"]) == 0
    out = capsys.readouterr().out
    import solvers

    for name in solvers.installed_backends():
        assert name in out
    assert solvers.version("daqp") in out


def test_list_robots_and_scenarios(capsys):
    assert main(["list", "robots"]) == 0
    out = capsys.readouterr().out
    assert "skidsteer4wd" in out and "120.000" in out and "solo12" in out
    assert main(["list", "scenarios"]) == 0
    assert "skidsteer-circle" in capsys.readouterr().out


def test_bench_builtin_writes_table_report_and_plot(tmp_path, capsys):
    assert (
        main(["bench", "--testset", "builtin", "--backends", "daqp,osqp", "--out", str(tmp_path)])
        == 0
    )
    with (tmp_path / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 15
    columns = "problem backend settings status found objective primal_residual dual_residual"
    for col in (columns + " duality_gap setup_time solve_time iterations").split():
        assert col in rows[0]
    assert all(r["found"] == "True" for r in rows if r["backend"] == "daqp")
    report = (tmp_path / "report.md").read_text()
    assert "| daqp | " in report and "shifted geo. mean" in report
    assert (tmp_path / "plot.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["bench", "--testset", "builtin", "--backends", "nosuch"],
            "unknown backend 'nosuch'; known backends: daqp",
        ),
        (["run", "nosuch"], "unknown scenario 'nosuch'; valid scenarios:"),
        (["run", "skidsteer-circle", "--duration", "-1"], "--duration must be positive, got -1.0"),
        (
            ["bench", "--testset", "mpc", "--path", "/nonexistent"],
            "test set folder /nonexistent not found",
        ),
    ],
)
def test_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert "\n" not in err and "Traceback" not in err


def test_unknown_option_lists_choices(capsys):
    with pytest.raises(SystemExit) as e:
        main(["list", "nosuch"])
    assert e.value.code == 2
    assert "choose from 'backends', 'robots', 'scenarios', 'testsets'" in capsys.readouterr().err


def test_compare_sweep_and_report_through_the_cli(tmp_path, capsys):
    import json

    cmp_out = tmp_path / "cmp"
    argv = ["compare", "skidsteer-circle", "--backends", "daqp,quadprog", "--controller", "C2",
            "--duration", "0.5", "--out", str(cmp_out)]
    assert main(argv) == 0
    table = capsys.readouterr().out
    assert "| daqp |" in table and "| quadprog |" in table
    spec = tmp_path / "spec.json"
    cells = {"backend": ["daqp", "nosuch"]}
    spec.write_text(
        json.dumps(
            {"scenario": "skidsteer-circle", "controller": "C2", "duration": 0.3, "grid": cells}
        )
    )
    sweep_out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--workers", "1", "--out", str(sweep_out)]) == 0
    out = capsys.readouterr().out
    assert "2 cells: 2 run, 0 already done, 1 failed" in out and "nosuch" in out
    assert main(["sweep", str(spec), "--workers", "1", "--out", str(sweep_out)]) == 0
    assert "0 run, 2 already done" in capsys.readouterr().out
    assert main(["report", str(cmp_out)]) == 0
    html = capsys.readouterr().out.strip()
    assert html.endswith(".html") and "daqp" in open(html).read()


def test_compare_reports_the_workbench_residuals():
    from sims.compare import compare

    table = compare("skidsteer-circle", backends=["daqp", "osqp"], controller="C2", duration=0.5)
    for row in table.rows():
        assert 0.0 <= row["primal_residual_max"] < 1e-5, row["backend"]
        assert 0.0 <= row["dual_residual_max"] < 1e-3, row["backend"]
    daqp, osqp = table.rows()
    assert daqp["primal_residual_max"] < osqp["primal_residual_max"] + 1e-12  # active set: exact
    assert "max primal residual" in table.markdown()


def test_viewer_opens_a_window_on_a_virtual_display():
    needs_program("xvfb-run", "xvfb xauth")
    env = {**os.environ, "MUJOCO_GL": "glfw"}
    env.pop("DISPLAY", None)
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable, "-m", "workbench.cli",
           "run", "lwr-line", "--viewer", "--duration", "0.3"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "lwr-line: ok" in done.stdout
    assert "simulated_time                   0.3" in done.stdout


def test_viewer_without_a_display_says_so():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    cmd = [sys.executable, "-m", "workbench.cli", "run", "lwr-line", "--viewer"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "--viewer needs a display" in done.stderr and "Traceback" not in done.stderr


def test_list_options_gives_type_default_unit_and_meaning(capsys):
    assert main(["list", "options", "skidsteer-circle"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if " ks " in line)
    for cell in ("float", "2.0", "N m/(rad/s)", "slip compensation gain of (40) (C3)"):
        assert cell in row
    assert main(["list", "options"]) == 2
    assert "list options needs a scenario" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("pair", "message"),
    [
        ("ks=fast", "option ks takes a float, got 'fast'"),
        ("saturate=maybe", "option saturate takes true or false, got 'maybe'"),
        ("nosuch=1", "unknown option 'nosuch'; valid options: timestep, rate, saturate, mu_hat"),
        ("ks", "--set takes key=value, got 'ks'"),
    ],
)
def test_set_is_typed_and_checked_against_the_scenarios_options(pair, message, capsys):
    assert main(["run", "skidsteer-circle", "--duration", "0.1", "--set", pair]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "see workbench list options skidsteer-circle" in err
    assert "\n" not in err


def test_run_and_compare_take_scenario_options(tmp_path, capsys):
    import json

    argv = ["run", "skidsteer-circle", "--controller", "C3", "--duration", "0.3", "--out",
            str(tmp_path / "run"), "--set", "ks=0", "--set", "saturate=no", "--set", "rate=none",
            "--log-format", "csv"]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["options"]["ks"] == 0.0 and summary["options"]["saturate"] is False
    assert summary["options"]["rate"] is None
    assert (tmp_path / "run" / "log.csv").is_file()
    argv = ["compare", "skidsteer-circle", "--backends", "daqp,quadprog", "--duration", "0.3",
            "--out", str(tmp_path / "cmp"), "--set", "ks=0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"report: {tmp_path / 'cmp' / 'report.html'}" in out
    for b in ("daqp", "quadprog"):
        summary = json.loads((tmp_path / "cmp" / b / "summary.json").read_text())
        assert summary["options"]["ks"] == 0.0
        assert (tmp_path / "cmp" / b / "log.parquet").is_file()


def test_run_takes_the_perturbations(tmp_path, capsys):
    import json

    argv = ["run", "skidsteer-circle", "--duration", "0.1", "--out", str(tmp_path),
            "--perturb-pose", "0.001,-0.002", "--timestep-scale", "1.01"]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["perturbation"] == {"pose": [0.001, -0.002], "timestep_scale": 1.01}
    with pytest.raises(SystemExit) as exit_:
        main(["run", "skidsteer-circle", "--perturb-pose", "1mm"])
    assert exit_.value.code == 2
    assert "expected DX,DYAW (metres, radians)" in capsys.readouterr().err
    assert main(["run", "skidsteer-circle", "--duration", "0.1", "--timestep-scale", "3"]) == 2
    assert "timestep_scale must be in [0.5, 2.0], got 3.0" in capsys.readouterr().err
