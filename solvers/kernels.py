"""Compiled kernels of the per-tick checks: validation of new numbers and the residuals.

On a control-loop QP (12 to 60 variables) each numpy call costs about a microsecond
whatever its size, so the checks written as numpy expressions cost more than DAQP's
whole solve. These loops, compiled once by numba (``cache=True``: later processes load
them from ``__pycache__``), do each check in one call and one pass over the data.

The residuals follow :meth:`solvers.qp.QP.residuals`, the plain statement that the tests
hold them to: stationarity ``Px + q + C'y + z = 0`` with sign conditions on multipliers
of infinite bounds, the largest violation of ``l <= Cx <= u`` and ``lb <= x <= ub``,
and qpsolvers' duality gap.

Stationarity is judged in the Jacobi-scaled problem (:func:`curvature_weights`): a variable
of small curvature ``P_ii`` counts its error as ``sqrt(max P_jj / P_ii)`` times larger
(at most ``WEIGHT_MAX``), the error of the same point in variables of equal curvature, so a
nearly flat direction of a badly scaled P cannot hide an x far from the optimum.
"""

from __future__ import annotations

import numba
import numpy as np

INF = np.inf
WEIGHT_MAX = 1e3
"""The largest factor a variable's stationarity error is weighted by."""
SMALL = 4096
"""Entries of ``[P; C]`` up to which the residuals' products are plain loops, not BLAS."""

# -- validation -----------------------------------------------------------------------


@numba.njit(cache=True)
def first_bad(a: np.ndarray, allowed: float) -> int:
    """Flat index of the first NaN, or infinity other than ``allowed`` (0: none allowed,
    ``inf`` or ``-inf``: a missing upper or lower bound), of ``a``; or -1."""
    flat = a.ravel()
    for i in range(flat.size):
        x = flat[i]
        if x != x or (not abs(x) < INF and x != allowed):
            return i
    return -1


@numba.njit(cache=True)
def first_greater(lo: np.ndarray, hi: np.ndarray) -> int:
    """Index of the first ``lo[i] > hi[i]``, or -1."""
    for i in range(lo.size):
        if lo[i] > hi[i]:
            return i
    return -1


# -- residuals -------------------------------------------------------------------------


@numba.njit(cache=True)
def curvature_weights(pdiag: np.ndarray) -> None:
    """``pdiag`` (P's diagonal) overwritten by the stationarity weights
    ``min(sqrt(max_j P_jj / P_ii), WEIGHT_MAX)``, 1 where ``P_ii <= 0`` (no curvature)."""
    pmax = 0.0
    for i in range(pdiag.size):
        pmax = max(pmax, pdiag[i])
    for i in range(pdiag.size):
        d = pdiag[i]
        pdiag[i] = min(np.sqrt(pmax / d), WEIGHT_MAX) if d > 0.0 else 1.0


@numba.njit(cache=True)
def jacobi_spread(P: np.ndarray, C: np.ndarray) -> float:
    """The spread (largest over smallest) of the equilibration factors of a dense QP,
    ``D = 1/sqrt(P_jj)`` and ``E_k = 1/|(C D)_k|_inf`` (zero rows: 1); -1 where a column has
    no curvature (its factor needs the Ruiz iterations of :mod:`solvers.scaling`)."""
    n, m = P.shape[0], C.shape[0]
    D = np.empty(n)
    lo, hi = np.inf, 0.0
    for j in range(n):
        if not P[j, j] > 0.0:
            return -1.0
        D[j] = 1.0 / np.sqrt(P[j, j])
        lo, hi = min(lo, D[j]), max(hi, D[j])
    for k in range(m):
        r = 0.0
        for j in range(n):
            r = max(r, abs(C[k, j]) * D[j])
        e = 1.0 / r if r > 0.0 else 1.0
        lo, hi = min(lo, e), max(hi, e)
    return hi / lo


