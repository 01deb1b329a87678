"""Wheel torque allocation (003, (34)-(39)): QP vs closed form, bounds, equalities, lifted wheel."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import solvers
from formulations.wheel_allocation import (
    WheelAllocation,
    closed_form,
    nominal_normal_forces,
    skid_steer_positions,
)
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
POS = skid_steer_positions(0.25, 0.2, 0.2)
N_NOM = nominal_normal_forces(120.0, 0.2, 0.2)
R, MU, TAU = 0.16, 0.6, 30.0


def solve(problem, backend: str = "daqp"):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


def test_nominal_normal_forces_eq35():
    # (35): N = M g l_r / (2 (l_f + l_r)) front, M g l_f / (...) rear; sums to M g.
    assert N_NOM == pytest.approx([294.3] * 4)
    assert nominal_normal_forces(100.0, 0.1, 0.3).sum() == pytest.approx(981.0)


def test_closed_form_satisfies_lagrange_conditions_eq38():
    W = np.array([1.0, 2.0, 1.5, 0.5])
    N = np.array([250.0, 300.0, 280.0, 310.0])
    F, lam = closed_form(POS, np.array([80.0, 0.0, 15.0]), N, W)
    # stationarity of (38): 2 W_i F_i / N_i^2 + lambda_1 - y_i lambda_2 ... = 0
    A = np.vstack([np.ones(4), -POS[:, 1]])
    np.testing.assert_allclose(2 * W * F / N**2 + A.T @ lam, 0.0, atol=1e-12)
    np.testing.assert_allclose(A @ F, [80.0, 15.0], atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("lateral", [False, True])
def test_qp_equals_closed_form_when_no_bound_active(backend, lateral):
    al = WheelAllocation(POS, R, MU, TAU, lateral=lateral)
    W = np.array([1.0, 2.0, 1.5, 0.5])
    N = np.array([250.0, 300.0, 280.0, 310.0])
    F_des = np.array([60.0, 10.0, 12.0])
    al.update(F_des, N, W)
    sol = solve(al.problem, backend)
    ref = al.closed_form(F_des, N, W)
    cmd = al.command(sol.x)
    assert np.all(np.abs(cmd.fx) < 0.9 * np.minimum(MU * N, TAU / R))  # no bound active
    np.testing.assert_allclose(cmd.fx, ref.fx, atol=1e-3)
    np.testing.assert_allclose(cmd.fy, ref.fy, atol=1e-3)
    np.testing.assert_allclose(cmd.torques, R * ref.fx, atol=1e-3)


@settings(max_examples=25, deadline=None)
@given(
    u=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    N=st.lists(st.floats(50.0, 400.0), min_size=4, max_size=4),
    lift=st.integers(-1, 3),
    ff=st.lists(st.floats(-5.0, 5.0), min_size=4, max_size=4),
)
def test_bounds_and_equalities_hold_when_feasible(u, N, lift, ff):
    """Virtual inputs made by forces inside the bounds are reproduced, within the bounds."""
    N = np.array(N)
    if lift >= 0:
        N[lift] = 0.0
    ff = np.array(ff)
    al = WheelAllocation(POS, R, MU, TAU)
    hi = np.minimum(MU * N, (TAU - ff) / R)
    lo = np.maximum(-MU * N, (-TAU - ff) / R)
    fx = lo + (np.array(u) + 1.0) / 2.0 * (hi - lo)  # a feasible allocation
    F_des = np.array([fx.sum(), 0.0, float(-POS[:, 1] @ fx)])
    al.update(F_des, N, feedforward=ff)
    cmd = al.command(solve(al.problem).x)
    np.testing.assert_allclose(cmd.residual, 0.0, atol=1e-5)
    assert np.all(np.abs(cmd.fx) <= MU * N + 1e-6)
    assert np.all(np.abs(cmd.torques) <= TAU + 1e-6)
    if lift >= 0:
        assert cmd.fx[lift] == pytest.approx(0.0, abs=1e-7)
        assert cmd.torques[lift] == pytest.approx(ff[lift], abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    fxy=st.lists(st.floats(-1.0, 1.0), min_size=8, max_size=8),
    N=st.lists(st.floats(50.0, 400.0), min_size=4, max_size=4),
)
def test_friction_polygon_holds_with_lateral_forces(fxy, N):
    N = np.array(N)
    al = WheelAllocation(POS, R, MU, 1e3, lateral=True, polygon_sides=8)
    # forces inside the inscribed polygon (a circle of radius mu N cos(pi/8)) are feasible
    v = np.array(fxy).reshape(2, 4)
    v = v / np.maximum(1.0, np.linalg.norm(v, axis=0)) * MU * N * np.cos(np.pi / 8)
    F_des = np.array([v[0].sum(), v[1].sum(), float(POS[:, 0] @ v[1] - POS[:, 1] @ v[0])])
    al.update(F_des, N)
    cmd = al.command(solve(al.problem).x)
    np.testing.assert_allclose(cmd.residual, 0.0, atol=1e-5)
    assert np.all(np.hypot(cmd.fx, cmd.fy) <= MU * N + 1e-6)


def test_lifted_wheel_carries_no_force_closed_form_and_qp():
    N = N_NOM.copy()
    N[2] = 0.0
    al = WheelAllocation(POS, R, MU, TAU)
    F_des = np.array([50.0, 0.0, 10.0])
    al.update(F_des, N)
    cmd = al.command(solve(al.problem).x)
    ref = al.closed_form(F_des, N)
    assert ref.fx[2] == 0.0
    assert cmd.fx[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(cmd.fx, ref.fx, atol=1e-4)
    np.testing.assert_allclose(cmd.residual, 0.0, atol=1e-6)


def test_infeasible_request_is_reported_infeasible():
    al = WheelAllocation(POS, R, MU, TAU)
    al.update(np.array([4 * TAU / R + 50.0, 0.0, 0.0]), N_NOM)  # beyond the motors
    b = solvers.get_backend("daqp", settings="mid")
    b.setup(al.problem)
    sol = b.solve()
    assert not sol.found
    assert sol.status is solvers.Status.INFEASIBLE


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("lateral", [False, True])
def test_cvxpy_form_reaches_the_same_optimum(backend, lateral):
    al = WheelAllocation(POS, R, MU, TAU, lateral=lateral)
    N = np.array([250.0, 300.0, 0.0, 310.0])
    al.update(np.array([150.0, 30.0, 40.0]), N, np.array([1.0, 2.0, 1.0, 3.0]))  # bounds active
    form = al.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    sol = solve(al.problem, backend)
    np.testing.assert_allclose(sol.x, form.x.value, atol=2e-3)
    assert np.any(np.isclose(sol.x, al.problem.ub, atol=1e-4))  # a bound is active


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match=r"positions has shape \(4, 3\); expected \(n, 2\)"):
        WheelAllocation(np.zeros((4, 3)), R, MU, TAU)
    with pytest.raises(ProblemError, match="rank-deficient"):
        WheelAllocation(np.array([[0.2, 0.1], [-0.2, 0.1]]), R, MU, TAU)
    al = WheelAllocation(POS, R, MU, TAU)
    with pytest.raises(
        ProblemError, match=r"normal_forces\[1\] = -1.0; normal_forces must be >= 0"
    ):
        al.update(np.zeros(3), np.array([1.0, -1.0, 1.0, 1.0]))
    with pytest.raises(ProblemError, match="every wheel is lifted"):
        al.update(np.zeros(3), np.zeros(4))
    with pytest.raises(ProblemError, match="mu = 0; mu must be finite and > 0"):
        WheelAllocation(POS, R, 0, TAU)


@pytest.mark.parametrize("lateral", [False, True])
def test_update_returns_only_the_fields_that_changed(lateral):
    al = WheelAllocation(POS, R, MU, TAU, lateral=lateral)
    h = {"h"} if lateral else set()
    assert set(al.update(np.array([50.0, 0.0, 5.0]), N_NOM)) == {"P", "b", "lb", "ub"} | h
    lb0, P0 = al.problem.lb.copy(), al.problem.P.copy()
    assert set(al.update(np.array([40.0, 0.0, -3.0]), N_NOM)) == {"b"}
    np.testing.assert_array_equal(al.problem.lb, lb0)
    np.testing.assert_array_equal(al.problem.P, P0)
    # a given feedforward moves the torque bounds: always reported, even when repeated
    # (a controller that updates twice in one tick passes the second call's dict on)
    ff = np.array([1.0, -1.0, 0.5, 0.0])
    for _ in range(2):
        assert (
            set(al.update(np.array([40.0, 0.0, -3.0]), N_NOM, feedforward=ff))
            == {"b", "lb", "ub"} | h
        )
    assert set(al.update(np.array([40.0, 0.0, -3.0]), N_NOM, np.full(4, 2.0))) == {"P", "b"}
    N = N_NOM.copy()
    N[2] = 0.0
    assert set(al.update(np.zeros(3), N, np.full(4, 2.0))) == {"P", "b", "lb", "ub"} | h
    assert al.problem.lb[2] == al.problem.ub[2] == 0.0


def test_lists_and_arrays_give_the_same_problem():
    a, b = WheelAllocation(POS, R, MU, TAU), WheelAllocation(POS, R, MU, TAU)
    fy, ff = [1.0, 2.0, -1.0, 0.0], [0.1, 0.2, 0.3, 0.4]
    a.update(np.array([30.0, 0.0, 4.0]), N_NOM, np.ones(4), np.array(fy), np.array(ff))
    b.update([30, 0, 4], N_NOM.tolist(), [1, 1, 1, 1], fy, ff)
    for f in ("P", "b", "lb", "ub"):
        np.testing.assert_array_equal(getattr(a.problem, f), getattr(b.problem, f))
