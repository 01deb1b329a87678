"""The conic row layout ``[A; G_finite; I_ub; -I_lb]`` shared by Clarabel and SCS.

Both solve ``A x + s = b`` with ``s`` in a zero cone (the equalities) followed by a
nonnegative cone (the finite inequalities and bounds). Rows with an infinite right-hand
side are left out; :meth:`ConicRows.same` tells when an update changed which are finite.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solvers.qp import QP
from solvers.sparse_pattern import bound_rows, selector


class ConicRows:
    """Which rows of G and which bounds are finite, and the maps to and from the conic form."""

    def __init__(self, qp: QP) -> None:
        self.ih, self.iub, self.ilb = self._finite(qp)

    @staticmethod
    def _finite(qp: QP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = qp.h if qp.h is not None else np.zeros(0)
        return (np.flatnonzero(np.isfinite(h)), *bound_rows(qp.lb, qp.ub))

    def same(self, qp: QP) -> bool:
        """True if the same rows are finite in ``qp`` now."""
        now = self._finite(qp)
        return all(
            np.array_equal(a, b) for a, b in zip(now, (self.ih, self.iub, self.ilb), strict=True)
        )

    def matrix(self, qp: QP) -> sp.csc_matrix:
        """The stacked ``[A; G_finite; I_ub; -I_lb]``."""
        blocks = []
        if qp.A is not None:
            blocks.append(sp.csc_matrix(qp.A))
        if qp.G is not None:
            blocks.append(sp.csc_matrix(qp.G)[self.ih])
        blocks += [selector(self.iub, qp.n), selector(self.ilb, qp.n, -1.0)]
        return sp.csc_matrix(sp.vstack(blocks, format="csc"))

    def rhs(self, qp: QP) -> np.ndarray:
        """The stacked ``[b; h_finite; ub_finite; -lb_finite]``."""
        return np.concatenate([
            qp.b if qp.b is not None else [],
            qp.h[self.ih] if qp.h is not None else [],
            qp.ub[self.iub],
            -qp.lb[self.ilb],
        ])

    def duals(self, qp: QP, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The conic multipliers as stacked ``[G; A]`` duals and ``z_box`` (qpsolvers' signs)."""
        me, nh, nu = qp.m_eq, len(self.ih), len(self.iub)
        duals = np.zeros(qp.m)
        duals[self.ih] = z[me : me + nh]
        duals[qp.m_ineq :] = z[:me]
        z_box = np.zeros(qp.n)
        z_box[self.iub] += z[me + nh : me + nh + nu]
        z_box[self.ilb] -= z[me + nh + nu :]
        return duals, z_box
