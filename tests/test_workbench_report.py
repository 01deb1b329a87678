"""HTML reports of run, comparison, demo, sweep, bench and replay folders."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import solvers
from sims.skidsteer.report import skidsteer_report
from workbench import api
from workbench.bench import bench
from workbench.errors import WorkbenchError
from workbench.machine import cpu_name
from workbench.report_figures import performance_profile


def _machine_ok(page: str) -> None:
    assert cpu_name() in page
    for name in solvers.installed_backends():
        assert f"<td>{name}</td><td>{solvers.version(name)}</td>" in page


def test_report_of_a_run_embeds_its_plots_and_lists_the_machine(tmp_path: Path) -> None:
    api.run("skidsteer-circle", controller="C2", duration=1.0, out=tmp_path, plot=True)
    n_png = len(list(tmp_path.glob("*.png")))
    assert n_png > 0
    page = api.report(tmp_path).read_text()
    assert "<h1>Run: skidsteer-circle</h1>" in page
    # the scenario's plots, the solver figure and the outcome figure
    assert page.count("data:image/png;base64,") == n_png + 2
    assert '<img class="solve-time" src="data:image/png;base64,' in page
    assert "<td>backend</td><td>daqp</td>" in page and "<td>rms_error_x</td>" in page
    _machine_ok(page)


def test_report_of_a_comparison_has_one_row_per_backend(tmp_path: Path) -> None:
    api.compare("skidsteer-circle", ["daqp", "osqp"], controller="C2", duration=0.5,
                out=tmp_path, plot=True)
    page = api.report(tmp_path).read_text()
    assert "<h1>Comparison: skidsteer-circle</h1>" in page
    headline = page.split('<table class="headline">', 1)[1].split("</table>", 1)[0]
    # the scenario's key metrics first, then the solver's
    head = re.findall(r"<th>([^<]*)</th>", headline)
    assert head[:7] == ["run", "status", "rms error x", "rms error y", "rms error heading",
                        "chattering index", "peak wheel speed"]
    assert head[7:] == ["solve median [us]", "solve p95 [us]", "solve max [us]", "max residual",
                        "missed deadlines", "QP failures", "fallbacks", "real-time factor"]
    for b in ("daqp", "osqp"):
        assert f"<tr class=\"\"><td>{b}</td><td>ok</td>" in headline
        res = api.load(tmp_path / b)
        median = res.summary["metrics"]["solve_time_median"] * 1e6
        assert f"<td>{median:.4g}</td>" in headline
    # the full table: one column per run
    assert '<table class="full"><tr><th></th><th>daqp</th><th>osqp</th></tr>' in page
    # one figure per kind, not one per backend: solver, outcome, then each run's own plots
    assert page.count('class="solve-time"') == 1 and page.count('class="outcome"') == 1
    assert page.count("<details><summary>") == 2
    _machine_ok(page)


def test_report_of_the_demo_has_one_comparison_per_set(tmp_path: Path) -> None:
    skidsteer_report(tmp_path, duration=0.3, set2_duration=0.3, controllers=("C2", "C3"))
    page = api.report(tmp_path).read_text()
    assert "<h1>Comparison: skidsteer-circle (set1)</h1>" in page
    assert "<h2>Comparison: skidsteer-rotate (set2)</h2>" in page
    assert page.count('<table class="headline">') == 1  # the first screen's
    assert page.count('<table class="headline-more">') == 1
    for c in ("C2", "C3"):
        assert f"<tr class=\"\"><td>{c}</td><td>ok</td>" in page
    assert "<h2>report.md</h2>" in page


def test_report_of_a_bench_ranks_backends_by_shifted_geometric_mean(tmp_path: Path) -> None:
    bench("builtin", backends=["osqp", "daqp"], out=tmp_path)
    page = api.report(tmp_path).read_text()
    assert "<h1>Bench: 15 problems x 2 backends</h1>" in page
    headline = page.split('<table class="headline">', 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr class=\"\"><td>(\w+)</td><td>[^<]*</td><td>([^<]*)</td>", headline)
    assert rows[0] == ("daqp", "15/15")  # the fastest first, every problem solved
    assert '<img class="solve-time"' in page


def test_performance_profile_is_the_ratio_to_the_best_backend() -> None:
    times = {"a": {"p1": 1.0, "p2": 4.0, "p3": math.inf},
             "b": {"p1": 2.0, "p2": 2.0, "p3": 3.0}}
    prof = performance_profile(times)
    np.testing.assert_allclose(prof["a"], [1.0, 2.0, np.inf])
    np.testing.assert_allclose(prof["b"], [1.0, 1.0, 2.0])


def test_report_of_a_sweep_lists_every_cell_and_the_failed_ones(tmp_path: Path) -> None:
    spec = {"scenario": "skidsteer-circle", "duration": 0.3,
            "grid": {"backend": ["daqp", "nosuch"]}}
    res = api.sweep(spec, tmp_path, workers=1)
    assert res.ran == 2
    page = api.report(tmp_path).read_text()
    assert "<h1>Sweep: 2 cells</h1>" in page and "<h2>Failed cells</h2>" in page
    # one group per backend: cells, ok, failed
    assert "<td>daqp</td><td>1</td><td>1</td><td>0</td>" in page
    assert "<td>nosuch</td><td>1</td><td>0</td><td>1</td>" in page
    assert "SolverNotFound: unknown backend &#x27;nosuch&#x27;" in page
    for row in res.wide():
        assert f"<td>{row['cell']}</td>" in page
    _machine_ok(page)


def test_report_of_a_replay_summarises_backends_and_modes(tmp_path: Path) -> None:
    api.record("skidsteer-circle", tmp_path / "rec", controller="C2", duration=0.3)
    api.bench_recorded(tmp_path / "rec", backends=["daqp"], out=tmp_path / "replay")
    page = api.report(tmp_path / "replay").read_text()
    assert "<h1>Recorded sequences replayed: 1 sequences</h1>" in page
    assert "<td>daqp</td><td>cold</td><td>25</td><td>25</td>" in page
    assert "<td>daqp</td><td>warm</td><td>25</td><td>25</td>" in page


def test_report_refuses_a_folder_without_results(tmp_path: Path) -> None:
    with pytest.raises(WorkbenchError) as e:
        api.report(tmp_path)
    assert str(e.value) == (
        f"report: {tmp_path} holds no results; expected a run (summary.json, or run folders "
        "below), sweep (results.csv with spec.json), bench (results.csv of a test set) or "
        "replay (replay.csv)"
    )
    api.record("skidsteer-circle", tmp_path / "rec", controller="C2", duration=0.05)
    with pytest.raises(WorkbenchError, match="holds recorded QP sequences: replay them with "
                       "workbench bench --recorded"):
        api.report(tmp_path / "rec")
    with pytest.raises(WorkbenchError, match="is not a folder"):
        api.report(tmp_path / "missing")
