"""DAQP's C entry point called directly (solvers/daqp_c.py) against ``daqp.solve``."""

from __future__ import annotations

import daqp
import numpy as np
import pytest
import qpsolvers

import solvers
from solvers import Status, daqp_c
from workbench.errors import WorkbenchError

pytestmark = pytest.mark.skipif(not daqp_c.available(), reason="DAQP release without known structs")


def _random_qp(rng: np.random.Generator, n: int, m_ineq: int, m_eq: int) -> tuple:
    J = rng.standard_normal((n + 2, n))
    H = J.T @ J + 1e-3 * np.eye(n)
    f = rng.standard_normal(n)
    A = rng.standard_normal((m_ineq + m_eq, n))
    bu = np.concatenate([np.full(n, 0.4), rng.uniform(0.0, 1.0, m_ineq), np.zeros(m_eq)])
    bl = np.concatenate([np.full(n, -0.4), np.full(m_ineq, -1e30), np.zeros(m_eq)])
    bu[n + m_ineq :] = bl[n + m_ineq :] = rng.uniform(-0.2, 0.2, m_eq)
    sense = np.zeros(n + m_ineq + m_eq, dtype=np.intc)
    sense[n + m_ineq :] = daqp_c.EQUALITY
    return H, f, A, bu, bl, sense


@pytest.mark.parametrize("seed", range(20))
def test_direct_call_gives_daqp_solve_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    H, f, A, bu, bl, sense = _random_qp(rng, int(rng.integers(2, 12)), int(rng.integers(0, 8)),
                                       int(rng.integers(0, 2)))
    x, fval, flag, info = daqp.solve(H, f, A, bu, bl, sense.copy(), primal_tol=1e-9)
    direct = daqp_c.DirectSolve(H, f, A, bu, bl, sense, f.size, {"primal_tol": 1e-9})
    flag_c, iters = direct()
    assert (flag_c, iters) == (flag, info["iterations"])
    np.testing.assert_array_equal(direct.x, x)
    np.testing.assert_array_equal(direct.lam, info["lam"])
    # new numbers written into the same arrays are what the next call solves
    f += 1.0
    x2, *_ = daqp.solve(H, f, A, bu, bl, sense.copy(), primal_tol=1e-9)
    direct()
    np.testing.assert_array_equal(direct.x, x2)


def test_backend_paths_agree_with_the_wrapper_including_fixed_variables() -> None:
    """The backend's direct calls (full and with fixed variables eliminated) give what the
    ``daqp.solve`` path gives on the same problems."""
    rng = np.random.default_rng(3)
    n = 8
    J = rng.standard_normal((10, n))
    P = J.T @ J + 1e-2 * np.eye(n)
    G, h = rng.standard_normal((5, n)), rng.uniform(0.1, 1.0, 5)
    A, b = rng.standard_normal((1, n)), np.array([0.1])
    lb, ub = np.full(n, -0.5), np.full(n, 0.5)
    lb[2] = ub[2] = 0.05  # a fixed variable: the eliminated path
    problem = qpsolvers.Problem(P, rng.standard_normal(n), G, h, A, b, lb, ub)
    direct, wrapped = solvers.get_backend("daqp"), solvers.get_backend("daqp")
    direct.setup(problem)
    wrapped.setup(problem)
    assert isinstance(direct._stateless, daqp_c.DirectSolve) and direct._reduced is not None
    wrapped._stateless = (wrapped.H, wrapped.qp.q, wrapped.A, wrapped.bu, wrapped.bl, wrapped.sense)
    wrapped._reduced = wrapped._answer = None
    for k in range(4):
        q = rng.standard_normal(n)
        fields = {"q": q, "P": P + k * np.eye(n)} if k != 2 else {
            "q": q, "lb": np.full(n, -0.5), "ub": np.full(n, 0.5)}
        direct.update(**fields)
        wrapped.update(**fields)
        a, w = direct.solve(), wrapped.solve()
        assert a.found and w.found
        np.testing.assert_array_equal(a.x, w.x)
        np.testing.assert_array_equal(a.duals, w.duals)
        np.testing.assert_array_equal(a.z_box, w.z_box)
        # the fused solve-and-check call's residuals: the check's own kernel on the same data
        assert (a.primal_residual, a.dual_residual, a.duality_gap, a.objective) == (
            w.primal_residual, w.dual_residual, w.duality_gap, w.objective)


