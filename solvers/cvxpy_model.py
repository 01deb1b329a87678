"""A DPP cvxpy model compiled once to the canonical QP; each tick its Parameters become the
QP's numbers through the compiled affine map, with no cvxpy call.

cvxpy canonicalises the model once (``get_problem_data``); :mod:`solvers.cvxpy_canon` turns
its parameter-to-data tensors into one sparse matrix per QP field, restricted to the
field's fixed sparsity pattern. :meth:`CvxpyModel.update` validates the new Parameter
values, writes them into the parameter vector ``p = [parameters; 1]`` and refills each field
that depends on them with one compiled sparse product, in place, returning those fields for
``Backend.update(**changed)``. Values and duals map back to the model's variables and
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
from solvers.cvxpy_canon import Canonical, canonical_maps
from workbench.errors import ProblemError


@numba.njit(cache=True)
def affine_map(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, p: np.ndarray, out: np.ndarray,
    where: np.ndarray,
) -> None:  # fmt: skip
    """``out[where[k]] = (T p)[k]`` for the CSR matrix ``T``: one field's new numbers."""
    for k in range(where.size):
        s = 0.0
        for i in range(indptr[k], indptr[k + 1]):
            s += data[i] * p[indices[i]]
        out[where[k]] = s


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

    Raises:
        ProblemError: the model is not DPP, not a QP, or maximises (naming the expression).

    Usage::

        model = CvxpyModel(form.problem)            # compile once
        backend.setup(model.problem)
        changed = model.update(W=W, w_des=w)        # per tick: no cvxpy call
        backend.update(**changed)
        sol = backend.solve()
        f = model.value(form.x, sol.x)              # duals: model.duals(sol)
    """

    def __init__(
        self, problem: Any, sparse: bool = False, presolve: bool = True, keep: Any = None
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
        self._canon_col = np.full(int(pp.x.size), -1)
        self._canon_col[user_cols] = user_cols  # until compiled, for columns()
        keep_cols = None if keep is None else self._canonical(keep)
        self.canon: Canonical = canonical_maps(pp, user_cols, presolve, keep_cols)
        canon = self.canon
        kept = canon.cols1 if canon.elim is None else canon.cols1[canon.elim.rcols]
        self._col_of = np.full(int(pp.x.size), -1)
        self._col_of[kept] = np.arange(canon.n)
        self._params(problem, pp)
        self._allocate(sparse)
        self._constraint_rows(problem, pp, inverse)
        self._selections: dict[int, tuple[np.ndarray, np.ndarray, Any]] = {}
        self._fill(tuple(self._maps))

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
        """The QP's own arrays (dense or CSC) and, per field, the compiled map into them."""
        c = self.canon
        n = c.n
        arrays: dict[str, Any] = {}
        self._maps: dict[str, tuple[Any, ...]] = {}
        for name, (T, rows, cols) in c.fields.items():
            if name in c.shapes:
                shape = c.shapes[name]
                if sparse:
                    M = sp.csc_matrix((np.zeros(rows.size), rows, np.searchsorted(
                        cols, np.arange(shape[1] + 1))), shape=shape)  # fmt: skip
                    out, where = M.data, np.arange(rows.size)
                else:
                    M = np.zeros(shape)
                    out, where = M.reshape(-1), rows * shape[1] + cols
                arrays[name] = M
            else:
                size = {"h": c.shapes.get("G", (0,))[0], "b": c.shapes.get("A", (0,))[0]}.get(
                    name, n
                )
                M = (
                    c.lb_const if name == "lb" else c.ub_const if name == "ub" else np.zeros(size)
                ).copy()
                out, where = M, rows
                arrays[name] = M
            T = sp.csr_matrix(T)
            T.sort_indices()
            self._maps[name] = (T.indptr.astype(np.int64), T.indices.astype(np.int64),
                                T.data.astype(float), out, where.astype(np.int64))  # fmt: skip
        if "lb" in arrays and "ub" not in arrays:
            arrays["ub"] = c.ub_const.copy()
        if "ub" in arrays and "lb" not in arrays:
            arrays["lb"] = c.lb_const.copy()
        self.arrays = arrays
        # the fields each Parameter's columns reach
        self._reaches: dict[int, tuple[str, ...]] = {}
        by_column = {name: sp.csc_matrix(T) for name, (T, _, _) in c.fields.items()}
        for pid, (_, prm) in self._slot.items():
            col = self._col[pid]
            self._reaches[pid] = tuple(
                name for name, T in by_column.items() if T[:, col : col + prm.size].nnz
            )
        self.problem = qpsolvers.Problem(
            arrays["P"], arrays["q"], arrays.get("G"), arrays.get("h"), arrays.get("A"),
            arrays.get("b"), arrays.get("lb"), arrays.get("ub"),
        )  # fmt: skip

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
    def _fill(self, names: tuple[str, ...]) -> None:
        p = self.p
        for name in names:
            indptr, indices, data, out, where = self._maps[name]
            affine_map(indptr, indices, data, p, out, where)

    def update(self, values: Mapping[Any, Any] | None = None, **by_name: Any) -> dict[str, Any]:
        """New Parameter values -> the QP's new numbers, in place.

        Args:
            values: ``{Parameter or name: value}``.
            **by_name: values by Parameter name.

        Returns:
            The QP fields that changed, for ``Backend.update(**changed)``.

        Raises:
            ProblemError: an unknown Parameter, a value of another shape, a NaN or inf, or a
                sign the Parameter's declaration excludes (naming the Parameter).
        """
        items = list(values.items()) if values else []
        items += by_name.items()
        fields: set[str] = set()
        staged = []
        for key, value in items:
            prm: Any = self.parameters.get(key) if isinstance(key, str) else key
            slot = None if prm is None else self._slot.get(prm.id)
            if slot is None:
                known = ", ".join(self.parameters)
                raise ProblemError(f"unknown Parameter {key!r}; the model has: {known}",
                                   field=str(key))  # fmt: skip
            view = slot[0]
            arr = (
                value
                if type(value) is np.ndarray and value.dtype == np.float64
                else np.asarray(value, dtype=float)
            )
            if arr.shape != view.shape:
                if arr.size == view.size and arr.ndim <= 1 and view.ndim <= 1:
                    arr = arr.reshape(view.shape)
                else:
                    raise ProblemError(
                        f"Parameter {prm.name()} has shape {view.shape}; got a value of shape "
                        f"{arr.shape}",
                        field=prm.name(),
                    )
            i = kernels.first_bad(arr, 0.0)
            if i >= 0:
                idx = np.unravel_index(i, arr.shape) if arr.ndim else ()
                raise ProblemError(
                    f"Parameter {prm.name()} has a non-finite entry ({arr.ravel()[i]}) at index "
                    f"{tuple(int(k) for k in idx)}; a Parameter must be finite",
                    field=prm.name(), index=idx,
                )  # fmt: skip
            if (prm.is_nonneg() and arr.min(initial=0.0) < 0) or (
                prm.is_nonpos() and arr.max(initial=0.0) > 0
            ):
                sign = "nonneg" if prm.is_nonneg() else "nonpos"
                raise ProblemError(
                    f"Parameter {prm.name()} is declared {sign}; got a value of the other sign",
                    field=prm.name(),
                )
            staged.append((view, arr))
            fields.update(self._reaches[prm.id])
        for view, arr in staged:
            view[...] = arr
        names = tuple(f for f in ("P", "q", "G", "h", "A", "b", "lb", "ub") if f in fields)
        self._fill(names)
        return {name: self.arrays[name] for name in names}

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
        x1 = np.zeros(c.cols1.size)
        if c.elim is None:
            x1[:] = x
        else:
            e = c.elim
            x1[e.rcols] = x
            x1[e.ecols] = e.D @ x + e.Ts @ self.p
        out = np.zeros(self._canon_col.size)
        out[c.cols1] = x1
        return out

    def value(self, expr: Any, x: np.ndarray) -> np.ndarray:
        """A selection's value (see :meth:`columns`) at a QP solution ``x``, as a flat array."""
        cached = self._selections.get(id(expr))
        if cached is None or cached[2] is not expr:
            canon = self._canonical(expr)
            cached = self._selections[id(expr)] = (canon, self._col_of[canon], expr)
        cols = cached[1]
        if cols.min(initial=0) >= 0:
            return x[cols]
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
        y_all = np.zeros(d.L.shape[0])
        y_all[d.g_rows] = y[:ng]
        for side, part in (("ub", np.maximum(z, 0.0)), ("lb", np.minimum(z, 0.0))):
            j, i, coef = d.bounds[side].T
            y_all[i.astype(np.int64)] = part[j.astype(np.int64)] / coef
        y_eq = np.zeros(self._zero)
        if c.elim is None:
            y_eq[:] = y[ng:]
        else:
            e = c.elim
            y_eq[e.rest] = y[ng:]
            f = self._full_data()
            x1 = self.full(solution.x)[c.cols1]
            grad = f["P"] @ x1 + f["q"][:, 0] + f["G"].T @ y_all + f["A"][e.rest].T @ y_eq[e.rest]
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
    """

    def __init__(self, formulation: Any, sparse: bool = False) -> None:
        self.formulation = formulation
        self.form = formulation.cvxpy_form()
        self.model = CvxpyModel(self.form.problem, sparse=sparse, keep=self.form.x)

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
