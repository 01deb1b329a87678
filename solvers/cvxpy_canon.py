"""cvxpy's canonical cone form of a DPP QP, as affine maps onto the workbench's canonical QP.

For a DPP model cvxpy keeps the problem data as tensors applied to the parameter vector
``p = [parameters (column-major); 1]`` (its ``ParamConeProg``)::

    P = T_P p,   [q; d] = T_q p,   [A_c | b_c] = T_A p,
    minimise 1/2 x'Px + q'x + d   s.t.   A_c x + b_c in (zero cone) x (nonnegative cone)

:func:`canonical_maps` turns these into one sparse matrix per field of

    minimise 1/2 x'Px + q'x   s.t.   G x <= h,  A x = b,  lb <= x <= ub

(each structural nonzero of the field one row, in column-major order, so that a CSC
matrix's ``data`` is the map's output as it stands). It presolves the structure, once:
an auxiliary variable that cvxpy adds for ``|a'x| <= c`` (in no cost and no equality,
bounded above by one row) is eliminated by adding that row to each of its lower rows
(Fourier-Motzkin, exact here); a row with one variable and a constant coefficient becomes a
bound. Every step is a constant combination of cone rows, so each map stays affine in ``p``
and the duals of the cone rows are recovered from the QP's (:class:`DualMap`).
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
        eq_rows: cone row of each row of ``A`` (the multiplier carries over).
        L_G: (rows of G, nonneg cone rows) constant: ``G = L_G A_nonneg``; the cone rows'
            multipliers are ``-L_G' y_G`` plus the bounds' share.
        L_lb, L_ub: (n, nonneg cone rows), the bound rows likewise with ``1/c`` folded in:
            a bound's multiplier ``z`` gives the cone rows ``-L' z`` (its sign part).
    """

    eq_rows: np.ndarray
    L_G: sp.csr_matrix
    L_lb: sp.csr_matrix
    L_ub: sp.csr_matrix


class Canonical(NamedTuple):
    """The workbench QP's fields as affine maps of cvxpy's parameter vector.

    Attributes:
        n: variables of the QP (cvxpy's canonical ones less the eliminated).
        keep: cvxpy's canonical index of each QP variable.
        fields: ``name -> (T, rows, cols)`` for P, q, G, h, A, b, lb, ub (vectors: cols 0);
            a field absent from the QP is absent here.
        shapes: each matrix field's shape.
        lb_const, ub_const: the bounds' values where no map writes (+-inf).
        d: the row of ``T_q`` giving the objective's constant.
        duals: the map back to the cone rows.
    """

    n: int
    keep: np.ndarray
    fields: dict[str, FieldMap]
    shapes: dict[str, tuple[int, int]]
    lb_const: np.ndarray
    ub_const: np.ndarray
    d: sp.csr_matrix
    duals: DualMap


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


