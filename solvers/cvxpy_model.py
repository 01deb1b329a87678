"""A DPP cvxpy model compiled once to the canonical QP; each tick its Parameters become the
QP's numbers through the compiled affine map, with no cvxpy call.

cvxpy canonicalises the model once (``get_problem_data``); :mod:`solvers.cvxpy_canon` turns
its parameter-to-data tensors into one sparse matrix per QP field, restricted to the
field's fixed sparsity pattern, after a presolve that gives the hand-written forms' QPs
(auxiliaries of ``|.|`` and of squares removed, constant equalities condensed, bounds,
equilibration). :meth:`CvxpyModel.update` validates the new Parameter
values, writes them into the parameter vector ``p = [parameters; 1]`` and refills each field
that depends on them with one compiled sparse product, in place, returning those fields for
``Backend.update(changed)``. Values and duals map back to the model's variables and
constraints by index arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
import qpsolvers
import scipy.sparse as sp

from solvers import kernels
from solvers.cvxpy_canon import Canonical, canonical_maps, equilibrate, gram_maps
from workbench.errors import ProblemError


@numba.njit(cache=True)
def affine_map(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, p: np.ndarray, out: np.ndarray,
    where: np.ndarray,
) -> None:
    """``out[where[k]] = (T p)[k]`` for the CSR matrix ``T``: one field's new numbers."""
    for k in range(where.size):
        s = 0.0
        for i in range(indptr[k], indptr[k + 1]):
            s += data[i] * p[indices[i]]
        out[where[k]] = s


@numba.njit(cache=True)
def _check_ranges(p: np.ndarray, prev: np.ndarray, ranges: np.ndarray) -> int:
    """New Parameter values in ``p`` (``ranges[k] = start, stop, sign, fields``): ``-1 - k``
    for the first slice holding a NaN, an infinity or (sign 1 / -1: declared nonneg /
    nonpos) the other sign; else the fields (bits) of the slices that differ from ``prev``."""
    changed = 0
    for k in range(ranges.shape[0]):
        sign = ranges[k, 2]
        differs = False
        for i in range(ranges[k, 0], ranges[k, 1]):
            x = p[i]
            if not abs(x) < np.inf or (sign > 0 and x < 0.0) or (sign < 0 and x > 0.0):
                return -1 - k
            differs |= x != prev[i]
        if differs:
            changed |= ranges[k, 3]
    return changed


_F64 = np.dtype(np.float64)


_FIELDS = ("P", "q", "G", "h", "A", "b", "lb", "ub", "gM", "gc")
"""The QP's fields, then the Gram stage's ``M`` and ``c`` (scratch in the same buffer)."""
_GRAM = 1 | 2 | 256 | 512  # P, q, gM, gc: refilled together, then the Gram terms added


_GRAM_BLAS = 20_000
"""``k g^2`` above which the Gram product goes to BLAS (numba's ``np.dot``): on the
condensed MPC's (100 x 120) ``M``, 1.5 ms in the loops against 0.14 ms."""


@numba.njit(cache=True)
def gram_update(
    buf: np.ndarray, m_off: int, c_off: int, k: int, g: int, D: np.ndarray, ppos: np.ndarray,
    qpos: np.ndarray,
) -> None:
    """``P[gcols, gcols] += M' D M``, ``q[gcols] += M' D c`` in the buffer, with ``M``
    (k, g) row-major at ``m_off`` and ``c`` at ``c_off`` (:class:`solvers.cvxpy_canon.Gram`)."""
    if k * g * g > _GRAM_BLAS:
        M = buf[m_off : m_off + k * g].reshape((k, g))
        W = M * D.reshape((k, 1))
        G = np.dot(M.T, W)
        qv = np.dot(W.T, buf[c_off : c_off + k])
        for a in range(g):
            buf[qpos[a]] += qv[a]
            for b in range(g):
                buf[ppos[a * g + b]] += G[a, b]
        return
    for a in range(g):
        sq = 0.0
        for r in range(k):
            sq += buf[m_off + r * g + a] * D[r] * buf[c_off + r]
        buf[qpos[a]] += sq
        for b in range(g):
            s = 0.0
            for r in range(k):
                s += buf[m_off + r * g + a] * D[r] * buf[m_off + r * g + b]
            buf[ppos[a * g + b]] += s


