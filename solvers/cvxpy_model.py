"""A cvxpy model compiled to the canonical QP, so that a formulation written in cvxpy runs on
every backend.

cvxpy canonicalises the model (with Parameters, DPP) for a QP solver; this module
takes that canonical data (``minimise 1/2 x'Px + q'x  s.t.  Ax = b, Fx <= g``) as a
:class:`qpsolvers.Problem` and maps a solution back to the model's variables. The
compile costs about a millisecond per set of Parameter values: the prototyping
path, not the control loop's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import qpsolvers

from workbench.errors import ProblemError


class CvxpyModel:
    """A cvxpy problem as a canonical QP.

    Args:
        problem: a ``cvxpy.Problem`` that is a QP (``problem.is_qp()``), minimising.

    Raises:
        ProblemError: the model is not a convex QP (cvxpy's own test), or maximises.

    Usage::

        model = CvxpyModel(form.problem)          # cvxpy Parameters set beforehand
        backend.setup(model.qp())
        values = model.values(backend.solve().x)   # {variable: array}
    """

    def __init__(self, problem: Any) -> None:
        import cvxpy as cp

        if not isinstance(problem, cp.Problem):
            raise ProblemError(f"expected a cvxpy.Problem, got {type(problem).__name__}")
        if not problem.is_qp():
            raise ProblemError(
                "the cvxpy model is not a QP (cvxpy's is_qp() is False): the objective must be "
                "convex quadratic and the constraints affine"
            )
        if isinstance(problem.objective, cp.Maximize):
            raise ProblemError("the cvxpy model maximises; write it as Minimize of the negation")
        self.problem = problem
        self._cp = cp

    def qp(self) -> qpsolvers.Problem:
        """The canonical QP at the Parameters' current values (new arrays each call)."""
        data, _, inverse = self.problem.get_problem_data(self._cp.OSQP)
        ids = {v.id for v in self.problem.variables()}
        # the last reduction's layout is the solver's x (earlier ones precede auxiliaries)
        self._offsets = [
            i.var_offsets
            for i in inverse
            if hasattr(i, "var_offsets") and ids <= set(i.var_offsets)
        ][-1]
        self.constant = float(data["param_prob"].apply_parameters(quad_obj=True)[2])
        P = data["P"].tocsc()
        P = (P + P.T) / 2
        self._last = (P, np.asarray(data["q"], dtype=float))
        G = data["F"] if data["F"].shape[0] else None
        A = data["A"] if data["A"].shape[0] else None
        vec = lambda key: np.asarray(data[key], dtype=float)  # noqa: E731
        return qpsolvers.Problem(
            P.tocsc(),
            vec("q"),
            None if G is None else G.tocsc(),
            None if G is None else vec("G"),
            None if A is None else A.tocsc(),
            None if A is None else vec("b"),
        )

    def values(self, x: np.ndarray) -> dict[Any, np.ndarray]:
        """The model's variables at a canonical solution ``x`` (cvxpy's column-major order)."""
        out = {}
        for v in self.problem.variables():
            k = self._offsets[v.id]
            out[v] = np.reshape(x[k : k + v.size], v.shape, order="F")
        return out

    def objective(self, x: np.ndarray) -> float:
        """The model's objective at ``x``: the canonical cost plus cvxpy's constant."""
        P, q = self._last
        return float(0.5 * x @ (P @ x) + q @ x) + self.constant
