"""The reference form of a formulation: a cvxpy problem written as readable math with Parameters."""

from __future__ import annotations

from typing import Any, NamedTuple


class CvxpyForm(NamedTuple):
    """A cvxpy model of a formulation.

    Attributes:
        problem: the ``cvxpy.Problem`` (DPP, so that re-solves with new Parameter values
            reuse the compiled form).
        x: the decision variable, ordered as the matrix form's ``x``.
        params: the Parameters by name; set ``params[name].value`` then ``problem.solve()``.
    """

    problem: Any
    x: Any
    params: dict[str, Any]
