"""Omnidirectional kinematics (002, Table 3.1, (3.9)-(3.12)) and the CBF safety filter."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import solvers
from formulations.cbf_safety_filter import CbfSafetyFilter, closest_on_segments
from formulations.laws.omni_kinematics import OmniKinematics, table_positions
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
A_, B_ = 0.25, 0.18
KIN = OmniKinematics(table_positions(A_, B_), wheel_radius=0.05)

speeds = st.floats(-1.0, 1.0)


@settings(max_examples=25, deadline=None)
@given(v=speeds, vn=speeds, w=st.floats(-2.0, 2.0))
def test_kinematics_reproduce_table_3_1(v, vn, w):
    c = KIN.wheel_commands(v, vn, w)
    a, b = A_, B_
    np.testing.assert_allclose(c.vx, [v + w * b, v - w * b, v - w * b, v + w * b], atol=1e-12)
    np.testing.assert_allclose(c.vy, [vn + w * a, vn + w * a, vn - w * a, vn - w * a], atol=1e-12)
    # (3.11)-(3.12) up to the hip flip: the signed speed along the angle gives (vx, vy)
    np.testing.assert_allclose(c.speed * np.cos(c.angle), c.vx, atol=1e-12)
    np.testing.assert_allclose(c.speed * np.sin(c.angle), c.vy, atol=1e-12)
    assert np.all(np.abs(c.angle) <= np.pi / 2 + 1e-12)
    np.testing.assert_allclose(np.abs(c.speed), np.hypot(c.vx, c.vy))
    np.testing.assert_allclose(c.rate, c.speed / 0.05)
    np.testing.assert_allclose(KIN.body_velocity(c.angle, c.speed), [v, vn, w], atol=1e-12)


def test_hip_limit_flips_the_wheel_speed():
    c = KIN.wheel_commands(-0.5, 0.0, 0.0)  # backwards: atan2 gives pi, outside +-90 deg
    np.testing.assert_allclose(c.angle, 0.0, atol=1e-12)
    np.testing.assert_allclose(c.speed, -0.5)
    assert c.flipped.all()
    c = KIN.wheel_commands(0.0, 0.3, 0.0)  # sideways: exactly 90 deg stays
    np.testing.assert_allclose(c.angle, np.pi / 2)
    assert not c.flipped.any()
    c = KIN.wheel_commands(0.0, 0.0, 1.0)  # spin in place: leg 0 at (a, -b) moves (b, a)
    assert c.angle[0] == pytest.approx(np.arctan2(A_, B_))
    assert c.speed[0] == pytest.approx(np.hypot(A_, B_))


def solve(problem, backend: str = "daqp"):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


def test_closest_point_on_segments():
    seg = np.array([[0.0, 0.0, 2.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    np.testing.assert_allclose(
        closest_on_segments(np.array([0.5, 3.0]), seg), [[0.5, 0.0], [1.0, 1.0]]
    )
    np.testing.assert_allclose(closest_on_segments(np.array([-1.0, -1.0]), seg)[0], [0.0, 0.0])


def test_safe_nominal_command_is_unchanged():
    f = CbfSafetyFilter(2, 1)
    circles = np.array([[5.0, 5.0, 0.3], [-4.0, 2.0, 0.5]])
    walls = np.array([[-3.0, -3.0, 3.0, -3.0]])
    f.update(np.array([0.0, 0.0, 0.3]), np.array([0.4, 0.1, 0.2]), circles, walls)
    cmd = f.command(solve(f.problem).x)
    assert not cmd.modified
    np.testing.assert_allclose([cmd.v, cmd.v_n, cmd.omega], [0.4, 0.1, 0.2], atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_barrier_never_negative_in_discrete_closed_loop(seed):
    """Random discs and walls between start and goal; simulate x+ = x + dt R(phi) u."""
    rng = np.random.default_rng(seed)
    dt, alpha = 0.05, 10.0  # alpha dt <= 1
    nc, ns = 3, 2
    f = CbfSafetyFilter(nc, ns, robot_radius=0.3, margin=0.05, alpha=alpha, v_max=1.0)
    goal = np.array([6.0, rng.uniform(-1, 1)])
    circles = np.column_stack(
        [rng.uniform(1.5, 4.5, nc), rng.uniform(-1, 1, nc), rng.uniform(0.2, 0.6, nc)]
    )
    circles[0, 1] = goal[1] * circles[0, 0] / goal[0]  # one disc on the straight way to the goal
    x0 = rng.uniform(1.5, 4.5, ns)
    walls = np.column_stack(
        [x0, rng.uniform(-2, 0, ns), x0 + rng.uniform(-0.5, 0.5, ns), rng.uniform(0, 2, ns)]
    )
    pose = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    h0, _ = f.barriers(pose[:2], circles, walls)
    if h0.min() < 0:
        circles[:, 2] = 0.05
        walls[:, 1] = np.maximum(walls[:, 1], 1.0)
        walls[:, 3] = np.maximum(walls[:, 3], 1.0)
    b = solvers.get_backend("daqp", settings="mid")
    f.update(pose, np.zeros(3), circles, walls)
    b.setup(f.problem)
    min_h, modified = np.inf, 0
    for _ in range(200):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        world = 1.5 * (goal - pose[:2])  # nominal: go to the goal, through the obstacles
        u_nom = np.array([c * world[0] + s * world[1], -s * world[0] + c * world[1], 0.5])
        b.update(**f.update(pose, np.clip(u_nom, -1, 1), circles, walls))
        sol = b.solve()
        assert sol.found
        cmd = f.command(sol.x)
        min_h = min(min_h, cmd.barriers.min())
        modified += cmd.modified
        pose = pose + dt * np.array([c * cmd.v - s * cmd.v_n, s * cmd.v + c * cmd.v_n, cmd.omega])
    h_end, _ = f.barriers(pose[:2], circles, walls)
    assert min(min_h, h_end.min()) >= -1e-7
    assert modified > 0  # the nominal command did need filtering


@pytest.mark.parametrize("backend", BACKENDS)
def test_cvxpy_form_reaches_the_same_optimum(backend):
    f = CbfSafetyFilter(1, 1, alpha=2.0, weights=np.array([1.0, 2.0, 0.5]))
    f.update(np.array([0.0, 0.0, 0.4]), np.array([0.9, 0.2, 0.3]),
             np.array([[1.0, 0.1, 0.3]]), np.array([[-1.0, 0.7, 2.0, 0.7]]))
    form = f.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    sol = solve(f.problem, backend)
    np.testing.assert_allclose(sol.x, form.x.value, atol=1e-5)
    assert f.command(sol.x).modified


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match="need >= 0 each and at least one obstacle"):
        CbfSafetyFilter(0, 0)
    f = CbfSafetyFilter(2)
    with pytest.raises(ProblemError, match=r"circles has shape \(1, 3\); expected \(2, 3\)"):
        f.update(np.zeros(3), np.zeros(3), np.zeros((1, 3)))