@numba.njit(cache=True)
def check_and_fill(
    p: np.ndarray, prev: np.ndarray, ranges: np.ndarray, expect: int, indptr: np.ndarray,
    indices: np.ndarray, data: np.ndarray, where: np.ndarray, buf: np.ndarray, m_off: int,
    c_off: int, k: int, g: int, D: np.ndarray, ppos: np.ndarray, qpos: np.ndarray,
) -> int:
    """A tick's map in one call: :func:`_check_ranges`, and where the fields that changed
    are those expected (``expect``: the map ``indptr, indices, data, where`` refills them),
    the refill (:func:`affine_map`, then :func:`gram_update` where ``g > 0``) and
    ``prev[:] = p``. Returns the mask as :func:`_check_ranges` does (nothing written where
    it is not ``expect``)."""
    mask = _check_ranges(p, prev, ranges)
    if mask != expect:
        return mask
    affine_map(indptr, indices, data, p, buf, where)
    if g > 0:
        gram_update(buf, m_off, c_off, k, g, D, ppos, qpos)
    prev[:] = p
    return mask


def _culprit(expr: Any, ok: str) -> Any:
    """The smallest sub-expression of ``expr`` whose ``ok`` test (a method name) fails."""
    while True:
        bad = [a for a in getattr(expr, "args", ()) if not getattr(a, ok)()]
        if not bad:
            return expr
        expr = bad[0]


def _refuse(problem: Any) -> None:
    """Raise ProblemError naming the first expression that keeps ``problem`` from being a
    minimising DPP QP."""
    import cvxpy as cp
    from cvxpy.constraints import Equality, Inequality, NonNeg, NonPos, Zero

    if not isinstance(problem, cp.Problem):
        raise ProblemError(f"expected a cvxpy.Problem, got {type(problem).__name__}")
    obj = problem.objective
    if isinstance(obj, cp.Maximize):
        raise ProblemError(
            f"the cvxpy model maximises {obj.expr}; write it as Minimize of its negation"
        )
    for v in problem.variables():
        if v.attributes["boolean"] or v.attributes["integer"]:
            raise ProblemError(f"Variable {v.name()} is integer or boolean; a QP is continuous")
    if not obj.is_dcp():
        raise ProblemError(
            f"the objective is not convex (not DCP): {_culprit(obj.expr, 'is_convex')} in "
            f"{obj.expr} (a Parameter multiplying a convex term must be declared nonneg=True)"
        )
    for c in problem.constraints:
        if not c.is_dcp():
            raise ProblemError(f"the constraint {c} is not convex (not DCP)")
        if type(c) in (Inequality, NonPos, NonNeg):
            if not c.expr.is_pwl():
                raise ProblemError(
                    f"the constraint {c} is not a QP constraint: an inequality must be "
                    "piecewise affine"
                )
        elif type(c) not in (Equality, Zero):
            raise ProblemError(
                f"the constraint {c} is a {type(c).__name__} cone, not a QP constraint"
            )
    if not obj.expr.is_qpwa():
        raise ProblemError(
            f"the objective is not quadratic (not a QP): {_culprit(obj.expr, 'is_qpwa')} "
            f"in {obj.expr}"
        )
    if not obj.expr.is_dpp():
        raise ProblemError(
            f"the objective is not DPP: {_culprit(obj.expr, 'is_dpp')}; Parameters must enter "
            "affinely (a Parameter times a Parameter, or inside a square, is not)"
        )
    for c in problem.constraints:
        if not c.is_dpp():
            raise ProblemError(
                f"the constraint {c} is not DPP: {_culprit(c, 'is_dpp')}; Parameters must "
                "enter affinely (a Parameter times a Parameter is not)"
            )
    for prm in problem.parameters():
        if prm.value is None:
            raise ProblemError(
                f"Parameter {prm.name()} has no value; give every Parameter a value before "
                "compiling",
                field=prm.name(),
            )


