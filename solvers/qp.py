"""The checked canonical QP that every backend solves.

    minimise    1/2 x'Px + q'x
    subject to  Gx <= h,  Ax = b,  lb <= x <= ub

The exchange type is :class:`qpsolvers.Problem`; :class:`QP` wraps one after
validating it, stacks the general constraints as ``l <= C x <= u`` with
``C = [G; A]`` (the form most backends take), and keeps that stacked copy
up to date when the numbers change with the structure fixed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NoReturn, TypeAlias

import numpy as np
import qpsolvers
import scipy.sparse as sp

from solvers import kernels
from workbench.compiled import entry_point, preload
from workbench.errors import ProblemError

Matrix: TypeAlias = np.ndarray | sp.csc_matrix

FIELDS = ("P", "q", "G", "h", "A", "b", "lb", "ub")
_FIELD_BIT = {name: i for i, name in enumerate(FIELDS)}
_NDIM = (2, 1, 2, 1, 2, 1, 1, 1)
_F64 = np.dtype(np.float64)
_NDARRAY = np.ndarray


def _flat_to_index(shape: tuple[int, ...], i: int) -> Any:
    """A flat index as a plain int (vectors) or tuple (matrices)."""
    idx = np.unravel_index(i, shape)
    return int(idx[0]) if len(idx) == 1 else tuple(int(k) for k in idx)


_ALLOWED = {"h": np.inf, "ub": np.inf, "lb": -np.inf}
"""The infinity each field may hold (a missing bound); the others must be finite."""


def _check_values(name: str, value: Any) -> None:
    """Raise ProblemError on NaN, or on an infinity other than the field's missing bound."""
    allowed = _ALLOWED.get(name, 0.0)
    arr = value if type(value) is np.ndarray else value.data  # a sparse matrix's entries
    i = kernels.first_bad(arr, allowed)
    if i < 0:
        return
    idx = _flat_to_index(arr.shape, i)
    bad = arr.ravel()[i]
    if allowed == 0.0:
        msg = (
            f"{name} has a non-finite entry ({bad}) at index {idx}; "
            f"{name} must be finite everywhere"
        )
    else:
        msg = f"{name}[{i}] = {bad}; {name} must be a number or {allowed} (a missing bound)"
    raise ProblemError(msg, field=name, index=idx)


def _as_vector(name: str, v: Any, n: int) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.shape != (n,):
        raise ProblemError(
            f"{name} has shape {np.shape(v)}; expected ({n},) to match the other fields",
            field=name,
        )
    return arr


def _as_matrix(name: str, M: Any, rows: int | None, cols: int) -> Matrix:
    if sp.issparse(M):
        M = sp.csc_matrix(M, dtype=float)
    else:
        M = np.asarray(M, dtype=float)
        if M.ndim == 1 and name != "P":
            M = M.reshape(1, -1)
    if M.ndim != 2 or M.shape[1] != cols or (rows is not None and M.shape[0] != rows):
        want = f"({rows if rows is not None else 'm'}, {cols})"
        raise ProblemError(
            f"{name} has shape {M.shape}; expected {want} to match the other fields", field=name
        )
    return M


def _check_psd(P: Matrix, tol: float = 1e-9, work: np.ndarray | None = None) -> None:
    """Raise ProblemError if P is not symmetric or not positive semidefinite.

    One compiled pass for symmetry and a Cholesky attempt on ``P + tol s I``
    (:func:`kernels.psd_status`); the eigenvalues are computed only to word the error.
    """
    n = P.shape[0]
    if n == 0:
        return
    if n > 2000 and sp.issparse(P):  # pragma: no cover - large sparse problems
        import scipy.sparse.linalg as spla

        lam = float(spla.eigsh(sp.csc_matrix(P), k=1, which="SA")[0][0])
        scale = max(1.0, float(abs(P).max()))
        if lam < -tol * scale:
            raise ProblemError(
                f"P is not positive semidefinite: its smallest eigenvalue is {lam:.3g}; "
                "a convex QP needs P >= 0",
                field="P",
            )
        return
    Pd = P.toarray() if sp.issparse(P) else np.ascontiguousarray(P)  # type: ignore[union-attr]
    status = kernels.psd_status(Pd, np.empty((n, n)) if work is None else work, tol)
    if status == 0:
        return
    if status == 1:
        asym = np.abs(Pd - Pd.T)
        i = _flat_to_index(asym.shape, int(np.argmax(asym)))
        raise ProblemError(
            f"P is not symmetric: |P - P'| = {asym.max():.3g} at index {i}; pass a symmetric P",
            field="P",
            index=i,
        )
    lam_min = float(np.linalg.eigvalsh(Pd)[0])
    raise ProblemError(
        f"P is not positive semidefinite: its smallest eigenvalue is {lam_min:.3g}; "
        "a convex QP needs P >= 0",
        field="P",
    )