@numba.njit(cache=True)
def _finish(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    Px: np.ndarray,
    Cx: np.ndarray,
    stat: np.ndarray,
    w: np.ndarray,
    V: np.ndarray,
    has_bounds: bool,
    out: np.ndarray,
) -> None:
    """Residuals and their magnitudes from ``Px``, ``Cx`` and ``stat = Px + C'y``.

    ``V = [q, ub, u, lb, l]`` (the QP's vector buffer); ``w`` the stationarity weights
    (:func:`curvature_weights`). Writes into ``out``: primal, dual, gap, objective, then
    the primal, dual and gap magnitudes.
    """
    n = x.size
    m = y.size
    q = V[:n]
    ub = V[n : 2 * n]
    u = V[2 * n : 2 * n + m]
    lb = V[2 * n + m : 3 * n + m]
    lo = V[3 * n + m :]
    primal = 0.0
    dual = 0.0
    s_primal = 0.0
    s_dual = 0.0
    support = 0.0
    probe = 0.0  # NaN if the point holds a NaN or an infinity
    for k in range(m):
        probe += y[k] * 0.0
        c = Cx[k]
        if abs(c) > s_primal:
            s_primal = abs(c)
        uk, lk, yk = u[k], lo[k], y[k]
        if uk < INF:
            primal = max(primal, c - uk)
            s_primal = max(s_primal, abs(uk))
            support += yk * uk
        elif yk > dual:  # a multiplier pushing against an infinite bound
            dual = yk
        if lk > -INF:
            primal = max(primal, lk - c)
            s_primal = max(s_primal, abs(lk))
            if not uk < INF:
                support += yk * lk
        elif -yk > dual:
            dual = -yk
    xPx = 0.0
    qx = 0.0
    for i in range(n):
        xi, zi = x[i], z[i]
        probe += (xi + zi) * 0.0
        xPx += xi * Px[i]
        qx += q[i] * xi
        s_dual = max(s_dual, abs(Px[i]), abs(q[i]), abs(stat[i] - Px[i]))
        r = stat[i] + q[i]
        if has_bounds:
            r += zi
            s_dual = max(s_dual, abs(zi))
            s_primal = max(s_primal, abs(xi))
            ui, li = ub[i], lb[i]
            if ui < INF:
                primal = max(primal, xi - ui)
                support += (zi if zi > 0.0 or not li > -INF else 0.0) * ui
            elif zi > dual:
                dual = zi
            if li > -INF:
                primal = max(primal, li - xi)
                support += (zi if zi < 0.0 or not ui < INF else 0.0) * li
            elif -zi > dual:
                dual = -zi
        dual = max(dual, w[i] * abs(r))
    gap = xPx + qx + support
    if probe != probe:
        out[:] = np.nan
        return
    out[0] = primal
    out[1] = dual
    out[2] = abs(gap)
    out[3] = 0.5 * xPx + qx
    out[4] = s_primal
    out[5] = s_dual
    out[6] = max(abs(xPx), abs(qx))


@numba.njit(cache=True)
def residuals_dense(
    P: np.ndarray,
    C: np.ndarray,
    V: np.ndarray,
    has_bounds: bool,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    out: np.ndarray,
) -> tuple[float, float, float, float]:
    """Residuals of a dense QP at ``(x, y, z)`` into ``out`` (see :func:`_finish`); returns
    its first four (primal, dual, gap, objective).

    ``Px`` and ``Cx`` go to BLAS (``np.dot``: on the 160-step ZMP QP, 320 x 160, plain
    loops took 43 us) above :data:`SMALL` entries, plain loops below (the README's 7-variable
    ``VelocityIK``: 1.7 us less, BLAS's call costing more than the products); ``C'y`` adds
    only the rows whose multiplier is nonzero, which for an active-set answer is a handful.
    """
    m = y.size
    n = x.size
    w = work[2 * n + m : 3 * n + m]
    for i in range(n):
        w[i] = P[i, i]
    curvature_weights(w)
    if n * (n + m) <= SMALL:
        Px = work[:n]
        Cx = work[2 * n : 2 * n + m]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += P[i, j] * x[j]
            Px[i] = s
        for k in range(m):
            s = 0.0
            for j in range(n):
                s += C[k, j] * x[j]
            Cx[k] = s
    else:
        Px = np.dot(P, x)
        Cx = np.dot(C, x) if m else work[:0]
    stat = work[n : 2 * n]
    stat[:] = Px
    if m:
        for k in range(m):
            yk = y[k]
            if yk != 0.0:
                for j in range(n):
                    stat[j] += yk * C[k, j]
    _finish(x, y, z, Px, Cx, stat, w, V, has_bounds, out)
    return out[0], out[1], out[2], out[3]


