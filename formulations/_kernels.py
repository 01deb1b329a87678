"""Small compiled loops behind the formulations' per-tick updates.

Each formulation's ``update`` refills a preallocated QP of a few dozen numbers; with
numpy every step is a separate call of about half a microsecond, so an update made
of twenty of them costs ten. These kernels (``numba.njit(cache=True)``: compiled once,
later processes load the machine code from ``__pycache__``) do a whole update's
arithmetic in one call, writing in place into the problem's arrays. They also check
their inputs (finite, bounds ordered) before writing anything and return a status, so
that the caller raises the same :class:`~workbench.errors.ProblemError` as the plain
validation (which it runs only on failure) and leaves the QP untouched.
"""

from __future__ import annotations

import numba
import numpy as np

OK = 0
BAD = 1  # an input failed its check: re-run the plain validation to raise its error


@numba.njit(cache=True)
def _finite(x: np.ndarray) -> bool:
    for v in x.flat:
        if not np.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def wrench_map(positions: np.ndarray, W: np.ndarray) -> None:
    """The entries of the 6 x 3n wrench map (:func:`formulations.friction_pyramid.wrench_map`)
    written into ``W``: identity blocks on the forces, ``[p]x`` on the moments."""
    for i in range(positions.shape[0]):
        x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
        c = 3 * i
        W[0, c] = 1.0
        W[1, c + 1] = 1.0
        W[2, c + 2] = 1.0
        W[3, c + 1] = -z
        W[3, c + 2] = y
        W[4, c] = z
        W[4, c + 2] = -x
        W[5, c] = -y
        W[5, c + 1] = x


@numba.njit(cache=True)
def force_update(
    wrench: np.ndarray,
    positions: np.ndarray,
    have_positions: bool,
    weights: np.ndarray,
    reg: float,
    wdes: np.ndarray,
    W: np.ndarray,
    SW: np.ndarray,
    P: np.ndarray,
    q: np.ndarray,
) -> int:
    """:meth:`FrictionPyramid.update` without a torque map: ``W``, ``S W``, ``P`` (when
    ``have_positions``), ``w_des`` and ``q = -W'S'S w_des``."""
    if not _finite(wrench):
        return BAD
    if have_positions and not _finite(positions):
        return BAD
    for k in range(6):
        wdes[k] = wrench[k]
    nx = W.shape[1]
    if have_positions:
        wrench_map(positions, W)
        for r in range(6):
            s = weights[r]
            for c in range(nx):
                SW[r, c] = s * W[r, c]
        dmax = -np.inf
        for i in range(nx):
            for j in range(i, nx):
                acc = 0.0
                for r in range(6):
                    acc += SW[r, i] * SW[r, j]
                P[i, j] = acc
                P[j, i] = acc
            if P[i, i] > dmax:
                dmax = P[i, i]
        r_abs = reg * dmax
        for i in range(nx):
            P[i, i] += r_abs
    for c in range(nx):
        acc = 0.0
        for r in range(6):
            acc += SW[r, c] * (weights[r] * wdes[r])
        q[c] = -acc
    return OK


ALL_LIFTED = 2  # every wheel's normal force is below the lift threshold
P_CHANGED = 1  # bits of a successful allocation_update's status ...
BOUNDS_CHANGED = 2  # ... lb, ub (and h) were recomputed


@numba.njit(cache=True)
def allocation_update(
    fd: np.ndarray,
    N: np.ndarray,
    Wt: np.ndarray,
    fy: np.ndarray,
    have_fy: bool,
    ff: np.ndarray,
    have_ff: bool,
    x: np.ndarray,
    tau_max: np.ndarray,
    radius: float,
    mu: float,
    lift: float,
    sides: int,
    cos_half: float,
    normal: np.ndarray,
    weights: np.ndarray,
    fy_given: np.ndarray,
    ff_given: np.ndarray,
    P: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    b: np.ndarray,
    h: np.ndarray,
) -> int:
    """:meth:`WheelAllocation.update`; returns -BAD, -ALL_LIFTED or the changed bits.

    ``h`` has length zero without lateral allocation.
    """
    n = N.shape[0]
    if not (_finite(fd) and _finite(N) and _finite(Wt)):
        return -BAD
    if (have_fy and not _finite(fy)) or (have_ff and not _finite(ff)):
        return -BAD
    for i in range(n):
        if N[i] < 0.0 or Wt[i] <= 0.0:
            return -BAD
    lateral = h.shape[0] > 0
    new_n = False
    new_p = False
    for i in range(n):
        # NaN in the stored values (before the first update) compares unequal
        if N[i] != normal[i]:
            new_n = True
        if Wt[i] != weights[i]:
            new_p = True
    new_p = new_p or new_n
    status = 0
    if new_p:
        total = 0.0
        count = 0
        for i in range(n):
            if N[i] > lift:
                total += N[i]
                count += 1
        if count == 0:
            return -ALL_LIFTED
        n_ref = total / count
        for i in range(n):
            normal[i] = N[i]
            weights[i] = Wt[i]
            ratio = 1.0 if N[i] <= lift else n_ref / N[i]
            d = 2.0 * Wt[i] * ratio * ratio
            P[i, i] = d
            if lateral:
                P[n + i, n + i] = d
        status |= P_CHANGED
    if have_fy:
        for i in range(n):
            fy_given[i] = fy[i]
    if have_ff:
        for i in range(n):
            ff_given[i] = ff[i]
    if new_n or have_ff:  # the bounds depend on N and the feedforward only
        for i in range(n):
            fmax = mu * N[i]
            lo_t = (-tau_max[i] - ff_given[i]) / radius
            hi_t = (tau_max[i] - ff_given[i]) / radius
            lo = max(-fmax, lo_t)
            hi = min(fmax, hi_t)
            if lo > hi:  # torque limits win when the intervals do not meet
                lo = min(max(0.0, lo_t), hi_t)
                hi = lo
            if N[i] <= lift:
                lo = 0.0
                hi = 0.0
            lb[i] = lo
            ub[i] = hi
            if lateral:
                lb[n + i] = -fmax
                ub[n + i] = fmax
                r = 1.0 if N[i] <= lift else fmax * cos_half
                for k in range(sides):
                    h[i * sides + k] = r
        status |= BOUNDS_CHANGED
    if lateral:
        for k in range(3):
            b[k] = fd[k]
    else:
        acc = 0.0
        for i in range(n):
            acc += x[i] * fy_given[i]
        b[0] = fd[0]
        b[1] = fd[2] - acc
    return status


