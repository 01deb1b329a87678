"""The compiled residual check equals the plain formulas, dense and sparse, with infinite bounds."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.qp import QP
from solvers.residuals import ResidualCheck


def random_qp(seed: int, sparse: bool) -> QP:
    rng = np.random.default_rng(seed)
    n, mi, me = 6, 5, 2
    M = rng.standard_normal((n, n))
    P = M @ M.T
    G = rng.standard_normal((mi, n))
    h = rng.standard_normal(mi)
    h[rng.random(mi) < 0.3] = np.inf
    A = rng.standard_normal((me, n))
    b = rng.standard_normal(me)
    lb = -rng.random(n)
    ub = rng.random(n)
    lb[rng.random(n) < 0.3] = -np.inf
    ub[rng.random(n) < 0.3] = np.inf
    if sparse:
        P, G, A = sp.csc_matrix(P), sp.csc_matrix(G), sp.csc_matrix(A)
    return QP(qpsolvers.Problem(P, rng.standard_normal(n), G, h, A, b, lb, ub))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), sparse=st.booleans(), point=st.integers(0, 10_000))
def test_compiled_equals_reference(seed, sparse, point):
    qp = random_qp(seed, sparse)
    check = ResidualCheck(qp)
    rng = np.random.default_rng(point)
    x = rng.standard_normal(qp.n)
    y = rng.standard_normal(qp.m)
    z = rng.standard_normal(qp.n)
    fused = check(x, y, z)
    ref = qp.residuals(x, y, z)
    np.testing.assert_allclose(fused[:3], ref, rtol=1e-10, atol=1e-10)
    assert (
        fused.objective == np.float64(qp.objective(x))
        or abs(fused.objective - qp.objective(x)) < 1e-10
    )


@pytest.mark.parametrize("sparse", [False, True])
def test_check_follows_updates(sparse):
    qp = random_qp(1, sparse=sparse)
    check = ResidualCheck(qp)
    rng = np.random.default_rng(2)
    x, y, z = rng.standard_normal(qp.n), rng.standard_normal(qp.m), rng.standard_normal(qp.n)
    before = check(x, y, z)
    h = qp.h.copy()
    h[np.isinf(h)] = 0.5  # which bounds are infinite changes too
    G = qp.G.toarray() * 2.0 if sparse else qp.G * 2.0
    qp.update(q=rng.standard_normal(qp.n), h=h, ub=np.full(qp.n, 2.0),
              G=sp.csc_matrix(G) if sparse else G)
    after = check(x, y, z)
    np.testing.assert_allclose(after[:3], qp.residuals(x, y, z), rtol=1e-10)
    assert after[:3] != before[:3]


@pytest.mark.parametrize("bad", ["x", "y", "z"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_nonfinite_point_gives_nan_residuals(bad, value):
    qp = random_qp(3, sparse=False)
    rng = np.random.default_rng(4)
    point = {"x": rng.standard_normal(qp.n), "y": rng.standard_normal(qp.m),
             "z": rng.standard_normal(qp.n)}
    point[bad][0] = value
    r = ResidualCheck(qp)(point["x"], point["y"], point["z"])
    assert all(np.isnan(v) for v in r)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), sparse=st.booleans())
def test_compiled_scales_equal_reference(seed, sparse):
    qp = random_qp(seed, sparse)
    check = ResidualCheck(qp)
    rng = np.random.default_rng(seed + 1)
    x, y, z = rng.standard_normal(qp.n), rng.standard_normal(qp.m), rng.standard_normal(qp.n)
    check(x, y, z)
    np.testing.assert_allclose(check.scales(), qp.scales(x, y, z), rtol=1e-12)
