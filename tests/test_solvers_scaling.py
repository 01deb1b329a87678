"""Badly scaled problems of issue 14 through every backend: the right answer or an honest
``found=False``, never a wrong ``found`` or certificate; and the equilibration
(:mod:`solvers.scaling`) itself: its answers map back exactly, updates follow it, and a
well-scaled problem is left alone."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from qpsolvers.problems import get_qpsut01, get_sparse_least_squares

import solvers
from solvers.qp import QP
from solvers.scaling import Equilibration
from solvers.solution import Status

BACKENDS = solvers.installed_backends() + solvers.qpsolvers_backends()
BASE, BASE_SOL = get_qpsut01()  # optimum (0.4, -0.4, 1.0)


def columns_scaled(p: qpsolvers.Problem, d: np.ndarray) -> qpsolvers.Problem:
    """The problem in ``x_s = x / d``: the same QP with its columns multiplied by ``d``."""
    D = np.diag(d)
    return qpsolvers.Problem(D @ p.P @ D, d * p.q, p.G @ D, p.h, p.A @ D, p.b, p.lb / d, p.ub / d)


def least_squares() -> tuple[qpsolvers.Problem, np.ndarray]:
    """qpsolvers' sparse least squares (n = 150) and its optimum (DAQP at high, dense)."""
    R, s, G, h, A, b, lb, ub = get_sparse_least_squares(150)
    P = sp.csc_matrix(R.T @ R)
    dense = qpsolvers.Problem(P.toarray(), -R.T @ s, G.toarray(), h, A.toarray(), b, lb, ub)
    ref = solvers.solve(dense, "daqp", "high")
    assert ref.found
    return qpsolvers.Problem(P, -R.T @ s, G, h, A, b, lb, ub), ref.x


def cases() -> dict[str, tuple[qpsolvers.Problem, np.ndarray]]:
    p, x = BASE, BASE_SOL.x
    d = np.array([1.0, 1.0, 1e8])
    small_q = qpsolvers.Problem(p.P, 1e-8 * p.q, p.G, p.h, p.A, p.b, p.lb, p.ub)
    # a diagonal QP with curvatures 1e4 .. 1e-8 and a unique optimum at ones, inside its box
    # and a slack sum row
    dg = np.array([1e4, 1.0, 1e-4, 1e-8])
    return {
        # issue 14: OSQP found with x 0.73 off; daqp, proxqp(_sparse) INFEASIBLE
        "third_variable_1e8": (columns_scaled(p, d), x / d),
        "third_variable_1e-8": (columns_scaled(p, 1.0 / d), x * d),
        # issue 14: quadprog INFEASIBLE on both
        "P_and_q_1e8": (
            qpsolvers.Problem(1e8 * p.P, 1e8 * p.q, p.G, p.h, p.A, p.b, p.lb, p.ub),
            x,
        ),
        "P_1e8": (
            qpsolvers.Problem(1e8 * p.P, p.q, p.G, p.h, p.A, p.b, p.lb, p.ub),
            solvers.solve(small_q, "daqp", "high").x,  # the same QP divided by 1e8
        ),
        # issue 14: osqp, clarabel, piqp, scs, cvxpy found with x 0.03 to 0.95 off
        "diagonal": (
            qpsolvers.Problem(
                np.diag(dg),
                -dg,
                np.ones((1, 4)),
                np.array([10.0]),
                lb=-2 * np.ones(4),
                ub=2 * np.ones(4),
            ),
            np.ones(4),
        ),
        # issue 14: clarabel found 2.5e-4 off
        "least_squares": least_squares(),
    }


CASES = cases()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", list(CASES))
def test_scaled_case_right_or_not_found(backend, case):
    problem, x_opt = CASES[case]
    sol = solvers.solve(problem, backend, "mid")
    assert sol.status not in (Status.INFEASIBLE, Status.UNBOUNDED), sol.status
    if sol.found:
        err = np.abs(sol.x - x_opt).max()
        assert err <= 1e-4 * max(1.0, np.abs(x_opt).max()), (sol.x, x_opt)


@pytest.mark.parametrize("backend", ["daqp", "quadprog", "osqp", "proxqp", "scs"])
@pytest.mark.parametrize("case", ["third_variable_1e8", "P_and_q_1e8", "P_1e8", "diagonal"])
def test_equilibration_lets_backends_solve(backend, case):
    """Measured on these, equilibrated: found and right (unscaled: daqp MAX_ITERATIONS,
    quadprog NUMERICAL_ERROR, every backend INACCURATE on the diagonal QP)."""
    problem, x_opt = CASES[case]
    b = solvers.get_backend(backend, "mid")
    b.setup(problem)
    assert b.scaling is not None
    sol = b.solve()
    assert sol.found, sol.status
    assert np.abs(sol.x - x_opt).max() <= 1e-4 * max(1.0, np.abs(x_opt).max())


