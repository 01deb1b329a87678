"""Robust terms (000), ARC with projection (003 (15)-(16), (25)-(33)), robust CLF-QP."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import found_or_honest_miss
from hypothesis import given, settings
from hypothesis import strategies as st

import solvers
from formulations.laws.adaptive_robust import AdaptiveRobustControl, projection
from formulations.laws.robust_terms import (
    RobustTrackingLaw,
    boundary_layer_terms,
    discontinuous_terms,
    disturbance_bound,
    uncertainty_basis,
)
from formulations.robust_clf_qp import RobustClfQP
from workbench.errors import ProblemError

BACKENDS = solvers.installed_backends()
N_J = 2
LAMBDA = np.array([4.0, 6.0])
K_R = np.array([20.0, 15.0])
K0 = np.array([1.0, 0.3, 4.0, 0.8, 0.2, 3.0])  # per joint (inertia, viscous, gravity)
RHO = 0.5
W = np.array([0.5, 0.2, 0.1])

seeds = st.integers(0, 2**32 - 1)


class DecoupledArm:
    """m_i qdd_i + c_i qd_i + g_i sin q_i = tau_i + tau_d,i: linear in K = (m, c, g) per joint."""

    def __init__(self, K: np.ndarray) -> None:
        self.m, self.c, self.g = K[0::3], K[1::3], K[2::3]

    @staticmethod
    def regressor(q, qd, nu, nu_dot) -> np.ndarray:
        """Y of (6): M nu_dot + F(q, qd) = Y K."""
        Y = np.zeros((N_J, 3 * N_J))
        for i in range(N_J):
            Y[i, 3 * i : 3 * i + 3] = (nu_dot[i], qd[i], np.sin(q[i]))
        return Y

    def accel(self, q, qd, tau, tau_d) -> np.ndarray:
        return (tau + tau_d - self.c * qd - self.g * np.sin(q)) / self.m


def scenario(seed: int):
    """True parameters and disturbance inside the bounds (2)-(4), and a random state."""
    rng = np.random.default_rng(seed)
    dK = rng.normal(size=6)
    K = K0 + dK / np.linalg.norm(dK) * RHO * rng.uniform(0, 1)
    K[0::3] = np.maximum(K[0::3], 0.2)  # keep inertias positive (still within rho)
    q, qd = rng.uniform(-2, 2, N_J), rng.uniform(-3, 3, N_J)
    qdes, qd_des, qdd_des = (
        rng.uniform(-2, 2, N_J),
        rng.uniform(-3, 3, N_J),
        rng.uniform(-5, 5, N_J),
    )
    scale = 10.0 ** rng.uniform(-3, 0)  # errors from tiny to large
    q = qdes - scale * (qdes - q)
    qd = qd_des - scale * (qd_des - qd)
    wQ = float(W @ uncertainty_basis(q, qd))
    d = rng.normal(size=N_J)
    tau_d = d / np.linalg.norm(d) * wQ * rng.uniform(0, 1)
    return K, q, qd, qdes, qd_des, qdd_des, tau_d


def true_vdot(law_Lambda, K_V, arm, q, qd, qdes, qd_des, qdd_des, tau, tau_d):
    """dV/dt of (12) along the plant, V = r'Mr/2 + e' Lambda K e (M constant here)."""
    e, e_dot = qdes - q, qd_des - qd
    r = e_dot + law_Lambda * e
    qdd = arm.accel(q, qd, tau, tau_d)
    r_dot = (qdd_des - qdd) + law_Lambda * e_dot
    return float(r @ (arm.m * r_dot) + 2.0 * e @ (law_Lambda * K_V * e_dot)), e, e_dot


@settings(max_examples=25, deadline=None)
@given(seed=seeds, eps=st.floats(0.01, 1.0), delta=st.floats(0.01, 1.0))
def test_boundary_layer_law_decreases_v_outside_bound_29(seed, eps, delta):
    K, q, qd, qdes, qd_des, qdd_des, tau_d = scenario(seed)
    arm = DecoupledArm(K)
    law = RobustTrackingLaw(LAMBDA, K_R, K0, RHO, W, eps=eps, delta=delta)
    e, e_dot = qdes - q, qd_des - qd
    nu, nu_dot = qd_des + LAMBDA * e, qdd_des + LAMBDA * e_dot
    Y = arm.regressor(q, qd, nu, nu_dot)
    tau = law.torque(Y, e, e_dot, q, qd)
    vdot, e, e_dot = true_vdot(LAMBDA, K_R, arm, q, qd, qdes, qd_des, qdd_des, tau, tau_d)
    V1 = e @ (LAMBDA * K_R * LAMBDA * e) + e_dot @ (K_R * e_dot)
    wQ = float(W @ uncertainty_basis(q, qd))
    assert vdot <= -V1 + (delta * wQ + RHO * eps) / 4 + 1e-9  # (26)
    if np.linalg.norm(np.r_[e, e_dot]) > law.ultimate_bound(q, qd):
        assert vdot < 0  # (29)


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_discontinuous_law_gives_vdot_below_minus_v1(seed):
    K, q, qd, qdes, qd_des, qdd_des, tau_d = scenario(seed)
    arm = DecoupledArm(K)
    law = RobustTrackingLaw(LAMBDA, K_R, K0, RHO, W)
    e, e_dot = qdes - q, qd_des - qd
    Y = arm.regressor(q, qd, qd_des + LAMBDA * e, qdd_des + LAMBDA * e_dot)
    vdot, e, e_dot = true_vdot(
        LAMBDA, K_R, arm, q, qd, qdes, qd_des, qdd_des, law.torque(Y, e, e_dot, q, qd), tau_d
    )
    V1 = e @ (LAMBDA * K_R * LAMBDA * e) + e_dot @ (K_R * e_dot)
    assert vdot <= -V1 + 1e-9  # (20)
    assert law.ultimate_bound(q, qd) == 0.0


def test_boundary_layer_terms_are_continuous_at_the_layer():
    Y = np.array([[1.0, 0.5], [0.2, 2.0]])
    r = np.array([0.3, -0.1])
    eps = float(np.linalg.norm(Y.T @ r))
    delta = float(np.linalg.norm(r))
    a = boundary_layer_terms(Y, r, 2.0, 3.0, eps, delta)
    b = boundary_layer_terms(Y, r, 2.0, 3.0, eps * (1 + 1e-9), delta * (1 + 1e-9))
    np.testing.assert_allclose(a.u_rho, b.u_rho, rtol=1e-8)
    np.testing.assert_allclose(a.u_d, b.u_d, rtol=1e-8)
    np.testing.assert_allclose(a.u_d, 3.0 * r / delta)


@given(seeds, st.floats(1e-3, 10.0), st.floats(1e-3, 10.0))
@settings(max_examples=30, deadline=None)
def test_compiled_terms_are_10_11_and_24_25(seed, eps, delta):
    """The compiled terms against (10)-(11) and (24)-(25) written in numpy, a quadruped's
    regressor shape (12 joints, 130 parameters), and w'Q of (3)-(4)."""
    rng = np.random.default_rng(seed)
    Y, r = rng.normal(size=(12, 130)), rng.normal(scale=0.1, size=12)
    q, qd, w = rng.normal(size=12), rng.normal(size=12), rng.uniform(0.0, 1.0, 3)
    wQ = disturbance_bound(w, q, qd)
    assert wQ == pytest.approx(w @ uncertainty_basis(q, qd), rel=1e-12)
    Ytr = Y.T @ r
    d = discontinuous_terms(Y, r, RHO, wQ)
    np.testing.assert_allclose(d.u_rho, RHO * Y @ Ytr / np.linalg.norm(Ytr), rtol=1e-10)
    np.testing.assert_allclose(d.u_d, wQ * r / np.linalg.norm(r), rtol=1e-10)
    b = boundary_layer_terms(Y, r, RHO, wQ, eps, delta)
    np.testing.assert_allclose(b.u_rho, RHO * Y @ Ytr / max(np.linalg.norm(Ytr), eps),
                               rtol=1e-10)
    np.testing.assert_allclose(b.u_d, wQ * r / max(np.linalg.norm(r), delta), rtol=1e-10)
    zero = discontinuous_terms(Y, np.zeros(12), RHO, wQ)  # (10)-(11) at r = 0: no term
    assert not zero.u_rho.any() and not zero.u_d.any()


