"""The fused residual check equals the plain formulas, dense and sparse, with infinite bounds."""

from __future__ import annotations

import numpy as np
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
def test_fused_equals_reference(seed, sparse, point):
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


def test_refresh_follows_updates():
    qp = random_qp(1, sparse=False)
    check = ResidualCheck(qp)
    rng = np.random.default_rng(2)
    x, y, z = rng.standard_normal(qp.n), rng.standard_normal(qp.m), rng.standard_normal(qp.n)
    h = qp.h.copy()
    h[np.isinf(h)] = 0.5  # finite pattern changes: the check rebuilds
    changed = qp.update(q=rng.standard_normal(qp.n), h=h, ub=np.full(qp.n, 2.0))
    check.refresh(changed)
    np.testing.assert_allclose(check(x, y, z)[:3], qp.residuals(x, y, z), rtol=1e-10)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), sparse=st.booleans())
def test_fused_scales_equal_reference(seed, sparse):
    qp = random_qp(seed, sparse)
    check = ResidualCheck(qp)
    rng = np.random.default_rng(seed + 1)
    x, y, z = rng.standard_normal(qp.n), rng.standard_normal(qp.m), rng.standard_normal(qp.n)
    check(x, y, z)
    np.testing.assert_allclose(check.scales(x, z), qp.scales(x, y, z), rtol=1e-12)