class CvxpyModel:
    """A minimising DPP cvxpy QP compiled to the workbench's canonical QP.

    Args:
        problem: a ``cvxpy.Problem``: DPP, a QP (``is_qp()``), minimising, every Parameter
            with a value.
        sparse: the QP's matrices as CSC (for sparse backends) rather than dense arrays.
        presolve: eliminate the auxiliaries of ``|.|``, solve constant equalities for the
            variables outside ``keep`` (condensing: ``x_e = D x_r + s(p)``, where every
            coefficient of ``x_e`` is constant) and turn one-variable rows into bounds
            (False: cvxpy's canonical QP entry for entry).
        keep: an expression selecting the variables the QP keeps (e.g. ``form.x``; default
            all of the model's variables; only cvxpy's auxiliaries are condensed out).
        scale: equilibrate the QP once, at the compile-time Parameter values (Ruiz on the
            matrices; constant diagonal factors): the backend solves ``x = D x~``
            and judges its residuals there; :meth:`value`, :meth:`duals` undo it.

    Raises:
        ProblemError: the model is not DPP, not a QP, or maximises (naming the expression).

    Usage::

        model = CvxpyModel(form.problem)            # compile once
        backend.setup(model.problem)
        changed = model.update(W=W, w_des=w)        # per tick: no cvxpy call
        backend.update(changed)
        sol = backend.solve()
        f = model.value(form.x, sol.x)              # duals: model.duals(sol)
    """

    def __init__(
        self,
        problem: Any,
        sparse: bool = False,
        presolve: bool = True,
        keep: Any = None,
        scale: bool = True,
    ) -> None:
        import cvxpy as cp

        _refuse(problem)
        self.cvxpy_problem = problem
        data, _, inverse = problem.get_problem_data(cp.OSQP)
        pp = data["param_prob"]
        ids = {v.id for v in problem.variables()}
        # the last reduction's layout is the canonical x (earlier ones precede auxiliaries)
        offsets = [i.var_offsets for i in inverse if ids <= set(getattr(i, "var_offsets", ()))]
        self._offsets = offsets[-1]
        user = [
            np.arange(k, k + v.size) for v in problem.variables() for k in [self._offsets[v.id]]
        ]
        user_cols = np.concatenate(user) if user else np.zeros(0, np.int64)
        self._n_canon = int(pp.x.size)
        keep_cols = None if keep is None else self._canonical(keep)
        self.canon: Canonical = canonical_maps(pp, user_cols, presolve, keep_cols)
        canon = self.canon
        kept = canon.cols1 if canon.elim is None else canon.cols1[canon.elim.rcols]
        if canon.gram is not None:
            kept = kept[canon.gram.ycols]
        self._col_of = np.full(int(pp.x.size), -1)
        self._col_of[kept] = np.arange(canon.n)
        self._params(problem, pp)
        gram_maps(canon)
        self.scaling = equilibrate(canon, self.p) if scale else None
        self._allocate(sparse)
        self._constraint_rows(problem, pp, inverse)
        self._selections: dict[int, tuple[np.ndarray, Any, np.ndarray, Any]] = {}
        self._fill((1 << len(_FIELDS)) - 1)

    # -- compile ------------------------------------------------------------------------
    def _params(self, problem: Any, pp: Any) -> None:
        """The parameter vector and each Parameter's slice of it (column-major values)."""
        self.p = np.zeros(int(pp.total_param_size) + 1)
        self.p[pp.param_id_to_col[-1]] = 1.0
        known = {prm.id for prm in problem.parameters()}
        for prm in pp.parameters:
            if prm.id not in known:
                raise ProblemError(
                    "a Parameter declared symmetric, diagonal, PSD or sparse is replaced by "
                    "cvxpy; declare it plain (shape and sign attributes only)"
                )
        self.parameters: dict[str, Any] = {}
        self._slot: dict[int, tuple[np.ndarray, Any]] = {}
        self._col: dict[int, int] = {}
        for prm in problem.parameters():
            col = pp.param_id_to_col.get(prm.id)
            if col is None:  # a Parameter that no data depends on
                continue
            view = self.p[col : col + prm.size].reshape(prm.shape, order="F")
            self.parameters[prm.name()] = prm
            self._slot[prm.id] = (view, prm)
            self._col[prm.id] = int(col)
            view[...] = prm.value

    def _allocate(self, sparse: bool) -> None:
        """The QP's own arrays (dense or CSC), all views into one buffer, so that the
        compiled map of any set of fields is one sparse product into that buffer."""
        c = self.canon
        n = c.n
        rows_of = {"q": n, "lb": n, "ub": n, "h": c.shapes.get("G", (0,))[0],
                   "b": c.shapes.get("A", (0,))[0]}
        if c.gram is not None:
            rows_of.update(gM=c.gram.T_M.shape[0], gc=c.gram.T_c.shape[0])
        present = [f for f in _FIELDS if f in c.fields]
        if ("lb" in present) != ("ub" in present):
            present.append("ub" if "lb" in present else "lb")
        size = {
            f: (c.fields[f][1].size if sparse else c.shapes[f][0] * c.shapes[f][1])
            if f in c.shapes
            else rows_of[f]
            for f in present
        }
        self._buffer = buf = np.zeros(sum(size.values()))
        arrays: dict[str, Any] = {}
        self._maps: dict[str, tuple[sp.csr_matrix, np.ndarray]] = {}
        offset = 0
        for name in present:
            view = buf[offset : offset + size[name]]
            empty = np.zeros(0, np.int64)
            T, rows, cols = c.fields[name] if name in c.fields else (None, empty, empty)
            if name in c.shapes:
                shape = c.shapes[name]
                if sparse:
                    indptr = np.searchsorted(cols, np.arange(shape[1] + 1))
                    M = sp.csc_matrix((np.zeros(rows.size), rows, indptr), shape=shape)
                    M.data = view  # the buffer's, not a copy
                    arrays[name] = M
                    where = np.arange(rows.size)
                else:
                    arrays[name] = view.reshape(shape)
                    where = rows * shape[1] + cols
            else:
                if name in ("lb", "ub"):
                    view[:] = c.lb_const if name == "lb" else c.ub_const
                arrays[name] = view
                where = rows
            if T is not None:
                self._maps[name] = (sp.csr_matrix(T), where.astype(np.int64) + offset)
            offset += size[name]
        self.arrays = arrays
        # per Parameter: name, its view into p, declared sign, the fields it reaches (bits)
        by_column = {name: sp.csc_matrix(T) for name, (T, _, _) in c.fields.items()}
        self._by_name: dict[str, tuple[str, np.ndarray, int, int, int]] = {}
        self._by_id: dict[int, tuple[str, np.ndarray, int, int, int]] = {}
        self._fills: dict[int, tuple[tuple[str, ...], tuple[np.ndarray, ...]]] = {}
        self._ranges: dict[tuple[Any, ...], tuple[Any, ...]] = {}
        self._p_prev = self.p.copy()
        for pid, (view, prm) in self._slot.items():
            col = self._col[pid]
            reach = sum(
                1 << _FIELDS.index(name)
                for name, T in by_column.items()
                if T[:, col : col + prm.size].nnz
            )
            if c.gram is not None and reach & _GRAM:
                reach |= _GRAM
            sign = 1 if prm.is_nonneg() else -1 if prm.is_nonpos() else 0
            slot = (prm.name(), view, sign, reach, col)
            self._by_name[prm.name()] = slot
            self._by_id[id(prm)] = slot
        self.problem = qpsolvers.Problem(
            arrays["P"], arrays["q"], arrays.get("G"), arrays.get("h"), arrays.get("A"),
            arrays.get("b"), arrays.get("lb"), arrays.get("ub"),
        )
        self._gram: tuple[Any, ...] | None = None
        no = np.zeros(0, np.int64)
        self._no_gram = (0, 0, 0, 0, np.zeros(0), no, no)
        if c.gram is not None:
            g = c.gram.gcols
            _, prow, pcol = c.fields["P"]
            key = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(prow, pcol, strict=True))}
            pwhere, qwhere = self._maps["P"][1], self._maps["q"][1]
            qkey = {int(i): k for k, i in enumerate(c.fields["q"][1])}
            ppos = np.array([pwhere[key[int(i), int(j)]] for i in g for j in g], dtype=np.int64)
            qpos = np.array([qwhere[qkey[int(i)]] for i in g], dtype=np.int64)
            D = c.gram.D
            self._gram = (int(self._maps["gM"][1][0]), int(self._maps["gc"][1][0]),
                          c.gram.rows.size, g.size, D, ppos, qpos)

    def _fill_of(self, mask: int) -> tuple[tuple[str, ...], tuple[np.ndarray, ...]]:
        """The fields of ``mask`` and their maps stacked into one CSR (indptr, indices,
        data, where), built on first use."""
        names = tuple(f for i, f in enumerate(_FIELDS) if mask >> i & 1 and f in self._maps)
        fill_names = tuple(f for f in names if f in ("P", "q", "G", "h", "A", "b", "lb", "ub"))
        T = sp.csr_matrix(sp.vstack([self._maps[f][0] for f in names]))
        T.sort_indices()
        where = np.concatenate([self._maps[f][1] for f in names])
        fill = (fill_names, (T.indptr.astype(np.int64), T.indices.astype(np.int64),
                             T.data.astype(float), where))
        self._fills[mask] = fill
        return fill

    def _constraint_rows(self, problem: Any, pp: Any, inverse: Any) -> None:
        """Each model constraint's rows among cvxpy's cone rows (zero cone first)."""
        ids = {c.id: c.id for c in problem.constraints}
        for inv in inverse:
            cmap = getattr(inv, "cons_id_map", None)
            if cmap:
                ids = {k: cmap.get(v, v) for k, v in ids.items()}
        start, offset = {}, 0
        for con in pp.constraints:
            start[con.id] = offset
            offset += con.size
        self._cone_rows = {
            c.id: np.arange(start[ids[c.id]], start[ids[c.id]] + c.size)
            for c in problem.constraints
            if ids[c.id] in start
        }
        self._zero = int(pp.cone_dims.zero)

    # -- per tick -----------------------------------------------------------------------
    def _fill(self, mask: int) -> tuple[str, ...]:
        """Refill the fields of ``mask`` (bits of :data:`_FIELDS`) from ``p``: one call."""
        fill = self._fills.get(mask)
        if fill is None:
            fill = self._fill_of(mask)
        indptr, indices, data, where = fill[1]
        affine_map(indptr, indices, data, self.p, self._buffer, where)
        if self._gram is not None and mask & _GRAM:
            gram_update(self._buffer, *self._gram)
        return fill[0]

    def update(self, values: Mapping[Any, Any] | None = None, **by_name: Any) -> dict[str, Any]:
        """New Parameter values -> the QP's new numbers, in place.

        Args:
            values: ``{Parameter or name: value}``.
            **by_name: values by Parameter name.

        Returns:
            The QP fields that changed (those that a Parameter whose value differs from
            the last one reaches), for ``Backend.update(changed)``.

        Raises:
            ProblemError: an unknown Parameter, a value of another shape, a NaN or inf, or a
                sign the Parameter's declaration excludes (naming the Parameter).
        """
        items = list(values.items()) if values else []
        if by_name:
            items += by_name.items()
        slots = []
        for key, value in items:
            slot = self._by_name.get(key) if type(key) is str else self._by_id.get(id(key))
            if slot is None:
                np.copyto(self.p, self._p_prev)
                raise ProblemError(
                    f"unknown Parameter {key!r}; the model has: {', '.join(self.parameters)}",
                    field=str(key),
                )
            view = slot[1]
            if type(value) is np.ndarray and value.shape == view.shape and value.dtype == _F64:
                view[...] = value
            else:
                try:
                    view[...] = self._conform(slot[0], view, value)
                except ProblemError:
                    np.copyto(self.p, self._p_prev)  # nothing written
                    raise
            slots.append(slot)
        key = tuple(s[0] for s in slots)
        plan = self._ranges.get(key)
        if plan is None:
            ranges = np.array(
                [(s[4], s[4] + s[1].size, s[2], s[3]) for s in slots], dtype=np.int64
            ).reshape(-1, 4)
            plan = self._ranges[key] = self._plan(ranges, int(np.bitwise_or.reduce(ranges[:, 3])))
        ranges, expect, fill, changed = plan
        mask = check_and_fill(self.p, self._p_prev, ranges, expect, *fill)
        if mask == expect:
            return dict(changed)
        if mask < 0:
            name, view, sign = slots[-1 - mask][:3]
            value = view.copy()
            np.copyto(self.p, self._p_prev)  # nothing written
            self._refuse_value(name, value, sign)
        if not mask:
            return {}
        # other fields changed than on the last tick: expect these from now on
        plan = self._ranges[key] = self._plan(ranges, mask)
        check_and_fill(self.p, self._p_prev, ranges, mask, *plan[2])
        return dict(plan[3])

    def _plan(self, ranges: np.ndarray, mask: int) -> tuple[Any, ...]:
        """For one set of Parameters given together (their ``ranges`` of ``p``, see
        :func:`_check_ranges`), expecting the fields of ``mask`` to change: the stacked map
        of those fields with the Gram stage's arguments (for :func:`check_and_fill`) and
        the dict :meth:`update` returns."""
        if any(mask >> i & 1 for i, f in enumerate(_FIELDS) if f in self._maps):
            names, arrays = self._fills.get(mask) or self._fill_of(mask)
        else:  # Parameters that reach no field
            no = np.zeros(0, np.int64)
            names, arrays = (), (np.zeros(1, np.int64), no, np.zeros(0), no)
        gram = self._gram if self._gram is not None and mask & _GRAM else self._no_gram
        return ranges, mask, (*arrays, self._buffer, *gram), {n: self.arrays[n] for n in names}

    @staticmethod
    def _conform(name: str, view: np.ndarray, arr: np.ndarray) -> np.ndarray:
        """A value as a float array of the Parameter's shape, or ProblemError naming it."""
        arr = np.asarray(arr, dtype=float)
        if arr.shape == view.shape:
            return arr
        if arr.size == view.size and arr.ndim <= 1 and view.ndim <= 1:
            return arr.reshape(view.shape)
        raise ProblemError(
            f"Parameter {name} has shape {view.shape}; got a value of shape {arr.shape}",
            field=name,
        )

    @staticmethod
    def _refuse_value(name: str, arr: np.ndarray, sign: int) -> None:
        """Raise the ProblemError that names what is wrong with a Parameter's value."""
        i = kernels.first_bad(arr, 0.0)
        if i >= 0:
            idx = tuple(int(k) for k in np.unravel_index(i, arr.shape)) if arr.ndim else ()
            raise ProblemError(
                f"Parameter {name} has a non-finite entry ({arr.ravel()[i]}) at index {idx}; "
                "a Parameter must be finite",
                field=name,
                index=idx,
            )
        declared = "nonneg" if sign > 0 else "nonpos"
        raise ProblemError(
            f"Parameter {name} is declared {declared}; got a value of the other sign", field=name
        )

    def qp(self) -> qpsolvers.Problem:
        """The QP at the Parameters' current ``.value`` (the model's own arrays, refilled)."""
        self.update({prm: prm.value for _, prm in self._slot.values()})
        return self.problem

    # -- back to the model --------------------------------------------------------------
    def _canonical(self, expr: Any) -> np.ndarray:
        """cvxpy's canonical columns of an expression that selects and stacks variables (a
        Variable, its entries or slices, ``hstack`` of those), in its column-major order.

        Raises:
            ProblemError: the expression is not a selection of variables.
        """
        probes = []
        saved = {v: v.value for v in expr.variables()}
        try:
            for scale, shift in ((1.0, 0.0), (3.0, 0.0), (1.0, 0.5)):
                for v in expr.variables():
                    k = self._offsets[v.id]
                    ramp = np.arange(k + 1.0, k + 1.0 + v.size) * scale + shift
                    v.value = np.reshape(ramp, v.shape, order="F")
                probes.append(np.ravel(expr.value, order="F"))
        finally:
            for v, val in saved.items():
                v.value = val
        one, three, half = probes
        canon = np.rint(one - 1.0).astype(np.int64)
        if not (
            np.array_equal(three, 3.0 * one)
            and np.array_equal(half, one + 0.5)
            and np.array_equal(canon + 1.0, one)
        ):
            raise ProblemError(f"{expr} is not a selection of the model's variables")
        return canon

    def columns(self, expr: Any) -> np.ndarray:
        """The QP columns of a selection of variables (see :meth:`_canonical`); -1 where a
        variable was condensed out."""
        return self._col_of[self._canonical(expr)]

    def full(self, x: np.ndarray) -> np.ndarray:
        """cvxpy's canonical variables at a QP solution (condensed ones recomputed)."""
        c = self.canon
        if self.scaling is not None:
            x = x * self.scaling.D
        if c.gram is not None:
            gr = c.gram
            xg = np.zeros(gr.ycols.size + gr.tcols.size)
            xg[gr.ycols] = x
            M = (gr.T_M @ self.p).reshape(gr.rows.size, gr.gcols.size)
            xg[gr.tcols] = M @ x[gr.gcols] + gr.T_c @ self.p
            x = xg
        x1 = np.zeros(c.cols1.size)
        if c.elim is None:
            x1[:] = x
        else:
            e = c.elim
            x1[e.rcols] = x
            x1[e.ecols] = e.D @ x + e.Ts @ self.p
        out = np.zeros(self._n_canon)
        out[c.cols1] = x1
        return out

    def value(self, expr: Any, x: np.ndarray) -> np.ndarray:
        """A selection's value (see :meth:`columns`) at a QP solution ``x``, as a flat array."""
        cached = self._selections.get(id(expr))
        if cached is None or cached[3] is not expr:
            canon = self._canonical(expr)
            cols = self._col_of[canon]
            D = self.scaling.D[cols] if self.scaling is not None else np.ones(cols.size)
            kept = bool(cols.min(initial=0) >= 0)
            if kept and np.array_equal(cols, np.arange(x.size)):
                cols = slice(None)  # the QP's x itself, in order: no gather
            cached = self._selections[id(expr)] = (canon, cols if kept else None, D, expr)
        cols = cached[1]
        if cols is not None:
            return x[cols] * cached[2]
        return self.full(x)[cached[0]]

    def values(self, x: np.ndarray) -> dict[Any, np.ndarray]:
        """The model's variables at a QP solution ``x``."""
        xc = self.full(x)
        out = {}
        for v in self.cvxpy_problem.variables():
            k = self._offsets[v.id]
            out[v] = np.reshape(xc[k : k + v.size], v.shape, order="F")
        return out

    def _full_data(self) -> dict[str, np.ndarray]:
        """The QP before condensing and bounds, at the current Parameters (dense)."""
        return {
            name: (T @ self.p).reshape(shape, order="F")
            for name, (T, shape) in self.canon.full.items()
        }

    def duals(self, solution: Any) -> dict[Any, np.ndarray]:
        """The model's constraints' multipliers (cvxpy's sign convention) at a solution with
        ``duals`` (rows ``[G; A]``) and ``z_box``."""
        c = self.canon
        d = c.duals
        y = np.asarray(solution.duals, dtype=float)
        z = np.asarray(solution.z_box, dtype=float)
        ng = d.g_rows.size
        if self.scaling is not None:
            sc = self.scaling
            y = np.concatenate([y[:ng] * sc.E_G, y[ng:] * sc.E_A])
            z = z / sc.D
        y_all = np.zeros(d.L.shape[0])
        y_all[d.g_rows] = y[:ng]
        for side, part in (("ub", np.maximum(z, 0.0)), ("lb", np.minimum(z, 0.0))):
            j, i, coef = d.bounds[side].T
            y_all[i.astype(np.int64)] = part[j.astype(np.int64)] / coef
        y_eq = np.zeros(self._zero)
        rest = np.arange(self._zero) if c.elim is None else c.elim.rest
        kept_rows = rest if c.gram is None else rest[c.gram.kept_rows]
        y_eq[kept_rows[d.a_rows]] = y[ng:]
        j, i, coef = d.fixed.T
        y_eq[kept_rows[i.astype(np.int64)]] = z[j.astype(np.int64)] / coef
        if c.gram is not None:  # stationarity in t: D t + e y = 0
            gr = c.gram
            x1 = self.full(solution.x)[c.cols1]
            t = x1[gr.tcols] if c.elim is None else x1[c.elim.rcols[gr.tcols]]
            y_eq[rest[gr.rows]] = -gr.D * t / gr.e
        if c.elim is not None:
            e = c.elim
            f = self._full_data()
            x1 = self.full(solution.x)[c.cols1]
            grad = f["P"] @ x1 + f["q"][:, 0] + f["G"].T @ y_all + f["A"][rest].T @ y_eq[rest]
            y_eq[e.rows] = np.linalg.solve(e.C_ee.T, -grad[e.ecols])
        cone = np.concatenate([y_eq, -(d.L.T @ y_all)])
        return {
            con: np.reshape(cone[rows], con.shape, order="F")
            for con in self.cvxpy_problem.constraints
            for rows in [self._cone_rows.get(con.id)]
            if rows is not None
        }

    def objective(self, x: np.ndarray) -> float:
        """The model's objective at a QP solution ``x`` (with cvxpy's constant)."""
        f = self._full_data()
        x1 = self.full(x)[self.canon.cols1]
        return float(0.5 * x1 @ (f["P"] @ x1) + f["q"][:, 0] @ x1 + (self.canon.d @ self.p)[0])


