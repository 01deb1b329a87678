"""Every installed backend against QPs whose optimum and status are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import solvers
from solvers import Status

BACKENDS = solvers.installed_backends() + ["qpsolvers:daqp"]


def kkt_solve(P, q, A, b):
    """Closed-form optimum of an equality-constrained QP from its KKT system."""
    n, m = P.shape[0], A.shape[0]
    K = np.block([[P, A.T], [A, np.zeros((m, m))]])
    sol = np.linalg.solve(K, np.concatenate([-q, b]))
    return sol[:n], sol[n:]


@pytest.fixture(params=BACKENDS)
def backend(request):
    return solvers.get_backend(request.param, settings="mid")


def test_equality_only(backend):
    rng = np.random.default_rng(0)
    M = rng.standard_normal((6, 6))
    P = M @ M.T + np.eye(6)
    q = rng.standard_normal(6)
    A = rng.standard_normal((2, 6))
    b = rng.standard_normal(2)
    x_ref, y_ref = kkt_solve(P, q, A, b)
    backend.setup(qpsolvers.Problem(P, q, A=A, b=b))
    sol = backend.solve()
    assert sol.found and sol.status is Status.SOLVED
    np.testing.assert_allclose(sol.x, x_ref, atol=1e-5)
    np.testing.assert_allclose(sol.y, y_ref, atol=1e-4)
    assert sol.primal_residual < 1e-5


def test_bounds_only_diagonal(backend):
    """Diagonal P with a box: the optimum is the unconstrained minimiser clipped to the box."""
    d = np.array([1.0, 2.0, 4.0, 0.5])
    q = np.array([-3.0, 1.5, 0.2, 0.4])
    lb, ub = np.full(4, -0.5), np.full(4, 1.0)
    x_ref = np.clip(-q / d, lb, ub)
    backend.setup(qpsolvers.Problem(np.diag(d), q, lb=lb, ub=ub))
    sol = backend.solve()
    assert sol.found
    np.testing.assert_allclose(sol.x, x_ref, atol=1e-5)
    # multipliers of active bounds: d x + q + z_box = 0
    np.testing.assert_allclose(sol.z_box, -(d * x_ref + q), atol=1e-4)
    assert sol.objective == pytest.approx(0.5 * x_ref @ (d * x_ref) + q @ x_ref, abs=1e-6)


def test_degenerate_redundant_constraints(backend):
    """Two copies of one active inequality plus a weakly active bound (LICQ fails)."""
    P = np.eye(2)
    q = np.array([-2.0, -2.0])
    G = np.array([[1.0, 1.0], [1.0, 1.0], [2.0, 2.0]])
    h = np.array([1.0, 1.0, 2.0])
    backend.setup(qpsolvers.Problem(P, q, G, h, lb=np.array([0.7, -np.inf]), ub=np.full(2, np.inf)))
    sol = backend.solve()
    assert sol.found
    np.testing.assert_allclose(sol.x, [0.7, 0.3], atol=1e-5)
    # the copies share the multiplier 1.7 of x0 + x1 <= 1 (rows weighted 1, 1, 2)
    assert sol.z @ np.array([1.0, 1.0, 2.0]) == pytest.approx(1.7, abs=1e-4)
    assert sol.z_box[0] == pytest.approx(-0.4, abs=1e-4)
    assert sol.dual_residual < 1e-5


def test_infeasible(backend):
    P = np.eye(2)
    q = np.ones(2)
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.array([-1.0, -1.0])  # x0 <= -1 and x0 >= 1
    backend.setup(qpsolvers.Problem(P, q, G, h))
    sol = backend.solve()
    assert not sol.found
    assert sol.status is Status.INFEASIBLE


def test_unbounded(backend):
    P = np.diag([1.0, 0.0])
    q = np.array([0.0, -1.0])  # x1 -> +inf decreases the cost without bound
    G = np.array([[1.0, 0.0]])
    h = np.array([1.0])
    backend.setup(qpsolvers.Problem(P, q, G, h))
    sol = backend.solve()
    assert not sol.found
    assert sol.status is Status.UNBOUNDED


def test_warm_equals_cold(backend):
    rng = np.random.default_rng(3)
    M = rng.standard_normal((8, 8))
    P = M @ M.T + 0.1 * np.eye(8)
    G = rng.standard_normal((10, 8))
    h = rng.uniform(0.1, 1.0, 10)
    backend.setup(qpsolvers.Problem(P, rng.standard_normal(8), G, h, lb=-np.ones(8), ub=np.ones(8)))
    backend.solve()
    for _ in range(3):
        q = rng.standard_normal(8)
        backend.update(q=q)
        warm = backend.solve(warm_start=True)
        cold = backend.solve(warm_start=False)
        assert warm.found and cold.found
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-5)
        ref = solvers.solve(
            qpsolvers.Problem(P, q, G, h, lb=-np.ones(8), ub=np.ones(8)), "clarabel", "high"
        )
        np.testing.assert_allclose(warm.x, ref.x, atol=1e-5)


def test_found_rejects_inaccurate_answer():
    """OSQP at its own defaults on a force-scale QP: not found when judged at 1e-9."""
    rng = np.random.default_rng(1)
    M = rng.standard_normal((12, 12))
    P = M @ M.T + np.eye(12)
    q = 100.0 * rng.standard_normal(12)
    G = rng.standard_normal((20, 12))
    h = rng.uniform(1.0, 5.0, 20)
    prob = qpsolvers.Problem(P, q, G, h)
    loose = solvers.solve(prob, "osqp", solvers.Settings("strict-check", 1e-9, 1e-9, native=True))
    exact = solvers.solve(prob, "daqp", "high")
    assert exact.found
    assert not loose.found and loose.status is Status.INACCURATE
    assert np.abs(loose.x - exact.x).max() > 1e-6


def test_unknown_backend_lists_known():
    with pytest.raises(
        solvers.SolverNotFound if hasattr(solvers, "SolverNotFound") else Exception
    ) as e:
        solvers.get_backend("gurobi-ish")
    assert "known backends: daqp" in str(e.value)


def test_solve_before_setup_is_an_error():
    from workbench.errors import WorkbenchError

    with pytest.raises(WorkbenchError, match="call setup"):
        solvers.get_backend("daqp").solve()


def test_update_fills_entries_that_were_zero(backend):
    """A dense problem's zeros at set-up may become nonzero later: the structure is dense."""
    P0 = np.diag([2.0, 1.0, 1.0])
    G0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    h = np.array([1.0, 1.0])
    A0 = np.array([[1.0, 0.0, 0.0]])
    b = np.array([0.5])
    backend.setup(qpsolvers.Problem(P0, -np.ones(3), G0, h, A0, b))
    backend.solve()
    P1 = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.3], [0.0, 0.3, 1.0]])
    G1 = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    A1 = np.array([[1.0, 1.0, 1.0]])
    backend.update(P=P1, G=G1, A=A1)
    sol = backend.solve()
    ref = solvers.solve(qpsolvers.Problem(P1, -np.ones(3), G1, h, A1, b), "clarabel", "high")
    assert sol.found
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-5)


