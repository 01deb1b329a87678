"""Backends on the external test sets and the built-in robot QPs: found means right."""

from __future__ import annotations

import warnings

import pytest

import solvers
from workbench.errors import ProblemError
from workbench.testsets import load_testset

BACKENDS = solvers.installed_backends()
SMALL = 300  # n + m: keeps the dense backends' share of the suite to seconds
NONCONVEX = {"VALUES"}  # P has eigenvalue -1.3e-5 (relative to max |P| = 1)


def size(p) -> int:
    return p.problem.q.shape[0] + sum(
        M.shape[0] for M in (p.problem.G, p.problem.A) if M is not None
    )


@pytest.fixture(scope="module")
def maros(testsets_dir):
    return [
        p
        for p in load_testset("maros-meszaros", testsets_dir / "maros_meszaros")
        if size(p) <= SMALL
    ]


@pytest.mark.parametrize("backend", BACKENDS)
def test_maros_meszaros_found_means_optimal(backend, maros):
    """Where a backend's answer passes the residual check, its cost is the published optimum."""
    found = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in maros:
            b = solvers.get_backend(backend, "mid")
            try:
                b.setup(p.problem)
            except ProblemError as e:
                assert p.name in NONCONVEX, f"{p.name} rejected: {e}"
                continue
            sol = b.solve()
            if not sol.found:
                continue
            found += 1
            x = sol.x
            scale = max(1.0, abs(p.optimal_cost), abs(float(p.problem.q @ x)), abs(p.cost_offset))
            cost = sol.objective + p.cost_offset
            assert abs(cost - p.optimal_cost) <= 1e-4 * scale, (p.name, cost, p.optimal_cost)
    assert found >= len(maros) // 4  # every backend solves a fair share


def test_maros_meszaros_rejects_the_nonconvex_one(testsets_dir):
    values = [
        p
        for p in load_testset("maros-meszaros", testsets_dir / "maros_meszaros")
        if p.name == "VALUES"
    ]
    with pytest.raises(ProblemError, match="not positive semidefinite"):
        solvers.get_backend("clarabel").setup(values[0].problem)


def test_mpc_problems_agree_across_backends(testsets_dir):
    problems = load_testset("mpc", testsets_dir / "mpc_qpbenchmark")
    assert len(problems) >= 40
    for p in problems[::6]:
        ref = solvers.solve(p.problem, "clarabel", "high")
        assert ref.found, p.name
        for name in ("daqp", "osqp", "proxqp", "piqp"):
            sol = solvers.solve(p.problem, name, "mid")
            if sol.found:
                assert sol.objective == pytest.approx(ref.objective, rel=1e-4, abs=1e-5), (
                    p.name,
                    name,
                )
        assert solvers.solve(p.problem, "daqp", "mid").found, p.name


@pytest.mark.parametrize("backend", BACKENDS)
def test_builtin_robot_qps(backend):
    """The exact active-set answer is the reference; any backend that says found agrees with it.

    Costs are compared, not points: the force QP's regularisation (1e-8 relative) leaves
    its minimiser flat to within solver tolerances, and backends that pass the residual
    check return forces up to 0.4 N apart with the same cost.
    """
    for p in load_testset("builtin"):
        ref = solvers.solve(p.problem, "daqp", "high")
        assert ref.found, p.name
        sol = solvers.solve(p.problem, backend, "mid")
        if sol.found:
            scale = max(1.0, abs(float(p.problem.q @ ref.x)), abs(ref.objective))
            assert abs(sol.objective - ref.objective) <= 1e-5 * scale, (p.name, backend)