def test_the_fused_call_solves_and_checks_what_the_two_calls_do() -> None:
    """``DirectSolve.checked`` (DAQP called from compiled code, then the residual kernel)
    against the ctypes call followed by the residual check: the same answer, exit flag,
    iterations and residuals, bit for bit, on random QPs."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        n = int(rng.integers(2, 9))
        J = rng.standard_normal((n + 2, n))
        G, h = rng.standard_normal((3, n)), rng.uniform(0.0, 1.0, 3)
        problem = qpsolvers.Problem(J.T @ J + 1e-3 * np.eye(n), rng.standard_normal(n), G, h,
                                    lb=np.full(n, -0.4), ub=np.full(n, 0.4))
        b = solvers.get_backend("daqp")
        b.setup(problem)
        solve, answer = b._stateless, b._answer
        assert isinstance(solve, daqp_c.DirectSolve) and answer is not None
        res = b._checked()
        fused = [a.copy() for a in answer], res[4:], res[:4]
        assert res[4:] == (solve.result.exitflag, solve.result.iter)
        solve.x[:] = solve.lam[:] = np.nan
        solve.result.exitflag = solve.result.iter = -99
        flag, iters = solve()
        assert fused[1] == (flag, iters) and flag == 1
        for got, want in zip(fused[0], answer, strict=True):
            np.testing.assert_array_equal(got, want)
        assert fused[2] == b._residuals(*answer)


@pytest.mark.parametrize("path", ["full", "fixed variable", "equilibrated"])
def test_each_solution_owns_its_arrays(path: str) -> None:
    """The direct call overwrites its buffers (lent to the check, which copies them); a
    Solution kept from an earlier tick must not change, on the full path, the path with a
    fixed variable eliminated (restored into the same buffers) and an equilibrated QP (not
    lent)."""
    b = solvers.get_backend("daqp")
    P = np.diag([1.0, 1.0, 1.0]) if path != "equilibrated" else np.diag([1e-4, 1.0, 1e4])
    lb = -np.ones(3)
    if path == "fixed variable":
        lb[1] = 1.0
    b.setup(qpsolvers.Problem(P, np.ones(3), lb=lb, ub=np.ones(3)))
    assert (b.scaling is not None) == (path == "equilibrated")
    assert bool(b._lent) == (path != "equilibrated")
    first = b.solve()
    kept = [a.copy() for a in (first.x, first.duals, first.z_box)]
    b.update(P=2 * P, q=-np.ones(3))
    second = b.solve()
    assert first.found and second.found and not np.array_equal(first.x, second.x)
    for a, k in zip((first.x, first.duals, first.z_box), kept, strict=True):
        np.testing.assert_array_equal(a, k)


def test_unknown_option_is_named_with_the_valid_ones() -> None:
    b = solvers.get_backend("daqp", itr_limit=5)
    with pytest.raises(WorkbenchError, match="no option 'itr_limit'.*iter_limit"):
        b.setup(qpsolvers.Problem(np.eye(2), np.ones(2), lb=-np.ones(2), ub=np.ones(2)))


def test_integer_settings_take_floats() -> None:
    s = daqp_c.settings_struct({"iter_limit": 50.0, "primal_tol": 1e-8})
    assert (s.iter_limit, s.primal_tol) == (50, 1e-8)


def test_without_the_fused_call_the_two_calls_give_the_same_solutions(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The fused call is used only after its own check at first use (``fused_agrees``);
    where that fails the backend makes the ctypes call and the residual check separately,
    with the same Solutions."""
    assert daqp_c.fused_agrees()
    rng = np.random.default_rng(11)
    n = 6
    J = rng.standard_normal((8, n))
    problem = qpsolvers.Problem(J.T @ J + 1e-2 * np.eye(n), rng.standard_normal(n),
                                rng.standard_normal((4, n)), rng.uniform(0.1, 1.0, 4),
                                lb=np.full(n, -0.3), ub=np.full(n, 0.3))
    fused = solvers.get_backend("daqp")
    fused.setup(problem)
    monkeypatch.setattr(daqp_c, "fused_agrees", lambda: False)
    split = solvers.get_backend("daqp")
    split.setup(problem)
    assert fused._checked is not None and split._checked is None
    for k in range(3):
        fields = {"P": J.T @ J + (k + 1) * 1e-2 * np.eye(n), "q": rng.standard_normal(n)}
        fused.update(**fields)
        split.update(**fields)
        a, b = fused.solve(), split.solve()
        assert a.found and b.found
        for f in ("x", "duals", "z_box"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        assert (a.primal_residual, a.dual_residual, a.duality_gap, a.objective) == (
            b.primal_residual, b.dual_residual, b.duality_gap, b.objective)


def _qp(n: int = 4) -> qpsolvers.Problem:
    return qpsolvers.Problem(np.eye(n), -np.ones(n), np.ones((1, n)), np.array([1.0]),
                             lb=np.full(n, -1.0), ub=np.full(n, 1.0))


def test_the_fused_path_hands_a_failure_to_the_check_that_certifies_it() -> None:
    """After a matrix update the next solve is the fused call (``_lent_solve``); an
    infeasible QP there still ends certified INFEASIBLE, and the next good update solves."""
    b = solvers.get_backend("daqp")
    b.setup(_qp())
    assert b.solve().found
    b.update(P=2 * np.eye(4), h=np.array([-5.0]))  # sum x <= -5 with |x_i| <= 1
    assert b._lent_solve is not None
    sol = b.solve()
    assert not sol.found and sol.status is Status.INFEASIBLE
    b.update(P=np.eye(4), h=np.array([1.0]))
    sol = b.solve()
    assert sol.found and sol.primal_residual <= 1e-9
    np.testing.assert_allclose(sol.x, 0.25, atol=1e-9)  # min |x - 1|^2 / 2 on sum x <= 1


def test_the_fused_path_keeps_an_acceptance_and_a_new_fixed_variable() -> None:
    """A formulation's acceptance still judges the fused path's answer; bounds that fix a
    variable after a matrix update turn the fused path off for the elimination."""
    b = solvers.get_backend("daqp")
    b.setup(_qp())
    b.solve()
    b.acceptance = lambda x, y, z: False
    b.update(P=2 * np.eye(4))
    sol = b.solve()
    assert not sol.found and sol.status is Status.INACCURATE
    b.acceptance = None
    b.update(P=3 * np.eye(4))
    assert b._lent_solve is not None
    lb = np.full(4, -1.0)
    lb[0] = 0.8
    b.update(lb=lb, ub=np.where(np.arange(4) == 0, 0.8, 1.0))
    assert b._lent_solve is None
    sol = b.solve()
    assert sol.found and sol.x[0] == 0.8
