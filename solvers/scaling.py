"""Equilibration of badly scaled QPs on the workbench side, before a backend sees them.

With ``x = D x_s`` and the rows ``[G; A]`` multiplied by ``E`` the QP becomes

    min 1/2 x_s' (D P D) x_s + (D q)' x_s   s.t.  E l <= E C D x_s <= E u,  lb / D <= x_s <= ub / D

(the Ruiz equilibration of the KKT matrix ``[P C'; C 0]``, Ruiz 2001, as OSQP applies it,
Stellato et al. 2020, Sec. 5.1), and its answer maps back as ``x = D x_s``, ``y = E y_s``,
``z_box = z_s / D``. ``D`` starts as the Jacobi scaling ``1/sqrt(P_jj)``, which makes every
curved column of the scaled KKT matrix norm 1 (``|P_ij| <= sqrt(P_ii P_jj)`` for a PSD P);
the rows ``E`` and the columns without curvature are then Ruiz-equilibrated
(inf-norms to 1). A flat direction of P stays visible to the backend's tolerances, which
a plain Ruiz of ``[P C'; C 0]`` lets a constraint column hide.

The workbench applies it where the factors span more than :data:`SPREAD` (the ratio of
the largest to the smallest factor of ``D`` and ``E``), once at set-up; updates are scaled
with the same factors. The residuals are always judged on the original data.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from solvers import kernels
from solvers.qp import _FIELD_BIT, QP

SPREAD = 1e3
"""Factors spanning more than this (P's curvatures or the rows' norms more than 1e6 apart,
or the cost's curvature against the rows' norms) trigger the equilibration. Measured: the
fuzz's force QPs and allocations span about 2 and stay untouched; the sparse ConvexMpc
(7.9e3) and the quadruped's and humanoid's whole-body QPs (1e4: regularisation 1e-4
against dynamics rows of norm 1e2) are equilibrated (at 1e5 they were not, and OSQP,
Clarabel and PIQP missed the MPC at ``high``); issue 14's cases span 1.9e6 to 1.8e9."""
_RUIZ_ITER = 20


def _scale(M: Any, left: np.ndarray, right: np.ndarray) -> Any:
    """``diag(left) M diag(right)``, a sparse M in its own pattern (explicit zeros kept)."""
    if not sp.issparse(M):
        return left[:, None] * np.asarray(M) * right[None, :]
    S = sp.csc_matrix(M, copy=True)
    cols = np.repeat(np.arange(S.shape[1]), np.diff(S.indptr))
    S.data *= left[S.indices] * right[cols]
    return S


def _inv_sqrt(norms: np.ndarray) -> np.ndarray:
    """``1/sqrt(norm)`` per entry, 1 where the norm is zero."""
    pos = norms > 0
    if pos.all():
        return 1.0 / np.sqrt(norms)
    out = np.ones(norms.size)
    out[pos] = 1.0 / np.sqrt(norms[pos])
    return out


def _abs_max(M: Any, axis: int) -> np.ndarray:
    """Inf-norms of M's rows (axis 1) or columns (axis 0), zeros for an empty M."""
    if M.shape[0] == 0:
        return np.zeros(M.shape[1 - axis])
    big = abs(M).max(axis=axis).toarray() if sp.issparse(M) else np.abs(M).max(axis=axis)
    return np.asarray(big, dtype=float).ravel()


def _row_factors(C: Any, D: np.ndarray) -> np.ndarray:
    """``1 / |(C D)_k|_inf`` per row, 1 for a zero row."""
    if sp.issparse(C):
        norms = _abs_max(_scale(C, np.ones(C.shape[0]), D), 1)
    else:
        norms = (np.abs(C) * D).max(axis=1) if C.shape[0] else np.zeros(0)
    return _inv_sqrt(norms) ** 2


