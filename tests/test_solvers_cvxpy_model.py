"""A cvxpy model compiled once: its per-tick affine map against cvxpy's own canonicalisation,
solutions and duals against cvxpy's own solve, and the refusals."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

import solvers
from formulations.cbf_safety_filter import CbfSafetyFilter
from formulations.examples import VelocityIK
from formulations.friction_pyramid import FrictionPyramid
from formulations.laws.preview_control import cart_table
from formulations.preview_zmp_qp import PreviewZmpQP
from formulations.robust_clf_qp import RobustClfQP
from formulations.wheel_allocation import WheelAllocation, skid_steer_positions
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
EXACT = {"daqp", "quadprog", "clarabel", "piqp", "piqp_sparse"}
"""Backends that reach these small QPs to 1e-6 at the mid preset (the others to ~1e-3)."""
FEET = np.array([[0.2, 0.15, -0.3], [0.2, -0.15, -0.3], [-0.2, 0.15, -0.3], [-0.2, -0.15, -0.3]])


def friction(torques: bool):
    T = np.random.default_rng(7).normal(scale=0.2, size=(12, 12))
    limits = (np.full(12, -20.0), np.full(12, 20.0)) if torques else None
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0, torque_limits=limits)
    fp.update(np.array([120.0, -30.0, 300.0, 5.0, -8.0, 3.0]), FEET, T if torques else None)
    return fp.cvxpy_form()


def allocation(lateral: bool):
    al = WheelAllocation(skid_steer_positions(0.25, 0.2, 0.2), 0.1, 0.7, 8.0, lateral=lateral)
    al.update(np.array([150.0, 30.0, 40.0]), np.array([250.0, 300.0, 0.0, 310.0]))
    return al.cvxpy_form()


def zmp():
    qp = PreviewZmpQP(cart_table(zc=0.18, g=9.81, T=0.01), 40)
    qp.update(np.array([0.0, 0.15, 0.0]), 0.0, np.linspace(0, 0.02, 40), np.full(40, -0.035),
              np.full(40, 0.01))
    return qp.cvxpy_form()


def cbf():
    f = CbfSafetyFilter(1, 1, alpha=2.0, weights=np.array([1.0, 2.0, 0.5]))
    f.update(np.array([0.0, 0.0, 0.4]), np.array([0.9, 0.2, 0.3]),
             np.array([[1.0, 0.1, 0.3]]), np.array([[-1.0, 0.7, 2.0, 0.7]]))
    return f.cvxpy_form()


def clf():
    k0 = np.array([1.0, 0.3, 4.0, 0.8, 0.2, 3.0])
    tau = (np.full(2, -5.0), np.full(2, 5.0))
    qp = RobustClfQP(np.array([4.0, 6.0]), np.array([20.0, 15.0]), k0, 0.5,
                     np.array([0.5, 0.2, 0.1]), *tau, decay=2.0)
    rng = np.random.default_rng(3)
    qp.update(np.array([1.0, -2.0]), rng.normal(size=2), rng.normal(size=2), np.diag(k0[0::3]),
              rng.normal(size=(2, 6)), rng.normal(size=2), rng.normal(size=2))
    return qp.cvxpy_form()


def ik():
    v = VelocityIK(7, 1e-2, np.full(7, 0.5))
    rng = np.random.default_rng(4)
    v.update(rng.standard_normal((6, 7)), 2.0 * rng.standard_normal(6))
    return v.cvxpy_form()


def wholebody():
    import example_robot_data
    import pinocchio as pin

    from formulations.whole_body_id import WholeBodyID, pd_tasks

    robot = example_robot_data.load("solo12")
    model = robot.model
    rng = np.random.default_rng(6)
    q = pin.integrate(model, robot.q0, rng.normal(scale=0.05, size=model.nv))
    v = rng.normal(scale=0.3, size=model.nv)
    wb = WholeBodyID(model, ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"], mu=0.6, fz_min=0.5,
                     torque_limits=np.full(12, 2.5))
    stance = np.array([True, True, False, True])
    wb.update(q, v, wb.zero_tasks(), stance)
    swing = np.array([wb.data.oMf[f].translation + (0.0, 0.0, 0.05) for f in wb.frame_ids])
    com = wb.data.com[0] + (0.01, -0.005, 0.0)
    tasks = pd_tasks(wb, q, v, com, np.eye(3), robot.q0, swing)
    wb.update(q, v, tasks, stance)
    return wb.cvxpy_form(tasks)


def mpc():
    from formulations.convex_mpc import NX, ConvexMpc

    q = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 50.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0]) * 100.0
    m = ConvexMpc(4, 6, 0.03, 2.5, np.diag([0.03, 0.06, 0.08]), mu=0.6, fz_max=60.0,
                  state_weights=q, force_weight=1e-4, shape="sparse")
    x0 = np.zeros(NX)
    x0[5], x0[9] = 0.24, 0.5
    ref = np.zeros((6, NX))
    ref[:, 3] = 0.5 * 0.03 * np.arange(1, 7)
    ref[:, 5], ref[:, 9] = 0.24, 0.5
    pair = (np.arange(6) // 3) % 2 == 0
    contacts = np.stack([pair, ~pair, ~pair, pair], axis=1)
    m.update(x0=x0, x_ref=ref, contacts=contacts, feet=FEET * [1.0, 1.0, 0.8])
    return m.cvxpy_form()


FORMS = {
    "friction": lambda: friction(False),
    "friction+torques": lambda: friction(True),
    "allocation": lambda: allocation(False),
    "allocation-lateral": lambda: allocation(True),
    "zmp": zmp,
    "cbf": cbf,
    "clf": clf,
    "velocity-ik": ik,
    "wholebody": wholebody,
    "convex-mpc": mpc,
}


def random_values(params, rng) -> dict:
    """New values for every Parameter, near the current ones (signs kept where declared)."""
    out = {}
    for prm in params:
        v = np.asarray(prm.value, dtype=float)
        new = v + rng.normal(scale=0.3 * (1.0 + np.abs(v)), size=v.shape)
        out[prm] = np.abs(new) if prm.is_nonneg() else new
    return out


def cvxpy_data(problem, values):
    for prm, v in values.items():
        prm.value = v
    data = problem.get_problem_data(cp.OSQP)[0]
    P = data["P"].toarray()
    return {"P": (P + P.T) / 2, "q": data["q"], "G": data["F"].toarray(), "h": data["G"],
            "A": data["A"].toarray(), "b": data["b"]}


def dense(M):
    return M.toarray() if hasattr(M, "toarray") else np.asarray(M)


def assert_same_data(model, ref):
    p = model.problem
    for name in ("P", "q", "G", "h", "A", "b"):
        mine = getattr(p, name)
        want = ref[name]
        if mine is None:
            assert want.size == 0, name
            continue
        np.testing.assert_allclose(dense(mine), want, rtol=0, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("name", FORMS)
def test_compiled_update_equals_cvxpys_canonical_data(name, sparse):
    form = FORMS[name]()
    model = solvers.CvxpyModel(form.problem, sparse=sparse, presolve=False, scale=False)
    rng = np.random.default_rng(11)
    for _ in range(3):
        values = random_values(form.problem.parameters(), rng)
        changed = model.update(values)
        assert set(changed) <= {"P", "q", "G", "h", "A", "b"}
        assert_same_data(model, cvxpy_data(form.problem, values))


def small_model(where: str):
    """A QP with Parameters in the objective, the constraints, or both."""
    x = cp.Variable(4, name="x")
    Q = cp.Parameter((3, 4), name="Q", value=np.arange(12.0).reshape(3, 4) / 10)
    r = cp.Parameter(3, name="r", value=np.ones(3))
    a = cp.Parameter(4, name="a", value=np.ones(4))
    c = cp.Parameter(name="c", value=2.0)
    w = cp.Parameter(4, nonneg=True, name="w", value=np.full(4, 0.5))
    obj_p = cp.sum_squares(Q @ x - r) + a @ x + cp.sum(cp.multiply(w, cp.square(x)))
    obj_c = cp.sum_squares(x - 1.0) + x[0]
    con_p = [a @ x == c, cp.abs(x[1] - c) <= 1.0 + w[0], x >= -c, 2.0 * x[3] <= c + 1.0]
    con_c = [cp.sum(x) == 1.0, cp.abs(x[1]) <= 1.5, x >= -2.0, x[3] <= 0.8]
    objective = obj_p if where in ("objective", "both") else obj_c
    constraints = con_p if where in ("constraints", "both") else con_c
    return cp.Problem(cp.Minimize(objective), constraints), x


@pytest.mark.parametrize("where", ["objective", "constraints", "both"])
def test_parameters_in_objective_constraints_or_both(where):
    problem, _ = small_model(where)
    model = solvers.CvxpyModel(problem, presolve=False, scale=False)
    rng = np.random.default_rng(2)
    for _ in range(3):
        values = random_values(problem.parameters(), rng)
        model.update(values)
        assert_same_data(model, cvxpy_data(problem, values))
    # only the fields a Parameter reaches are reported changed
    if where == "objective":
        assert set(model.update(a=np.zeros(4))) == {"q"}
        assert model.update(a=np.zeros(4)) == {}  # the same values: nothing to hand over
        assert set(model.update(w=np.ones(4), a=np.zeros(4))) == {"P"}
        # the next tick changes both again: both are handed over and written
        prm = {q.name(): q for q in problem.parameters()}
        values.update({prm["a"]: np.full(4, 0.3), prm["w"]: np.full(4, 2.0)})
        assert set(model.update(w=np.full(4, 2.0), a=np.full(4, 0.3))) == {"P", "q"}
        assert_same_data(model, cvxpy_data(problem, values))
    if where == "constraints":
        assert set(model.update(c=3.0)) == {"h", "b"}
        assert set(model.update(a=np.zeros(4))) == {"A"}


def test_one_variable_rows_become_bounds_only_for_a_share_of_the_variables():
    """A single one-variable row stays a row (the ZMP QP's bounded first jerk would give
    DAQP 160 bound rows); rows bounding every variable become lb, ub."""
    x = cp.Variable(10, name="x")
    r = cp.Parameter(10, name="r", value=np.linspace(-1.0, 1.0, 10))
    cost = cp.Minimize(cp.sum_squares(x - r))
    few = solvers.CvxpyModel(cp.Problem(cost, [x[0] <= 0.5, cp.sum(x) <= 3.0]), scale=False)
    assert few.problem.lb is None and few.problem.ub is None
    assert few.problem.G.shape == (2, 10)
    every = solvers.CvxpyModel(cp.Problem(cost, [x <= 0.5, cp.sum(x) <= 3.0]), scale=False)
    assert every.problem.G.shape == (1, 10)
    np.testing.assert_array_equal(every.problem.ub, 0.5)
    for model in (few, every):  # the same optimum either way
        b = solvers.get_backend("daqp")
        b.setup(model.problem)
        sol = b.solve()
        assert sol.found
        want = np.linspace(-1.0, 1.0, 10)  # x[0] <= 0.5 and sum(x) <= 3 are inactive
        np.testing.assert_allclose(
            model.value(x, sol.x), want if model is few else np.minimum(want, 0.5), atol=1e-9
        )


def test_zmp_form_compiles_to_the_matrix_forms_rows():
    form = zmp()
    model = solvers.CvxpyModel(form.problem, keep=form.x)
    assert model.problem.P.shape == (40, 40) and model.problem.G.shape == (80, 40)
    assert model.problem.lb is None  # the first jerk's bounded row pair stays rows


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("sparse", [False, True])
def test_values_and_duals_match_cvxpys_own_solve(backend, sparse):
    problem, x = small_model("both")
    model = solvers.CvxpyModel(problem, sparse=sparse)
    rng = np.random.default_rng(5)
    b = solvers.get_backend(backend, settings="mid")
    b.setup(model.problem)
    for _ in range(3):
        values = random_values(problem.parameters(), rng)
        b.update(**model.update(values))
        sol = b.solve()
        assert sol.found, sol.status
        for prm, v in values.items():
            prm.value = v
        problem.solve(solver=cp.CLARABEL, **TIGHT)
        tol = 2e-6 if backend in EXACT else 1e-3
        np.testing.assert_allclose(model.values(sol.x)[x], x.value, atol=tol)
        duals = model.duals(sol)
        for con in problem.constraints:
            np.testing.assert_allclose(duals[con], con.dual_value, atol=10 * tol, err_msg=str(con))
        assert model.objective(sol.x) == pytest.approx(problem.value, abs=10 * tol)


TIGHT = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "name", ["friction+torques", "allocation-lateral", "zmp", "cbf", "clf", "wholebody"]
)
def test_every_form_compiled_reaches_cvxpys_optimum(backend, name):
    form = FORMS[name]()
    model = solvers.CvxpyModel(form.problem, sparse=backend.endswith("_sparse"), keep=form.x)
    b = solvers.get_backend(backend, settings="mid")
    b.setup(model.problem)
    sol = b.solve()
    if backend not in EXACT and not sol.found:
        # an iterative backend at mid may miss the workbench's acceptance on these forms (as
        # on their matrix forms): it must then say so, never return an unchecked point
        assert sol.status in (solvers.Status.INACCURATE, solvers.Status.MAX_ITERATIONS)
        return
    assert sol.found, sol.status
    form.problem.solve(solver=cp.CLARABEL, **TIGHT)
    tol = 1e-5 if backend in EXACT else 1e-3
    assert model.objective(sol.x) == pytest.approx(form.problem.value, rel=tol, abs=tol)
    want = np.ravel(form.x.value, order="F")
    # weakly determined: U under a 1e-6 jerk weight, the forces under a 1e-4 one
    tol *= {"zmp": 1e2, "wholebody": 1e1}.get(name, 1.0)
    np.testing.assert_allclose(model.value(form.x, sol.x), want, atol=tol * max(1, abs(want).max()))


def test_convex_mpc_form_compiles_to_the_sparse_matrix_forms_size():
    """Its dynamics equalities stay (the states are kept variables, as in the sparse shape);
    DAQP reaches cvxpy's optimum (quadprog needs P > 0: the MPC's zero state weights;
    clarabel misses the acceptance on the matrix form too)."""
    form = FORMS["convex-mpc"]()
    model = solvers.CvxpyModel(form.problem, keep=form.x)
    assert model.problem.P.shape == (144, 144)
    sol = solvers.solve(model.problem, "daqp", "mid")
    assert sol.found, sol.status
    form.problem.solve(solver=cp.CLARABEL, **TIGHT)
    np.testing.assert_allclose(model.value(form.x, sol.x), form.x.value, atol=1e-5)


def test_presolve_gives_the_matrix_forms_qp():
    """|.| auxiliaries eliminated, one-variable rows as bounds, and the wrench residual
    t = W f - w_des folded into P = W'W + reg I each tick (a Parameter-dependent Gram term):
    the hand-written force QP's P, q, G, h exactly."""
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0)
    rng = np.random.default_rng(3)
    fp.update(np.array([10.0, -5.0, 120.0, 1.0, -2.0, 0.5]), FEET)
    form = fp.cvxpy_form()
    plain = solvers.CvxpyModel(form.problem, presolve=False).problem
    model = solvers.CvxpyModel(form.problem, scale=False)
    p = model.problem
    # 12 forces + 6 wrench residuals + 8 auxiliaries of |t'f| <= mu f_n without presolve
    assert plain.P.shape == (26, 26) and p.P.shape == (12, 12) and p.A is None
    assert p.G.shape == (16, 12)  # 4 pyramid faces per foot; fz_min, fz_max became bounds
    np.testing.assert_array_equal(model.columns(form.x), np.arange(12))
    np.testing.assert_array_equal(p.lb[2::3], 5.0)
    np.testing.assert_array_equal(p.ub[2::3], 150.0)
    for _ in range(3):
        feet = FEET + rng.normal(scale=0.01, size=FEET.shape)
        w = np.array([10.0, -5.0, 120.0, 1.0, -2.0, 0.5]) + rng.normal(size=6)
        fp.update(w, feet)
        changed = model.update(fp.cvxpy_values())
        assert set(changed) == {"P", "q"}
        # P = W'W + reg I, reg the form's constant (written at the first positions)
        reg = np.diag(p.P - fp._W.T @ fp._W)
        np.testing.assert_allclose(p.P - np.diag(reg), fp._W.T @ fp._W, atol=1e-12)
        np.testing.assert_allclose(reg, reg[0], rtol=1e-9)
        assert 0 < reg[0] < 1e-3
        np.testing.assert_allclose(p.q, fp.problem.q, atol=1e-12)
        rows = np.ones(24, dtype=bool)
        rows[4::6] = rows[5::6] = False  # the hand-written G keeps fz bounds as rows
        np.testing.assert_allclose(p.G, fp.problem.G[rows], atol=1e-15)