@pytest.mark.parametrize("sparse", [False, True])
def test_scaled_answer_maps_back(sparse):
    """DAQP's answer to the equilibrated problem (unit diagonal of P), unscaled, is the
    original's optimum and stationary on the original data to 1e-9."""
    p, x_opt = CASES["third_variable_1e8"]
    if sparse:
        p = qpsolvers.Problem(
            sp.csc_matrix(p.P), p.q, sp.csc_matrix(p.G), p.h, sp.csc_matrix(p.A), p.b, p.lb, p.ub
        )
    qp = QP(p)
    eq = Equilibration.of(qp)
    assert eq is not None
    assert np.allclose(eq.scaled.dense("P").diagonal(), 1.0)
    s = eq.scaled
    dense = qpsolvers.Problem(s.dense("P"), s.q, s.dense("G"), s.h, s.dense("A"), s.b, s.lb, s.ub)
    ref = solvers.solve(dense, "daqp", "high", equilibrate=False)
    assert ref.found
    x, duals, z_box = eq.unscale(ref.x, ref.duals, ref.z_box)
    assert np.allclose(x, x_opt, rtol=1e-9, atol=1e-15)
    r = qp.P @ x + qp.q + qp.C.T @ duals + z_box
    assert np.all(np.abs(r) <= 1e-9 * np.abs(qp.dense("P")).max(axis=1))


def test_updates_are_scaled():
    """A new q through update on an equilibrated workspace: the same answer as set up fresh."""
    p, _ = CASES["P_and_q_1e8"]
    b = solvers.get_backend("daqp", "mid")
    b.setup(p)
    assert b.scaling is not None and b._work_qp() is b.scaling.scaled
    assert b._require_qp() is b.qp  # what users of the backend (the recorder) see
    q2 = 1e8 * np.array([1.0, -2.0, 0.5])
    b.update(q=q2)
    sol = b.solve()
    fresh = solvers.solve(
        qpsolvers.Problem(p.P, q2, p.G, p.h, p.A, p.b, p.lb, p.ub), "daqp", "high"
    )
    assert sol.found and fresh.found
    assert np.allclose(sol.x, fresh.x, atol=1e-6)


@pytest.mark.parametrize("field", ["P", "q", "G", "h", "A", "b", "lb", "ub"])
def test_update_scaled_in_place_equals_a_fresh_scaling(field):
    """Each field's update, scaled in place (dense: one compiled pass), gives bit for bit the
    scaled copy that the same factors give the updated problem from scratch, and leaves the
    other fields' scaled numbers as they were."""
    p, _ = CASES["third_variable_1e8"]
    qp = QP(p)
    eq = Equilibration.of(qp)
    assert eq is not None and not qp.sparse
    before = {k: np.copy(getattr(eq.scaled, k)) for k in ("P", "C", "V")}
    rng = np.random.default_rng(7)
    cur = getattr(qp, field)
    new = cur * (1.0 + 0.1 * rng.random(cur.shape))
    if field == "P":
        new = 0.5 * (new + new.T)
    if field in ("lb", "ub"):  # keep lb <= ub: widen the bound
        new = cur - np.abs(cur) * 0.1 if field == "lb" else cur + np.abs(cur) * 0.1
    qp.update(**{field: new})
    eq.refresh((field,))
    fresh = Equilibration(qp, eq.D, eq.E).scaled
    for k in ("P", "C", "V"):
        assert np.array_equal(getattr(eq.scaled, k), getattr(fresh, k))
    changed = {"P": "P", "G": "C", "A": "C"}.get(field, "V")
    for k in {"P", "C", "V"} - {changed}:
        assert np.array_equal(getattr(eq.scaled, k), before[k])
    assert not np.array_equal(getattr(eq.scaled, changed), before[changed])


def test_well_scaled_problems_are_left_alone():
    """The fuzz's force QPs and QPSUT01 go to the backend as they are."""
    from solvers.fuzz import force_instance

    rng = np.random.default_rng(3)
    for k in range(10):
        form = force_instance(rng, 2 + k % 5, False)
        assert Equilibration.of(QP(form.problem)) is None
    assert Equilibration.of(QP(BASE)) is None


@pytest.mark.parametrize("case", ["third_variable_1e8", "P_and_q_1e8", "diagonal"])
def test_compiled_spread_equals_factors(case):
    """The compiled test of set-up (dense, every column curved) gives the factors' spread."""
    from solvers import kernels
    from solvers.scaling import factors, spread

    for qp in (QP(CASES[case][0]), QP(BASE)):
        assert kernels.jacobi_spread(qp.P, qp.C) == pytest.approx(spread(*factors(qp)), rel=1e-12)
