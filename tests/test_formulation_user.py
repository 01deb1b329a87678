"""The worked example of a user-defined formulation (formulations/examples.py), both forms."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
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
