"""Preview ZMP control (001, (1), (2), (14)-(17)): gains, tracking, QP = LQ, push recovery, plan."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from formulations.laws.footstep_plan import footstep_plan
from formulations.laws.preview_control import (
    PreviewController,
    augmented_system,
    cart_table,
    gains_from_riccati,
    preview_gains,
)
from formulations.preview_zmp_qp import PreviewZmpQP
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
MODEL = cart_table(zc=0.18, g=9.81, T=0.01)  # 001, Table I
NL = 160
GAINS = preview_gains(MODEL, NL)
SOLE = 0.035  # half of 001's 7 cm sole


def backend_for(problem, name: str = "daqp"):
    b = solvers.get_backend(name, settings="mid")
    b.setup(problem)
    return b


def test_cart_table_matrices_eq17():
    T, zc, g = 0.01, 0.18, 9.81
    x = np.array([0.1, 0.2, 0.3])
    u = 4.0
    xn = MODEL.A @ x + MODEL.B * u
    assert xn[2] == pytest.approx(0.3 + u * T)
    assert xn[1] == pytest.approx(0.2 + 0.3 * T + u * T**2 / 2)
    assert xn[0] == pytest.approx(0.1 + 0.2 * T + 0.3 * T**2 / 2 + u * T**3 / 6)
    assert MODEL.C @ x == pytest.approx(0.1 - zc / g * 0.3)  # (1)


def test_gains_match_an_iterated_riccati_recursion():
    At, Bt = augmented_system(MODEL)
    Q = np.diag([1.0, 0.0, 0.0, 0.0])
    R = 1e-6
    P = np.eye(4)
    for _ in range(200_000):
        PB = P @ Bt
        Pn = Q + At.T @ P @ At - np.outer(At.T @ PB, At.T @ PB) / (R + Bt @ PB)
        if np.max(np.abs(Pn - P)) <= 1e-13 * np.max(np.abs(P)):
            break
        P = Pn
    else:
        pytest.fail("Riccati recursion did not converge")
    ref = gains_from_riccati(At, Bt, Pn, R, NL)
    assert GAINS.Gi == pytest.approx(ref.Gi, rel=1e-6)
    np.testing.assert_allclose(GAINS.Gx, ref.Gx, rtol=1e-6)
    np.testing.assert_allclose(GAINS.Gp, ref.Gp, rtol=1e-5, atol=1e-6 * abs(ref.Gi))
    # the preview gains decay: the far future matters little
    assert abs(GAINS.Gp[-1]) < 1e-4 * abs(GAINS.Gp[0])


def test_zero_steady_state_zmp_error_on_a_step():
    ctl = PreviewController(MODEL, GAINS)
    ref = np.r_[np.zeros(50), np.full(1000, 0.03)]
    x = np.zeros(3)
    for k in range(600):
        p = MODEL.C @ x
        x = MODEL.A @ x + MODEL.B * ctl.control(x, p, ref[k : k + NL + 1])
    assert MODEL.C @ x == pytest.approx(0.03, abs=1e-9)
    assert x[1] == pytest.approx(0.0, abs=1e-8)


def test_qp_first_jerk_equals_lq_law_without_active_constraints():
    """Run the LQ law from rest; at several ticks the long-horizon QP's first jerk agrees."""
    N = 2 * NL
    qp = PreviewZmpQP(MODEL, N)
    b = backend_for(qp.problem)
    ctl = PreviewController(MODEL, GAINS)
    plan = footstep_plan(3)
    ref = np.r_[plan.x_ref, np.full(N + NL, plan.x_ref[-1])]
    x, u_prev = np.zeros(3), 0.0
    checked = 0
    for k in range(200):
        u = ctl.control(x, MODEL.C @ x, ref[k : k + NL + 1])
        if k % 40 == 20:
            window = ref[k + 1 : k + 1 + N].copy()
            window[NL:] = ref[k + NL]  # the LQ law assumes the reference held beyond NL
            b.update(**qp.update(x, u_prev, window, np.full(N, -1.0), np.full(N, 1.0)))
            sol = b.solve()
            assert sol.found
            assert qp.command(sol.x).jerk == pytest.approx(u, rel=1e-5, abs=1e-6)
            checked += 1
        x, u_prev = MODEL.A @ x + MODEL.B * u, u
    assert checked == 5