def canonical_maps(pp: Any, user_cols: np.ndarray, presolve: bool = True) -> Canonical:
    """The workbench QP of a ``ParamConeProg`` (see the module docstring).

    Args:
        pp: cvxpy's ``ParamConeProg`` (``get_problem_data(...)[0]["param_prob"]``).
        user_cols: canonical columns of the model's own variables (never eliminated).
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
    keep = np.flatnonzero(alive)
    n = keep.size
    col_of = np.full(n0, -1)
    col_of[keep] = np.arange(n)

    # one-variable rows with a constant coefficient -> bounds
    bound: dict[str, dict[int, dict[int, float]]] = {"lb": {}, "ub": {}}
    rows_G: list[dict[int, float]] = []
    for comb in ineq:
        touched: Any = (
            np.flatnonzero(pat[list(comb)][:, :n0].any(axis=0) & alive) if presolve else []
        )
        if len(touched) == 1:
            j = touched[0]
            _, c, is_const = coefficient(comb, int(j))
            side = "ub" if c > 0 else "lb"
            if is_const and c != 0.0 and col_of[j] not in bound[side]:
                bound[side][int(col_of[j])] = {r: w / c for r, w in comb.items()}
                continue
        rows_G.append(comb)

    pat_csr = sp.csr_matrix(pat[:, :n0])

    def combine(combs: list[dict[int, float]]) -> FieldMap:
        """(T, rows, cols) of the matrix ``L A_c`` on the kept columns (column-major)."""
        L = _dense_rows(combs, list(range(len(combs))), len(combs), 0, m).tocoo()
        counts = np.diff(pat_csr.indptr)[L.col]
        i = np.repeat(L.row, counts)
        r = np.repeat(L.col, counts)
        w = np.repeat(L.data, counts)
        starts = np.repeat(pat_csr.indptr[L.col], counts)
        offset = np.arange(i.size) - np.repeat(np.cumsum(counts) - counts, counts)
        j = pat_csr.indices[starts + offset]
        ok = col_of[j] >= 0
        i, r, w, j = i[ok], r[ok], w[ok], j[ok]
        key = col_of[j] * len(combs) + i  # column-major
        uniq, k = np.unique(key, return_inverse=True)
        T = sp.csr_matrix((w, (k, r + j * m)), shape=(uniq.size, TA.shape[0])) @ TA
        return sp.csr_matrix(T), uniq % len(combs), uniq // len(combs)

    def rhs(combs: list[dict[int, float]], sign: float) -> sp.csr_matrix:
        """``sign * L b_c``: the right-hand sides of the combined rows."""
        data = [sign * w for comb in combs for w in comb.values()]
        rows = [i for i, comb in enumerate(combs) for _ in comb]
        cols = [r + n0 * m for comb in combs for r in comb]
        L = sp.csr_matrix((data, (rows, cols)), shape=(len(combs), TA.shape[0]))
        return sp.csr_matrix(L @ TA)

    vec = lambda T: (sp.csr_matrix(T), np.arange(T.shape[0]), np.zeros(T.shape[0], np.int64))  # noqa: E731
    fields: dict[str, FieldMap] = {}
    shapes: dict[str, tuple[int, int]] = {"P": (n, n)}
    # P, symmetric by construction: (T_ij + T_ji) / 2, column-major over the kept columns
    pi, pj = np.nonzero(p_rows.reshape(n0, n0, order="F")[np.ix_(keep, keep)])
    mask = np.zeros((n, n), dtype=bool)
    mask[pi, pj] = mask[pj, pi] = True
    cj, ci = np.nonzero(mask.T)  # column-major order
    oi, oj = keep[ci], keep[cj]
    k = np.arange(ci.size)
    L_P = sp.csr_matrix(
        (
            np.full(2 * k.size, 0.5),
            (np.concatenate([k, k]), np.concatenate([oi + oj * n0, oj + oi * n0])),
        ),
        shape=(k.size, n0 * n0),
    )
    fields["P"] = (sp.csr_matrix(L_P @ TP), ci.astype(np.int64), cj.astype(np.int64))
    fields["q"] = vec(Tq[keep])
    if rows_G:
        fields["G"] = combine(rows_G)
        fields["h"] = vec(rhs(rows_G, -1.0))
        shapes["G"] = (len(rows_G), n)
    if zero:
        eq = [{r: 1.0} for r in range(zero)]
        fields["A"] = combine(eq)
        fields["b"] = vec(rhs(eq, -1.0))
        shapes["A"] = (zero, n)
    lb_const = np.full(n, -np.inf)
    ub_const = np.full(n, np.inf)
    if pp.lower_bounds is not None:
        lb_const[:] = np.asarray(pp.lower_bounds, dtype=float)[keep]
    if pp.upper_bounds is not None:
        ub_const[:] = np.asarray(pp.upper_bounds, dtype=float)[keep]
    L_bound = {}
    for side in ("lb", "ub"):
        cols = sorted(bound[side])
        combs = [bound[side][j] for j in cols]
        if cols:
            T = rhs(combs, -1.0)
            fields[side] = (T, np.array(cols, dtype=np.int64), np.zeros(len(cols), np.int64))
        L_bound[side] = _dense_rows(combs, cols, n, zero, nonneg)
    if (pp.lower_bounds is not None or pp.upper_bounds is not None) and "lb" not in fields:
        fields["lb"] = (sp.csr_matrix((0, K)), np.zeros(0, np.int64), np.zeros(0, np.int64))
    duals = DualMap(
        np.arange(zero), _dense_rows(rows_G, list(range(len(rows_G))), len(rows_G), zero, nonneg),
        L_bound["lb"], L_bound["ub"],
    )  # fmt: skip
    return Canonical(n, keep, fields, shapes, lb_const, ub_const, Tq[n0], duals)


def _dense_rows(
    combs: list[dict[int, float]], at: list[int], rows: int, zero: int, nonneg: int
) -> sp.csr_matrix:
    """The combinations as a (rows, nonneg) sparse matrix, combination k at row ``at[k]``."""
    data = [w for comb in combs for w in comb.values()]
    ri = [at[k] for k, comb in enumerate(combs) for _ in comb]
    ci = [r - zero for comb in combs for r in comb]
    return sp.csr_matrix((data, (ri, ci)), shape=(rows, nonneg))
