"""The workbench's own check of a primal-dual point, one compiled pass per tick.

:class:`ResidualCheck` evaluates, for the current numbers of a :class:`QP`, the
residuals that :meth:`QP.residuals` states in plain numpy (primal violation, dual
residual with the sign conditions, duality gap, objective) and the magnitudes they
are judged relative to, in one call of :mod:`solvers.kernels` (dense or CSC). It reads
the QP's arrays as they are at each call, so updates need no refresh. Measured
here: about a microsecond on the 12-variable force QP, where the same formulas as numpy
expressions took 8 us.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np
import scipy.sparse as sp
from scipy.optimize import nnls

from solvers import kernels
from solvers.qp import QP
from workbench.compiled import entry_point


class Residuals(NamedTuple):
    """Primal residual, dual residual, duality gap and objective of a point."""

    primal: float
    dual: float
    gap: float
    objective: float


class ResidualCheck:
    """Residuals of points for one :class:`QP`.

    Args:
        qp: the problem; its arrays are read at each evaluation.
    """

    def __init__(self, qp: QP) -> None:
        self.qp = qp
        self._work = np.zeros(3 * qp.n + qp.m)
        self._out = np.zeros(7)
        self._dense = not qp.sparse
        self._P, self._C, self._V, self._bounds = qp.P, qp.C, qp.V, qp.has_bounds
        """A dense QP's arrays, fixed (an update writes into them)."""
        self._lent_args: tuple[object, ...] = ()

    def lend(self, x: np.ndarray, y: np.ndarray, z_box: np.ndarray) -> bool:
        """Take a backend's own answer buffers, which it writes every solve: :meth:`of_lent`
        then checks them through the kernel's compiled entry point, without the dispatcher's
        typing of nine arguments (0.9 of 1.5 us on a 7-variable QP). False (nothing lent)
        for a sparse QP or buffers that are not contiguous float64 of the QP's sizes."""
        qp = self.qp
        ok = self._dense and all(
            type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous
            and a.shape == (k,)
            for a, k in ((x, qp.n), (y, qp.m), (z_box, qp.n))
        )
        if not ok:
            return False
        args = (self._P, self._C, self._V, self._bounds, x, y, z_box, self._work, self._out)
        self._lent_call, self._lent_args = entry_point(kernels.residuals_dense, *args), args
        return True

    @property
    def lent_args(self) -> tuple[object, ...]:
        """:func:`solvers.kernels.residuals_dense`'s arguments for the lent buffers (empty
        where nothing is lent): for a backend that runs the check in its own compiled call."""
        return self._lent_args

    def of_lent(self) -> tuple[float, float, float, float]:
        """:meth:`__call__` of the lent buffers as they stand, as a plain tuple."""
        return self._lent_call(*self._lent_args)  # type: ignore[no-any-return]

    def __call__(self, x: np.ndarray, y: np.ndarray, z_box: np.ndarray) -> Residuals:
        """Residuals of the point (NaN or inf anywhere in it gives NaN residuals)."""
        if self._dense:
            r = kernels.residuals_dense(
                self._P, self._C, self._V, self._bounds, x, y, z_box, self._work, self._out
            )
        else:  # a sparse update may rebuild C: read the QP's matrices now
            qp = self.qp
            P, C = cast(sp.csc_matrix, qp.P), cast(sp.csc_matrix, qp.C)
            r = kernels.residuals_csc(
                P.data, P.indices, P.indptr, C.data, C.indices, C.indptr,
                qp.V, qp.has_bounds, x, y, z_box, self._work, self._out,
            )
        return tuple.__new__(Residuals, r)  # type: ignore[no-any-return]

    def scales(self) -> tuple[float, float, float]:
        """Magnitudes at the last evaluated point: primal max(|Cx|, |finite u, l|, |x| if
        bounded), dual max(|Px|, |q|, |C'y|, |z_box|), gap max(|x'Px|, |q'x|)."""
        r = self._out.tolist()
        return r[4], r[5], r[6]

    def within(
        self, x: np.ndarray, y: np.ndarray, z_box: np.ndarray, eps_abs: float, eps_rel: float
    ) -> tuple[bool, bool]:
        """(primal, dual) tests row by row: each constraint row and bound within
        ``eps_abs + eps_rel * s`` at its own magnitude ``s`` (``|C_k||x|`` or its finite
        limit), each variable's weighted stationarity error within the same of its own terms
        (``|P_i||x|``, ``|q_i|``, ``|C_i|'|y|``, ``|z_i|``). Multipliers against an infinite
        limit are judged at the largest multiplier. Complementarity, row by row: each
        row's or bound's slack within its primal tolerance or its multiplier within the
        multipliers' (bounds in the variables of equal curvature); summed into one duality
        gap, a multiplier on a slack row or a variable off its active bound hides behind
        the objective's magnitude."""
        qp = self.qp
        P, C = qp.P, qp.C
        aP, aC = abs(P), abs(C)
        ax = np.abs(x)
        Cx = C @ x
        with np.errstate(invalid="ignore"):  # inf - inf of a row free on both sides
            viol = np.maximum(Cx - qp.u, qp.l - Cx)
            lim = np.where(Cx > qp.u, np.abs(qp.u), np.where(Cx < qp.l, np.abs(qp.l), 0.0))
        scale = np.maximum(aC @ ax, np.nan_to_num(lim, posinf=0.0))
        primal = bool(np.all(np.nan_to_num(viol, nan=-1.0) <= eps_abs + eps_rel * scale))
        r = P @ x + qp.q + C.T @ y
        s_dual = np.maximum.reduce([aP @ ax, np.abs(qp.q), aC.T @ np.abs(y)])
        sign = [np.where(np.isfinite(qp.u), 0.0, y), np.where(np.isfinite(qp.l), 0.0, -y)]
        if qp.has_bounds:
            r = r + z_box
            s_dual = np.maximum(s_dual, np.abs(z_box))
            bviol = np.maximum(x - qp.ub, qp.lb - x)
            blim = np.where(x > qp.ub, np.abs(qp.ub), np.where(x < qp.lb, np.abs(qp.lb), 0.0))
            primal = primal and bool(np.all(bviol <= eps_abs + eps_rel * np.maximum(ax, blim)))
            sign += [
                np.where(np.isfinite(qp.ub), 0.0, z_box),
                np.where(np.isfinite(qp.lb), 0.0, -z_box),
            ]
        w = np.array(P.diagonal(), dtype=float)
        kernels.curvature_weights(w)
        big = max(float(np.max(np.abs(y), initial=0.0)), float(np.max(np.abs(z_box), initial=0.0)))
        dual = bool(np.all(w * np.abs(r) <= eps_abs + eps_rel * w * s_dual)) and all(
            float(np.max(v, initial=0.0)) <= eps_abs + eps_rel * big for v in sign
        )
        # complementarity of the bounds by the min-function in the variables of equal
        # curvature: a spurious multiplier on a flat variable's slack bound moves it by
        # z / P_jj and the duality gap hardly (rows: the gap)
        comp = True
        if qp.has_bounds:
            with np.errstate(invalid="ignore"):
                bslack = np.where(z_box > 0, qp.ub - x, x - qp.lb)
            bslack = np.where(np.isfinite(bslack), bslack, 0.0)
            comp = comp and bool(
                np.all(
                    (bslack <= (eps_abs + eps_rel * ax) * w)
                    | (np.abs(z_box) * w <= eps_abs + eps_rel * big)
                )
            )
        return primal, dual and comp



