"""Where ``found`` ends: an exact point perturbed just inside each tolerance is found, just
outside INACCURATE, per residual kind and preset, through every backend's check; and every
backend returns a Solution (never a solver's own exception) on unconstrained, unbounded and
singular problems, quietly."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import solvers
from solvers.backend import RawResult
from solvers.qp import QP
from solvers.solution import Status
from workbench.errors import NoSolutionFound

BACKENDS = solvers.installed_backends() + solvers.qpsolvers_backends()
PRESETS = list(solvers.PRESETS)

# minimise 1/2 x0^2 - 10 x0 - x1  s.t.  x1 <= 0,  x0 <= 20,  -x0 <= 20
# optimum x = (10, 0), z = (1, 0, 0): the last two rows let a multiplier pair change only
# the duality gap (40 gamma), the first a multiplier change only stationarity of x1 (which
# has no curvature), and x1 itself only the primal residual (row scale |x1|, limit 0).
PROBLEM = qpsolvers.Problem(
    np.diag([1.0, 0.0]),
    np.array([-10.0, -1.0]),
    np.array([[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]]),
    np.array([0.0, 20.0, 20.0]),
)
X, Z = np.array([10.0, 0.0]), np.array([1.0, 0.0, 0.0])


def bound(kind: str, s: solvers.Settings) -> float:
    """The perturbation at which ``kind`` reaches the preset's tolerance."""
    if kind == "primal":  # x1 = d: violation d <= eps_abs + eps_rel * d
        return s.eps_abs / (1.0 - s.eps_rel)
    if kind == "dual":  # z0 = 1 + d: |d| <= eps_abs + eps_rel * (1 + d)
        return (s.eps_abs + s.eps_rel) / (1.0 - s.eps_rel)
    return (s.eps_abs + s.eps_rel * 100.0) / 40.0  # gap 40 g <= eps_abs + eps_rel * 100


def point(kind: str, d: float) -> tuple[np.ndarray, np.ndarray]:
    x, z = X.copy(), Z.copy()
    if kind == "primal":
        x[1] = d
    elif kind == "dual":
        z[0] += d
    else:
        z[1] = z[2] = d
    return x, z


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("kind", ["primal", "dual", "gap"])
def test_found_ends_at_the_tolerance(backend, preset, kind):
    b = solvers.get_backend(backend, preset)
    qp = QP(PROBLEM)
    b.setup(qp)
    d = bound(kind, b.settings)
    for factor, found in ((0.9, True), (1.1, False)):
        x, z = point(kind, factor * d)
        sol = b._check(qp, RawResult(x, z, None, Status.SOLVED), 0.0)
        assert sol.found is found, (kind, factor, sol)
        assert sol.status is (Status.SOLVED if found else Status.INACCURATE)


def test_flat_direction_cannot_hide_a_wrong_x():
    """P = diag(1, 1e-8): x1 off its optimum by 0.5 leaves a stationarity error 5e-9
    (below eps_abs); in the Jacobi-scaled problem it is 5e-6, INACCURATE at mid."""
    p = qpsolvers.Problem(np.diag([1.0, 1e-8]), np.array([-1.0, -1e-8]))
    b = solvers.get_backend("daqp", "mid")
    qp = QP(p)
    b.setup(qp)
    exact = b._check(qp, RawResult(np.array([1.0, 1.0]), np.zeros(0), None, Status.SOLVED), 0)
    off = b._check(qp, RawResult(np.array([1.0, 0.5]), np.zeros(0), None, Status.SOLVED), 0)
    assert exact.found and not off.found and off.status is Status.INACCURATE