@pytest.mark.parametrize("backend", BACKENDS)
def test_cvxpy_form_on_every_backend_matches_the_matrix_form(backend):
    rng = np.random.default_rng(4)
    ik_ = VelocityIK(n=7, damping=1e-2, dq_max=np.full(7, 0.5))
    form = ik_.cvxpy_form()
    model = solvers.CvxpyModel(form.problem, sparse=backend.endswith("_sparse"))
    b = solvers.get_backend(backend, settings="mid")
    b.setup(model.problem)
    ref = solvers.get_backend("daqp", settings="high")
    ref.setup(ik_.problem)
    for _ in range(3):
        J, v = rng.standard_normal((6, 7)), 2.0 * rng.standard_normal(6)
        ref.update(**ik_.update(J, v))
        b.update(**model.update(J=J, v_des=v))
        want, sol = ref.solve(), b.solve()
        assert sol.found, sol.status
        tol = 1e-5 if backend in EXACT else 1e-3
        np.testing.assert_allclose(model.value(form.x, sol.x), want.x, atol=tol)
        assert np.abs(model.value(form.x, sol.x)).max() <= 0.5 + 1e-6


def test_qp_reads_the_parameters_values():
    rng = np.random.default_rng(5)
    ik_ = VelocityIK(n=4, damping=1e-2, dq_max=np.full(4, 10.0), task_dim=3)
    ik_.update(rng.standard_normal((3, 4)), np.ones(3))
    form = ik_.cvxpy_form()
    model = solvers.CvxpyModel(form.problem)
    first = model.value(form.x, solvers.solve(model.qp(), "clarabel").x)
    form.params["v_des"].value = -np.ones(3)
    second = model.value(form.x, solvers.solve(model.qp(), "clarabel").x)
    np.testing.assert_allclose(second, -first, atol=1e-6)  # the QP is odd in v_des here