def test_push_lq_leaves_the_sole_qp_stays_inside():
    v0 = 0.2  # [m/s] CoM velocity after a push, standing on one 7 x 5 cm sole
    steps = 250
    ctl = PreviewController(MODEL, GAINS)
    x = np.array([0.0, v0, 0.0])
    p_lq = []
    for _ in range(steps):
        p = MODEL.C @ x
        p_lq.append(p)
        x = MODEL.A @ x + MODEL.B * ctl.control(x, p, np.zeros(NL + 1))
    assert max(np.abs(p_lq)) > 2 * SOLE  # the LQ law asks for a ZMP off the sole

    for bound, expect_inside in ((SOLE, True), (1.0, False)):
        qp = PreviewZmpQP(MODEL, NL)
        b = backend_for(qp.problem)
        x, u_prev = np.array([0.0, v0, 0.0]), 0.0
        p_qp = []
        for _ in range(steps):
            p_qp.append(MODEL.C @ x)
            b.update(**qp.update(x, u_prev, np.zeros(NL), np.full(NL, -bound), np.full(NL, bound)))
            sol = b.solve()
            assert sol.found
            u_prev = qp.command(sol.x).jerk
            x = MODEL.A @ x + MODEL.B * u_prev
        inside = bool(max(np.abs(p_qp)) <= SOLE + 1e-7)
        assert inside is expect_inside  # the constraint, not the cost, keeps it on the sole
        np.testing.assert_allclose(x, 0.0, atol=1e-5)  # and the CoM is stopped


def test_walking_plan_zmp_stays_in_support_and_tracks():
    plan = footstep_plan(4)
    N = 100
    qp = PreviewZmpQP(MODEL, N)
    b = backend_for(qp.problem)
    x, u_prev = np.zeros(3), 0.0
    err = []
    for k in range(plan.t.shape[0] - 1):
        p = MODEL.C @ x
        assert plan.x_min[k] - 1e-7 <= p <= plan.x_max[k] + 1e-7
        err.append(abs(p - plan.x_ref[k]))
        w = plan.window(k, N)
        b.update(**qp.update(x, u_prev, w.x_ref, w.x_min, w.x_max))
        sol = b.solve()
        assert sol.found
        u_prev = qp.command(sol.x).jerk
        x = MODEL.A @ x + MODEL.B * u_prev
    assert np.mean(err) < 5e-3
    assert MODEL.C @ x == pytest.approx(plan.x_ref[-1], abs=1e-3)


def test_footstep_plan_reference_inside_its_support():
    plan = footstep_plan(5, step_length=0.05, step_width=0.08)
    for ref, lo, hi in ((plan.x_ref, plan.x_min, plan.x_max), (plan.y_ref, plan.y_min, plan.y_max)):
        assert np.all(lo <= ref + 1e-12) and np.all(ref <= hi + 1e-12)
    ss = plan.single_support
    np.testing.assert_allclose((plan.x_max - plan.x_min)[ss], 0.07)
    np.testing.assert_allclose((plan.y_max - plan.y_min)[ss], 0.05)
    np.testing.assert_allclose(plan.footsteps[-2:, 0], 0.25)  # feet together at the end
    assert plan.x_ref[-1] == pytest.approx(0.25) and plan.y_ref[-1] == pytest.approx(0.0)


def test_zmp_variables_give_the_jerk_forms_optimum():
    """``variables="zmp"``: N bounds instead of 2N rows, the same plan (upper bound active)."""
    N = 60
    a, b = PreviewZmpQP(MODEL, N), PreviewZmpQP(MODEL, N, variables="zmp")
    x0, ref = np.array([0.0, 0.15, 0.0]), np.linspace(0.0, 0.02, N)
    lo, hi = np.full(N, -SOLE), np.full(N, 0.01)
    a.update(x0, 0.2, ref, lo, hi)
    assert set(b.update(x0, 0.2, ref, lo, hi)) == {"q", "lb", "ub"}
    assert b.problem.G is None and b.problem.lb.shape == (N,)
    sa, sb = backend_for(a.problem).solve(), backend_for(b.problem).solve()
    assert sa.found and sb.found
    ca, cb = a.command(sa.x), b.command(sb.x)
    assert b.first_jerk(sb.x) == pytest.approx(ca.jerk, rel=1e-8) == cb.jerk
    np.testing.assert_allclose(cb.zmp, ca.zmp, atol=1e-9)
    np.testing.assert_allclose(cb.states, ca.states, rtol=1e-8, atol=1e-10)
    assert np.max(cb.zmp) == pytest.approx(0.01, abs=1e-9)
    # the same cost of the same jerks: W = s Zu U
    W = b._row_scale * (b._Zu @ sa.x)
    np.testing.assert_allclose(b.jerks(W), sa.x, rtol=1e-9, atol=1e-12)
    cost = [0.5 * x @ f.problem.P @ x + f.problem.q @ x for f, x in ((a, sa.x), (b, W))]
    assert cost[1] == pytest.approx(cost[0], rel=1e-9)