P_ARC = 8
THETA_MIN = np.array([-1.0, -1.0, 80.0, 3.0, -5.0, -5.0, -2.0, -2.0])
THETA_MAX = np.array([1.0, 1.0, 160.0, 8.0, 5.0, 5.0, 2.0, 2.0])
DELTA_D = np.array([2.0, 1.0])


def make_arc(**kw) -> AdaptiveRobustControl:
    return AdaptiveRobustControl(
        np.array([5.0, 5.0]), np.diag([5.6, 5.6]), np.full(P_ARC, 50.0), THETA_MIN, THETA_MAX,
        DELTA_D, kw.pop("eps", 0.1), **kw,
    )


@settings(max_examples=25, deadline=None)
@given(seed=seeds, eps=st.floats(1e-3, 1.0))
def test_arc_lyapunov_decreases_outside_eps_ball(seed, eps):
    """(29), (31)-(33): dV/dt = s'(u_t + Psi theta + Delta) <= -s'Ks + eps."""
    rng = np.random.default_rng(seed)
    arc = make_arc(eps=eps, theta0=rng.uniform(THETA_MIN, THETA_MAX))
    theta = rng.uniform(THETA_MIN, THETA_MAX)
    Psi = rng.normal(scale=rng.uniform(0.01, 3.0), size=(2, P_ARC))
    Delta = rng.uniform(-1, 1, 2) * DELTA_D
    e, e_dot = rng.normal(scale=10.0 ** rng.uniform(-3, 0), size=(2, 2))
    out = arc.control(e, e_dot, Psi)
    vdot = float(out.s @ (out.u_t + Psi @ theta + Delta))
    assert vdot <= -out.s @ arc.K @ out.s + eps + 1e-9
    if 5.6 * out.s @ out.s > eps:
        assert vdot < 0


