"""The worked example of a user-defined formulation (formulations/examples.py), both forms."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import solvers
from formulations import Formulation
from formulations.examples import VelocityIK

BACKENDS = solvers.installed_backends()
RNG = np.random.default_rng(0)
J = RNG.normal(size=(6, 7))


def solve(problem, backend: str):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


@pytest.mark.parametrize("backend", BACKENDS)
def test_matrix_form_equals_damped_least_squares_when_no_limit_is_active(backend):
    ik = VelocityIK(7, 1e-3, np.full(7, 100.0))
    v = RNG.normal(size=6)
    ik.update(J, v)
    dq = solve(ik.problem, backend).x
    np.testing.assert_allclose(dq, np.linalg.solve(J.T @ J + 1e-3 * np.eye(7), J.T @ v), atol=1e-4)


@pytest.mark.parametrize("backend", BACKENDS)
def test_matrix_and_cvxpy_forms_reach_the_same_optimum(backend):
    ik = VelocityIK(7, 1e-3, np.full(7, 0.3))
    ik.update(J, 3.0 * RNG.normal(size=6))  # limits active
    form = ik.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    sol = solve(ik.problem, backend)
    np.testing.assert_allclose(sol.x, form.x.value, atol=1e-4)
    assert np.isclose(np.abs(sol.x).max(), 0.3, atol=1e-5)


class _PushedAgainstAWall(Formulation):
    """min 1/4 x^2 - 6 x  s.t.  x <= 0: the optimum x* = 0 with multiplier 6."""

    acceptance_tol = 1e-3

    def __init__(self) -> None:
        self._problem = qpsolvers.Problem(np.array([[0.5]]), np.array([-6.0]),
                                          np.array([[1.0]]), np.array([0.0]))

    @property
    def problem(self) -> qpsolvers.Problem:
        return self._problem

    def update(self) -> dict[str, np.ndarray]:
        return {}


@pytest.mark.parametrize(("x", "accepted"), [
    (0.0, True),
    (-1.4e-7, True),   # an interior point's slack: gap 8.4e-7 > the 2.5e-7 the plain bound allows
    (-5e-4, True),     # within acceptance_tol of x*
    (-2e-3, False),    # beyond it
    (2e-3, False),     # infeasible beyond the tolerance
])
def test_acceptance_snaps_an_interior_point_onto_its_active_rows(x, accepted):
    form = _PushedAgainstAWall()
    assert form.accepts(np.array([x]), np.array([6.0]), np.zeros(1)) is accepted
    if x == -1.4e-7:  # what the strong-convexity bound alone says
        assert 6.0 * 1.4e-7 > form.gap_tolerance(np.array([x]))