@numba.njit(cache=True)
def residuals_csc(
    P_data: np.ndarray,
    P_indices: np.ndarray,
    P_indptr: np.ndarray,
    C_data: np.ndarray,
    C_indices: np.ndarray,
    C_indptr: np.ndarray,
    V: np.ndarray,
    has_bounds: bool,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    work: np.ndarray,
    out: np.ndarray,
) -> tuple[float, float, float, float]:
    """Residuals of a QP whose P and C are CSC arrays (P full, not a triangle), as
    :func:`residuals_dense`."""
    n = x.size
    m = y.size
    Px = work[:n]
    stat = work[n : 2 * n]
    Cx = work[2 * n : 2 * n + m]
    w = work[2 * n + m : 3 * n + m]
    Px[:] = 0.0
    Cx[:] = 0.0
    w[:] = 0.0
    for j in range(n):
        xj = x[j]
        for k in range(P_indptr[j], P_indptr[j + 1]):
            Px[P_indices[k]] += P_data[k] * xj
            if P_indices[k] == j:
                w[j] += P_data[k]
    curvature_weights(w)
    for j in range(n):
        xj = x[j]
        s = 0.0
        for k in range(C_indptr[j], C_indptr[j + 1]):
            r = C_indices[k]
            Cx[r] += C_data[k] * xj
            s += C_data[k] * y[r]
        stat[j] = Px[j] + s
    _finish(x, y, z, Px, Cx, stat, w, V, has_bounds, out)
    return out[0], out[1], out[2], out[3]


# -- fixed variables (lb == ub) eliminated before a dense solve ---------------------------


@numba.njit(cache=True)
def eliminate_fixed(
    P: np.ndarray,
    C: np.ndarray,
    V: np.ndarray,
    free: np.ndarray,
    Hr: np.ndarray,
    Ar: np.ndarray,
    vr: np.ndarray,
) -> int:
    """The QP over the free variables, with every ``lb[i] == ub[i]`` fixed at that value.

    Writes, for the ``nr`` free variables listed into ``free[:nr]``: ``Hr`` (nr*nr,
    row-major) = P restricted; ``Ar`` (m*nr) = C's free columns; ``vr`` = ``[f, bu, bl]``
    with ``f = q_r + P_rf x_f`` and ``bu = [ub_r; u - C_f x_f]``, ``bl = [lb_r; l - C_f x_f]``
    (DAQP's layout). Returns ``nr``.
    """
    m = C.shape[0]
    n = P.shape[0]
    q = V[:n]
    ub = V[n : 2 * n]
    u = V[2 * n : 2 * n + m]
    lb = V[2 * n + m : 3 * n + m]
    lo = V[3 * n + m :]
    nr = 0
    for i in range(n):
        if lb[i] != ub[i]:
            free[nr] = i
            nr += 1
    if nr == n or nr == 0:  # nothing to eliminate, or nothing left: the full QP is solved
        return nr
    f = vr[:nr]
    bu = vr[nr : 2 * nr + m]
    bl = vr[2 * nr + m : 3 * nr + 2 * m]
    for a in range(nr):
        i = free[a]
        s = q[i]
        for j in range(n):
            if lb[j] == ub[j]:
                s += P[i, j] * lb[j]
        f[a] = s
        for b in range(nr):
            Hr[a * nr + b] = P[i, free[b]]
        bu[a] = ub[i]
        bl[a] = lb[i]
    for k in range(m):
        off = 0.0
        for j in range(n):
            if lb[j] == ub[j]:
                off += C[k, j] * lb[j]
        for a in range(nr):
            Ar[k * nr + a] = C[k, free[a]]
        bu[nr + k] = u[k] - off
        bl[nr + k] = lo[k] - off
    return nr


