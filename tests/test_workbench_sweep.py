"""Sweeps and comparisons on the local process pool and on Ray: same numbers, resume, failures."""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from workbench import api
from workbench.errors import WorkbenchError
from workbench.executors import LocalExecutor, RayExecutor, get_executor
from workbench.sweep import ERROR, cell_id, cells, load_spec, parse_spec, sweep

TIMING = {"solve_time_median", "solve_time_p95", "solve_time_max", "compute_time_median",
          "compute_time_p95", "deadline_misses", "wall_time", "realtime_factor"}
"""Metrics that measure the machine, not the run: excluded when results must agree."""

GRID = {
    "scenario": "skidsteer-circle",
    "controller": "C2",
    "duration": 1.0,
    "grid": {"backend": ["daqp", "quadprog"], "seed": [0, 1]},
}


@pytest.fixture(scope="module")
def ray_session() -> Iterator[None]:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _numbers(wide: list[dict]) -> dict[str, dict[str, float]]:
    return {r["cell"]: {k: v for k, v in r.items() if isinstance(v, float) and k not in TIMING}
            for r in wide}


def test_sweep_and_compare_give_the_same_numbers_on_the_local_pool_and_on_ray(
    tmp_path: Path, ray_session: None
) -> None:
    local = sweep(GRID, tmp_path / "local", LocalExecutor(2))
    on_ray = sweep(GRID, tmp_path / "ray", RayExecutor())
    assert local.cells == on_ray.cells == 4 and local.ran == on_ray.ran == 4
    a, b = _numbers(local.wide()), _numbers(on_ray.wide())
    assert set(a) == set(b) and len(a) == 4
    for cell in a:
        assert a[cell] == b[cell]  # bit-identical: same code, same seeds, same solvers
        assert a[cell]["rms_error_x"] < 0.01 and a[cell]["fallbacks"] == 0.0
    assert all(r["status"] == "ok" for r in local.wide())

    kw = dict(controller="C2", duration=1.0, seed=0)
    serial = api.compare("skidsteer-circle", ["daqp", "osqp"], **kw)
    pooled = api.compare("skidsteer-circle", ["daqp", "osqp"], executor="local", workers=2, **kw)
    rayed = api.compare("skidsteer-circle", ["daqp", "osqp"], executor="ray", **kw)
    for comp in (pooled, rayed):
        for r0, r1 in zip(serial.rows(), comp.rows(), strict=True):
            assert r0["backend"] == r1["backend"] and r0["status"] == r1["status"] == "ok"
            for k in serial.control_metrics:
                assert r0[k] == r1[k], k
            assert r1["qp_failures"] == 0.0 and r1["solve_time_max"] >= r1["solve_time_median"]


def test_resumed_sweep_runs_no_finished_cell_twice(tmp_path: Path) -> None:
    spec = dict(GRID, grid={"backend": ["daqp"], "seed": [0, 1]})
    first = sweep(spec, tmp_path, LocalExecutor(2))
    assert (first.cells, first.ran, first.skipped) == (2, 2, 0)
    again = sweep(spec, tmp_path, LocalExecutor(2))
    assert (again.cells, again.ran, again.skipped) == (2, 0, 2)
    wider = dict(GRID, grid={"backend": ["daqp", "quadprog"], "seed": [0, 1]})
    third = sweep(wider, tmp_path, LocalExecutor(2))
    assert (third.cells, third.ran, third.skipped) == (4, 2, 2)
    rows = list(csv.DictReader((tmp_path / "results.csv").open()))
    per_cell = Counter((r["cell"], r["metric"]) for r in rows)
    assert len({c for c, _ in per_cell}) == 4
    assert set(per_cell.values()) == {1}  # every metric of every cell written once


def test_a_sweep_killed_mid_write_reruns_the_torn_cell(tmp_path: Path) -> None:
    spec = dict(GRID, grid={"backend": ["daqp"], "seed": [0, 1]})
    sweep(spec, tmp_path, LocalExecutor(1))
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines(keepends=True)
    torn_cell = lines[-1].split(",")[0]
    keep = [ln for ln in lines if not ln.startswith(torn_cell)]
    path.write_text("".join(keep) + lines[-1][:20])  # the cell's first line, torn
    resumed = sweep(spec, tmp_path, LocalExecutor(1))
    assert (resumed.ran, resumed.skipped) == (1, 1)
    assert {r["cell"] for r in resumed.rows} == {cell_id(p) for p in cells(parse_spec(spec))}