UNCONSTRAINED = qpsolvers.Problem(np.diag([2.0, 1.0]), np.array([-2.0, 1.0]))
UNBOUNDED = qpsolvers.Problem(
    np.diag([1.0, 0.0]), np.array([0.0, -1.0]), np.array([[1.0, 0.0]]), np.array([1.0])
)
SINGULAR = qpsolvers.Problem(
    np.zeros((2, 2)), np.array([1.0, 1.0]), np.array([[-1.0, 0.0], [0.0, -1.0]]), np.zeros(2)
)


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_empty_update_changes_nothing(backend):
    """``update()`` with no field (a compiled cvxpy model whose Parameters kept their
    values) is a no-op on every backend: clarabel 0.11 panicked in Rust on it."""
    b = solvers.get_backend(backend, "mid")
    b.setup(qpsolvers.Problem(np.diag([2.0, 1.0]), np.array([-2.0, -1.0]),
                              np.array([[1.0, 0.0]]), np.array([0.5])))
    first = b.solve()
    b.update()
    again = b.solve()
    assert first.found and again.found
    np.testing.assert_allclose(again.x, [0.5, 1.0], atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_unconstrained_qp_is_solved(backend):
    sol = solvers.solve(UNCONSTRAINED, backend, "mid")
    assert sol.found, sol.status
    np.testing.assert_allclose(sol.x, [1.0, -1.0], atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("problem", [UNBOUNDED, SINGULAR], ids=["unbounded", "singular"])
def test_unbounded_or_singular_returns_a_status(backend, problem):
    sol = solvers.solve(problem, backend, "mid")
    if problem is UNBOUNDED:
        assert not sol.found and sol.status is Status.UNBOUNDED
    else:  # an LP with optimum 0 at x = 0: solved, or a failure with a status
        assert sol.found or sol.status in set(Status) - {Status.SOLVED, Status.INFEASIBLE}
        if sol.found:
            np.testing.assert_allclose(sol.x, 0.0, atol=1e-5)


def test_wrong_certificate_is_not_reported():
    """A backend's INFEASIBLE on a feasible problem is checked by the LPs and withdrawn."""
    b = solvers.get_backend("daqp", "mid")
    qp = QP(PROBLEM)
    b.setup(qp)
    raw = RawResult(None, None, None, Status.INFEASIBLE)
    sol = b._check(qp, raw, 0.0)
    assert b._failure(qp, sol.status, 0.0) is Status.NUMERICAL_ERROR


def test_highs_is_quiet(capfd):
    b = solvers.get_backend("highs", "mid")
    b.setup(PROBLEM)
    b.solve()
    solvers.solve(PROBLEM, "qpsolvers:highs", "mid")
    assert capfd.readouterr().out == ""


@pytest.mark.parametrize("solver", ["osqp", "scs", "clarabel", "proxqp", "piqp", "daqp"])
def test_qpsolvers_gets_the_preset(solver):
    b = solvers.get_backend(f"qpsolvers:{solver}", "high")
    assert b._kwargs, "no preset options mapped"
    tol = [v for k, v in b._kwargs.items() if "eps" in k or "tol" in k]
    assert tol and max(tol) <= 1e-9


@pytest.mark.parametrize("backend", ["daqp", "osqp", "highs"])
def test_right_point_with_wrong_multipliers_is_found(backend):
    """With a formulation's acceptance set, an exact x with zero multipliers is found: the
    workbench's own (the active set's sign-constrained least squares) certify it; the same
    x 1e-2 N off is not found, and without the acceptance the point is judged as given."""
    from solvers import fuzz

    rng = np.random.default_rng(2)
    for _ in range(100):  # an instance with friction rows active at the optimum
        form = fuzz.force_instance(rng, 4, False)
        ref = solvers.solve(form.problem, "daqp", "high")
        if ref.found and np.abs(ref.duals).max() > 1e-2:
            break
    assert ref.found and np.abs(ref.duals).max() > 1e-2
    b = solvers.get_backend(backend, "mid")
    b.setup(form.problem)
    b.acceptance = form.accepts
    qp = b.qp
    assert qp is not None
    zero = np.zeros(qp.m), np.zeros(qp.n)
    sol = b._check(qp, RawResult(ref.x, *zero, Status.SOLVED), 0.0)
    assert sol.found
    assert sol.dual_residual <= 1e-6 and np.all(sol.z >= 0.0)
    off = b._check(qp, RawResult(ref.x + 1e-2, *zero, Status.SOLVED), 0.0)
    assert not off.found and off.status is Status.INACCURATE
    b.acceptance = None
    assert not b._check(qp, RawResult(ref.x, *zero, Status.SOLVED), 0.0).found


@pytest.mark.parametrize("status", [Status.INACCURATE, Status.MAX_ITERATIONS, Status.TIME_LIMIT])
def test_only_a_solved_status_is_found(status):
    """The exact optimum under a backend's status other than SOLVED is not found, whatever
    its residuals and the acceptance."""
    b = solvers.get_backend("daqp", "mid")
    qp = QP(PROBLEM)
    b.setup(qp)
    b.acceptance = lambda x, y, z: True
    sol = b._check(qp, RawResult(X, Z, None, status), 0.0)
    assert not sol.found and sol.status is status


def test_a_required_solve_that_fails_raises_no_solution_found_with_its_problem() -> None:
    infeasible = qpsolvers.Problem(np.eye(2), np.zeros(2), lb=np.ones(2), ub=np.zeros(2) + 2.0,
                                   A=np.array([[1.0, 1.0]]), b=np.array([10.0]))
    with pytest.raises(NoSolutionFound, match="daqp found no checked solution: status") as err:
        solvers.solve(infeasible, "daqp", "mid", require=True)
    assert err.value.problem is infeasible and not err.value.solution.found
    assert solvers.solve(infeasible, "daqp", "mid").status.value == "infeasible"