@pytest.mark.parametrize("variables", ["jerk", "zmp"])
def test_terminal_cost_adds_its_square_to_the_objective(variables):
    """terminal=(w, e): the QP's objective grows by cs w/2 (e' x(k+N) - p_ref(k+N))^2 for
    every plan, up to a constant."""
    N, w, e = 30, 50.0, np.array([1.0, 0.3, 0.0])
    plain = PreviewZmpQP(MODEL, N, variables=variables)
    term = PreviewZmpQP(MODEL, N, variables=variables, terminal=(w, e))
    rng = np.random.default_rng(3)
    x0, ref = rng.normal(size=3) * 0.05, rng.normal(size=N) * 0.02
    for qp in (plain, term):
        qp.update(x0, 0.1, ref, np.full(N, -1.0), np.full(N, 1.0))
    gaps = []
    for _ in range(4):
        U = rng.normal(size=N)
        x = U if variables == "jerk" else term._row_scale * (term._Zu @ U)
        obj = [0.5 * x @ qp.problem.P @ x + qp.problem.q @ x for qp in (plain, term)]
        xN = (term._Sx @ x0 + term._Su @ U)[-3:]
        gaps.append(obj[1] - obj[0] - 0.5 * term.cost_scale * w * (e @ xN - ref[-1]) ** 2)
    np.testing.assert_allclose(gaps, gaps[0], rtol=1e-9, atol=1e-12)
    with pytest.raises(ProblemError, match="terminal's e has shape"):
        PreviewZmpQP(MODEL, N, terminal=(w, np.ones(2)))


@pytest.mark.parametrize("variables", ["jerk", "zmp"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_cvxpy_form_reaches_the_same_optimum(backend, variables):
    N = 40
    qp = PreviewZmpQP(MODEL, N, variables=variables)
    x0 = np.array([0.0, 0.15, 0.0])
    ref = np.linspace(0.0, 0.02, N)
    qp.update(x0, 0.0, ref, np.full(N, -SOLE), np.full(N, 0.01))  # upper bound active
    form = qp.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    sol = backend_for(qp.problem, backend).solve()
    assert sol.found, sol.status
    np.testing.assert_allclose(qp.command(sol.x).zmp, qp.command(form.x.value).zmp, atol=1e-5)
    assert np.max(qp.command(sol.x).zmp) == pytest.approx(0.01, abs=1e-5)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match="variables = .zmps.; valid: jerk, zmp, auto"):
        PreviewZmpQP(MODEL, 10, variables="zmps")
    qp = PreviewZmpQP(MODEL, 10)
    with pytest.raises(ProblemError, match=r"p_ref has shape \(9,\); expected \(10,\)"):
        qp.update(np.zeros(3), 0.0, np.zeros(9), np.zeros(10), np.ones(10))
    with pytest.raises(ProblemError, match=r"p_min\[0\] = 1.0 > p_max\[0\] = 0.0"):
        qp.update(np.zeros(3), 0.0, np.zeros(10), np.ones(10), np.zeros(10))
    with pytest.raises(ProblemError, match="double_support = 0.7 >= step_duration = 0.6"):
        footstep_plan(2, double_support=0.7)
    ctl = PreviewController(MODEL, GAINS)
    with pytest.raises(ProblemError, match=r"expected \(161,\) = p_ref\(k..k\+NL\)"):
        ctl.control(np.zeros(3), 0.0, np.zeros(NL))


def test_q_by_recursion_equals_the_condensed_product():
    # update applies Zu' by a backward recursion on the model; check it against the matrix
    N = 60
    qp = PreviewZmpQP(cart_table(), N)
    rng = np.random.default_rng(4)
    x, u = rng.normal(size=3) * 0.05, 0.3
    ref, lo = rng.normal(size=N) * 0.05, np.full(N, -0.1)
    qp.update(x, u, ref, lo, np.full(N, 0.1))
    p_free = qp._Z @ x
    q = qp.cost_scale * qp.Qe * qp._Zu.T @ (p_free - ref) - qp._RD0 * u
    np.testing.assert_allclose(qp.problem.q, q, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(qp.problem.h[N:], (p_free - lo) * qp._row_scale, rtol=1e-14)
    b = PreviewZmpQP(cart_table(), N)
    b.update(x.tolist(), u, ref.tolist(), lo.tolist(), [0.1] * N)
    np.testing.assert_array_equal(b.problem.q, qp.problem.q)