# -- refusals -----------------------------------------------------------------------------
def test_not_a_qp_is_refused_naming_the_expression():
    x = cp.Variable(2, name="x")
    with pytest.raises(ProblemError, match=r"objective is not quadratic \(not a QP\): Pnorm"):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(cp.norm(x, 2)), [x >= 1]))
    with pytest.raises(ProblemError, match=r"constraint Pnorm.*<= 1.0 is not a QP constraint"):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(cp.sum(x)), [cp.norm(x, 2) <= 1]))
    with pytest.raises(ProblemError, match=r"not convex \(not DCP\): -\(quad_over_lin\(x"):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(-cp.sum_squares(x) + x[0]), [x >= 1]))


def test_not_dpp_is_refused_naming_the_expression():
    x = cp.Variable(2, name="x")
    a = cp.Parameter(name="a", value=1.0)
    b = cp.Parameter(name="b", value=2.0)
    with pytest.raises(
        ProblemError, match=r"constraint a \* b \* x\[0\] <= 1.0 is not DPP: a \* b;"
    ):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(cp.sum_squares(x)), [a * b * x[0] <= 1]))
    w = cp.Parameter(nonneg=True, name="w", value=1.0)
    Q = cp.Parameter((2, 2), name="Q", value=np.eye(2))
    with pytest.raises(ProblemError, match=r"objective is not DPP: w \* quad_over_lin\(Q @ x"):
        solvers.CvxpyModel(cp.Problem(cp.Minimize(w * cp.sum_squares(Q @ x) + x[0]), [x >= 1]))
    solvers.CvxpyModel(cp.Problem(cp.Minimize(w * cp.sum_squares(x) + x[0]), [x >= 1]))  # DPP