@numba.njit(cache=True)
def restore_fixed(
    P: np.ndarray,
    C: np.ndarray,
    V: np.ndarray,
    free: np.ndarray,
    nr: int,
    xr: np.ndarray,
    lam: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
) -> None:
    """The full point from the reduced solution ``xr`` and DAQP's ``lam = [box_r; rows]``:
    fixed variables at their value, their bound multipliers from stationarity,
    ``z_f = -(Px + q + C'y)_f``."""
    m = C.shape[0]
    n = P.shape[0]
    q = V[:n]
    ub = V[n : 2 * n]
    lb = V[2 * n + m : 3 * n + m]
    for i in range(n):
        x[i] = lb[i]
        z[i] = 0.0
    for a in range(nr):
        x[free[a]] = xr[a]
        z[free[a]] = lam[a]
    for k in range(m):
        y[k] = lam[nr + k]
    for i in range(n):
        if lb[i] == ub[i]:
            s = q[i]
            for j in range(n):
                s += P[i, j] * x[j]
            for k in range(m):
                s += C[k, i] * y[k]
            z[i] = -s


# -- the update of a dense QP, validated then written, in one call ----------------------


@numba.njit(cache=True, fastmath={"reassoc"})
def _bad_matrix(M: np.ndarray, rows: int, cols: int) -> bool:
    """Wrong shape, or a NaN or inf (``x * 0`` is NaN only for those; reassociating the
    sum lets it vectorise, and NaN still propagates)."""
    if M.shape[0] != rows or M.shape[1] != cols:
        return True
    s = 0.0
    for i in range(rows):
        for j in range(cols):
            s += M[i, j] * 0.0
    return s != s


@numba.njit(cache=True)
def _bad_vector(v: np.ndarray, size: int, allowed: float) -> bool:
    """Wrong size, NaN, or an infinity other than ``allowed`` (see :func:`first_bad`)."""
    return v.size != size or first_bad(v, allowed) >= 0


@numba.njit(cache=True)
def update_dense(
    bits: int,
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    P_qp: np.ndarray,
    C_qp: np.ndarray,
    V: np.ndarray,
    mi: int,
    psd_work: np.ndarray,
) -> int:
    """:meth:`QP.update` of a dense QP: the fields of ``bits`` (bit i for the i-th of
    P, q, G, h, A, b, lb, ub) checked for shape and numbers (and a new P for symmetry and
    a Cholesky factor, :func:`psd_status`, where ``psd_work`` is (n, n)), then written into
    the QP's ``P``, ``C = [G; A]`` and ``V = [q, ub, u, lb, l]``.

    Returns -1 when written, else the index of the first field that fails (nothing
    written; the caller's plain checks then name what is wrong).
    """
    n = P_qp.shape[0]
    m = C_qp.shape[0]
    me = m - mi
    if bits & 1 and (
        _bad_matrix(P, n, n) or (psd_work.shape[0] == n and psd_status(P, psd_work, 1e-9) != 0)
    ):
        return 0
    if bits & 2 and _bad_vector(q, n, 0.0):
        return 1
    if bits & 4 and _bad_matrix(G, mi, n):
        return 2
    if bits & 8 and _bad_vector(h, mi, INF):
        return 3
    if bits & 16 and _bad_matrix(A, me, n):
        return 4
    if bits & 32 and _bad_vector(b, me, 0.0):
        return 5
    if bits & 64 and _bad_vector(lb, n, -INF):
        return 6
    if bits & 128 and _bad_vector(ub, n, INF):
        return 7
    if bits & 192:
        for i in range(n):
            lo = lb[i] if bits & 64 else V[2 * n + m + i]
            hi = ub[i] if bits & 128 else V[n + i]
            if lo > hi:
                return 6
    if bits & 1:
        P_qp[:, :] = P
    if bits & 2:
        V[:n] = q
    if bits & 4:
        C_qp[:mi, :] = G
    if bits & 8:
        V[2 * n : 2 * n + mi] = h
    if bits & 16:
        C_qp[mi:, :] = A
    if bits & 32:
        V[2 * n + mi : 2 * n + m] = b
        V[3 * n + m + mi :] = b
    if bits & 64:
        V[2 * n + m : 3 * n + m] = lb
    if bits & 128:
        V[n : 2 * n] = ub
    return -1