@numba.njit(cache=True)
def zmp_update(
    x: np.ndarray,
    u_prev: float,
    p_ref: np.ndarray,
    p_min: np.ndarray,
    p_max: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    scale: float,
    Z: np.ndarray,
    RD0: np.ndarray,
    row_scale: np.ndarray,
    gx: np.ndarray,
    gt: np.ndarray,
    wt: float,
    x0: np.ndarray,
    ref: np.ndarray,
    p_free: np.ndarray,
    q: np.ndarray,
    h: np.ndarray,
) -> int:
    """:meth:`PreviewZmpQP.update`: ``q = scale Zu' (Z x0 - p_ref) - RD0 u_prev
    + wt (gx' x0 - p_ref[-1]) gt`` (the share of ``PreviewZmpQP``'s ``terminal`` cost) and
    the scaled support rows of ``h``.

    ``Zu[j, i] = C A^(j-i) B`` (``j >= i``, zero above the diagonal) is never formed: with
    ``e = p_free - p_ref``, ``(Zu' e)_i = B' y_i`` where ``y_i = sum_{j>=i} (A')^(j-i) C' e_j``
    obeys ``y_i = C' e_i + A' y_{i+1}`` (``y_N = 0``), so ``q`` costs ``O(N)`` instead of
    the ``O(N^2)`` product (same numbers to rounding: the predictions' own powers of ``A``).
    Returns BAD (nothing written) on a wrong shape, a non-finite entry or ``p_min > p_max``.
    """
    N = q.shape[0]
    if not _zmp_inputs(x, p_ref, p_min, p_max, N):
        return BAD
    _free_response(x, p_ref, Z, x0, ref, p_free)
    for i in range(N):
        p = p_free[i]
        h[i] = (p_max[i] - p) * row_scale[i]
        h[N + i] = (p - p_min[i]) * row_scale[i]
    y0 = y1 = y2 = 0.0
    for i in range(N - 1, -1, -1):
        e = p_free[i] - p_ref[i]
        n0 = C[0] * e + A[0, 0] * y0 + A[1, 0] * y1 + A[2, 0] * y2
        n1 = C[1] * e + A[0, 1] * y0 + A[1, 1] * y1 + A[2, 1] * y2
        n2 = C[2] * e + A[0, 2] * y0 + A[1, 2] * y1 + A[2, 2] * y2
        y0, y1, y2 = n0, n1, n2
        q[i] = scale * (B[0] * y0 + B[1] * y1 + B[2] * y2) - RD0[i] * u_prev
    _add_terminal(x0, p_ref, gx, gt, wt, q)
    return OK


@numba.njit(cache=True)
def _zmp_inputs(
    x: np.ndarray, p_ref: np.ndarray, p_min: np.ndarray, p_max: np.ndarray, N: int
) -> bool:
    """The ZMP QP's update inputs of the horizon's shapes, finite, ``p_min <= p_max``."""
    if x.shape[0] != 3 or p_ref.shape[0] != N or p_min.shape[0] != N or p_max.shape[0] != N:
        return False
    if not (_finite(x) and _finite(p_ref) and _finite(p_min) and _finite(p_max)):
        return False
    for i in range(N):
        if p_min[i] > p_max[i]:
            return False
    return True


@numba.njit(cache=True)
def _free_response(
    x: np.ndarray, p_ref: np.ndarray, Z: np.ndarray, x0: np.ndarray, ref: np.ndarray,
    p_free: np.ndarray,
) -> None:
    """The state and the reference kept (``x0``, ``ref``) and the ZMPs without jerks,
    ``p_free = Z x0``."""
    for k in range(3):
        x0[k] = x[k]
    for i in range(p_free.shape[0]):
        ref[i] = p_ref[i]
        p_free[i] = Z[i, 0] * x0[0] + Z[i, 1] * x0[1] + Z[i, 2] * x0[2]


@numba.njit(cache=True)
def _add_terminal(
    x0: np.ndarray, p_ref: np.ndarray, gx: np.ndarray, gt: np.ndarray, wt: float, q: np.ndarray
) -> None:
    """``q += wt (gx' x0 - p_ref[-1]) gt`` (nothing for ``wt = 0``)."""
    if wt == 0.0:
        return
    c = wt * ((gx[0] * x0[0] + gx[1] * x0[1] + gx[2] * x0[2]) - p_ref[p_ref.shape[0] - 1])
    for i in range(q.shape[0]):
        q[i] += c * gt[i]


@numba.njit(cache=True)
def zmp_update_bounds(
    x: np.ndarray,
    u_prev: float,
    p_ref: np.ndarray,
    p_min: np.ndarray,
    p_max: np.ndarray,
    Z: np.ndarray,
    q_scale: np.ndarray,
    r0: np.ndarray,
    row_scale: np.ndarray,
    gx: np.ndarray,
    gt: np.ndarray,
    wt: float,
    x0: np.ndarray,
    ref: np.ndarray,
    p_free: np.ndarray,
    q: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> int:
    """:meth:`PreviewZmpQP.update` in the ZMP variables ``W = s (p - p_free)``:
    ``q = q_scale (p_free - p_ref) - r0 u_prev`` plus the terminal cost's share (as
    :func:`zmp_update`) and the bounds ``s (p_min - p_free) <= W <= s (p_max - p_free)``,
    all ``O(N)``. Returns BAD (nothing written) on a wrong shape,
    a non-finite entry or ``p_min > p_max``."""
    N = q.shape[0]
    if not _zmp_inputs(x, p_ref, p_min, p_max, N):
        return BAD
    _free_response(x, p_ref, Z, x0, ref, p_free)
    for i in range(N):
        p = p_free[i]
        s = row_scale[i]
        lb[i] = (p_min[i] - p) * s
        ub[i] = (p_max[i] - p) * s
        q[i] = q_scale[i] * (p - p_ref[i]) - r0[i] * u_prev
    _add_terminal(x0, p_ref, gx, gt, wt, q)
    return OK


@numba.njit(cache=True)
def finite2(a: np.ndarray, b: np.ndarray) -> bool:
    """Both arrays finite."""
    return _finite(a) and _finite(b)


STANCE_CHANGED = 1  # bit of wbid_update's status: lb, ub and the pyramid rows of h rewritten


@numba.njit(cache=True)
def wbid_layout(nv: int, nc: int) -> tuple[int, ...]:
    """Offsets in :class:`WholeBodyID`'s one float workspace (one kernel argument instead of
    fifteen): P, A, b, G, h, lb, ub, (unused), h_nle, drift, JtJ, Jframes, acc, diag_v, end.

    The mass matrix is not copied: its rows are A's first six and G's first ``nv - 6``."""
    nf = 3 * nc
    nx = nv + 2 * nf
    ne = 6 + nf
    ng = 2 * (nv - 6) + 4 * nc
    sizes = (nx * nx, ne * nx, ne, ng * nx, ng, nx, nx, 0, nv, nf, nv * nv, nc * 6 * nv,
             nf, nv)
    out = [0]
    for size in sizes:
        out.append(out[-1] + size)
    return (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9],
            out[10], out[11], out[12], out[13], out[14])


