"""The built-in test set: QPs of this project's formulations at representative states."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import qpsolvers

from formulations import (
    FrictionPyramid,
    PreviewZmpQP,
    WheelAllocation,
    nominal_normal_forces,
    skid_steer_positions,
)
from formulations.laws import cart_table, footstep_plan
from workbench.testsets import NamedProblem

FEET = np.array(
    [[0.2, 0.15, -0.25], [0.2, -0.15, -0.25], [-0.2, 0.15, -0.25], [-0.2, -0.15, -0.25]]
)


def copy_problem(p: qpsolvers.Problem) -> qpsolvers.Problem:
    """A problem with its own copies of the arrays (formulations refill theirs in place)."""
    c = lambda a: None if a is None else np.array(a)  # noqa: E731
    P, q = np.array(p.P), np.array(p.q)
    return qpsolvers.Problem(P, q, c(p.G), c(p.h), c(p.A), c(p.b), c(p.lb), c(p.ub))


def builtin_problems(count: int = 5, seed: int = 0) -> Iterator[NamedProblem]:
    """``count`` instances each of the force, allocation and preview-ZMP QPs.

    - ``force-k``: 12-variable friction-pyramid force distribution of four feet
      (000 section 2.1) for a random wrench around the weight of a 20 kg trunk;
    - ``alloc-k``: 4-variable wheel torque allocation of the skid-steer robot of 003
      (eqs. (34)-(39)) for a random virtual force and moment;
    - ``zmp160-k``: the 160-step condensed preview-ZMP QP of 001 at successive
      windows of a footstep plan.
    """
    rng = np.random.default_rng(seed)
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0)
    for k in range(count):
        w = rng.normal(size=6) * [10, 10, 5, 1, 1, 1] + [0, 0, 200, 0, 0, 0]
        fp.update(w, FEET + rng.normal(scale=0.01, size=FEET.shape))
        yield NamedProblem(f"force-{k}", copy_problem(fp.problem))
    al = WheelAllocation(skid_steer_positions(0.25, 0.2, 0.2), 0.16, 0.6, 30.0)
    normal = nominal_normal_forces(120.0, 0.2, 0.2)
    for k in range(count):
        al.update(rng.normal(size=3) * [60.0, 0.0, 15.0], normal)
        yield NamedProblem(f"alloc-{k}", copy_problem(al.problem))
    zmp = PreviewZmpQP(cart_table(), 160)
    steps = footstep_plan(8)
    stride = max(1, (steps.t.shape[0] - 1) // count)
    for k in range(count):
        win = steps.window(k * stride, 160)
        zmp.update(np.zeros(3), 0.0, win.x_ref, win.x_min, win.x_max)
        yield NamedProblem(f"zmp160-{k}", copy_problem(zmp.problem))