def test_fixed_variables_lb_equals_ub(backend):
    """Variables pinned by lb == ub (how a formulation switches a contact off)."""
    P = np.eye(4)
    q = -np.arange(1.0, 5.0)
    lb = np.array([0.0, -1.0, 0.0, -10.0])
    ub = np.array([0.0, 10.0, 0.0, 10.0])
    G = np.array([[1.0, 1.0, 1.0, 1.0]])
    h = np.array([5.0])
    backend.setup(qpsolvers.Problem(P, q, G, h, lb=lb, ub=ub))
    sol = backend.solve()
    assert sol.found
    # x0 = x2 = 0; x1 + x3 <= 5 with the unconstrained optimum (2, 4): projection gives (1.5, 3.5)
    np.testing.assert_allclose(sol.x, [0.0, 1.5, 0.0, 3.5], atol=1e-5)
    # a contact switch: x0 freed, x3 pinned (quadprog rebuilds its equality columns)
    backend.update(lb=np.array([-10.0, -1.0, 0.0, 1.0]), ub=np.array([10.0, 10.0, 0.0, 1.0]))
    sol = backend.solve()
    assert sol.found
    # x2 = 0, x3 = 1; x0 + x1 <= 4 with the unconstrained optimum (1, 2): inside
    np.testing.assert_allclose(sol.x, [1.0, 2.0, 0.0, 1.0], atol=1e-5)
    np.testing.assert_allclose(sol.z_box[[2, 3]], [3.0, 3.0], atol=1e-5)