class QP:
    """A validated QP with its general constraints stacked as ``l <= C x <= u``.

    The arrays are copied. For a dense problem ``G`` and ``A`` are views into the
    rows of ``C``, and ``h`` and ``b`` views into ``u``, so an update writes each
    number once.

    Args:
        problem: the canonical problem.
        check_psd: check that P is positive semidefinite (an eigenvalue
            computation, done once here and on each update of P).

    Raises:
        ProblemError: naming the field (and index) of NaN, inf other than a
            missing bound, shapes that disagree, lb > ub, P not symmetric or not PSD.
    """

    def __init__(self, problem: qpsolvers.Problem, check_psd: bool = True) -> None:
        if not isinstance(problem, qpsolvers.Problem):
            raise ProblemError(
                f"expected a qpsolvers.Problem, got {type(problem).__name__}; "
                "build one with qpsolvers.Problem(P, q, G, h, A, b, lb, ub)"
            )
        self.check_psd = check_psd
        shape = problem.P.shape if hasattr(problem.P, "shape") else np.shape(problem.P)
        if len(shape) != 2 or shape[0] != shape[1]:
            raise ProblemError(f"P has shape {shape}; P must be a square matrix", field="P")
        n = int(shape[0])
        self.n = n
        if (problem.G is None) != (problem.h is None):
            raise ProblemError(
                "G and h must be given together", field="G" if problem.G is None else "h"
            )
        if (problem.A is None) != (problem.b is None):
            raise ProblemError(
                "A and b must be given together", field="A" if problem.A is None else "b"
            )
        P = _as_matrix("P", problem.P, n, n)
        q = _as_vector("q", problem.q, n)
        G = None if problem.G is None else _as_matrix("G", problem.G, None, n)
        A = None if problem.A is None else _as_matrix("A", problem.A, None, n)
        h = None if G is None else _as_vector("h", problem.h, G.shape[0])
        b = None if A is None else _as_vector("b", problem.b, A.shape[0])
        self.has_bounds = problem.lb is not None or problem.ub is not None
        lb = np.full(n, -np.inf) if problem.lb is None else _as_vector("lb", problem.lb, n)
        ub = np.full(n, np.inf) if problem.ub is None else _as_vector("ub", problem.ub, n)
        self.m_ineq = 0 if G is None else G.shape[0]
        self.m_eq = 0 if A is None else A.shape[0]
        self.m = self.m_ineq + self.m_eq
        self.sparse = any(sp.issparse(M) for M in (P, G, A) if M is not None)
        values = {"P": P, "q": q, "G": G, "h": h, "A": A, "b": b, "lb": lb, "ub": ub}
        for name, value in values.items():
            if value is not None:
                _check_values(name, value)
        self._check_order(lb, ub)
        self._psd_work = np.empty((n, n)) if check_psd else np.empty((0, 0))
        self._no_psd = np.empty((0, 0))
        if check_psd:
            _check_psd(P, work=self._psd_work)
        self._allocate(values)

    # -- structure ---------------------------------------------------------
    def _allocate(self, v: dict[str, Any]) -> None:
        """Own copies: C = [G; A], u = [h; b], l = [-inf; b], with G, A, h, b views where dense.

        The vectors share one buffer ``V = [q, ub, u, lb, l]``, so that ``[ub; u]`` and
        ``[lb; l]`` are contiguous (DAQP's layout, used without a copy) and the residual
        kernel takes them in one argument.
        """
        mi, n, m = self.m_ineq, self.n, self.m
        V = np.empty(3 * n + 2 * m)
        self.V = V
        self.q = V[:n]
        self.ub = V[n : 2 * n]
        self.u = V[2 * n : 2 * n + m]
        self.lb = V[2 * n + m : 3 * n + m]
        self.l = V[3 * n + m :]
        self.upper = V[n : 2 * n + m]
        self.lower = V[2 * n + m :]
        self.q[:] = v["q"]
        self.ub[:] = v["ub"]
        self.lb[:] = v["lb"]
        self.l[:mi] = -np.inf
        if v["h"] is not None:
            self.u[:mi] = v["h"]
        if v["b"] is not None:
            self.u[mi:] = v["b"]
            self.l[mi:] = v["b"]
        self.h: np.ndarray | None = self.u[:mi] if v["h"] is not None else None
        self.b: np.ndarray | None = self.u[mi:] if v["b"] is not None else None
        blocks = [M for M in (v["G"], v["A"]) if M is not None]
        if self.sparse:
            self.P: Matrix = sp.csc_matrix(v["P"], copy=True)
            self.G: Matrix | None = None if v["G"] is None else sp.csc_matrix(v["G"], copy=True)
            self.A: Matrix | None = None if v["A"] is None else sp.csc_matrix(v["A"], copy=True)
            self._stack_sparse()
        else:
            self.P = np.array(v["P"], dtype=float)
            self.C: Matrix = np.vstack(blocks) if blocks else np.zeros((0, n))
            self.G = self.C[:mi] if v["G"] is not None else None
            self.A = self.C[mi:] if v["A"] is not None else None
        # per updatable field: its array
        self._slots = {
            name: getattr(self, name)
            for name in FIELDS
            if getattr(self, name) is not None and (self.has_bounds or name not in ("lb", "ub"))
        }
        # for _fast_update: which fields exist, and typed stand-ins for those that don't
        self._present = sum(1 << i for i, name in enumerate(FIELDS) if name in self._slots)
        empty = {"G": np.zeros((0, n)), "A": np.zeros((0, n)), "h": np.zeros(0), "b": np.zeros(0)}
        self._own = [
            getattr(self, name) if getattr(self, name) is not None else empty[name]
            for name in FIELDS
        ]
        self._plans: dict[tuple[str, ...], Any] = {}
        if not self.sparse:  # the update's kernel loaded now, not at a loop's first tick
            preload(kernels.update_dense, 0, *self._own, self.P, self.C, self.V, mi,
                    self._psd_work if self.check_psd else self._no_psd)

    def _stack_sparse(self) -> None:
        blocks = [sp.csc_matrix(M) for M in (self.G, self.A) if M is not None]
        self.C = sp.csc_matrix(sp.vstack(blocks)) if blocks else sp.csc_matrix((0, self.n))

    def problem(self) -> qpsolvers.Problem:
        """The current numbers as a qpsolvers.Problem (views, not copies)."""
        return qpsolvers.Problem(
            self.P,
            self.q,
            self.G,
            self.h,
            self.A,
            self.b,
            self.lb if self.has_bounds else None,
            self.ub if self.has_bounds else None,
        )

    # -- validation --------------------------------------------------------
    @staticmethod
    def _check_order(lb: np.ndarray, ub: np.ndarray) -> None:
        i = kernels.first_greater(lb, ub)
        if i >= 0:
            raise ProblemError(
                f"lb[{i}] = {lb[i]} > ub[{i}] = {ub[i]}; each lower bound must not "
                "exceed its upper bound",
                field="lb",
                index=i,
            )

    def update(self, **fields: Any) -> tuple[str, ...]:
        """Write new numbers into the fixed structure, validating each field first.

        Nothing is written unless every field passes, so a refused update leaves the
        problem as it was.

        Args:
            **fields: any of P, q, G, h, A, b, lb, ub, with the shapes (and, for
                sparse matrices, the sparsity pattern) given at construction.

        Returns:
            The names of the fields that changed.

        Raises:
            ProblemError: a field that is unknown, absent from the structure,
                of another shape or pattern, or that fails validation.
        """
        return self.write(fields)

    def write(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        """:meth:`update` with the fields in a dict (what ``Backend.update`` passes on)."""
        return self._fast_update(fields) or self._write_checked(fields)

    def _write_checked(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        """:meth:`write` field by field in Python: any input, and what is wrong named."""
        staged: list[tuple[str, Any, Any]] = []
        slots = self._slots
        for name, value in fields.items():
            slot = slots.get(name)
            if slot is None:
                self._refuse(name)
            ready = type(value) is np.ndarray and value.dtype is _F64
            if not (ready and value.shape == slot.shape):
                value = self._conform(name, slot, value)
            _check_values(name, value)
            staged.append((name, slot, value))
        if "lb" in fields or "ub" in fields:
            self._check_order(
                np.asarray(fields.get("lb", self.lb), dtype=float),
                np.asarray(fields.get("ub", self.ub), dtype=float),
            )
        if "P" in fields and self.check_psd:
            _check_psd(staged[list(fields).index("P")][2], work=self._psd_work)
        for _, cur, new in staged:
            if type(cur) is np.ndarray:
                np.copyto(cur, new)
            else:
                np.copyto(cur.data, new.data)
        if self.sparse and ("G" in fields or "A" in fields):
            self._stack_sparse()
        if "b" in fields:
            self.l[self.m_ineq :] = self.b
        return tuple(fields)

    def _fast_update(self, fields: Mapping[str, Any]) -> tuple[str, ...] | None:
        """The control loop's case in one compiled call (:func:`kernels.update_dense`): a
        dense QP, numpy arrays (a new P checked for PSD there by a Cholesky attempt); returns
        the names written. None where the plain path must run, which then writes the update
        or names what is wrong.

        What a set of field names needs is worked out once per set and kept
        (:meth:`_plan`); contiguous values go to the kernel's compiled entry point, which
        skips the dispatcher's typing of its 14 arguments (0.5 us of 2). The plan keeps
        the last contiguous values in its arguments: the same arrays again (a formulation's
        own buffers, every tick) are checked for their dtype and rank only (an array's
        type and layout stay; its shape and dtype can be reassigned in place).
        """
        names = tuple(fields)
        plan = self._plans.get(names, False)
        if plan is False:
            plan = self._plans[names] = self._plan(names)
        if plan is None:
            return None
        index, ndims, args, entry = plan
        k = 0
        for value in fields.values():  # an index, not zip: 0.2 us of a two-field update
            i = index[k]
            if value is not args[i]:
                if type(value) is not _NDARRAY or value.dtype is not _F64 or value.ndim != ndims[k]:
                    return None
                if not value.flags.c_contiguous:  # numba's dispatcher, on a copy of them
                    return self._strided_update(fields, plan)
                args[i] = value
            elif value.dtype is not _F64 or value.ndim != ndims[k]:
                return None
            k += 1
        status: int = entry(*args)
        return names if status < 0 else None

    def _strided_update(self, fields: Mapping[str, Any], plan: Any) -> tuple[str, ...] | None:
        """:meth:`_fast_update` through numba's dispatcher (a value not C-contiguous)."""
        index, ndims, args, _ = plan
        args = args.copy()
        for k, value in enumerate(fields.values()):
            if type(value) is not _NDARRAY or value.dtype is not _F64 or value.ndim != ndims[k]:
                return None
            args[index[k]] = value
        status: int = kernels.update_dense(*args)
        return tuple(fields) if status < 0 else None

    def _plan(
        self, names: tuple[str, ...]
    ) -> tuple[tuple[int, ...], tuple[int, ...], list[Any], Any] | None:
        """(argument index per name, rank per name, the kernel's arguments with the QP's own
        arrays in the fields' places, its entry point for contiguous values) for
        :meth:`_fast_update`, or None where the plain path runs: a sparse QP, a name outside
        the structure, or a single field other than P (for one field the call's 14
        arguments cost more than it saves)."""
        psd = self.check_psd and "P" in names
        if self.sparse or (len(names) < 2 and not psd):
            return None
        bits = 0
        for name in names:
            i = _FIELD_BIT.get(name)
            if i is None or not self._present >> i & 1:
                return None
            bits |= 1 << i
        psd_work = self._psd_work if psd else self._no_psd
        args = [bits, *self._own, self.P, self.C, self.V, self.m_ineq, psd_work]
        index = tuple(_FIELD_BIT[name] + 1 for name in names)
        ndims = tuple(_NDIM[_FIELD_BIT[name]] for name in names)
        return index, ndims, args, entry_point(kernels.update_dense, *args)

    def _refuse(self, name: str) -> NoReturn:
        if name not in FIELDS:
            raise ProblemError(
                f"unknown QP field {name!r}; valid fields: {', '.join(FIELDS)}", field=name
            )
        raise ProblemError(
            f"{name} was not in the problem's structure; set up a new problem instead",
            field=name,
        )

    @staticmethod
    def _conform(name: str, cur: Any, value: Any) -> Any:
        """The new value as an array of the set-up shape (and pattern), or ProblemError."""
        if sp.issparse(cur):
            new = value if sp.isspmatrix_csc(value) else sp.csc_matrix(value)
            if (
                new.shape != cur.shape
                or new.nnz != cur.nnz
                or not np.array_equal(new.indptr, cur.indptr)
                or not np.array_equal(new.indices, cur.indices)
            ):
                raise ProblemError(
                    f"{name}'s sparsity pattern changed; an update keeps the structure fixed "
                    "(set up a new problem instead)",
                    field=name,
                )
            return new
        new = np.asarray(value.toarray() if sp.issparse(value) else value, dtype=float)
        if new.shape != cur.shape:
            if cur.ndim == 1 and new.size == cur.size:
                return new.reshape(cur.shape)
            raise ProblemError(
                f"{name} has shape {new.shape}; expected {cur.shape} (the set-up shape)",
                field=name,
            )
        return new

    # -- residuals ---------------------------------------------------------
    def products(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Px, Cx, C'y): the matrix products the residuals and their magnitudes share."""
        return self.P @ x, self.C @ x, self.C.T @ y

    def residuals(
        self,
        x: np.ndarray,
        y: np.ndarray,
        z_box: np.ndarray,
        products: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[float, float, float]:
        """Primal residual, dual residual and duality gap of a primal-dual point.

        The plain statement of what :class:`solvers.residuals.ResidualCheck` computes
        in one compiled pass (and what the tests hold it to). The duals follow qpsolvers'
        sign convention on the stacked rows: ``y[i] > 0``
        pushes against ``u[i]``, ``y[i] < 0`` against ``l[i]``; ``z_box`` likewise for
        the bounds. Stationarity is ``Px + q + C'y + z_box = 0``.

        Returns:
            (primal, dual, gap): the largest constraint violation [inf-norm]; the largest
            of the weighted stationarity error (:func:`solvers.kernels.curvature_weights`)
            and the dual sign violations (a multiplier pushing
            against an infinite bound); and ``|x'Px + q'x + h'z + b'y + ub'z+ + lb'z-|``
            as qpsolvers defines it (a one-sided bound takes all of its multiplier).
        """
        Px, Cx, Cty = products if products is not None else self.products(x, y)
        uf, lf = np.isfinite(self.u), np.isfinite(self.l)
        ubf, lbf = np.isfinite(self.ub), np.isfinite(self.lb)
        stationarity = Px + self.q + Cty
        violations = [0.0, np.max(Cx - self.u, initial=0.0), np.max(self.l - Cx, initial=0.0)]
        sign = [0.0, np.max(y[~uf], initial=0.0), np.max(-y[~lf], initial=0.0)]
        support = float(np.where(uf, self.u, np.where(lf, self.l, 0.0)) @ y)
        if self.has_bounds:
            stationarity = stationarity + z_box
            violations += [np.max(x - self.ub), np.max(self.lb - x)]
            sign += [np.max(z_box[~ubf], initial=0.0), np.max(-z_box[~lbf], initial=0.0)]
            both = ubf & lbf
            upper = np.where(both, np.maximum(z_box, 0.0), z_box) * np.where(ubf, self.ub, 0.0)
            lower = np.where(both, np.minimum(z_box, 0.0), z_box) * np.where(lbf, self.lb, 0.0)
            support += float(upper.sum() + lower.sum())
        w = np.array(self.P.diagonal(), dtype=float)
        kernels.curvature_weights(w)  # stationarity in the Jacobi-scaled problem
        dual = max(float(np.max(w * np.abs(stationarity), initial=0.0)), *map(float, sign))
        gap = abs(float(x @ Px + self.q @ x) + support)
        return max(map(float, violations)), dual, gap

    def scales(
        self,
        x: np.ndarray,
        y: np.ndarray,
        z_box: np.ndarray,
        products: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[float, float, float]:
        """Magnitudes that the residuals are judged relative to (primal, dual, gap)."""
        Px, Cx, Cty = products if products is not None else self.products(x, y)
        sp_ = max(
            float(np.max(np.abs(Cx), initial=0.0)),
            float(np.max(np.abs(self.u[np.isfinite(self.u)]), initial=0.0)),
            float(np.max(np.abs(x), initial=0.0)) if self.has_bounds else 0.0,
        )
        sd = max(
            float(np.max(np.abs(Px), initial=0.0)),
            float(np.max(np.abs(self.q), initial=0.0)),
            float(np.max(np.abs(Cty), initial=0.0)),
            float(np.max(np.abs(z_box), initial=0.0)),
        )
        sg = max(abs(float(x @ Px)), abs(float(self.q @ x)))
        return sp_, sd, sg

    def objective(self, x: np.ndarray) -> float:
        """The cost 1/2 x'Px + q'x at x."""
        return float(0.5 * x @ (self.P @ x) + self.q @ x)

    def dense(self, name: str) -> np.ndarray:
        """A matrix field as a dense array."""
        M = getattr(self, name)
        return M.toarray() if sp.issparse(M) else np.asarray(M)
