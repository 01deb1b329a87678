"""HTML reports of run, comparison, sweep and replay folders."""

from __future__ import annotations

from pathlib import Path

import pytest

import solvers
from workbench import api
from workbench.errors import WorkbenchError
from workbench.machine import cpu_name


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
    assert page.count("data:image/png;base64,") == n_png
    assert "<td>backend</td><td>daqp</td>" in page and "<td>rms_error_x</td>" in page
    _machine_ok(page)


def test_report_of_a_comparison_has_one_row_per_backend(tmp_path: Path) -> None:
    api.compare("skidsteer-circle", ["daqp", "osqp"], controller="C2", duration=0.5,
                out=tmp_path, plot=True)  # fmt: skip
    page = api.report(tmp_path).read_text()
    assert "<h1>Comparison: skidsteer-circle</h1>" in page
    assert "<tr class=\"\"><td>daqp</td><td>ok</td>" in page
    assert "<tr class=\"\"><td>osqp</td><td>ok</td>" in page
    assert "<h2>osqp</h2>" in page and "data:image/png;base64," in page
    _machine_ok(page)


def test_report_of_a_sweep_lists_every_cell_and_the_failed_ones(tmp_path: Path) -> None:
    spec = {"scenario": "skidsteer-circle", "duration": 0.3,
            "grid": {"backend": ["daqp", "nosuch"]}}  # fmt: skip
    res = api.sweep(spec, tmp_path, workers=1)
    assert res.ran == 2
    page = api.report(tmp_path).read_text()
    assert "<h1>Sweep: 2 cells</h1>" in page and "<h2>Failed cells</h2>" in page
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
        f"report: {tmp_path} holds no results; expected a run (summary.json), comparison "
        "(comparison.md), sweep (results.csv) or replay (replay.csv)"
    )
    with pytest.raises(WorkbenchError, match="is not a folder"):
        api.report(tmp_path / "missing")
