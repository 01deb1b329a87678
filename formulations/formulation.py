"""The formulation interface: (state, reference) -> canonical QP -> command.

A formulation never imports a solver. It owns a preallocated
:class:`qpsolvers.Problem` whose arrays it refills in place each tick, and says
which fields changed so that a backend with a persistent workspace updates only
those (``Backend.update(**changed)``).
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
            ready for ``Backend.update(**changed)``.
        """
