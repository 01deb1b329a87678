"""Drake's side of ``make bench-peers-drake``: our QP each tick, solved by Drake.

Drake (the ``drake`` wheel, in its own venv) has no TSID-like whole-body layer; what is
compared is the solve: the same :class:`formulations.wbc.WholeBodyQP` (projected by
default), assembled by our code with Pinocchio, handed each tick to one
``MathematicalProgram`` built once (its cost's and constraints' coefficients updated in
place) and solved by Drake's OSQP or Clarabel at :data:`TOLERANCES`. Drake's wrappers set
their solver up on every ``Solve``; nothing checks Drake's answer but its status. Run by
``run.py`` with our venv's python and the Drake venv's ``site-packages`` appended last
(argv: problem, solver, site, [formulation]).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

TOLERANCES: dict[str, dict[str, float | int]] = {
    # the QP is flat along the forces (P's smallest eigenvalue is the force weight, 1e-7):
    # a relative gap of 1e-9 (Clarabel's default 1e-8) leaves torques 10 N m from the
    # optimum, so both are asked for more than their defaults
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-12, "tol_feas": 1e-10},
}


def main(name: str, solver: str, site: str, formulation: str = "projected") -> None:
    """Build the problem and the program, and serve them."""
    sys.path.append(site)  # after our packages: our numpy, Drake's pydrake
    from ours import Built
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

    b = Built(name, formulation)
    wb, pb = b.wb, b.wb.problem
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(pb.P.shape[0], "x")
    cost = prog.AddQuadraticCost(pb.P, pb.q, x, is_convex=True).evaluator()
    rows: list[tuple[Any, ...]] = []
    if pb.G is not None:
        lo = np.full(pb.G.shape[0], -np.inf)
        rows.append((prog.AddLinearConstraint(pb.G, lo, pb.h, x).evaluator(), pb.G, lo, pb.h))
    if pb.A is not None:
        rows.append((prog.AddLinearConstraint(pb.A, pb.b, pb.b, x).evaluator(), pb.A, pb.b,
                     pb.b))
    prog.AddBoundingBoxConstraint(pb.lb, pb.ub, x)  # the contacts never switch here
    solvers = {"osqp": OsqpSolver, "clarabel": ClarabelSolver}
    if solver not in solvers:
        raise SystemExit(f"unknown Drake solver {solver!r}; valid: {', '.join(solvers)}")
    s = solvers[solver]()
    options = SolverOptions()
    for key, value in TOLERANCES[solver].items():
        options.SetOption(s.solver_id(), key, value)

    def tick(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b.reference(t)
        wb.update(q, v)
        cost.UpdateCoefficients(pb.P, pb.q, 0.0, True)
        for ev, M, lo, hi in rows:
            ev.UpdateCoefficients(M, lo, hi)
        r = s.Solve(prog, None, options)
        if not r.is_success():
            raise SystemExit(f"Drake {solver} failed: {r.get_solution_result()}")
        cmd = wb.command(r.GetSolution(x))
        return cmd.tau, cmd.dv

    b.serve(tick)


if __name__ == "__main__":
    main(*sys.argv[1:])