def test_maximise_is_refused():
    x = cp.Variable(2, name="x")
    with pytest.raises(ProblemError, match=r"maximises .*write it as Minimize"):
        solvers.CvxpyModel(cp.Problem(cp.Maximize(-cp.sum_squares(x)), [x >= 1]))


def test_bad_parameter_values_are_refused_naming_the_parameter():
    form = FORMS["friction"]()
    model = solvers.CvxpyModel(form.problem)
    before = model.problem.q.copy()
    with pytest.raises(ProblemError, match=r"Parameter W has shape \(6, 12\); got .*\(6, 11\)"):
        model.update(W=np.zeros((6, 11)))
    bad = np.zeros(6)
    bad[2] = np.nan
    with pytest.raises(ProblemError, match=r"Parameter w_des has a non-finite entry \(nan\) at "
                       r"index \(2,\)") as err:
        model.update(W=np.ones((6, 12)), w_des=bad)
    assert err.value.field == "w_des"
    np.testing.assert_array_equal(model.problem.q, before)  # nothing written
    with pytest.raises(ProblemError, match=r"unknown Parameter 'V'; the model has: W, w_des"):
        model.update(V=np.zeros(3))
    al = solvers.CvxpyModel(FORMS["allocation"]().problem)
    with pytest.raises(ProblemError, match=r"Parameter cost_weight is declared nonneg"):
        al.update(cost_weight=-np.ones(4))