# -- positive semidefiniteness of P, by a Cholesky attempt ------------------------------


@numba.njit(cache=True)
def psd_status(P: np.ndarray, work: np.ndarray, tol: float) -> int:
    """0 if ``P`` is symmetric (to ``1e-9`` of its largest entry) and ``P + tol s I`` has a
    Cholesky factor (``s = max(1, max |P_ij|)``: P has no eigenvalue below ``-tol s``,
    up to the factorisation's rounding); 1 if it is not symmetric; 2 if the factorisation
    breaks down (not PSD). ``work`` is an (n, n) scratch array. O(n^3 / 3), no eigenvalues.
    """
    n = P.shape[0]
    scale = 1.0
    for i in range(n):
        for j in range(n):
            a = abs(P[i, j])
            if a > scale:
                scale = a
    for i in range(n):
        for j in range(i):
            if abs(P[i, j] - P[j, i]) > 1e-9 * scale:
                return 1
    shift = tol * scale
    for j in range(n):
        d = P[j, j] + shift
        for k in range(j):
            d -= work[j, k] * work[j, k]
        if not d > 0.0:
            return 2
        d = np.sqrt(d)
        work[j, j] = d
        for i in range(j + 1, n):
            s = P[i, j]
            for k in range(j):
                s -= work[i, k] * work[j, k]
            work[i, j] = s / d
    return 0


# -- the equilibration of a dense QP, applied per tick ----------------------------------


@numba.njit(cache=True)
def scale_dense(
    bits: int,
    P: np.ndarray,
    C: np.ndarray,
    V: np.ndarray,
    D: np.ndarray,
    E: np.ndarray,
    mi: int,
    Ps: np.ndarray,
    Cs: np.ndarray,
    Vs: np.ndarray,
) -> None:
    """The equilibrated numbers of the fields of ``bits`` (as :func:`update_dense`) written
    in place: ``Ps = D P D``, ``Cs = E C D``, ``Vs = [D q, ub / D, E u, lb / D, E l]``
    (:class:`solvers.scaling.Equilibration`, in the same order of operations)."""
    n = P.shape[0]
    m = C.shape[0]
    if bits & 1:
        for i in range(n):
            for j in range(n):
                Ps[i, j] = D[i] * P[i, j] * D[j]
    for lo, hi, bit in ((0, mi, 4), (mi, m, 16)):
        if bits & bit:
            for k in range(lo, hi):
                for j in range(n):
                    Cs[k, j] = E[k] * C[k, j] * D[j]
    if bits & 2:
        for i in range(n):
            Vs[i] = D[i] * V[i]
    if bits & 128:
        for i in range(n):
            Vs[n + i] = V[n + i] / D[i]
    if bits & 64:
        for i in range(n):
            Vs[2 * n + m + i] = V[2 * n + m + i] / D[i]
    for lo, hi, bit in ((0, mi, 8), (mi, m, 32)):
        if bits & bit:
            for k in range(lo, hi):
                Vs[2 * n + k] = E[k] * V[2 * n + k]
                Vs[3 * n + m + k] = E[k] * V[3 * n + m + k]