@settings(max_examples=25, deadline=None)
@given(seed=seeds, dt=st.floats(1e-3, 0.5))
def test_projection_keeps_estimates_inside_bounds(seed, dt):
    rng = np.random.default_rng(seed)
    arc = make_arc(theta0=rng.uniform(THETA_MIN, THETA_MAX))
    for _ in range(50):
        Psi = rng.normal(scale=5.0, size=(2, P_ARC))
        s = rng.normal(scale=2.0, size=2)
        th = arc.adapt(Psi, s, dt)
        assert np.all(th >= THETA_MIN) and np.all(th <= THETA_MAX)


def test_projection_eq16_cases():
    th = np.array([1.0, -1.0, 0.0])
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    np.testing.assert_array_equal(
        projection(th, np.array([2.0, -3.0, 4.0]), lo, hi), [0.0, 0.0, 4.0]
    )
    np.testing.assert_array_equal(
        projection(th, np.array([-2.0, 3.0, -4.0]), lo, hi), [-2.0, 3.0, -4.0]
    )


def clf_qp(**kw) -> RobustClfQP:
    return RobustClfQP(LAMBDA, K_R, K0, RHO, W, np.full(N_J, -kw.get("tau", 200.0)),
                       np.full(N_J, kw.get("tau", 200.0)), decay=2.0)