@numba.njit(cache=True)
def wbid_update(
    M: np.ndarray,
    nle: np.ndarray,
    stance: np.ndarray,
    stance_now: np.ndarray,
    bounds_set: bool,
    limits: np.ndarray,
    w_com: float,
    fz_min: float,
    fz_max: float,
    ws: np.ndarray,
) -> int:
    """The state-dependent blocks of :meth:`WholeBodyID.update` from Pinocchio's results.

    ``ws`` is the workspace of :func:`wbid_layout`. ``M`` is read from its upper triangle
    only (what CRBA fills); the workspace's ``JtJ`` holds ``Jcom' Jcom`` from numpy (BLAS:
    the same rounding as before, which matters: quadprog's answer on this QP, with its
    ``lb == ub`` bounds, flips with 1e-17 changes of ``P``), ``Jframes`` (nc, 6, nv) the
    contact frames' Jacobians (``LOCAL_WORLD_ALIGNED``) and ``acc`` (nc, 3) their
    classical accelerations at zero ``vdot``. The contact schedule's bounds are rewritten
    only when ``stance`` differs from ``stance_now`` (or ``bounds_set`` is False); returns
    STANCE_CHANGED then, else 0 (-BAD, nothing written, when the sizes disagree).
    """
    nv = M.shape[0]
    na = nv - 6
    nc = stance.shape[0]
    nf = 3 * nc
    nx = nv + 2 * nf
    ne = 6 + nf
    ng = 2 * na + 4 * nc
    o = wbid_layout(nv, nc)
    sizes_ok = ws.shape[0] == o[14] and stance_now.shape[0] == nc and nle.shape[0] == nv
    if not (sizes_ok and M.shape[1] == nv and limits.shape[0] == na):
        return -BAD  # not this formulation's workspace (an attribute overwritten?)
    P = ws[o[0] : o[1]].reshape((nx, nx))
    A = ws[o[1] : o[2]].reshape((ne, nx))
    b = ws[o[2] : o[3]]
    G = ws[o[3] : o[4]].reshape((ng, nx))
    h = ws[o[4] : o[5]]
    lb = ws[o[5] : o[6]]
    ub = ws[o[6] : o[7]]
    h_nle = ws[o[8] : o[9]]
    drift = ws[o[9] : o[10]]
    JtJ = ws[o[10] : o[11]].reshape((nv, nv))
    Jframes = ws[o[11] : o[12]].reshape((nc, 6, nv))
    acc = ws[o[12] : o[13]]
    diag_v = ws[o[13] : o[14]]
    for r in range(nv):
        h_nle[r] = nle[r]
    # cost: w_com Jcom'Jcom + diag on the accelerations
    for i in range(nv):
        for j in range(nv):
            P[i, j] = JtJ[i, j] * w_com
        P[i, i] += diag_v[i]
    # equalities: floating-base rows M_b vdot - J_b' f = -h_b; contacts J vdot - s = -Jdot v
    for r in range(6):
        for c in range(nv):
            A[r, c] = M[r, c] if r <= c else M[c, r]
        b[r] = -nle[r]
    for i in range(nc):
        for k in range(3):
            row = 6 + 3 * i + k
            for c in range(nv):
                A[row, c] = Jframes[i, k, c]
            drift[3 * i + k] = acc[3 * i + k]
            b[row] = -acc[3 * i + k]
    for r in range(6):
        for j in range(nf):
            A[r, nv + j] = -A[6 + j, r]
    # torque limits: +-(M_a vdot - J_a' f) <= limits -+ h_a
    for r in range(na):
        for c in range(nv):
            G[r, c] = M[6 + r, c] if 6 + r <= c else M[c, 6 + r]
        for j in range(nf):
            G[r, nv + j] = -A[6 + j, 6 + r]
        for c in range(nv + nf):
            G[na + r, c] = -G[r, c]
        h[r] = limits[r] - nle[6 + r]
        h[na + r] = limits[r] + nle[6 + r]
    changed = not bounds_set
    for i in range(nc):
        if stance[i] != stance_now[i]:
            changed = True
    if not changed:
        return 0
    inf = np.inf
    for i in range(nc):
        stance_now[i] = stance[i]
        f0 = nv + 3 * i
        s0 = nv + nf + 3 * i
        r0 = 2 * na + 4 * i
        if stance[i]:
            lb[f0], lb[f0 + 1], lb[f0 + 2] = -inf, -inf, fz_min
            ub[f0], ub[f0 + 1], ub[f0 + 2] = inf, inf, fz_max
            for k in range(3):
                lb[s0 + k] = 0.0
                ub[s0 + k] = 0.0
            for k in range(4):
                h[r0 + k] = 0.0
        else:
            for k in range(3):
                lb[f0 + k] = 0.0
                ub[f0 + k] = 0.0
                lb[s0 + k] = -inf
                ub[s0 + k] = inf
            for k in range(4):
                h[r0 + k] = 1.0  # relaxed: the force is fixed at zero by its bounds
    return STANCE_CHANGED


@numba.njit(cache=True)
def wbid_tasks(
    Jcom: np.ndarray,
    acom: np.ndarray,
    com: np.ndarray,
    orientation: np.ndarray,
    posture: np.ndarray,
    swing: np.ndarray,
    w_com: float,
    w_ori: float,
    w_post: float,
    w_swing: float,
    q: np.ndarray,
) -> int:
    """:meth:`WholeBodyID.set_tasks`: the cost's linear term; BAD on a wrong task shape."""
    nv = Jcom.shape[1]
    ns = swing.size
    if com.size != 3 or orientation.size != 3 or posture.size != nv - 6:
        return BAD
    if nv + 2 * ns != q.shape[0]:
        return BAD
    e0 = w_com * (acom[0] - com[0])
    e1 = w_com * (acom[1] - com[1])
    e2 = w_com * (acom[2] - com[2])
    for c in range(nv):
        q[c] = Jcom[0, c] * e0 + Jcom[1, c] * e1 + Jcom[2, c] * e2
    for k in range(3):
        q[3 + k] -= w_ori * orientation[k]
    for k in range(nv - 6):
        q[6 + k] -= w_post * posture[k]
    k = nv + ns
    for s in swing.flat:
        q[k] = -w_swing * s
        k += 1
    return OK


