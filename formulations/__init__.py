"""Control problems posed as QPs: each has a matrix form (fast) and a cvxpy reference form."""

from formulations.formulation import Formulation

__all__ = ["Formulation"]
