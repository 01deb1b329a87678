"""Convex MPC over friction pyramids (Di Carlo et al. 2018): model, shapes, one-tick limit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import solvers
from formulations import FrictionPyramid
from formulations.convex_mpc import NX, ConvexMpc
from workbench.errors import ProblemError

MASS, INERTIA = 2.5, np.diag([0.03, 0.06, 0.08])  # about solo12's trunk
FEET = np.array([[0.19, 0.15, -0.24], [0.19, -0.15, -0.24], [-0.19, 0.15, -0.24],
                 [-0.19, -0.15, -0.24]])
Q = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 50.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0]) * 100.0
HORIZON, DT = 10, 0.03


def trot(horizon: int = HORIZON, phase: int = 0) -> np.ndarray:
    """Diagonal pairs alternating every 5 steps (0.15 s at 30 ms)."""
    pair = ((np.arange(horizon) + phase) // 5) % 2 == 0
    return np.stack([pair, ~pair, ~pair, pair], axis=1)


def instance(mpc: ConvexMpc, seed: int = 0, speed: float = 0.5) -> dict:
    rng = np.random.default_rng(seed)
    x0 = np.zeros(NX)
    x0[[0, 1, 2]] = rng.normal(scale=0.03, size=3)
    x0[5] = 0.24 + rng.normal(scale=0.005)
    x0[[6, 7, 8]] = rng.normal(scale=0.1, size=3)
    x0[9] = speed + rng.normal(scale=0.05)
    t = DT * np.arange(1, mpc.horizon + 1)
    ref = np.zeros((mpc.horizon, NX))
    ref[:, 2] = 0.3 * t  # turning at 0.3 rad/s: the yaw the model is linearised about
    ref[:, 3] = speed * t
    ref[:, 5] = 0.24
    ref[:, 8] = 0.3
    ref[:, 9] = speed
    feet = FEET + rng.normal(scale=0.01, size=FEET.shape)
    return {"x0": x0, "x_ref": ref, "contacts": trot(mpc.horizon, seed), "feet": feet}


def make(shape: str, horizon: int = HORIZON) -> ConvexMpc:
    return ConvexMpc(4, horizon, DT, MASS, INERTIA, mu=0.6, fz_max=60.0, state_weights=Q,
                     force_weight=1e-4, shape=shape)


def solve(mpc: ConvexMpc, backend: str, settings: str = "mid") -> np.ndarray:
    b = solvers.get_backend(backend, settings)
    b.setup(mpc.problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol.x


def test_the_step_is_the_exact_zero_order_hold_of_the_continuous_model() -> None:
    mpc = make("condensed")
    psi, feet = 0.7, FEET
    Ad, Bd, dd = (m[0] for m in mpc.discretise(np.array([psi]), feet[None]))
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    Ac = np.zeros((NX, NX))
    Ac[0:3, 6:9], Ac[3:6, 9:12] = Rz.T, np.eye(3)
    Bc = np.zeros((NX, 12))
    inv_iw = Rz @ np.linalg.inv(INERTIA) @ Rz.T
    for i, r in enumerate(feet):
        Bc[6:9, 3 * i : 3 * i + 3] = inv_iw @ np.cross(r, np.eye(3), axisb=0, axisc=0)
        Bc[9:12, 3 * i : 3 * i + 3] = np.eye(3) / MASS
    dc = np.zeros(NX)
    dc[11] = -9.81
    M = np.zeros((NX + 13, NX + 13))
    M[:NX, :NX], M[:NX, NX : NX + 12], M[:NX, -1] = Ac, Bc, dc
    E = scipy.linalg.expm(M * DT)
    np.testing.assert_allclose(Ad, E[:NX, :NX], atol=1e-14)
    np.testing.assert_allclose(Bd, E[:NX, NX : NX + 12], atol=1e-14)
    np.testing.assert_allclose(dd, E[:NX, -1], atol=1e-14)


ROLLOUT_CASES = [
    ("condensed", "daqp", 1e-9),
    ("sparse", "clarabel", 1e-7),
    ("sparse", "piqp_sparse", 1e-7),
    ("sparse", "daqp", 1e-9),
]


@pytest.mark.parametrize(("shape", "backend", "tol"), ROLLOUT_CASES)
def test_prediction_is_a_rollout_of_its_own_model(shape: str, backend: str, tol: float) -> None:
    mpc = make(shape)
    args = instance(mpc)
    mpc.update(**args)
    plan = mpc.plan(solve(mpc, backend))
    U = plan.forces.reshape(HORIZON, 12)
    np.testing.assert_allclose(plan.states, mpc.rollout(args["x0"], U), atol=tol)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sparse_and_condensed_shapes_give_the_same_forces(seed: int) -> None:
    plans = {}
    cases = (("condensed", "daqp"), ("condensed", "clarabel"), ("sparse", "clarabel"),
             ("sparse", "piqp_sparse"), ("sparse", "daqp"))
    for shape, backend in cases:
        mpc = make(shape)
        mpc.update(**instance(mpc, seed))
        plans[shape, backend] = mpc.plan(solve(mpc, backend))
    ref = plans["condensed", "daqp"]
    assert np.abs(ref.forces).max() > 5.0  # the robot is carried
    for key, plan in plans.items():
        np.testing.assert_allclose(plan.forces, ref.forces, atol=2e-4 * 60, err_msg=str(key))
        np.testing.assert_allclose(plan.states, ref.states, atol=1e-5, err_msg=str(key))


def test_swing_feet_carry_nothing_and_stance_feet_stay_in_the_pyramid() -> None:
    mpc = make("condensed")
    args = instance(mpc, 3)
    mpc.update(**args)
    f = mpc.plan(solve(mpc, "daqp")).forces
    swing = ~args["contacts"]
    assert np.abs(f[swing]).max() == 0.0
    st = f[args["contacts"]]
    assert (st[:, 2] >= -1e-9).all() and (st[:, 2] <= 60.0 + 1e-9).all()
    assert (np.abs(st[:, :2]) <= 0.6 * st[:, 2:3] + 1e-7).all()
    # the stance pair carries the weight on average over the horizon
    assert abs(f[..., 2].sum(axis=1).mean() - MASS * 9.81) < 0.2 * MASS * 9.81


@pytest.mark.parametrize("backend", ["daqp", "quadprog"])
def test_a_new_schedule_changes_only_the_bounds_and_the_kept_workspace_follows(
    backend: str,
) -> None:
    """quadprog once called this "inconsistent": a swing foot's pyramid rows at zero force."""
    mpc = make("condensed")
    args = instance(mpc, 0)
    first = mpc.update(**args)
    assert set(first) == {"P", "q", "lb", "ub"}
    assert set(mpc.update(**args)) == {"P", "q"}
    b = solvers.get_backend(backend, "high")
    b.setup(mpc.problem)
    b.solve()
    changed = mpc.update(**(args | {"contacts": trot(HORIZON, 2)}))
    assert set(changed) == {"P", "q", "lb", "ub"}
    b.update(**changed)
    kept = b.solve()
    assert kept.found, kept.status
    fresh = solve(mpc, "daqp")
    np.testing.assert_allclose(kept.x, fresh, atol=1e-8)