@numba.njit(cache=True)
def clf_update(
    tau_nominal: np.ndarray,
    e: np.ndarray,
    e_dot: np.ndarray,
    M: np.ndarray,
    Y: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    Lambda: np.ndarray,
    K_V: np.ndarray,
    K0: np.ndarray,
    rho: float,
    w: np.ndarray,
    decay: float,
    r: np.ndarray,
    qvec: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
) -> tuple[int, float, float]:
    """:meth:`RobustClfQP.update`; returns ``(status, V, free)`` (BAD: nothing written)."""
    n = Lambda.shape[0]
    m = K0.shape[0]
    vectors = tau_nominal.shape[0] == n and e.shape[0] == n and e_dot.shape[0] == n
    if not (vectors and M.shape == (n, n) and Y.shape == (n, m)):
        return BAD, 0.0, 0.0
    if not (_finite(tau_nominal) and _finite(e) and _finite(e_dot) and _finite(M)):
        return BAD, 0.0, 0.0
    if not _finite(Y):
        return BAD, 0.0, 0.0
    for i in range(n):
        r[i] = e_dot[i] + Lambda[i] * e[i]
    nq = 0.0
    for x in q.flat:
        nq += x * x
    nqd = 0.0
    for x in qd.flat:
        nqd += x * x
    wQ = w[0] * 1.0 + w[1] * np.sqrt(nq) + w[2] * np.sqrt(nqd)
    # V = 1/2 r'M r + e' (Lambda K_V e)
    rMr = 0.0
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += r[i] * M[i, j]
        rMr += acc * r[j]
    eLe = 0.0
    eLed = 0.0
    rr = 0.0
    for i in range(n):
        lk = Lambda[i] * K_V[i]
        eLe += e[i] * (lk * e[i])
        eLed += e[i] * (lk * e_dot[i])
        rr += r[i] * r[i]
    V = 0.5 * rMr + eLe
    # free = r'Y K0 + rho |Y'r| + wQ |r| + 2 e' Lambda K_V e_dot
    rYK = 0.0
    Ytr2 = 0.0
    for k in range(m):
        yk = 0.0
        for i in range(n):
            yk += Y[i, k] * r[i]
        Ytr2 += yk * yk
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += Y[i, k] * K0[k]
        rYK += r[i] * acc
    free = rYK + rho * np.sqrt(Ytr2) + wQ * np.sqrt(rr) + 2.0 * eLed
    for i in range(n):
        qvec[i] = -tau_nominal[i]
        G[0, i] = -r[i]
    h[0] = -decay * V - free
    return OK, V, free


# -- the composed whole-body QP (formulations.wbc) ---------------------------------------


@numba.njit(cache=True)
def wb_task_cost(
    J: np.ndarray, w: np.ndarray, drift: np.ndarray, e: np.ndarray, rate: np.ndarray,
    v_ref: np.ndarray, a_ref: np.ndarray, kp: float, kd: float, P: np.ndarray, q: np.ndarray,
) -> None:
    """One task's ``P += J' W J``, ``q += J' W (drift - a*)`` with the PD law
    ``a* = a_ref - kp e - kd (rate - v_ref)``: a row of ``P`` per nonzero entry of ``J``
    (a leg's frame moves a third of a humanoid's joints), each along the whole row
    (contiguous, vectorised; no row views: each costs a reference count)."""
    m, n = J.shape
    for r in range(m):
        wr = w[r]
        if wr == 0.0:
            continue
        desired = a_ref[r] - kp * e[r] - kd * (rate[r] - v_ref[r])
        res = wr * (drift[r] - desired)
        for a in range(n):
            ja = J[r, a]
            if ja == 0.0:
                continue
            q[a] += ja * res
            wj = wr * ja
            for b in range(n):
                P[a, b] += wj * J[r, b]


@numba.njit(cache=True)
def wb_com_rows(Jcom: np.ndarray, com: np.ndarray, vcom: np.ndarray, acom: np.ndarray,
                reference: np.ndarray, J: np.ndarray, drift: np.ndarray, e: np.ndarray,
                rate: np.ndarray) -> None:
    """:class:`formulations.wbc.ComTask`'s rows from Pinocchio's: ``J = Jcom``,
    ``drift = acom``, ``e = com - reference``, ``rate = vcom`` (one call, not four)."""
    for i in range(3):
        for j in range(Jcom.shape[1]):
            J[i, j] = Jcom[i, j]
        drift[i] = acom[i]
        e[i] = com[i] - reference[i]
        rate[i] = vcom[i]


@numba.njit(cache=True)
def wb_posture_cost(
    w: np.ndarray, e: np.ndarray, rate: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray,
    kp: float, kd: float, offset: int, P: np.ndarray, q: np.ndarray,
) -> None:
    """A task with ``J = [0 I]`` from column ``offset`` and no drift: ``W`` on P's
    diagonal, ``-W a*`` in q (``a*`` as in :func:`wb_task_cost`)."""
    for i in range(w.shape[0]):
        P[offset + i, offset + i] += w[i]
        q[offset + i] -= w[i] * (a_ref[i] - kp * e[i] - kd * (rate[i] - v_ref[i]))


@numba.njit(cache=True)
def wb_com_task(
    kp: float, kd: float, Jcom: np.ndarray, com: np.ndarray, vcom: np.ndarray,
    acom: np.ndarray, rows: np.ndarray, J: np.ndarray, P: np.ndarray, q: np.ndarray,
) -> None:
    """:class:`formulations.wbc.ComTask` in one call: :func:`wb_com_rows`, then
    :func:`wb_task_cost`; ``rows``: the task's reference, velocity, acceleration, weight,
    error, rate and drift."""
    ref, v_ref, a_ref, w, e, rate, drift = (rows[0], rows[1], rows[2], rows[3], rows[4],
                                            rows[5], rows[6])
    wb_com_rows(Jcom, com, vcom, acom, ref, J, drift, e, rate)
    wb_task_cost(J, w, drift, e, rate, v_ref, a_ref, kp, kd, P, q)


@numba.njit(cache=True)
def wb_posture_task(
    kp: float, kd: float, qs: np.ndarray, vs: np.ndarray, vector: bool, q_ref: np.ndarray,
    rows: np.ndarray, P: np.ndarray, q: np.ndarray,
) -> None:
    """:class:`formulations.wbc.PostureTask` in one call: the joints' error ``e = qs - q_ref``
    (``vector``: every joint after the free-flyer's 7 coordinates a vector space; else
    the caller wrote ``e``) with ``kp > 0``, ``rate = vs[6:]``, then
    :func:`wb_posture_cost`; ``rows`` as :func:`wb_com_task`'s."""
    v_ref, a_ref, w, e, rate = rows[1], rows[2], rows[3], rows[4], rows[5]
    for i in range(w.shape[0]):
        if vector and kp > 0.0:
            e[i] = qs[7 + i] - q_ref[7 + i]
        rate[i] = vs[6 + i]
    wb_posture_cost(w, e, rate, v_ref, a_ref, kp, kd, 6, P, q)