def factors(qp: QP) -> tuple[np.ndarray, np.ndarray]:
    """(D, E): Jacobi on P's curved columns, then Ruiz on the rows and the flat columns."""
    diag = np.array(qp.P.diagonal(), dtype=float)
    D = _inv_sqrt(diag)
    flat = ~(diag > 0)
    E = _row_factors(qp.C, D)
    for _ in range(_RUIZ_ITER if flat.any() else 0):
        step = _inv_sqrt(_abs_max(_scale(qp.C, E, D), 0))
        if np.all(np.abs(step[flat] - 1.0) < 1e-2):
            break
        D[flat] *= step[flat]
        E = _row_factors(qp.C, D)
    return D, E


def spread(D: np.ndarray, E: np.ndarray) -> float:
    """Largest over smallest factor."""
    if E.size == 0:
        return float(D.max() / D.min())
    return float(max(D.max(), E.max()) / min(D.min(), E.min()))


class Equilibration:
    """The scaled copy of a QP and the maps between its answers and the original's.

    Args:
        qp: the original problem (validated); its arrays are read on each refresh.
        D: column factors (``x = D x_s``).
        E: row factors of ``[G; A]``.
    """

    def __init__(self, qp: QP, D: np.ndarray, E: np.ndarray) -> None:
        self.qp, self.D, self.E = qp, D, E
        self._mi = qp.m_ineq
        f = self._fields(qp, ("P", "q", "G", "h", "A", "b", "lb", "ub"))
        lb, ub = (f["lb"], f["ub"]) if qp.has_bounds else (None, None)
        problem = qpsolvers.Problem(f["P"], f["q"], f["G"], f["h"], f["A"], f["b"], lb, ub)
        self.scaled = QP(problem, check_psd=False)

    @classmethod
    def of(cls, qp: QP) -> Equilibration | None:
        """The equilibration of a QP that needs one (factors spanning more than SPREAD)."""
        if qp.n == 0:
            return None
        if not qp.sparse and 0.0 < kernels.jacobi_spread(qp.P, qp.C) <= SPREAD:
            return None  # the common case, in one compiled pass (a microsecond)
        D, E = factors(qp)
        return cls(qp, D, E) if spread(D, E) > SPREAD else None

    def _fields(self, qp: QP, names: tuple[str, ...]) -> dict[str, Any]:
        D, E, mi = self.D, self.E, self._mi
        Eg, Ea = E[:mi], E[mi:]
        make = {
            "P": lambda: _scale(qp.P, D, D),
            "q": lambda: D * qp.q,
            "G": lambda: None if qp.G is None else _scale(qp.G, Eg, D),
            "h": lambda: None if qp.h is None else Eg * qp.h,
            "A": lambda: None if qp.A is None else _scale(qp.A, Ea, D),
            "b": lambda: None if qp.b is None else Ea * qp.b,
            "lb": lambda: qp.lb / D,
            "ub": lambda: qp.ub / D,
        }
        return {k: make[k]() for k in names}

    def refresh(self, changed: tuple[str, ...]) -> None:
        """Write the scaled numbers of the ``changed`` fields of the original QP (dense: in
        place, in one compiled pass; the original's numbers are validated, and positive
        finite factors keep them so)."""
        qp, s = self.qp, self.scaled
        if qp.sparse:
            s.update(**self._fields(qp, changed))
            return
        bits = 0
        for name in changed:
            bits |= 1 << _FIELD_BIT[name]
        kernels.scale_dense(bits, qp.P, qp.C, qp.V, self.D, self.E, self._mi, s.P, s.C, s.V)

    def unscale(
        self, x: np.ndarray | None, duals: np.ndarray | None, z_box: np.ndarray | None
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """The original problem's point and multipliers from the scaled problem's."""
        ok = x is not None and x.shape == self.D.shape
        xo = self.D * x if ok else x  # type: ignore[operator]
        do = self.E * duals if duals is not None and duals.shape == self.E.shape else duals
        zo = z_box / self.D if z_box is not None and z_box.shape == self.D.shape else z_box
        return xo, do, zo