def test_two_sided_rows_written_as_opposite_pairs(backend):
    """lo <= S x <= hi as [S; -S] x <= [hi; -lo] (how the ZMP QP bounds its predictions),
    with an equality and bounds; vector updates move which side is active."""
    P = np.diag([1.0, 2.0, 3.0])
    S = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    G = np.vstack([S, -S, [[0.0, 0.0, 1.0]]])  # one unpaired row too
    A = np.array([[1.0, 1.0, 1.0]])
    lb, ub = np.full(3, -5.0), np.full(3, 5.0)
    # x = argmin 1/2 x'Px + q'x, lo <= S x <= hi, x3 <= 10, sum(x) = 1
    cases = [
        (np.array([-4.0, 0.0, 0.0]), np.array([0.5, 2.0]), np.array([-2.0, -2.0])),  # x1 at hi
        (np.array([4.0, 0.0, 0.0]), np.array([2.0, 2.0]), np.array([-0.5, -2.0])),  # x1 at lo
        (np.array([0.0, -4.0, -4.0]), np.array([2.0, 1.5]), np.array([-2.0, -2.0])),  # S2 at hi
    ]
    q, hi, lo = cases[0]
    backend.setup(qpsolvers.Problem(P, q, G, np.r_[hi, -lo, 10.0], A, np.ones(1), lb, ub))
    for q, hi, lo in cases:
        backend.update(q=q, h=np.r_[hi, -lo, 10.0])
        sol = backend.solve()
        ref = solvers.solve(
            qpsolvers.Problem(P, q, G, np.r_[hi, -lo, 10.0], A, np.ones(1), lb, ub),
            "clarabel", "high",
        )
        assert sol.found
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-5)
        np.testing.assert_allclose(sol.z, ref.z, atol=1e-4)  # duals split back onto each row


@pytest.mark.parametrize("settings", ["default", "mid", "high"])
@pytest.mark.parametrize("name", [b for b in ("proxqp", "proxqp_sparse") if b in BACKENDS])
def test_proxqp_matrix_update_after_the_first_solve_converges_fast(name, settings):
    """The force QP's P changes after the first (cold) solve: the warm-started re-solve
    took 1137 (mid) to 91,000 (high) iterations when warm mode was switched on after the
    update instead of before it. A matrix update now builds a new workspace (a cold start:
    224 iterations at high), which bounds it well below those."""
    from formulations.friction_pyramid import FrictionPyramid

    pos = np.array([[0.2, 0.15, -0.25], [0.2, -0.15, -0.25], [-0.2, 0.15, -0.25],
                    [-0.2, -0.15, -0.25]])
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0)
    fp.update(np.array([0.0, 0, 200, 0, 0, 0]), pos)
    b = solvers.get_backend(name, settings=settings, check_psd=False)
    b.setup(fp.problem)
    assert b.solve().found
    rng = np.random.default_rng(0)
    for _ in range(3):
        w = rng.normal(size=6) * [10, 10, 5, 1, 1, 1] + [0, 0, 200, 0, 0, 0]
        b.update(**fp.update(w, pos + rng.normal(scale=0.01, size=(4, 3))))
        sol = b.solve()
        assert sol.found
        assert sol.iterations < 500