@numba.njit(cache=True)
def wb_momentum_task(
    r0: int, r1: int, kp: float, kd: float, Ag: np.ndarray, hg: np.ndarray, dhg: np.ndarray,
    rows: np.ndarray, J: np.ndarray, P: np.ndarray, q: np.ndarray,
) -> None:
    """:class:`formulations.wbc.MomentumTask` in one call: ``J = Ag[r0:r1]``,
    ``rate = hg[r0:r1]``, ``drift = dhg[r0:r1]``, ``e = 0``, then :func:`wb_task_cost`;
    ``rows`` as :func:`wb_com_task`'s."""
    v_ref, a_ref, w, e, rate, drift = rows[1], rows[2], rows[3], rows[4], rows[5], rows[6]
    for i in range(r1 - r0):
        for j in range(Ag.shape[1]):
            J[i, j] = Ag[r0 + i, j]
        rate[i] = hg[r0 + i]
        drift[i] = dhg[r0 + i]
        e[i] = 0.0
    wb_task_cost(J, w, drift, e, rate, v_ref, a_ref, kp, kd, P, q)


@numba.njit(cache=True)
def wb_orientation_task(
    R: np.ndarray, t: np.ndarray, Jw: np.ndarray, dw: np.ndarray, cols: np.ndarray,
    Rf: np.ndarray, tf: np.ndarray, rows: np.ndarray, J: np.ndarray, P: np.ndarray,
    q: np.ndarray,
) -> None:
    """:class:`formulations.wbc.FrameTask`'s orientation of a frame at its joint's origin
    (the joint's placement ``R``, ``t``), without gains, in one call: Pinocchio's
    ``getFrameJacobian(LOCAL)[3:]`` (``R' w`` of the world Jacobian ``Jw``'s angular
    rows on the support ``cols``, in Eigen's order; zero elsewhere), which also writes the
    frame's placement ``Rf``, ``tf``; ``drift`` its ``getFrameAcceleration(LOCAL)``'s
    angular part (the joint's ``dw``); then :func:`wb_task_cost` (``kp = kd = 0``);
    ``rows`` as :func:`wb_com_task`'s."""
    v_ref, a_ref, w, e, rate, drift = rows[1], rows[2], rows[3], rows[4], rows[5], rows[6]
    for i in range(3):
        for j in range(J.shape[1]):
            J[i, j] = 0.0
        for j in range(3):
            Rf[i, j] = R[i, j]
        tf[i] = t[i]
        drift[i] = dw[i]
    for k in range(cols.shape[0]):
        c = cols[k]
        w0, w1, w2 = Jw[3, c], Jw[4, c], Jw[5, c]
        for i in range(3):
            J[i, c] = (R[0, i] * w0 + R[1, i] * w1) + R[2, i] * w2
    wb_task_cost(J, w, drift, e, rate, v_ref, a_ref, 0.0, 0.0, P, q)


POINT, SURFACE = 0, 1  # contact kinds of wb_terms


@numba.njit(cache=True)
def wb_layout(nv: int, nf: int, nc: int) -> tuple[int, int, int, int, int, int, int, int]:
    """Offsets in :class:`formulations.wbc.WholeBodyQP`'s float array ``F`` (one kernel
    argument instead of seven): Msym (nv, nv), Jc (nf, nv), dc, sref, fq (nf each), gravity
    (3), the contacts' placements (nc, 12), end. Its int array ``ints``: nf, nc, then the
    contacts' meta (nc, 5) and cols (:func:`wb_terms`)."""
    o1 = nv * nv
    o2 = o1 + nf * nv
    o3 = o2 + nf
    o4 = o3 + nf
    o5 = o4 + nf
    o6 = o5 + 3
    return 0, o1, o2, o3, o4, o5, o6, o6 + 12 * nc


@numba.njit(cache=True)
def _blocks(F: np.ndarray, nv: int, nf: int, nc: int) -> tuple:
    """Views of ``F`` (:func:`wb_layout`): Msym, Jc, dc, sref, fq, gravity, placement."""
    o = wb_layout(nv, nf, nc)
    return (F[o[0] : o[1]].reshape((nv, nv)), F[o[1] : o[2]].reshape((nf, nv)), F[o[2] : o[3]],
            F[o[3] : o[4]], F[o[4] : o[5]], F[o[5] : o[6]],
            F[o[6] : o[7]].reshape((nc, 12)))


