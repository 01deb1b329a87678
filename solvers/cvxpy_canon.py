"""cvxpy's canonical cone form of a DPP QP, as affine maps onto the workbench's canonical QP.

For a DPP model cvxpy keeps the problem data as tensors applied to the parameter vector
``p = [parameters (column-major); 1]`` (its ``ParamConeProg``)::

    P = T_P p,   [q; d] = T_q p,   [A_c | b_c] = T_A p,
    minimise 1/2 x'Px + q'x + d   s.t.   A_c x + b_c in (zero cone) x (nonnegative cone)

:func:`canonical_maps` turns these into one sparse matrix per field of

    minimise 1/2 x'Px + q'x   s.t.   G x <= h,  A x = b,  lb <= x <= ub

(each structural nonzero of the field one row, in column-major order, so that a CSC
matrix's ``data`` is the map's output as it stands). It presolves the structure, once:

- an auxiliary variable that cvxpy adds for ``|a'x| <= c`` (in no cost and no equality,
  bounded by one row on one side) is eliminated by adding that row to each row on the
  other side (Fourier-Motzkin, exact here);
- equalities whose coefficients are constant define variables outside the kept ones
  (cvxpy's ``t = x - x_ref`` of a square, dynamics ``X[k+1] = A X[k] + B U[k]``): solved
  for them, ``x_e = D x_r + s(p)`` with D constant (condensing, :func:`_eliminate`);
- a row with one variable and a constant coefficient becomes a bound (a one-variable
  equality, ``lb = ub``), where at least :data:`BOUNDED_SHARE` of the variables get one;
- :func:`equilibrate` scales rows and columns by constants.

Every step is a constant combination of rows and columns, so each map stays affine in
``p``, and the duals of cvxpy's rows are recovered from the QP's (:class:`DualMap`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from workbench.errors import ProblemError

FieldMap = tuple[sp.csr_matrix, np.ndarray, np.ndarray]
"""(T, rows, cols): the field's structural entries ``(rows[k], cols[k])`` = ``(T @ p)[k]``."""


class DualMap(NamedTuple):
    """How the cone rows' multipliers follow from the QP's.

    Attributes:
        L: (G rows before bounds, nonneg cone rows) constant: ``G = L A_nonneg``; the cone
            rows' multipliers are ``-L' y`` over those rows.
        g_rows: which of them the QP keeps as G rows.
        bounds: per side, rows ``(variable, G row, c)``: the row ``c x_j <= h_i`` became the
            bound, and its multiplier is ``z_j / c`` (the sign part of that side).
        a_rows: the equality rows (of the condensed QP) that the QP keeps as A rows.
        fixed: rows ``(variable, equality row, c)``: ``c x_j = b_i`` became ``lb = ub``,
            its multiplier ``z_j / c``.
    """

    L: sp.csr_matrix
    g_rows: np.ndarray
    bounds: dict[str, np.ndarray]
    a_rows: np.ndarray
    fixed: np.ndarray


class Canonical(NamedTuple):
    """The workbench QP's fields as affine maps of cvxpy's parameter vector.

    Attributes:
        n: variables of the QP.
        cols1: cvxpy's canonical index of each variable left by the ``|.|`` elimination.
        full: the QP over those (before condensing and bounds) as flat tensors, column-major.
        fields: ``name -> (T, rows, cols)`` for P, q, G, h, A, b, lb, ub (vectors: cols 0);
            a field absent from the QP is absent here.
        shapes: each matrix field's shape.
        lb_const, ub_const: the bounds' values where no map writes (+-inf).
        d: the row of ``T_q`` giving the objective's constant.
        duals: the map back to the cone rows.
        elim: the condensing, or None.
        const: the constant's column in ``p``.
        gram: the least-squares condensing (:class:`Gram`), or None.
    """

    n: int
    cols1: np.ndarray
    full: dict[str, tuple[sp.csr_matrix, tuple[int, int]]]
    fields: dict[str, FieldMap]
    shapes: dict[str, tuple[int, int]]
    lb_const: np.ndarray
    ub_const: np.ndarray
    d: sp.csr_matrix
    duals: DualMap
    elim: Any
    const: int
    gram: Any