# -- in the loop ----------------------------------------------------------------------------
def float_columns(result) -> dict:
    return {
        k: np.asarray(v, dtype=float)
        for k, v in result.columns.items()
        if np.asarray(v).dtype.kind == "f" and not k.endswith("time")
    }


@pytest.mark.parametrize("backend", ["daqp", "osqp"])
@pytest.mark.parametrize("controller", ["C2", "C3"])
def test_skidsteer_allocation_in_cvxpy_gives_the_same_trajectory(controller, backend):
    import sims

    runs = [
        sims.run("skidsteer-circle", controller=controller, backend=backend, duration=1.0,
                 form=form)
        for form in ("matrix", "cvxpy")
    ]
    assert all(r.status == "ok" for r in runs)
    a, b = (float_columns(r) for r in runs)
    assert a.keys() == b.keys() and "fx" in a
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=1e-6, err_msg=k)
    assert np.abs(a["fx"]).max() > 1.0  # the allocation did carry force


def test_unknown_form_is_refused():
    import sims
    from workbench.errors import ScenarioError

    with pytest.raises(ScenarioError, match="unknown form 'cvx'; valid forms: matrix, cvxpy"):
        sims.run("skidsteer-circle", controller="C3", duration=0.1, form="cvx")


@pytest.mark.parametrize("scenario, duration", [("quadruped-stand", 0.3), ("quadruped-crawl", 0.8)])
def test_quadruped_whole_body_qp_in_cvxpy_gives_the_same_trajectory(scenario, duration):
    """The crawl's swing phase starts at 0.35 s: a new stance is a new compiled form."""
    import sims

    runs = [sims.run(scenario, backend="daqp", duration=duration, form=form)
            for form in ("matrix", "cvxpy")]
    assert all(r.status == "ok" for r in runs)
    a, b = (float_columns(r) for r in runs)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=1e-6, err_msg=k)