@numba.njit(cache=True)
def wb_terms(
    q: np.ndarray, v: np.ndarray, J: np.ndarray, R: np.ndarray, p: np.ndarray, vel: np.ndarray,
    acc: np.ndarray, acc_gf: np.ndarray, light: bool, M: np.ndarray, nle: np.ndarray,
    reg: float, Pv: np.ndarray, qv: np.ndarray, com: np.ndarray, vcom: np.ndarray,
    acom: np.ndarray, Jcom: np.ndarray, F: np.ndarray, ints: np.ndarray,
) -> int:
    """The CoM's terms (``light``), every contact's Jacobian and drift, and the tick's
    start of the accelerations' cost, at the state ``(q, v)``; BAD (nothing written) if
    ``q`` or ``v`` has a non-finite entry.

    From Pinocchio's ``computeAllTerms`` and ``centerOfMass`` (``light`` False), or from
    ``crba`` (world convention: ``M``'s upper triangle, the joint Jacobians ``J`` and
    placements ``R``, ``p``) and ``nonLinearEffects`` (``nle``, the joints' velocities
    ``vel`` and accelerations at ``dv = 0`` with gravity, ``acc_gf``) (``light``). Then
    this writes into ``data`` what those two leave out: ``acc = acc_gf + (R' g, 0)``
    (``data.a`` as ``computeAllTerms`` leaves it) and, the whole robot being the
    free-flyer's subtree (``M``'s linear rows are ``m R_b' Jcom``, ``h``'s linear rows
    ``m R_b' (acom - g)``), ``Jcom = R_b M[:3] / m``, ``com = p_b + R_b c_b`` with
    ``m [c_b]x = M[3:6, :3]``, ``vcom = Jcom v``, ``acom = g + R_b h[:3] / m``
    (at ``dv = 0``). Arrays of joints: :func:`formulations.wbc.data_views.joint_views`.

    Contact ``c`` (``meta[c] = kind, joint, first row, first and last index into cols``,
    ``cols``: the columns of the joint's support; in ``ints``, :func:`wb_layout`) sits at
    ``placement[c] = (R_f row-major, t_f)`` in its joint's frame, at ``p_f = p + R t_f``:

    - POINT (3 rows, world-aligned): ``J v_c + w_c x p_f`` per column (Pinocchio's
      ``getFrameJacobian(LOCAL_WORLD_ALIGNED)[:3]``); drift the classical acceleration
      ``R (a + dw x t_f + w x (v + w x t_f))`` (``getFrameClassicalAcceleration``);
    - SURFACE (6 rows, the frame's own axes ``R_w = R R_f``): ``R_w' (v_c + w_c x p_f)``,
      ``R_w' w_c`` (``getFrameJacobian(LOCAL)``); drift the spatial acceleration
      ``(R_f' (a + dw x t_f), R_f' dw)`` (``getFrameAcceleration(LOCAL)``).

    Also writes ``Msym`` (``M`` from its upper triangle, what CRBA fills), ``Pv = reg I``
    and ``qv = 0`` (the tasks add to them). ``Msym``, ``Jc``, ``dc``, ``gravity`` and
    ``placement`` are blocks of ``F`` (:func:`wb_layout`)."""
    if not (_finite(q) and _finite(v)):
        return BAD
    nv = J.shape[1]
    nf, nc = ints[0], ints[1]
    Msym, Jc, dc, _, _, gravity, placement = _blocks(F, nv, nf, nc)
    meta = ints[2 : 2 + 5 * nc].reshape((nc, 5))
    cols = ints[2 + 5 * nc :]
    for r in range(nv):
        for c in range(nv):
            Pv[r, c] = 0.0
        Pv[r, r] = reg
        for c in range(r, nv):
            Msym[r, c] = M[r, c]
            Msym[c, r] = M[r, c]
    for r in range(qv.shape[0]):
        qv[r] = 0.0
    if light:
        for i in range(1, acc.shape[0]):
            for k in range(3):
                acc[i, k] = acc_gf[i, k] + (R[i, 0, k] * gravity[0] + R[i, 1, k] * gravity[1]
                                            + R[i, 2, k] * gravity[2])
                acc[i, 3 + k] = acc_gf[i, 3 + k]
        inv_m = 1.0 / Msym[0, 0]
        cb0, cb1, cb2 = Msym[1, 5] * inv_m, -Msym[0, 5] * inv_m, Msym[0, 4] * inv_m
        for i in range(3):
            r0, r1, r2 = R[1, i, 0], R[1, i, 1], R[1, i, 2]  # R_b's row i
            com[i] = p[1, i] + r0 * cb0 + r1 * cb1 + r2 * cb2
            acom[i] = gravity[i] + (r0 * nle[0] + r1 * nle[1] + r2 * nle[2]) * inv_m
            s = 0.0
            for j in range(nv):
                jc = (r0 * Msym[0, j] + r1 * Msym[1, j] + r2 * Msym[2, j]) * inv_m
                Jcom[i, j] = jc
                s += jc * v[j]
            vcom[i] = s
    Rw = np.empty((3, 3))  # a sole's axes (no row views in the loops)
    for k in range(meta.shape[0]):
        kind, jid, f0, c0, c1 = meta[k, 0], meta[k, 1], meta[k, 2], meta[k, 3], meta[k, 4]
        tx, ty, tz = placement[k, 9], placement[k, 10], placement[k, 11]
        px = p[jid, 0] + R[jid, 0, 0] * tx + R[jid, 0, 1] * ty + R[jid, 0, 2] * tz
        py = p[jid, 1] + R[jid, 1, 0] * tx + R[jid, 1, 1] * ty + R[jid, 1, 2] * tz
        pz = p[jid, 2] + R[jid, 2, 0] * tx + R[jid, 2, 1] * ty + R[jid, 2, 2] * tz
        wx, wy, wz = vel[jid, 3], vel[jid, 4], vel[jid, 5]
        bx, by, bz = acc[jid, 3], acc[jid, 4], acc[jid, 5]
        # linear acceleration of the frame's origin at dv = 0 (spatial, joint frame)
        ax = acc[jid, 0] + by * tz - bz * ty
        ay = acc[jid, 1] + bz * tx - bx * tz
        az = acc[jid, 2] + bx * ty - by * tx
        for j in range(Jc.shape[1]):
            for i in range(3 if kind == POINT else 6):
                Jc[f0 + i, j] = 0.0
        if kind == POINT:
            ux = vel[jid, 0] + wy * tz - wz * ty  # the frame origin's velocity
            uy = vel[jid, 1] + wz * tx - wx * tz
            uz = vel[jid, 2] + wx * ty - wy * tx
            cx = ax + wy * uz - wz * uy
            cy = ay + wz * ux - wx * uz
            cz = az + wx * uy - wy * ux
            for i in range(3):
                dc[f0 + i] = R[jid, i, 0] * cx + R[jid, i, 1] * cy + R[jid, i, 2] * cz
            for n in range(c0, c1):
                j = cols[n]
                ox, oy, oz = J[3, j], J[4, j], J[5, j]
                Jc[f0, j] = J[0, j] + oy * pz - oz * py
                Jc[f0 + 1, j] = J[1, j] + oz * px - ox * pz
                Jc[f0 + 2, j] = J[2, j] + ox * py - oy * px
            continue
        for m in range(3):  # column m of R_f (row-major): the sole's axis m
            f0m, f1m, f2m = placement[k, m], placement[k, 3 + m], placement[k, 6 + m]
            for i in range(3):
                Rw[i, m] = R[jid, i, 0] * f0m + R[jid, i, 1] * f1m + R[jid, i, 2] * f2m
            dc[f0 + m] = f0m * ax + f1m * ay + f2m * az  # R_f' (a + dw x t_f), R_f' dw
            dc[f0 + 3 + m] = f0m * bx + f1m * by + f2m * bz
        for n in range(c0, c1):
            j = cols[n]
            ox, oy, oz = J[3, j], J[4, j], J[5, j]
            ux = J[0, j] + oy * pz - oz * py
            uy = J[1, j] + oz * px - ox * pz
            uz = J[2, j] + ox * py - oy * px
            for i in range(3):
                Jc[f0 + i, j] = Rw[0, i] * ux + Rw[1, i] * uy + Rw[2, i] * uz
                Jc[f0 + 3 + i, j] = Rw[0, i] * ox + Rw[1, i] * oy + Rw[2, i] * oz
    return OK


