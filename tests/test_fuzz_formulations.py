"""Seeded fuzzing of every installed backend through the force QP and the wheel allocation
(:mod:`solvers.fuzz`): random feasible and infeasible instances and update sequences on a
kept workspace, each case in a worker with a wall-clock guard. No hang, crash, escaped
exception, wrong certificate or wrong ``found``; misses are allowed (and counted).

``FUZZ_CASES`` sets the cases per backend (150 here, thousands in ``make fuzz``) and
``FUZZ_SEED`` the seed; failing solves are saved under ``FUZZ_OUT`` (default: pytest's tmp).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import qpsolvers

import solvers
from solvers import fuzz
from solvers.solution import Status

CASES = int(os.environ.get("FUZZ_CASES", "150"))
SEED = int(os.environ.get("FUZZ_SEED", "0"))
REGRESSIONS = sorted((Path(__file__).parent / "fuzz_regressions").glob("*.npz"))


@pytest.mark.parametrize("backend", solvers.installed_backends())
def test_fuzz(backend, tmp_path):
    out = Path(os.environ.get("FUZZ_OUT", tmp_path))
    report = fuzz.fuzz(backend, CASES, seed=SEED, out=out)
    print(f"{backend}: {report.cases} cases, {report.solves} solves, {dict(report.verdicts)}")
    assert report.cases == CASES
    assert report.failed() == 0, f"{report.failures[:10]}; saved in {out}"
    assert report.verdicts["infeasible"] > 0  # the infeasible instances were recognised


def _replay_agrees(path: Path) -> None:
    sol, ref = fuzz.replay(path)
    if sol.found:
        assert ref.found and abs(sol.objective - ref.objective) <= 1e-6 * max(
            1.0, abs(ref.objective)
        )
    if sol.status in (Status.INFEASIBLE, Status.UNBOUNDED):
        assert sol.status is ref.status


if REGRESSIONS:  # failing solves saved by `make fuzz` and kept here

    @pytest.mark.parametrize("path", REGRESSIONS, ids=[p.stem for p in REGRESSIONS])
    def test_replay(path):
        _replay_agrees(path)


def test_a_saved_solve_replays_on_its_backend_and_preset(tmp_path):
    """What `make fuzz` saves (the QP's fields, backend, preset) replays as it was solved."""
    form = fuzz.force_instance(np.random.default_rng(4), 3, False)
    meta = dict(backend="clarabel", kind="force", seed=4, step=0, settings="high")
    fuzz._save(tmp_path, form.problem, meta)
    (path,) = tmp_path.glob("*.npz")
    sol, ref = fuzz.replay(path)
    assert sol.backend == "clarabel" and sol.found and ref.found
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-4)
    _replay_agrees(path)


@pytest.mark.parametrize("backend", ["highs", "qpsolvers:highs"])
def test_highs_stall_returns_within_its_bound(backend, testsets_dir):
    """HiGHS 1.16 cycles on this force QP: it returns at its iteration cap or time limit,
    found False (or, were it fixed upstream, the optimum)."""
    path = testsets_dir / "regressions" / "highs_stall_friction_pyramid.npz"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    d = np.load(path)
    problem = qpsolvers.Problem(d["P"], d["q"], d["G"], d["h"])
    ref = solvers.solve(problem, "daqp", "high")
    sol = solvers.solve(problem, backend, "mid")
    if sol.found:
        assert abs(sol.objective - ref.objective) <= 1e-6 * abs(ref.objective)
    else:
        assert sol.status in (Status.MAX_ITERATIONS, Status.TIME_LIMIT, Status.NUMERICAL_ERROR)


def test_proxqp_matrix_updates_stay_bounded():
    """Dense ProxQP through force QPs of one size by update(P, q, G, h): stalled at case 5
    (667,961 iterations) before; now each solve is within max_iter * max_iter_in."""
    b = solvers.get_backend("proxqp", "mid")
    rng = np.random.default_rng(0)
    iters = []
    for k in range(20):
        form = fuzz.force_instance(rng, 4, False)
        p = form.problem
        if k == 0:
            b.setup(p)
        else:
            b.update(P=p.P, q=p.q, G=p.G, h=p.h)
        sol = b.solve()
        iters.append(sol.iterations)
        assert sol.status is not Status.INFEASIBLE
    assert max(iters) < 1000, iters
