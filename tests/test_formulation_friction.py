"""Friction-pyramid forces (000, section 2.1): exact wrenches, pyramids, infeasible wrenches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import solvers
from formulations.friction_pyramid import FrictionPyramid, pyramid_rows, wrench_map
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
MU, FZ_MIN, FZ_MAX = 0.6, 5.0, 150.0
POS = np.array([[0.2, 0.15, -0.25], [0.2, -0.15, -0.25], [-0.2, 0.15, -0.25], [-0.2, -0.15, -0.25]])


def solve(problem, backend: str = "daqp"):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


def feasible_forces(u: np.ndarray, n: int) -> np.ndarray:
    """Forces inside every pyramid from numbers in [0, 1]."""
    u = u.reshape(n, 3)
    f = np.empty((n, 3))
    f[:, 2] = FZ_MIN + u[:, 2] * (FZ_MAX - FZ_MIN)
    f[:, :2] = (2 * u[:, :2] - 1) * MU * f[:, 2:3] * 0.999
    return f


def inside_pyramids(forces: np.ndarray, tol: float = 1e-6) -> bool:
    fz = forces[:, 2]
    return bool(
        np.all(np.abs(forces[:, 0]) <= MU * fz + tol)
        and np.all(np.abs(forces[:, 1]) <= MU * fz + tol)
        and np.all(fz >= FZ_MIN - tol)
        and np.all(fz <= FZ_MAX + tol)
    )


def test_wrench_map_is_sum_of_forces_and_moments():
    rng = np.random.default_rng(1)
    f = rng.normal(size=(4, 3))
    w = wrench_map(POS) @ f.ravel()
    np.testing.assert_allclose(w[:3], f.sum(axis=0))
    np.testing.assert_allclose(w[3:], np.cross(POS, f).sum(axis=0))


def test_pyramid_rows_rotate_with_the_contact_frame():
    c, s = np.cos(0.3), np.sin(0.3)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    f_local = np.array([0.5, -0.2, 10.0])
    C = pyramid_rows(MU, Rx)
    d = np.array([0, 0, 0, 0, FZ_MAX, -FZ_MIN])
    assert np.all(C @ (Rx @ f_local) <= d + 1e-12)
    assert not np.all(C @ (Rx @ np.array([7.0, 0.0, 10.0])) <= d)


@settings(max_examples=25, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=12, max_size=12), dz=st.floats(-0.05, 0.05))
def test_feasible_wrenches_are_reproduced_inside_pyramids(u, dz):
    pos = POS + np.array([0.0, 0.0, dz])
    w = wrench_map(pos) @ feasible_forces(np.array(u), 4).ravel()
    fp = FrictionPyramid(4, MU, FZ_MIN, FZ_MAX)
    fp.update(w, pos)
    cmd = fp.command(solve(fp.problem).x)
    assert cmd.reproduced
    np.testing.assert_allclose(cmd.residual, 0.0, atol=1e-4)
    assert inside_pyramids(cmd.forces)


@pytest.mark.parametrize("backend", BACKENDS)
def test_feasible_wrench_on_every_backend(backend):
    rng = np.random.default_rng(3)
    w = wrench_map(POS) @ feasible_forces(rng.uniform(size=12), 4).ravel()
    fp = FrictionPyramid(4, MU, FZ_MIN, FZ_MAX)
    fp.update(w, POS)
    cmd = fp.command(solve(fp.problem, backend).x)
    assert cmd.reproduced, np.abs(cmd.residual).max()
    assert inside_pyramids(cmd.forces, tol=1e-4)


@settings(max_examples=25, deadline=None)
@given(scale=st.floats(1.5, 4.0), lateral=st.floats(-1.0, 1.0))
def test_infeasible_wrench_gives_constrained_least_squares_and_says_so(scale, lateral):
    # More lateral force than friction allows: |fx| > mu fz in total.
    fz = 4 * 60.0
    w = np.array([scale * MU * fz, lateral * 20.0, fz, 0.0, 0.0, 0.0])
    fp = FrictionPyramid(4, MU, FZ_MIN, FZ_MAX)
    fp.update(w, POS)
    sol = solve(fp.problem)
    cmd = fp.command(sol.x)
    assert not cmd.reproduced
    assert inside_pyramids(cmd.forces)
    # the constrained least-squares answer: the cvxpy reference reaches the same cost
    form = fp.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    assert sol.objective == pytest.approx(form.problem.value - 0.5 * w @ w, rel=1e-5, abs=1e-4)
    # and the residual is orthogonal to every feasible direction: no pyramid-feasible
    # force set reproduces more of the wrench (checked against forces at the limit)
    best = wrench_map(POS) @ np.tile([MU * 150.0, 0.0, 150.0], 4)
    assert cmd.wrench[0] == pytest.approx(min(w[0], MU * cmd.wrench[2]), rel=1e-4)
    assert cmd.wrench[0] <= best[0] + 1e-6


def test_torque_bounds_through_torque_map():
    rng = np.random.default_rng(5)
    T = rng.normal(scale=0.2, size=(12, 12))
    tau_max = np.full(12, 8.0)
    fp = FrictionPyramid(4, MU, FZ_MIN, FZ_MAX, torque_limits=(-tau_max, tau_max))
    w = np.array([0.0, 0.0, 400.0, 0.0, 0.0, 0.0])
    fp.update(w, POS, torque_map=T)
    cmd = fp.command(solve(fp.problem).x)
    assert np.all(np.abs(T @ cmd.forces.ravel()) <= tau_max + 1e-6)
    assert inside_pyramids(cmd.forces)


@pytest.mark.parametrize("backend", BACKENDS)
def test_cvxpy_form_reaches_the_same_optimum(backend):
    rng = np.random.default_rng(7)
    T = rng.normal(scale=0.2, size=(12, 12))
    fp = FrictionPyramid(
        4, MU, FZ_MIN, FZ_MAX, torque_limits=(np.full(12, -20.0), np.full(12, 20.0))
    )
    w = np.array([120.0, -30.0, 300.0, 5.0, -8.0, 3.0])  # partly infeasible: active pyramids
    fp.update(w, POS, torque_map=T)
    form = fp.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    sol = solve(fp.problem, backend)
    # forces are unique only up to the tiny regularisation; the cost and the wrench are not
    assert sol.objective == pytest.approx(form.problem.value - 0.5 * w @ w, rel=1e-4, abs=1e-3)
    np.testing.assert_allclose(fp.command(sol.x).wrench, fp.command(form.x.value).wrench, atol=1e-2)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match="fz_min = 10 > fz_max = 5; need fz_min <= fz_max"):
        FrictionPyramid(4, MU, 10, 5)
    fp = FrictionPyramid(4, MU)
    with pytest.raises(ProblemError, match="positions must be given on the first update"):
        fp.update(np.zeros(6))
    with pytest.raises(ProblemError, match=r"positions has shape \(3, 3\); expected \(4, 3\)"):
        fp.update(np.zeros(6), np.zeros((3, 3)))
    with pytest.raises(
        ProblemError, match="torque_map given but the formulation has no torque_limits"
    ):
        fp.update(np.zeros(6), POS, torque_map=np.zeros((12, 12)))


def test_update_returns_only_the_fields_that_changed():
    fp = FrictionPyramid(
        4, MU, FZ_MIN, FZ_MAX, torque_limits=(np.full(12, -20.0), np.full(12, 20.0))
    )
    G0, h0 = fp.problem.G.copy(), fp.problem.h.copy()
    assert set(fp.update(np.array([0, 0, 100.0, 0, 0, 0]), POS)) == {"P", "q"}
    P0 = fp.problem.P.copy()
    assert set(fp.update(np.array([5.0, 0, 90.0, 0, 1, 0]))) == {"q"}  # positions held
    np.testing.assert_array_equal(fp.problem.P, P0)
    np.testing.assert_array_equal(fp.problem.G, G0)
    np.testing.assert_array_equal(fp.problem.h, h0)
    T = np.random.default_rng(3).normal(size=(12, 12))
    assert set(fp.update(np.zeros(6), torque_map=T)) == {"G", "q"}
    np.testing.assert_array_equal(fp.problem.h, h0)  # h never changes


def test_lists_and_arrays_give_the_same_problem():
    a, b = FrictionPyramid(4, MU), FrictionPyramid(4, MU)
    w = [3.0, -2.0, 120.0, 0.5, -1.0, 0.2]
    a.update(np.array(w), POS)
    b.update(w, POS.tolist())
    for f in ("P", "q", "G", "h"):
        np.testing.assert_array_equal(getattr(a.problem, f), getattr(b.problem, f))
    with pytest.raises(ProblemError, match="wrench has a non-finite entry"):
        a.update(np.array([np.nan, 0, 0, 0, 0, 0]), POS)
    np.testing.assert_array_equal(a.problem.q, b.problem.q)  # nothing written on an error