@numba.njit(cache=True)
def wb_dynamics(
    Msym: np.ndarray,
    nle: np.ndarray,
    Jc: np.ndarray,
    dc: np.ndarray,
    n_dyn: int,
    tau_max: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
) -> int:
    """The dynamics' and contacts' rows of :class:`formulations.wbc.WholeBodyQP`'s reduced
    and full formulations (after :func:`wb_terms`).

    ``x = (dv, f, ...)``. Writes A's first ``n_dyn`` rows ``M dv - Jc' f (- S' tau) = -h``
    (6: the floating base only, the reduced formulation; nv: the full one, whose ``-S'``
    columns are constant and not touched), the contact rows ``Jc dv - s = -dc`` and, when
    ``tau_max`` is not empty, G's first ``2 (nv - 6)`` rows
    ``+-(M_a dv - J_a' f) <= tau_max -+ h_a``. Returns OK, or BAD on sizes that disagree.
    """
    nv = Msym.shape[0]
    nf = Jc.shape[0]
    na = nv - 6
    ntr = tau_max.shape[0]
    if Jc.shape[1] != nv or A.shape[0] != n_dyn + nf or (ntr != 0 and ntr != na):
        return BAD
    if ntr != 0 and G.shape[0] < 2 * na:
        return BAD
    for r in range(n_dyn):
        for c in range(nv):
            A[r, c] = Msym[r, c]
        for j in range(nf):
            A[r, nv + j] = -Jc[j, r]
        b[r] = -nle[r]
    for j in range(nf):
        row = n_dyn + j
        for c in range(nv):
            A[row, c] = Jc[j, c]
        b[row] = -dc[j]
    if ntr == 0:
        return OK
    for r in range(na):
        for c in range(nv):
            G[r, c] = Msym[6 + r, c]
            G[na + r, c] = -Msym[6 + r, c]
        for j in range(nf):
            G[r, nv + j] = -Jc[j, 6 + r]
            G[na + r, nv + j] = Jc[j, 6 + r]
        h[r] = tau_max[r] - nle[6 + r]
        h[na + r] = tau_max[r] + nle[6 + r]
    return OK


@numba.njit(cache=True)
def wb_torques(Msym: np.ndarray, nle: np.ndarray, Jc: np.ndarray, x: np.ndarray,
               tau: np.ndarray) -> None:
    """Reduced formulation: ``tau = M_a dv + h_a - J_a' f`` from ``x = (dv, f, ...)``."""
    nv, nf = Msym.shape[0], Jc.shape[0]
    for r in range(nv - 6):
        acc = nle[6 + r]
        for c in range(nv):
            acc += Msym[6 + r, c] * x[c]
        for j in range(nf):
            acc -= Jc[j, 6 + r] * x[nv + j]
        tau[r] = acc


@numba.njit(cache=True)
def _solve_in_place(A: np.ndarray, B: np.ndarray) -> bool:
    """``B <- A^-1 B`` by Gaussian elimination with partial pivoting (A is overwritten);
    False where a pivot is below ``1e-12 max |A|`` (singular: rounding leaves 1e-16
    pivots, not zeros). Every update runs along rows (contiguous, vectorised)."""
    n, k = A.shape[0], B.shape[1]
    tiny = 0.0
    for i in range(n):
        for j in range(n):
            tiny = max(tiny, abs(A[i, j]))
    tiny *= 1e-12
    for c in range(n):
        p, amax = c, abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > amax:
                p, amax = r, abs(A[r, c])
        if not amax > tiny:
            return False
        if p != c:
            for j in range(c, n):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            for j in range(k):
                B[c, j], B[p, j] = B[p, j], B[c, j]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            m = A[r, c] * inv
            if m == 0.0:
                continue
            for j in range(c + 1, n):
                A[r, j] -= m * A[c, j]
            for j in range(k):
                B[r, j] -= m * B[c, j]
    for c in range(n - 1, -1, -1):
        for i in range(c + 1, n):
            a = A[c, i]
            if a != 0.0:
                for j in range(k):
                    B[c, j] -= a * B[i, j]
        inv = 1.0 / A[c, c]
        for j in range(k):
            B[c, j] *= inv
    return True


@numba.njit(cache=True)
def wb_project_layout(nv: int, nf: int, ny: int, ng: int
                      ) -> tuple[int, int, int, int, int, int, int, int]:
    """Offsets in :func:`wb_project`'s ``W`` after the weights ``(2, nf)``: P (ny, ny), q,
    G (ng, ny), h, ``[B d0]`` (nv, ny + 1), ``[T t0]`` (nv - 6, ny + 1), the work arrays
    (at their largest, ``r = nv`` dependent columns), end."""
    na, m1 = nv - 6, ny + 1
    o0 = 2 * nf
    o1 = o0 + ny * ny
    o2 = o1 + ny
    o3 = o2 + ng * ny
    o4 = o3 + ng
    o5 = o4 + nv * m1
    o6 = o5 + na * m1
    return o0, o1, o2, o3, o4, o5, o6, o6 + 2 * nv * nv + 3 * nv * m1 + na * nv + m1 * m1


@numba.njit(cache=True)
def _carve(W: np.ndarray, o: int, rows: int, cols: int) -> tuple[np.ndarray, int]:
    """``W[o : o + rows cols]`` as a (rows, cols) view, and the offset after it."""
    return W[o : o + rows * cols].reshape((rows, cols)), o + rows * cols


