"""Certify infeasibility or unboundedness where a backend cannot, with two LPs (HiGHS via scipy).

Called only when a solve failed, so it costs nothing on the control loop's successful
ticks; a backend's own INFEASIBLE or UNBOUNDED is reported only where these LPs agree.
Each LP is bounded by ``time_limit``; one that reaches it certifies nothing.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp

from solvers.qp import QP
from solvers.solution import Status


def _bounds(lb: np.ndarray, ub: np.ndarray) -> list[tuple[float | None, float | None]]:
    return [
        (None if not np.isfinite(lo) else float(lo), None if not np.isfinite(hi) else float(hi))
        for lo, hi in zip(lb, ub, strict=True)
    ]


def is_infeasible(qp: QP, tol: float = 1e-9, time_limit: float = 1.0) -> bool:
    """True if no x satisfies the constraints (phase-1 LP reports infeasible)."""
    G, h = qp.G, qp.h
    A_ub = b_ub = None
    if G is not None and h is not None:
        fin = np.isfinite(h)
        A_ub, b_ub = (sp.csr_matrix(G)[fin], h[fin])
    res = so.linprog(
        np.zeros(qp.n),
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=None if qp.A is None else sp.csr_matrix(qp.A),
        b_eq=qp.b,
        bounds=_bounds(qp.lb, qp.ub),
        method="highs",
        options={"primal_feasibility_tolerance": tol, "time_limit": time_limit},
    )
    return bool(res.status == 2)


def is_unbounded(qp: QP, tol: float = 1e-7, time_limit: float = 1.0) -> bool:
    """True if a feasible QP has a direction d with Pd = 0, q'd < 0 in the recession cone."""
    P = sp.csr_matrix(qp.P)
    rows_eq = [P]
    if qp.A is not None:
        rows_eq.append(sp.csr_matrix(qp.A))
    A_eq = sp.vstack(rows_eq)
    A_ub = None
    if qp.G is not None:
        fin = np.isfinite(qp.h)  # type: ignore[arg-type]
        A_ub = sp.csr_matrix(qp.G)[fin]
    lo = np.where(np.isfinite(qp.lb), 0.0, -1.0)
    hi = np.where(np.isfinite(qp.ub), 0.0, 1.0)
    res = so.linprog(
        qp.q,
        A_ub=A_ub,
        b_ub=None if A_ub is None else np.zeros(A_ub.shape[0]),
        A_eq=A_eq,
        b_eq=np.zeros(A_eq.shape[0]),
        bounds=list(zip(lo, hi, strict=True)),
        method="highs",
        options={"time_limit": time_limit},
    )
    scale = max(1.0, float(np.abs(qp.q).max(initial=0.0)))
    return bool(
        res.status == 0 and res.fun < -tol * scale and not is_infeasible(qp, time_limit=time_limit)
    )


def diagnose(qp: QP) -> Status | None:
    """INFEASIBLE or UNBOUNDED where the LPs certify it, else None."""
    if is_infeasible(qp):
        return Status.INFEASIBLE
    if is_unbounded(qp):
        return Status.UNBOUNDED
    return None