def solve(problem, backend: str = "daqp"):
    b = solvers.get_backend(backend, settings="mid")
    b.setup(problem)
    sol = b.solve()
    assert sol.found, (backend, sol.status)
    return sol


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_clf_qp_torque_decreases_v_for_every_uncertainty_in_bounds(seed):
    K, q, qd, qdes, qd_des, qdd_des, tau_d = scenario(seed)
    arm = DecoupledArm(K)
    e, e_dot = qdes - q, qd_des - qd
    Y = DecoupledArm.regressor(q, qd, qd_des + LAMBDA * e, qdd_des + LAMBDA * e_dot)
    M0 = np.diag(K0[0::3])  # the QP knows the nominal inertia only
    qp = clf_qp()
    qp.update(np.zeros(N_J), e, e_dot, M0, Y, q, qd)  # nominal: zero torque
    cmd = qp.command(solve(qp.problem).x)
    assert cmd.slack == pytest.approx(0.0, abs=1e-6)  # 200 N m is plenty here
    vdot, _, _ = true_vdot(LAMBDA, K_R, arm, q, qd, qdes, qd_des, qdd_des, cmd.tau, tau_d)
    V_true = 0.5 * (e_dot + LAMBDA * e) @ (arm.m * (e_dot + LAMBDA * e)) + e @ (LAMBDA * K_R * e)
    # worst case over the bounds is an upper bound of the true rate
    assert vdot <= cmd.worst_case_rate + 1e-7
    assert cmd.worst_case_rate <= -2.0 * cmd.V + 1e-6
    assert vdot <= -2.0 * cmd.V + 1e-6
    assert V_true >= 0


def test_clf_qp_leaves_a_satisfying_nominal_unchanged_and_reports_slack():
    K, q, qd, qdes, qd_des, qdd_des, _ = scenario(11)
    e, e_dot = qdes - q, qd_des - qd
    Y = DecoupledArm.regressor(q, qd, qd_des + LAMBDA * e, qdd_des + LAMBDA * e_dot)
    M0 = np.diag(K0[0::3])
    qp = clf_qp()
    qp.update(np.zeros(N_J), e, e_dot, M0, Y, q, qd)
    good = qp.command(solve(qp.problem).x).tau + 0.5 * np.sign(e_dot + LAMBDA * e)  # stricter
    qp.update(good, e, e_dot, M0, Y, q, qd)
    cmd = qp.command(solve(qp.problem).x)
    np.testing.assert_allclose(cmd.tau, good, atol=1e-6)
    tight = clf_qp(tau=0.01)
    tight.update(np.zeros(N_J), e, e_dot, M0, Y, q, qd)
    cmd = tight.command(solve(tight.problem).x)
    assert cmd.slack > 0 and np.all(np.abs(cmd.tau) <= 0.01 + 1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_clf_qp_cvxpy_form_reaches_the_same_optimum(backend):
    K, q, qd, qdes, qd_des, qdd_des, _ = scenario(5)
    e, e_dot = qdes - q, qd_des - qd
    Y = DecoupledArm.regressor(q, qd, qd_des + LAMBDA * e, qdd_des + LAMBDA * e_dot)
    qp = clf_qp(tau=5.0)
    qp.update(np.array([1.0, -2.0]), e, e_dot, np.diag(K0[0::3]), Y, q, qd)
    form = qp.cvxpy_form()
    form.problem.solve(solver="CLARABEL")
    b = solvers.get_backend(backend, settings="mid")
    b.setup(qp.problem)
    sol = b.solve()
    if found_or_honest_miss(sol, backend):
        np.testing.assert_allclose(sol.x, form.x.value, atol=1e-4, rtol=1e-5)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ProblemError, match="give both eps and delta"):
        RobustTrackingLaw(LAMBDA, K_R, K0, RHO, W, eps=0.1)
    with pytest.raises(ProblemError, match=r"theta_min must be <= theta_max \(13\)"):
        AdaptiveRobustControl(
            np.ones(2), np.eye(2), np.ones(2), np.ones(2), np.zeros(2), np.ones(2), 0.1
        )
    with pytest.raises(ProblemError, match=r"K must be symmetric positive definite \(32\)"):
        AdaptiveRobustControl(
            np.ones(2), -np.eye(2), np.ones(2), np.zeros(2), np.ones(2), np.ones(2), 0.1
        )