def test_a_failing_cell_is_recorded_with_its_error_and_the_sweep_finishes(tmp_path: Path) -> None:
    spec = {"scenario": "skidsteer-circle", "duration": 0.5,
            "grid": {"backend": ["daqp", "nosuch"], "controller": ["C2", "C9"]}}
    res = sweep(spec, tmp_path / "a", LocalExecutor(2))
    assert res.ran == 4
    wide = {(r["backend"], r["controller"]): r for r in res.wide()}
    assert wide[("daqp", "C2")]["status"] == "ok"
    assert wide[("daqp", "C2")]["rms_error_x"] < 0.01
    assert wide[("nosuch", "C2")]["status"] == ERROR
    assert wide[("nosuch", "C2")]["reason"].startswith("SolverNotFound: unknown backend 'nosuch'")
    assert wide[("daqp", "C9")]["reason"] == (
        "ScenarioError: unknown controller 'C9' for scenario 'skidsteer-circle'; "
        "valid controllers: C1, C2, C3, or a sims.Controller ('path/to/file.py:ClassName' "
        "from the command line)"
    )
    assert len(res.errors()) == 3
    bad_option = sweep(dict(spec, wheels=3, grid={"backend": ["daqp"]}), tmp_path / "b")
    ((_, reason),) = bad_option.errors()
    assert reason.startswith(
        "ScenarioError: unknown option(s) wheels for scenario 'skidsteer-circle'; valid options:"
    )


def test_random_sample_draws_the_same_parameters_at_every_grid_point(tmp_path: Path) -> None:
    text = """
scenario = "skidsteer-circle"
duration = 0.5
controller = "C2"
samples = 3
sample_seed = 7

[grid]
backend = ["daqp", "quadprog"]

[random]
mu_hat = {low = 0.5, high = 1.0}
push = {low = 0, high = 20, integer = true}
settings = ["mid", "high"]
"""
    path = tmp_path / "spec.toml"
    path.write_text(text)
    spec = load_spec(path)
    grid = cells(spec)
    assert len(grid) == 6
    draws = {b: [(c["mu_hat"], c["push"], c["settings"]) for c in grid if c["backend"] == b]
             for b in ("daqp", "quadprog")}
    assert draws["daqp"] == draws["quadprog"]
    for mu, push, settings in draws["daqp"]:
        assert 0.5 <= mu <= 1.0 and isinstance(push, int) and 0 <= push <= 20
        assert settings in ("mid", "high")
    assert cells(load_spec(path)) == grid  # seeded: the same sample every time
    (tmp_path / "spec.json").write_text(json.dumps({"scenario": "x", "grid": {"seed": [1]}}))
    assert cells(load_spec(tmp_path / "spec.json")) == [{"scenario": "x", "seed": 1}]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"grid": {"seed": [0]}}, "sweep spec needs a 'scenario' (fixed, or a grid axis)"),
        ({"scenario": "s", "grid": {"seed": []}},
         "sweep grid axis 'seed' must be a non-empty list, got []"),
        ({"scenario": "s", "seed": 0, "grid": {"seed": [1]}},
         "sweep parameter(s) seed given more than once (fixed, grid, random)"),
        ({"scenario": "s", "random": {"mu": {"low": 0}}, "samples": 2},
         "sweep random parameter 'mu' must be a list to choose from or "
         "{low = .., high = ..[, integer = true]}, got {'low': 0}"),
        ({"scenario": "s", "random": {"mu": [1, 2]}},
         "sweep 'samples' must be a positive integer when there is a [random] table, got 0"),
    ],
)
def test_malformed_specs_are_refused_with_what_is_wrong(spec: dict, message: str) -> None:
    with pytest.raises(WorkbenchError) as e:
        parse_spec(spec)
    assert str(e.value) == message


def test_spec_files_and_executors_are_checked(tmp_path: Path) -> None:
    with pytest.raises(WorkbenchError, match=r"sweep spec .*missing.toml not found"):
        load_spec(tmp_path / "missing.toml")
    (tmp_path / "s.yaml").write_text("scenario: x")
    with pytest.raises(WorkbenchError, match=r"expected a .json or .toml file"):
        load_spec(tmp_path / "s.yaml")
    with pytest.raises(WorkbenchError, match="unknown executor 'dask'; valid executors: local, ra"):
        get_executor("dask")
    with pytest.raises(WorkbenchError, match="workers must be at least 1, got 0"):
        get_executor("local", workers=0)
    sweep(dict(GRID, grid={"backend": ["daqp"]}, duration=0.1), tmp_path / "s", LocalExecutor(1))
    with pytest.raises(WorkbenchError, match="holds a sweep over other parameters"):
        sweep(dict(GRID, grid={"settings": ["mid"]}, duration=0.1), tmp_path / "s")


def test_the_wide_table_has_one_float_column_per_metric(tmp_path: Path) -> None:
    res = sweep(dict(GRID, grid={"backend": ["daqp"]}, duration=0.5), tmp_path, LocalExecutor(1))
    (row,) = res.wide()
    assert math.isclose(row["simulated_time"], 0.492)  # 41 ticks of 12 ms