def _row_info(TA: sp.csr_matrix, m: int, n: int, const: int) -> tuple[Any, Any, Any]:
    """Structure of ``[A_c | b_c]`` (m, n+1): nonzero, coefficient constant, and its value."""
    nnz = np.diff(TA.indptr)
    first = np.where(nnz > 0, TA.indices[np.minimum(TA.indptr[:-1], TA.indices.size - 1)], -1)
    const_only = (nnz == 0) | ((nnz == 1) & (first == const))
    value = np.asarray(TA[:, [const]].todense()).ravel()
    shape = (n + 1, m)  # column-major flattening of (m, n+1)
    return (
        (nnz > 0).reshape(shape).T,
        const_only.reshape(shape).T,
        value.reshape(shape).T,
    )


def canonical_maps(
    pp: Any, user_cols: np.ndarray, presolve: bool = True, keep_cols: np.ndarray | None = None
) -> Canonical:
    """The workbench QP of a ``ParamConeProg`` (see the module docstring).

    Args:
        pp: cvxpy's ``ParamConeProg`` (``get_problem_data(...)[0]["param_prob"]``).
        user_cols: canonical columns of the model's own variables.
        keep_cols: canonical columns the QP keeps (default ``user_cols``); the others are
            eliminated where constant equalities define them.
        presolve: eliminate the ``|.|`` auxiliaries and turn one-variable rows into bounds;
            False keeps cvxpy's canonical QP as it is (what the tests compare entry by entry).
    """
    n0 = int(pp.x.size)
    const = int(pp.param_id_to_col[-1])
    K = int(pp.total_param_size) + 1
    zero, nonneg = int(pp.cone_dims.zero), int(pp.cone_dims.nonneg)
    m = zero + nonneg
    TA = sp.csr_matrix(pp.A) if m else sp.csr_matrix((0, K))
    TP = sp.csr_matrix(pp.P) if pp.P is not None else sp.csr_matrix((n0 * n0, K))
    Tq = sp.csr_matrix(pp.q)
    if getattr(pp, "lb_tensor", None) is not None or getattr(pp, "ub_tensor", None) is not None:
        raise ProblemError(
            "variable bounds given as Parameters (Variable(bounds=[...]) with Parameters) are "
            "not supported; write them as constraints (x >= lo, x <= hi)"
        )
    pat, const_only, coef = _row_info(TA, m, n0, const)
    p_rows = np.diff(TP.indptr) > 0
    in_P = p_rows.reshape(n0, n0).any(axis=0) | p_rows.reshape(n0, n0).any(axis=1)
    in_q = np.diff(Tq.indptr)[:n0] > 0

    # G rows as combinations of nonneg cone rows: G = L A_nonneg, h = -L b_nonneg
    ineq: list[dict[int, float]] = [{zero + r: -1.0} for r in range(nonneg)]
    alive = np.ones(n0, dtype=bool)

    def coefficient(comb: dict[int, float], j: int) -> tuple[bool, float, bool]:
        """(touches column j, its coefficient, constant)."""
        rows = [r for r in comb if pat[r, j]]
        if not rows:
            return False, 0.0, True
        return True, sum(comb[r] * coef[r, j] for r in rows), all(const_only[r, j] for r in rows)

    if presolve and m:
        user = np.zeros(n0, dtype=bool)
        user[user_cols] = True
        free_eq = ~pat[:zero, :n0].any(axis=0)
        lower = np.asarray(pp.lower_bounds) if pp.lower_bounds is not None else None
        upper = np.asarray(pp.upper_bounds) if pp.upper_bounds is not None else None
        for j in np.flatnonzero(~user & ~in_P & ~in_q & free_eq):
            if (lower is not None and lower[j] > -np.inf) or (
                upper is not None and upper[j] < np.inf
            ):
                continue
            up: list[tuple[int, float]] = []
            lo: list[tuple[int, float]] = []
            ok = True
            for i, comb in enumerate(ineq):
                touches, c, is_const = coefficient(comb, int(j))
                if touches:
                    ok &= is_const and c != 0.0
                    (up if c > 0 else lo).append((i, c))
            if not ok or not up or not lo or min(len(up), len(lo)) != 1:
                continue
            one, many = (up, lo) if len(up) == 1 else (lo, up)
            (i1, c1), new = one[0], []
            for i2, c2 in many:
                comb = {r: w / abs(c2) for r, w in ineq[i2].items()}
                for r, w in ineq[i1].items():
                    comb[r] = comb.get(r, 0.0) + w / abs(c1)
                new.append(comb)
            gone = {i1, *(i for i, _ in many)}
            ineq = [c for i, c in enumerate(ineq) if i not in gone] + new
            alive[j] = False
    cols1 = np.flatnonzero(alive)
    n1 = cols1.size
    col1 = np.full(n0, -1)
    col1[cols1] = np.arange(n1)
    pat_csr = sp.csr_matrix(pat[:, :n0])

    def combine(combs: list[dict[int, float]]) -> sp.csr_matrix:
        """The flat tensor (rows * n1, K), column-major, of the matrix ``L A_c``."""
        mc = len(combs)
        L = _rows_matrix(combs, mc, 0, m).tocoo()
        counts = np.diff(pat_csr.indptr)[L.col]
        i = np.repeat(L.row, counts)
        r = np.repeat(L.col, counts)
        w = np.repeat(L.data, counts)
        starts = np.repeat(pat_csr.indptr[L.col], counts)
        offset = np.arange(i.size) - np.repeat(np.cumsum(counts) - counts, counts)
        j = pat_csr.indices[starts + offset]
        ok = col1[j] >= 0
        i, r, w, j = i[ok], r[ok], w[ok], j[ok]
        Lf = sp.csr_matrix((w, (col1[j] * mc + i, r + j * m)), shape=(mc * n1, TA.shape[0]))
        return sp.csr_matrix(Lf @ TA)

    def rhs(combs: list[dict[int, float]]) -> sp.csr_matrix:
        """``-L b_c``: the right-hand sides of the combined rows."""
        L = _rows_matrix(combs, len(combs), 0, m)
        B = TA[np.arange(m) + n0 * m]
        return sp.csr_matrix(-(L @ B))

    # the full QP over the variables left by the |.| elimination
    sym = p_rows.reshape(n0, n0, order="F")[np.ix_(cols1, cols1)]
    pi, pj = np.nonzero(sym | sym.T)
    oi, oj = cols1[pi], cols1[pj]
    k = pi + pj * n1
    L_P = sp.csr_matrix(
        (np.full(2 * k.size, 0.5), (np.concatenate([k, k]),
         np.concatenate([oi + oj * n0, oj + oi * n0]))),
        shape=(n1 * n1, n0 * n0),
    )
    full = {
        "P": (sp.csr_matrix(L_P @ TP), (n1, n1)),
        "q": (sp.csr_matrix(Tq[cols1]), (n1, 1)),
        "G": (combine(ineq), (len(ineq), n1)),
        "h": (rhs(ineq), (len(ineq), 1)),
        "A": (combine([{r: 1.0} for r in range(zero)]), (zero, n1)),
        "b": (rhs([{r: 1.0} for r in range(zero)]), (zero, 1)),
    }
    fields = dict(full)
    elim = (
        _eliminate(full, const, user_cols if keep_cols is None else keep_cols, col1)
        if presolve
        else None
    )
    if elim is not None:
        fields = elim.fields
    n = n1 if elim is None else elim.rcols.size
    gram = None
    if presolve:
        keep1 = col1[user_cols if keep_cols is None else keep_cols]
        kept = np.zeros(n1, dtype=bool)
        kept[keep1[keep1 >= 0]] = True
        gram = _gram(fields, const, kept if elim is None else kept[elim.rcols])
        if gram is not None:
            fields = gram.fields
            n = gram.ycols.size
    G, _ = fields["G"]
    mg = len(ineq)
    g_rows = list(range(mg))
    bounds: dict[str, dict[int, tuple[int, float]]] = {"lb": {}, "ub": {}}
    if presolve and mg:
        g_rows = []
        for i, single in enumerate(_single_columns(G, mg, n, const)):
            if single is not None:
                jb, c = single
                side = "ub" if c > 0 else "lb"
                if jb not in bounds[side]:
                    bounds[side][jb] = (i, c)
                    continue
            g_rows.append(i)
    A, (ma, _) = fields["A"]
    T_b = fields["b"][0]
    a_rows = list(range(ma))
    fixed: dict[int, tuple[int, float]] = {}  # one-variable equalities -> lb = ub
    if presolve and ma:
        a_rows = []
        for i, single in enumerate(_single_columns(A, ma, n, const)):
            if single is not None:
                jb, c = single
                if jb not in fixed and jb not in bounds["lb"] and jb not in bounds["ub"]:
                    fixed[jb] = (i, c)
                    continue
            a_rows.append(i)
    if 0 < len(set(bounds["lb"]) | set(bounds["ub"]) | set(fixed)) < BOUNDED_SHARE * n:
        # a handful of bounds would give the backend n bound rows (DAQP's, OSQP's): keep rows
        g_rows, a_rows = list(range(mg)), list(range(ma))
        bounds, fixed = {"lb": {}, "ub": {}}, {}
    out: dict[str, FieldMap] = {}
    shapes: dict[str, tuple[int, int]] = {"P": (n, n)}
    out["P"] = _entries(*fields["P"])
    out["q"] = _entries(*fields["q"])
    if gram is not None:  # the Gram block's entries are structural even where T is zero
        g = gram.gcols
        out["P"] = _with_pattern(out["P"], np.repeat(g, g.size), np.tile(g, g.size), n)
        out["q"] = _with_pattern(out["q"], g, np.zeros(g.size, np.int64), n)
    T_h = fields["h"][0]
    if g_rows:
        rows = np.array(g_rows)
        Tg = fields["G"][0][(rows[:, None] + np.arange(n)[None, :] * mg).T.ravel()]
        out["G"] = _entries(sp.csr_matrix(Tg), (rows.size, n))
        out["h"] = _entries(sp.csr_matrix(T_h[rows]), (rows.size, 1))
        shapes["G"] = (rows.size, n)
    if a_rows:
        rows = np.array(a_rows)
        Ta = A[(rows[:, None] + np.arange(n)[None, :] * ma).T.ravel()]
        out["A"] = _entries(sp.csr_matrix(Ta), (rows.size, n))
        out["b"] = _entries(sp.csr_matrix(T_b[rows]), (rows.size, 1))
        shapes["A"] = (rows.size, n)
    lb_const = np.full(n, -np.inf)
    ub_const = np.full(n, np.inf)
    if pp.lower_bounds is not None or pp.upper_bounds is not None:
        raise ProblemError(
            "variable bounds (Variable(bounds=[...])) are not supported; write them as "
            "constraints (x >= lo, x <= hi)"
        )
    for side in ("lb", "ub"):
        rows_T = {j: T_h[i] / c for j, (i, c) in bounds[side].items()}
        rows_T.update({j: T_b[i] / c for j, (i, c) in fixed.items()})
        js = sorted(rows_T)
        if js:
            out[side] = (
                sp.csr_matrix(sp.vstack([rows_T[j] for j in js])),
                np.array(js, dtype=np.int64),
                np.zeros(len(js), np.int64),
            )
    table = lambda b: np.array([[j, i, c] for j, (i, c) in sorted(b.items())]).reshape(-1, 3)  # noqa: E731
    duals = DualMap(
        _rows_matrix(ineq, mg, zero, nonneg), np.array(g_rows, dtype=np.int64),
        {side: table(b) for side, b in bounds.items()}, np.array(a_rows, dtype=np.int64),
        table(fixed),
    )
    return Canonical(
        n, cols1, full, out, shapes, lb_const, ub_const, Tq[n0], duals, elim, const, gram
    )


