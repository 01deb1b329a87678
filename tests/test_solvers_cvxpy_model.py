"""A formulation written in cvxpy, compiled to the canonical QP, runs on every backend."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from formulations.examples import VelocityIK
from workbench.errors import ProblemError


@pytest.mark.parametrize("backend", solvers.installed_backends())
def test_cvxpy_model_on_every_backend_matches_matrix_form(backend):
    rng = np.random.default_rng(4)
    J, v = rng.standard_normal((6, 7)), 2.0 * rng.standard_normal(6)
    ik = VelocityIK(n=7, damping=1e-2, dq_max=np.full(7, 0.5))
    changed = ik.update(J, v)
    ref = solvers.solve(ik.problem, "daqp", "high")
    form = ik.cvxpy_form()
    model = solvers.CvxpyModel(form.problem)
    sol = solvers.solve(model.qp(), backend, "mid")
    if backend == "quadprog":
        # cvxpy's canonical P is singular (its auxiliary variables carry the squares):
        # quadprog needs P > 0 and must say it failed, not return a point
        assert not sol.found and sol.status is solvers.Status.NUMERICAL_ERROR
        return
    assert sol.found, sol.status
    dq = model.values(sol.x)[form.x]
    np.testing.assert_allclose(dq, ref.x, atol=2e-4)
    assert np.abs(dq).max() <= 0.5 + 1e-6  # the limits hold
    # same cost as the matrix form, up to the constant 1/2 |v|^2 cvxpy keeps
    assert model.objective(sol.x) == pytest.approx(ref.objective + 0.5 * v @ v, rel=1e-5, abs=1e-6)
    assert "P" in changed


def test_new_parameter_values_recompile():
    rng = np.random.default_rng(5)
    ik = VelocityIK(n=4, damping=1e-2, dq_max=np.full(4, 10.0), task_dim=3)
    J = rng.standard_normal((3, 4))
    ik.update(J, np.ones(3))
    form = ik.cvxpy_form()
    model = solvers.CvxpyModel(form.problem)
    first = model.values(solvers.solve(model.qp(), "clarabel").x)[form.x]
    form.params["v_des"].value = -np.ones(3)
    second = model.values(solvers.solve(model.qp(), "clarabel").x)[form.x]
    np.testing.assert_allclose(second, -first, atol=1e-6)  # the QP is odd in v_des here


def test_not_a_qp_is_refused():
    import cvxpy as cp

    x = cp.Variable(2)
    with pytest.raises(ProblemError, match="not a QP"):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(cp.norm(x, 2)), [x >= 1]))