def test_horizon_one_with_rate_weights_only_is_the_one_tick_force_qp() -> None:
    """N = 1, Q on omega and v only: the MPC is 000's force QP with S = sqrt(Q) dt / (m, I)."""
    qw = np.zeros(NX)
    qw[6:9], qw[9:12] = [3.0, 2.0, 1.0], [1.0, 1.0, 4.0]
    x0 = np.zeros(NX)
    x0[6:12] = [0.1, -0.2, 0.05, 0.3, 0.0, -0.1]
    ref = np.zeros((1, NX))
    ref[0, 6:12] = [0.0, 0.1, 0.0, 0.5, 0.1, 0.0]
    weights = np.sqrt(qw[6:12]) * DT / np.concatenate([np.diag(INERTIA), [MASS] * 3])
    weights = np.concatenate([weights[3:], weights[:3]])  # force rows first, as W orders them
    fp = FrictionPyramid(4, mu=0.6, fz_min=0.0, fz_max=60.0, wrench_weights=weights, reg=1e-6)
    force = MASS * ((ref[0, 9:12] - x0[9:12]) / DT + [0.0, 0.0, 9.81])
    moment = INERTIA @ (ref[0, 6:9] - x0[6:9]) / DT
    fp.update(np.concatenate([force, moment]), FEET)
    reg = fp.reg * float(np.max(np.sum((weights[:, None] * fp._W) ** 2, axis=0)))
    mpc = ConvexMpc(4, 1, DT, MASS, INERTIA, 0.6, 60.0, qw, force_weight=reg, shape="condensed")
    mpc.update(x0, ref, np.ones((1, 4), dtype=bool), FEET)
    f_mpc = mpc.plan(solve(mpc, "daqp")).forces.reshape(-1)
    f_qp = solve_fp(fp)
    np.testing.assert_allclose(f_mpc, f_qp, atol=1e-6)


def solve_fp(fp: FrictionPyramid) -> np.ndarray:
    b = solvers.get_backend("daqp", "high")
    b.setup(fp.problem)
    return b.solve().x


@pytest.mark.parametrize("shape", ["sparse", "condensed"])
def test_the_qp_is_the_same_wherever_the_robot_stands(shape: str) -> None:
    """The sparse shape's states are the errors from the reference: the QP of a robot
    moved by (5, -3, 0.1) m and tilted by 0.1 rad roll (its reference with it) is the same
    QP (a turn is not: it turns the linearisation's B with feet that did not turn); the
    plan's states move with it."""
    mpc, moved = make(shape), make(shape)
    args = instance(mpc, 3)
    mpc.update(**args)
    shift = np.zeros(NX)
    shift[0], shift[3:6] = 0.1, [5.0, -3.0, 0.1]
    moved.update(**(args | {"x0": args["x0"] + shift, "x_ref": args["x_ref"] + shift}))
    a, b = mpc.problem, moved.problem
    for field in ("P", "q", "A", "b", "G", "h", "lb", "ub"):
        x, y = getattr(a, field), getattr(b, field)
        if x is None:
            assert y is None
            continue
        x, y = (m.toarray() if hasattr(m, "toarray") else m for m in (x, y))
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * max(1.0, np.abs(x).max()),
                                   err_msg=field)
    plan, moved_plan = mpc.plan(solve(mpc, "clarabel")), moved.plan(solve(moved, "clarabel"))
    np.testing.assert_allclose(moved_plan.states - plan.states, np.tile(shift, (HORIZON, 1)),
                               atol=1e-6)