@numba.njit(cache=True)
def wb_project(
    nle: np.ndarray, tau_max: np.ndarray, idx: np.ndarray, nrig: int, torque_weight: float,
    F: np.ndarray, ints: np.ndarray, Pv: np.ndarray, qv: np.ndarray, W: np.ndarray, ng: int,
) -> int:
    """The projected formulation of :class:`formulations.wbc.WholeBodyQP`: the active rigid
    contacts' rows ``J_a dv = -dJ_a v`` and the floating base's ``M_b dv + h_b = J_b' f``
    (``E dv = e(f)``, ``r = nrig + 6`` rows) solved for the ``dep`` columns of ``dv``, so
    that ``dv = d0 + B y`` with ``y = (dv[free], f[fvar])`` (``idx = (rigid, dep, free,
    fvar)``, ``nrig`` rigid rows; ``Bd0 = [B d0]``); the soft and the inactive contacts'
    slack costs ``ws |J dv + dJ v - s*|^2`` (``W[:2 nf] = (ws, fw)``) are added to the
    accelerations' cost ``(Pv, qv)``. ``W`` also holds the outputs and the work arrays
    (:func:`wb_project_layout`: no allocation per call); ``F``, ``ints``: :func:`wb_layout`.
    Writes ``P = B' Pv B + diag(fw)``, ``q = B' (Pv d0 + qv) + (0, fq[fvar])`` (``fq``:
    the forces' linear term), the torques
    ``tau = T y + t0`` (``Tt0 = [T t0]``) and, with ``tau_max``, G's first ``2 (nv - 6)``
    rows ``+-T y <= tau_max -+ t0``; ``torque_weight`` adds ``w |tau|^2``. B's free rows
    are ``[I 0]``: every product runs over the ``r`` dependent rows only (BLAS on them gathered).
    Returns OK, or BAD (nothing written) where ``E[:, dep]`` is singular (then the caller
    picks the columns again)."""
    nv, nf, nc = nle.shape[0], ints[0], ints[1]
    na = nv - 6
    r = nrig + 6
    nz = nv - r
    nfv = idx.shape[0] - nrig - nv
    ny = nz + nfv
    m1 = ny + 1
    Msym, Jc, dc, sref, fq, _, _ = _blocks(F, nv, nf, nc)
    rig, dep = idx[:nrig], idx[nrig : nrig + r]
    free, fvar = idx[nrig + r : nrig + nv], idx[nrig + nv :]
    ws, fw = W[:nf], W[nf : 2 * nf]
    lay = wb_project_layout(nv, nf, ny, ng)
    P, q = W[lay[0] : lay[1]].reshape((ny, ny)), W[lay[1] : lay[2]]
    G, h = W[lay[2] : lay[3]].reshape((ng, ny)), W[lay[3] : lay[4]]
    Bd0, Tt0 = W[lay[4] : lay[5]].reshape((nv, m1)), W[lay[5] : lay[6]].reshape((na, m1))
    Ed, o = _carve(W, lay[6], r, r)  # the work arrays
    X, o = _carve(W, o, r, m1)
    Pd, o = _carve(W, o, nv, r)
    Md, o = _carve(W, o, na, r)
    H, o = _carve(W, o, nv, m1)
    Hd, o = _carve(W, o, r, m1)
    PQ, _ = _carve(W, o, m1, m1)
    # E[:, dep] X = [-E[:, free] | (0; J_b,fvar') | e0]: X = [B_dep d0_dep]
    X[...] = 0.0
    for i in range(nrig):  # (no row views in the loops: each costs a reference count)
        ri = rig[i]
        X[i, ny] = -dc[ri]
        for k in range(r):
            Ed[i, k] = Jc[ri, dep[k]]
        for k in range(nz):
            X[i, k] = -Jc[ri, free[k]]
    for i in range(nrig, r):
        b = i - nrig
        X[i, ny] = -nle[b]
        for k in range(nfv):
            X[i, nz + k] = Jc[fvar[k], b]
        for k in range(r):
            Ed[i, k] = Msym[b, dep[k]]
        for k in range(nz):
            X[i, k] = -Msym[b, free[k]]
    if not _finite(Ed):
        return BAD
    if not _solve_in_place(Ed, X):
        return BAD
    for j in range(nf):  # after the solve: nothing written on BAD
        w = ws[j]
        if w == 0.0:
            continue
        res = w * (dc[j] - sref[j])
        for a in range(nv):
            ja = Jc[j, a]
            if ja == 0.0:
                continue
            qv[a] += ja * res
            for b in range(nv):
                Pv[a, b] += w * ja * Jc[j, b]
    Bd0[...] = 0.0
    for k in range(r):
        d = dep[k]
        for j in range(m1):
            Bd0[d, j] = X[k, j]
    for k in range(nz):
        Bd0[free[k], k] = 1.0
    # the products by BLAS on the dependent columns gathered: H = Pv [B d0] + (0 qv),
    # T = M_a [B d0] + (-J_a,act' h_a)
    for k in range(r):
        c = dep[k]
        for a in range(nv):
            Pd[a, k] = Pv[a, c]
        for a in range(na):
            Md[a, k] = Msym[6 + a, c]
    np.dot(Pd, X, H)
    np.dot(Md, X, Tt0)
    for a in range(nv):
        for k in range(nz):
            H[a, k] += Pv[a, free[k]]
        H[a, ny] += qv[a]
    for a in range(na):
        for k in range(nz):
            Tt0[a, k] += Msym[6 + a, free[k]]
        for j in range(nfv):
            Tt0[a, nz + j] -= Jc[fvar[j], 6 + a]
        Tt0[a, ny] += nle[6 + a]
    for k in range(r):
        d = dep[k]
        for j in range(m1):
            Hd[k, j] = H[d, j]
    np.dot(X.T, Hd, PQ)  # [P q] = B' [H_B g] (and a last row not used)
    for i in range(nz):
        fi = free[i]
        for j in range(m1):
            PQ[i, j] += H[fi, j]
    if torque_weight > 0.0:
        PQ += torque_weight * (Tt0.T @ Tt0)
    for i in range(ny):
        for j in range(i, ny):
            P[i, j] = PQ[i, j]
        q[i] = PQ[i, ny]
    for j in range(nfv):
        P[nz + j, nz + j] += fw[fvar[j]]
        q[nz + j] += fq[fvar[j]]
    for i in range(ny):
        for j in range(i + 1, ny):
            P[j, i] = P[i, j]
    if tau_max.shape[0] == 0:
        return OK
    for i in range(na):
        t0 = Tt0[i, ny]
        for j in range(ny):
            G[i, j] = Tt0[i, j]
            G[na + i, j] = -Tt0[i, j]
        h[i] = tau_max[i] - t0
        h[na + i] = tau_max[i] + t0
    return OK


@numba.njit(cache=True)
def wb_project_torques(Tt0: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """The projected formulation's torques ``tau = T y + t0`` (from ``[T t0]``) into
    ``out[:nv - 6]``."""
    ny = y.shape[0]
    for i in range(Tt0.shape[0]):
        acc = Tt0[i, ny]
        for j in range(ny):
            acc += Tt0[i, j] * y[j]
        out[i] = acc


@numba.njit(cache=True)
def wb_unproject(Tt0: np.ndarray, Bd0: np.ndarray, y: np.ndarray, fvar: np.ndarray,
                 out: np.ndarray) -> None:
    """The projected formulation's command into ``out = (tau, dv, f)``: ``tau = T y + t0``,
    ``dv = B y + d0`` (from ``[T t0]``, ``[B d0]``), the forces ``fvar`` from ``y``'s last
    ``fvar.size`` entries (the others zero)."""
    ny, na, nv = y.shape[0], Tt0.shape[0], Bd0.shape[0]
    wb_project_torques(Tt0, y, out)
    for i in range(nv):
        acc = Bd0[i, ny]
        for j in range(ny):
            acc += Bd0[i, j] * y[j]
        out[na + i] = acc
    for i in range(na + nv, out.shape[0]):
        out[i] = 0.0
    nz = ny - fvar.shape[0]
    for k in range(fvar.shape[0]):
        out[na + nv + fvar[k]] = y[nz + k]

