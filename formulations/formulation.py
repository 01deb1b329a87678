"""The formulation interface: (state, reference) -> canonical QP -> command.

A formulation never imports a solver. It owns a preallocated
:class:`qpsolvers.Problem` whose arrays it refills in place each tick, and says
which fields changed so that a backend with a persistent workspace updates only
those (``Backend.update(changed)``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
import qpsolvers


class Formulation(ABC):
    """A control problem posed as one QP per tick.

    Attributes:
        fixed_structure: shapes and sparsity never change between ticks (only numbers),
            so a backend may keep its factorisation and warm start.
    """

    fixed_structure: ClassVar[bool] = True

    @property
    @abstractmethod
    def problem(self) -> qpsolvers.Problem:
        """The QP with the numbers of the last :meth:`update` (arrays owned by the formulation)."""

    @abstractmethod
    def update(self, *args: Any, **kwargs: Any) -> dict[str, np.ndarray]:
        """Refill the QP for a new state and reference.

        Returns:
            The fields that changed, by qpsolvers name (``P, q, G, h, A, b, lb, ub``),
            ready for ``Backend.update(changed)``.
        """

    acceptance_tol: float | None = None
    """The formulation's own tolerance in its units (e.g. [N]); None: no own acceptance."""

    def accepts(self, x: np.ndarray, duals: np.ndarray, z_box: np.ndarray) -> bool:
        """The formulation's acceptance of a solved point, in its own units.

        Every row and bound of :attr:`problem` held to ``acceptance_tol``, and the cost's
        suboptimality, bounded by the gap between the cost at ``x`` and the exact dual
        function at the given multipliers (any multipliers give a lower bound on the
        optimum; those of rows slack by more than one unit are dropped), within
        :meth:`gap_tolerance`: strong convexity then puts ``x`` within ``acceptance_tol``
        of the optimum. Set ``backend.acceptance = formulation.accepts`` and a backend's
        ``found`` requires it: what the large terms of a QP (1e4 N force bounds) let the
        relative residual check pass. Always True without a tolerance; needs P positive
        definite (the built-in formulations regularise it).

        An interior point (an interior-point solver's) stays a little inside the rows it
        should hold, and a large multiplier times that slack can exceed the gap allowed
        although the point is close: such a point is also accepted where its least-norm
        step ``dx`` onto its active rows (multiplier positive, slack within the tolerance)
        plus the distance bound of the snapped point stays within ``acceptance_tol``.

        Args:
            x: the point.
            duals: multipliers of ``[G; A]`` (qpsolvers' signs).
            z_box: multipliers of the bounds (positive at ub, negative at lb).
        """
        tol = self.acceptance_tol
        if tol is None:
            return True
        C, d, lam = self._stacked(x.size, duals, z_box)
        slack = d - C @ x
        if np.any(slack < -tol):
            return False
        P = np.asarray(self.problem.P)
        allowed = self.gap_tolerance(x)
        gap = self._gap(P, C, d, lam, x, slack)
        if gap is None or gap <= allowed:
            return gap is not None
        active = (lam > 0.0) & (slack > 0.0) & (slack <= tol)
        if not active.any():
            return False
        CA = C[active]
        dx = np.linalg.lstsq(CA, slack[active], rcond=None)[0]
        if np.abs(CA @ dx - slack[active]).max() > 1e-9 * max(1.0, float(np.abs(d).max())):
            return False  # the active rows cannot all be met at once
        snapped = x + dx
        slack = d - C @ snapped
        if np.any(slack < -tol):
            return False
        gap = self._gap(P, C, d, lam, snapped, slack)
        if gap is None:
            return False
        left = tol - float(np.linalg.norm(dx))  # the snapped point's share of the tolerance
        return left > 0.0 and gap <= allowed * (left / tol) ** 2

    def _stacked(
        self, n: int, duals: np.ndarray, z_box: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every finite row and bound of :attr:`problem` as ``C x <= d``, with its
        multiplier (>= 0; an equality as two rows)."""
        p = self.problem
        rows, rhs, lam = [], [], []
        if p.G is not None and p.h is not None:
            G = np.asarray(p.G)
            fin = np.isfinite(p.h)
            rows.append(G[fin])
            rhs.append(p.h[fin])
            lam.append(np.maximum(duals[: G.shape[0]][fin], 0.0))
        mi = 0 if p.G is None else np.asarray(p.G).shape[0]
        if p.A is not None and p.b is not None:
            A = np.asarray(p.A)
            rows += [A, -A]
            rhs += [p.b, -p.b]
            y = duals[mi:]
            lam += [np.maximum(y, 0.0), np.maximum(-y, 0.0)]
        for bound, sign, z in ((p.ub, 1.0, z_box), (p.lb, -1.0, -z_box)):
            if bound is not None:
                fin = np.isfinite(bound)
                rows.append(sign * np.eye(n)[fin])
                rhs.append(sign * np.asarray(bound)[fin])
                lam.append(np.maximum(z[fin], 0.0))
        C = np.vstack(rows) if rows else np.zeros((0, n))
        d = np.concatenate(rhs) if rhs else np.zeros(0)
        return C, d, np.concatenate(lam) if lam else np.zeros(0)

    def _gap(
        self, P: np.ndarray, C: np.ndarray, d: np.ndarray, lam: np.ndarray, x: np.ndarray,
        slack: np.ndarray,
    ) -> float | None:
        """Cost at ``x`` minus the dual function at ``lam`` (rows slack by more than one unit
        dropped); None where P is singular."""
        lam = np.where(slack > 1.0, 0.0, lam)
        g = self.problem.q + C.T @ lam
        try:
            dual = -0.5 * float(g @ np.linalg.solve(P, g)) - float(d @ lam)
        except np.linalg.LinAlgError:
            return None
        return 0.5 * float(x @ P @ x) + float(self.problem.q @ x) - dual

    def gap_tolerance(self, x: np.ndarray) -> float:
        """The suboptimality :meth:`accepts` allows at ``x``: ``lambda_min(P) tol^2 / 2``,
        so that ``x`` is within ``acceptance_tol`` of the optimum (P's norm, strong
        convexity)."""
        tol = self.acceptance_tol or 0.0
        lam_min = float(np.linalg.eigvalsh(np.asarray(self.problem.P))[0])
        return 0.5 * max(lam_min, 0.0) * tol**2