BOUNDED_SHARE = 0.125
"""One-variable rows become bounds only where at least this share of the variables gets
one: the 160-step ZMP QP's single bounded jerk made DAQP carry 160 bound rows (and each
tick validate and refill 2 x 160 bounds) for one row pair."""


def _single_columns(T: sp.csr_matrix, m: int, n: int, const: int) -> list[Any]:
    """Per row of the (m, n) flat tensor ``T``: ``(column, coefficient)`` if the row has one
    variable with a constant nonzero coefficient (a bound), else None."""
    nnz = np.diff(T.indptr).reshape(n, m).T > 0
    cmask = _constant_rows(T, const).reshape(n, m).T
    value = np.asarray(T[:, [const]].todense()).ravel().reshape(n, m).T
    out: list[Any] = []
    for i in range(m):
        cols = np.flatnonzero(nnz[i])
        ok = cols.size == 1 and cmask[i, cols[0]] and value[i, cols[0]] != 0.0
        out.append((int(cols[0]), float(value[i, cols[0]])) if ok else None)
    return out


def _constant_rows(T: sp.csr_matrix, const: int) -> np.ndarray:
    """Rows of a tensor that no Parameter reaches (empty, or the constant column only)."""
    nnz = np.diff(T.indptr)
    last = T.indices[np.maximum(T.indptr[1:] - 1, 0)] if T.indices.size else np.zeros(nnz.size)
    return (nnz == 0) | ((nnz == 1) & (last == const))