def _active(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float) -> list[np.ndarray]:
    """[at hi, at lo]: finite limits within ``tol`` times their magnitude (at least 1)."""
    with np.errstate(invalid="ignore"):
        return [
            np.isfinite(lim) & (gap <= tol * np.maximum(1.0, np.abs(lim)))
            for gap, lim in ((hi - v, hi), (v - lo, lo))
        ]


def refined_multipliers(
    qp: QP, x: np.ndarray, eps_abs: float, max_n: int = 500
) -> tuple[np.ndarray, np.ndarray] | None:
    """Multipliers for ``x`` from its active rows and bounds (within ``eps_abs`` times the
    limit's magnitude): the sign-constrained least squares of stationarity,
    ``min ||P x + q + C_A' y_A + z_A||`` with each side's sign (:func:`scipy.optimize.nnls`).
    None above ``max_n`` variables or for a non-finite x."""
    if qp.n > max_n or not np.all(np.isfinite(x)):
        return None
    C, eye = qp.dense("C"), np.eye(qp.n)
    rows = _active(C @ x, qp.l, qp.u, eps_abs)
    bounds = _active(x, qp.lb, qp.ub, eps_abs) if qp.has_bounds else [np.zeros(qp.n, bool)] * 2
    blocks = [C[rows[0]].T, -C[rows[1]].T, eye[:, bounds[0]], -eye[:, bounds[1]]]
    y, z = np.zeros(qp.m), np.zeros(qp.n)
    M = np.hstack(blocks)
    if M.shape[1]:
        t, _ = nnls(M, -np.asarray(qp.P @ x + qp.q, dtype=float))
        parts = np.split(t, np.cumsum([b.shape[1] for b in blocks])[:-1])
        y[rows[0]] += parts[0]
        y[rows[1]] -= parts[1]
        z[bounds[0]] += parts[2]
        z[bounds[1]] -= parts[3]
    return y, z