@pytest.mark.parametrize("shape", ["sparse", "condensed"])
def test_cvxpy_form_has_the_matrix_form_optimum(shape: str) -> None:
    mpc = make(shape, horizon=6)
    mpc.update(**instance(mpc, 4))
    form = mpc.cvxpy_form()
    assert form.problem.is_dpp()
    assert set(form.params) == set(mpc.cvxpy_values())
    form.problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    z = solve(mpc, "clarabel")
    np.testing.assert_allclose(form.x.value[: mpc.n_forces], z[: mpc.n_forces], atol=1e-4)


def test_condensed_cvxpy_form_compiles_to_the_matrix_forms_qp() -> None:
    """Unscaled, tick after tick (new state, reference, feet and schedule through the
    Parameters): the matrix form's P, q, pyramid rows and bounds, no equality; a stance
    foot's f_x, f_y bounded by mu fz_max (implied by its pyramid) where the matrix form has
    none."""
    mpc = make("condensed")
    mpc.update(**instance(mpc, 0))
    form = mpc.cvxpy_form()
    model = solvers.CvxpyModel(form.problem, keep=form.x, scale=False)
    np.testing.assert_array_equal(model.columns(form.x), np.arange(mpc.n_forces))
    qp, ref = model.problem, mpc.problem
    assert qp.A is None and qp.P.shape == ref.P.shape == (120, 120)
    for seed in (1, 2, 3):
        mpc.update(**instance(mpc, seed))
        changed = model.update(mpc.cvxpy_values())
        assert {"P", "q", "ub"} <= set(changed)
        np.testing.assert_allclose(qp.P, ref.P, rtol=0, atol=1e-12 * np.abs(ref.P).max())
        np.testing.assert_allclose(qp.q, ref.q, rtol=0, atol=1e-12 * np.abs(ref.q).max())
        np.testing.assert_array_equal(np.unique(qp.G, axis=0), np.unique(ref.G, axis=0))
        np.testing.assert_array_equal(qp.h, ref.h)
        for got, want, sign in ((qp.lb, ref.lb, -1.0), (qp.ub, ref.ub, 1.0)):
            np.testing.assert_array_equal(got, np.where(np.isinf(want), sign * 0.6 * 60.0, want))


@pytest.mark.parametrize(("backend", "settings", "tol"), [
    ("daqp", "mid", 1e-8), ("quadprog", "mid", 1e-8), ("clarabel", "high", 1e-5),
])
def test_compiled_condensed_cvxpy_form_plans_the_matrix_forms_forces(
    backend: str, settings: str, tol: float,
) -> None:
    """One compiled model and one backend workspace over ticks of new states and
    schedules: the forces of the matrix form solved by DAQP, to ``tol`` [N] (measured
    3e-10 N on daqp and quadprog, 5e-7 N on clarabel)."""
    mpc = make("condensed")
    mpc.update(**instance(mpc, 0))
    form = mpc.cvxpy_form()
    model = solvers.CvxpyModel(form.problem, keep=form.x)
    b = solvers.get_backend(backend, settings)
    b.setup(model.problem)
    for seed in range(5):
        args = instance(mpc, seed) | {"contacts": trot(HORIZON, 3 * seed)}
        mpc.update(**args)
        changed = model.update(mpc.cvxpy_values())
        assert bool(changed) == (seed > 0)  # seed 0: the values compiled with
        if changed:  # clarabel's update() with no field panics (clarabel 0.11.1)
            b.update(**changed)
        sol = b.solve()
        assert sol.found, (seed, sol.status)
        want = solve(mpc, "daqp", "high")
        assert np.abs(want).max() > 5.0
        np.testing.assert_allclose(model.value(form.x, sol.x), want, rtol=0, atol=tol,
                                   err_msg=str(seed))


def test_bad_input_names_what_is_wrong() -> None:
    mpc = make("condensed")
    args = instance(mpc)
    with pytest.raises(ProblemError, match=r"x_ref has shape \(3, 12\); expected \(10, 12\)"):
        mpc.update(**(args | {"x_ref": np.zeros((3, NX))}))
    with pytest.raises(ProblemError, match="contacts has shape"):
        mpc.update(**(args | {"contacts": np.ones((10, 3), dtype=bool)}))
    with pytest.raises(ProblemError, match="x0 has a non-finite entry"):
        mpc.update(**(args | {"x0": np.full(NX, np.nan)}))
    with pytest.raises(ProblemError, match="valid shapes: sparse, condensed"):
        ConvexMpc(4, 10, DT, MASS, INERTIA, 0.6, 60.0, Q, shape="dense")