class CompiledForm:
    """A formulation run through its cvxpy form, compiled: the same ``update`` inputs and
    ``command`` as the matrix form, but the QP the backend solves is :class:`CvxpyModel`'s.

    Each tick the formulation's ``update`` computes its quantities and ``cvxpy_values()``
    hands them to the model as Parameter values; the solution maps back to the matrix
    form's ``x`` (``form.x``) for its ``command``.

    Args:
        formulation: an object with ``update``, ``command``, ``cvxpy_form()`` and
            ``cvxpy_values()`` (the Parameters' values after the last update, by name).
        sparse: the compiled QP's matrices as CSC.
        scale: equilibrate the compiled QP (see :class:`CvxpyModel`).
    """

    def __init__(self, formulation: Any, sparse: bool = False, scale: bool = True) -> None:
        self.formulation = formulation
        self.form = formulation.cvxpy_form()
        self.model = CvxpyModel(self.form.problem, sparse=sparse, keep=self.form.x, scale=scale)

    @property
    def problem(self) -> qpsolvers.Problem:
        """The compiled QP (the model's arrays, refilled in place)."""
        return self.model.problem

    def update(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        """The formulation's update, then its Parameter values through the compiled map."""
        self.formulation.update(*args, **kwargs)
        return self.model.update(self.formulation.cvxpy_values())

    def command(self, x: np.ndarray) -> Any:
        """The formulation's command at the matrix form's ``x`` recovered from ``x``."""
        return self.formulation.command(self.model.value(self.form.x, x))