def _entries(T: sp.csr_matrix, shape: tuple[int, int]) -> FieldMap:
    """A flat (column-major) tensor as (T on the structural nonzeros, their rows, cols)."""
    T = sp.csr_matrix(T)
    T.eliminate_zeros()
    nz = np.flatnonzero(np.diff(T.indptr) > 0)
    return sp.csr_matrix(T[nz]), (nz % shape[0]).astype(np.int64), (nz // shape[0]).astype(np.int64)


def _rows_matrix(combs: list[dict[int, float]], rows: int, zero: int, cols: int) -> sp.csr_matrix:
    """The combinations as a (rows, cols) sparse matrix over cone rows ``zero ..``."""
    data = [w for comb in combs for w in comb.values()]
    ri = [k for k, comb in enumerate(combs) for _ in comb]
    ci = [r - zero for comb in combs for r in comb]
    return sp.csr_matrix((data, (ri, ci)), shape=(rows, cols))


class Elimination(NamedTuple):
    """Variables solved from constant equalities, ``x_e = D x_r + s(p)`` (condensing).

    Attributes:
        rcols, ecols: kept and eliminated columns (of the QP before elimination).
        D: (e, r) constant.
        Ts: (e, K) tensor of ``s(p)``.
        rows: the equality rows solved for ``x_e`` (their multipliers follow from
            stationarity, with ``C_ee``); ``rest`` the rows the QP keeps.
        C_ee: the constant block of those rows on ``x_e``.
        fields: the QP's flat tensors over ``x_r``.
    """

    rcols: np.ndarray
    ecols: np.ndarray
    D: np.ndarray
    Ts: sp.csr_matrix
    rows: np.ndarray
    rest: np.ndarray
    C_ee: np.ndarray
    fields: dict[str, tuple[sp.csr_matrix, tuple[int, int]]]


def _dense_const(T: sp.csr_matrix, shape: tuple[int, int], const: int) -> np.ndarray:
    """The constant part of a flat tensor as a dense matrix."""
    return np.asarray(T[:, [const]].todense()).reshape(shape, order="F")


def _eliminate(
    full: dict[str, tuple[sp.csr_matrix, tuple[int, int]]], const: int, keep: np.ndarray,
    col1: np.ndarray,
) -> Elimination | None:
    """Solve constant equality rows for variables outside ``keep`` whose every coefficient
    (in P, G and A) is constant, by Gauss-Jordan with partial pivoting; None if none can be."""
    TA, (ma, n) = full["A"]
    if not ma:
        return None
    cand = np.ones(n, dtype=bool)
    cand[col1[keep][col1[keep] >= 0]] = False
    for name in ("P", "G", "A"):
        T, shape = full[name]
        var = ~_constant_rows(T, const).reshape(shape, order="F")
        cand &= ~var.any(axis=0)
        if name == "P":
            cand &= ~var.any(axis=1)
    row_const = ~(~_constant_rows(TA, const).reshape((ma, n), order="F")).any(axis=1)
    A0 = _dense_const(TA, (ma, n), const)
    E = np.flatnonzero(row_const)
    M = A0[E]  # a copy: Gauss-Jordan on the constant rows, one pivot per row
    scale = np.maximum(1.0, np.abs(M).max(axis=1, initial=0.0))
    rows, ecols = [], []
    free = cand.copy()
    for k, r in enumerate(E):
        c = np.flatnonzero(free & (M[k] != 0.0))
        if not c.size:
            continue
        j = int(c[np.argmax(np.abs(M[k, c]))])
        if abs(M[k, j]) <= 1e-9 * scale[k]:
            continue
        nz = np.flatnonzero(M[:, j])
        nz = nz[nz != k]
        if nz.size:
            M[nz] -= np.outer(M[nz, j] / M[k, j], M[k])
        rows.append(int(r))
        ecols.append(j)
        free[j] = False
    if not rows:
        return None
    rows_a, ecols_a = np.array(rows), np.array(ecols)
    rcols = np.setdiff1d(np.arange(n), ecols_a)
    rest = np.setdiff1d(np.arange(ma), rows_a)
    C_ee = A0[np.ix_(rows_a, ecols_a)]
    C_inv = np.linalg.inv(C_ee)
    D = -C_inv @ A0[np.ix_(rows_a, rcols)]
    S = np.zeros((n, rcols.size))
    S[rcols, np.arange(rcols.size)] = 1.0
    S[ecols_a] = D
    Tb = full["b"][0]
    Ts = sp.csr_matrix(C_inv @ Tb[rows_a].toarray())

    def times_S(name: str, row_sel: np.ndarray | None = None, left: bool = False) -> Any:
        """The flat tensor of ``M S`` (``S' M S`` for P) over the kept rows ``row_sel``."""
        T, (mr, _) = full[name]
        sel = np.arange(mr) if row_sel is None else row_sel
        rr = rcols if left else sel
        idx = (rr[:, None] + rcols[None, :] * mr).T.ravel()
        mask = np.ones(T.shape[1])
        mask[const] = 0.0
        var = sp.csr_matrix(T[idx] @ sp.diags(mask))
        M0 = _dense_const(T, (mr, n), const)
        C = S.T @ M0 @ S if left else M0[sel] @ S
        cvec = sp.csr_matrix((C.ravel(order="F"), (np.arange(C.size), np.full(C.size, const))),
                             shape=(C.size, T.shape[1]))
        out = var + cvec
        out.eliminate_zeros()
        return sp.csr_matrix(out), M0

    P_r, P0 = times_S("P", left=True)
    fields = {"P": (P_r, (rcols.size, rcols.size))}
    Tq = full["q"][0]
    fields["q"] = (sp.csr_matrix(S.T @ Tq.toarray() + S.T @ P0[:, ecols_a] @ Ts.toarray()),
                   (rcols.size, 1))
    G_r, G0 = times_S("G")
    mg = full["G"][1][0]
    fields["G"] = (G_r, (mg, rcols.size))
    fields["h"] = (sp.csr_matrix(full["h"][0].toarray() - G0[:, ecols_a] @ Ts.toarray()), (mg, 1))
    if rest.size:
        A_r, _ = times_S("A", rest)
        fields["A"] = (A_r, (rest.size, rcols.size))
        Tb_r = Tb[rest].toarray() - A0[np.ix_(rest, ecols_a)] @ Ts.toarray()
        fields["b"] = (sp.csr_matrix(Tb_r), (rest.size, 1))
    else:
        fields["A"] = (sp.csr_matrix((0, Tb.shape[1])), (0, rcols.size))
        fields["b"] = (sp.csr_matrix((0, Tb.shape[1])), (0, 1))
    return Elimination(rcols, ecols_a, D, Ts, rows_a, rest, C_ee, fields)


class Scaling(NamedTuple):
    """Constant equilibration ``x = D x~``, rows of G and A times ``E``.

    Attributes:
        D: (n,) column scale.
        E_G, E_A: row scales of G and A.
    """

    D: np.ndarray
    E_G: np.ndarray
    E_A: np.ndarray


def gram_maps(canon: Canonical) -> None:
    """Put the Gram stage's ``M`` (row-major) and ``c`` maps into ``canon.fields`` as
    ``gM``, ``gc`` (unscaled; :func:`equilibrate` rescales ``gM``)."""
    gram = canon.gram
    if gram is not None:
        k = gram.T_M.shape[0]
        canon.fields["gM"] = (gram.T_M, np.arange(k), np.zeros(k, np.int64))
        kc = gram.T_c.shape[0]
        canon.fields["gc"] = (gram.T_c, np.arange(kc), np.zeros(kc, np.int64))


def equilibrate(canon: Canonical, p: np.ndarray, iterations: int = 10) -> Scaling:
    """Ruiz equilibration of the QP's matrices at ``p`` (the compile-time Parameters); the
    cost is not scaled (OSQP and SCS then met the acceptance on fewer forms). Scales the
    maps of ``canon.fields`` in place (constant diagonal factors, so each stays affine)."""
    n = canon.n
    mats = {}
    for name in ("P", "G", "A"):
        if name in canon.fields:
            T, rows, cols = canon.fields[name]
            mats[name] = sp.csr_matrix((T @ p, (rows, cols)), shape=canon.shapes[name])
    gram = canon.gram
    if gram is not None:
        g = gram.gcols
        M = (gram.T_M @ p).reshape(gram.rows.size, g.size)
        block = np.zeros((n, n))
        block[np.ix_(g, g)] = M.T @ (gram.D[:, None] * M)
        mats["P"] = sp.csr_matrix(mats["P"] + block)
    mg = canon.shapes.get("G", (0, n))[0]
    ma = canon.shapes.get("A", (0, n))[0]
    D, E_G, E_A = np.ones(n), np.ones(mg), np.ones(ma)

    def colmax(M: sp.csr_matrix | None, size: int, axis: int) -> np.ndarray:
        if M is None or M.nnz == 0:
            return np.zeros(size)
        return np.asarray(abs(M).max(axis=axis).todense()).ravel()

    for _ in range(iterations):
        P = mats["P"].multiply(np.outer(D, D)) if "P" in mats else None
        G = sp.csr_matrix(mats["G"].multiply(np.outer(E_G, D))) if "G" in mats else None
        A = sp.csr_matrix(mats["A"].multiply(np.outer(E_A, D))) if "A" in mats else None
        col = np.maximum.reduce([colmax(P, n, 0), colmax(G, n, 0), colmax(A, n, 0)])
        D /= np.sqrt(np.where(col > 0, col, 1.0))
        if G is not None:
            r = colmax(G, mg, 1)
            E_G /= np.sqrt(np.where(r > 0, r, 1.0))
        if A is not None:
            r = colmax(A, ma, 1)
            E_A /= np.sqrt(np.where(r > 0, r, 1.0))
    factor = {
        "P": lambda r, k: D[r] * D[k],
        "q": lambda r, k: D[r],
        "G": lambda r, k: E_G[r] * D[k],
        "h": lambda r, k: E_G[r],
        "A": lambda r, k: E_A[r] * D[k],
        "b": lambda r, k: E_A[r],
        "lb": lambda r, k: 1.0 / D[r],
        "ub": lambda r, k: 1.0 / D[r],
    }
    for name, (T, rows, cols) in list(canon.fields.items()):
        if name not in factor:
            continue
        f = factor[name](rows, cols)
        canon.fields[name] = (sp.csr_matrix(sp.diags(f) @ T), rows, cols)
    if gram is not None:  # x = D x~: M's columns times D
        g = gram.gcols
        scaled = np.tile(D[g], gram.rows.size)
        canon.fields["gM"] = (sp.csr_matrix(sp.diags(scaled) @ gram.T_M), np.arange(scaled.size),
                              np.zeros(scaled.size, np.int64))
    canon.lb_const[:] /= D
    canon.ub_const[:] /= D
    return Scaling(D, E_G, E_A)


class Gram(NamedTuple):
    """Auxiliaries ``t = M(p) y + c(p)`` of ``1/2 t' D t`` folded into the cost (cvxpy's
    ``sum_squares(W f - w)`` with ``W`` a Parameter): ``P_y += M' D M``, ``q_y += M' D c``,
    each tick by :func:`solvers.cvxpy_model.gram_update` after the affine maps (``M`` and
    ``c`` are affine, their product is not).

    Attributes:
        ycols, tcols: kept and folded columns (of the QP before this step).
        rows: the equality row defining each ``t``; ``kept_rows`` the rows the QP keeps.
        e: each row's constant coefficient on its ``t``.
        D: each ``t``'s constant cost weight (P's diagonal).
        gcols: the kept columns (indices into ``ycols``) that ``M`` touches.
        T_M: (k * g, K) the flat tensor of ``M[:, gcols]``, row-major; T_c: (k, K).
        fields: the QP's flat tensors over ``ycols`` (the affine parts).
    """

    ycols: np.ndarray
    tcols: np.ndarray
    rows: np.ndarray
    kept_rows: np.ndarray
    e: np.ndarray
    D: np.ndarray
    gcols: np.ndarray
    T_M: sp.csr_matrix
    T_c: sp.csr_matrix
    fields: dict[str, tuple[sp.csr_matrix, tuple[int, int]]]


def _gram(
    fields: dict[str, tuple[sp.csr_matrix, tuple[int, int]]], const: int, kept: np.ndarray
) -> Gram | None:
    """Find the auxiliaries outside ``kept`` that appear only on P's diagonal (constant,
    > 0) and in one equality row each (constant coefficient), and fold them (:class:`Gram`)."""
    TP, (n, _) = fields["P"]
    TA, (ma, _) = fields["A"]
    if not ma:
        return None
    Tq, _ = fields["q"]
    TG, (mg, _) = fields["G"]
    p_nz = (np.diff(TP.indptr) > 0).reshape(n, n, order="F")
    p_const = _constant_rows(TP, const).reshape(n, n, order="F")
    p_diag = np.asarray(TP[np.arange(n) * (n + 1)][:, [const]].todense()).ravel()
    off = p_nz.copy()
    off[np.diag_indices(n)] = False
    a_nz = (np.diff(TA.indptr) > 0).reshape(ma, n, order="F")
    a_const = _constant_rows(TA, const).reshape(ma, n, order="F")
    a_val = np.asarray(TA[:, [const]].todense()).ravel().reshape(ma, n, order="F")
    g_nz = (
        (np.diff(TG.indptr) > 0).reshape(mg, n, order="F").any(axis=0) if mg else np.zeros(n, bool)
    )
    cand = (
        ~kept & ~off.any(axis=0) & ~off.any(axis=1) & p_const.diagonal() & (p_diag > 0)
        & (np.diff(Tq.indptr)[:n] == 0) & ~g_nz & (a_nz.sum(axis=0) == 1)
    )
    tcols, rows, used = [], [], set()
    for j in np.flatnonzero(cand):
        r = int(np.flatnonzero(a_nz[:, j])[0])
        if r in used or not a_const[r, j] or a_val[r, j] == 0.0:
            continue  # one folded t per row
        tcols.append(int(j))
        rows.append(r)
        used.add(r)
    if not tcols:
        return None
    t_arr, r_arr = np.array(tcols), np.array(rows)
    ycols = np.setdiff1d(np.arange(n), t_arr)
    kept_rows = np.setdiff1d(np.arange(ma), r_arr)
    e = a_val[r_arr, t_arr]
    D = p_diag[t_arr]
    gcols = np.flatnonzero(a_nz[np.ix_(r_arr, ycols)].any(axis=0))
    g = gcols.size
    idx = (r_arr[:, None] + ycols[gcols][None, :] * ma).ravel()  # row-major (r, a)
    scale = np.repeat(-1.0 / e, g)
    T_M = sp.csr_matrix(sp.diags(scale) @ TA[idx])
    T_c = sp.csr_matrix(sp.diags(1.0 / e) @ fields["b"][0][r_arr])
    ny = ycols.size

    def restrict(T: sp.csr_matrix, rows_: np.ndarray, m: int, cols_: np.ndarray) -> Any:
        return sp.csr_matrix(T[(rows_[:, None] + cols_[None, :] * m).T.ravel()])

    new = {
        "P": (restrict(TP, ycols, n, ycols), (ny, ny)),
        "q": (sp.csr_matrix(Tq[ycols]), (ny, 1)),
        "G": (restrict(TG, np.arange(mg), mg, ycols), (mg, ny)),
        "h": fields["h"],
        "A": (restrict(TA, kept_rows, ma, ycols), (kept_rows.size, ny)),
        "b": (sp.csr_matrix(fields["b"][0][kept_rows]), (kept_rows.size, 1)),
    }
    return Gram(ycols, t_arr, r_arr, kept_rows, e, D, gcols, T_M, T_c, new)


def _with_pattern(fm: FieldMap, rows: np.ndarray, cols: np.ndarray, nrows: int) -> FieldMap:
    """A field map with the entries ``(rows, cols)`` added as structural (zero maps where
    new), kept in column-major order."""
    T, r0, c0 = fm
    key0 = c0 * nrows + r0
    key = np.union1d(key0, cols * nrows + rows)
    pos = np.searchsorted(key, key0)
    Tc = T.tocoo()
    T_new = sp.csr_matrix((Tc.data, (pos[Tc.row], Tc.col)), shape=(key.size, T.shape[1]))
    return T_new, (key % nrows).astype(np.int64), (key // nrows).astype(np.int64)
