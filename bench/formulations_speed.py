"""Per-tick update + solve time of the formulations with daqp (medians over many ticks).

Run: ``PYTHONPATH=. .venv/bin/python bench/formulations_speed.py [--ticks N]``.

Each tick refills the preallocated QP (``Formulation.update``) and solves it through
the workbench backend (``Backend.update`` + ``Backend.solve``, residuals checked);
the whole-body rows include Pinocchio. The backend is set up once on a ``QP`` built
with ``check_psd=False`` (every P here is PD by construction), so that the per-tick P
updates of the force and whole-body QPs skip the eigenvalue check.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import NamedTuple

import example_robot_data
import numpy as np
import pinocchio as pin

import solvers
from formulations.formulation import Formulation
from formulations.friction_pyramid import FrictionPyramid
from formulations.laws.footstep_plan import footstep_plan
from formulations.laws.preview_control import cart_table
from formulations.preview_zmp_qp import PreviewZmpQP
from formulations.wheel_allocation import (
    WheelAllocation,
    nominal_normal_forces,
    skid_steer_positions,
)
from formulations.whole_body_id import WholeBodyID, pd_tasks
from solvers import QP
from workbench.machine import describe

TARGETS_US = {
    "force distribution (4 contacts)": 15.0,
    "whole-body QP solo12": 60.0,
    "whole-body QP talos": 120.0,
    "preview ZMP QP 160 steps (warm)": 60.0,
    "  same, variables=zmp (bounds)": 60.0,
    "wheel allocation (4 wheels)": 10.0,
}


class Timing(NamedTuple):
    """Medians per tick [us] and the fraction of ticks solved (residual-checked)."""

    formulation: float
    solver: float
    total: float
    total_p95: float
    solved: float


def run(
    form: Formulation,
    args_for: Callable[[int], tuple],
    ticks: int,
    step: Callable[[np.ndarray], None] | None = None,
) -> Timing:
    """Time ``form.update`` + ``backend.update`` + ``backend.solve`` over ``ticks`` ticks.

    ``solver`` is the backend's own solve call (``Solution.solve_time``, without the
    workbench's validation and residual check); ``total`` is the whole tick.
    """
    backend = solvers.get_backend("daqp", settings="mid")
    form.update(*args_for(0))
    backend.setup(QP(form.problem, check_psd=False))
    backend.solve()
    t_form = np.empty(ticks)
    t_solver = np.empty(ticks)
    t_total = np.empty(ticks)
    found = 0
    for k in range(ticks):
        a = args_for(k)
        t0 = time.perf_counter()
        changed = form.update(*a)
        t1 = time.perf_counter()
        backend.update(changed)
        sol = backend.solve()
        t_total[k] = time.perf_counter() - t0
        t_form[k] = t1 - t0
        t_solver[k] = sol.solve_time
        found += sol.found
        if step is not None:
            step(sol.x)
    med = lambda t: float(np.median(t) * 1e6)  # noqa: E731
    return Timing(med(t_form), med(t_solver), med(t_total), float(np.percentile(t_total, 95) * 1e6),
                  found / ticks)


def bench_force(ticks: int) -> Timing:
    rng = np.random.default_rng(0)
    pos = np.array(
        [[0.2, 0.15, -0.25], [0.2, -0.15, -0.25], [-0.2, 0.15, -0.25], [-0.2, -0.15, -0.25]]
    )
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0)
    wrenches = rng.normal(size=(ticks, 6)) * [10, 10, 5, 1, 1, 1] + [0, 0, 200, 0, 0, 0]
    jitter = rng.normal(scale=0.01, size=(ticks, 4, 3))
    return run(fp, lambda k: (wrenches[k], pos + jitter[k]), ticks)


def bench_wholebody(name: str, feet: list[str], ticks: int) -> Timing:
    robot = example_robot_data.load(name)
    model = robot.model
    wb = WholeBodyID(model, feet)
    rng = np.random.default_rng(1)
    q0 = robot.q0
    qs = [pin.integrate(model, q0, rng.normal(scale=0.01, size=model.nv)) for _ in range(64)]
    vs = rng.normal(scale=0.05, size=(64, model.nv))
    wb.update(q0, np.zeros(model.nv), wb.zero_tasks(), np.ones(len(feet), dtype=bool))
    tasks = pd_tasks(wb, q0, np.zeros(model.nv), wb.data.com[0].copy(), np.eye(3), q0)
    stance = np.ones(len(feet), dtype=bool)
    return run(wb, lambda k: (qs[k % 64], vs[k % 64], tasks, stance), ticks)


def pinocchio_floor(name: str, feet: list[str], ticks: int) -> float:
    """Median [us] of the Pinocchio calls alone of one whole-body update (same states).

    ``computeAllTerms``, ``centerOfMass`` at the acceleration level and per contact
    ``getFrameJacobian`` + ``getFrameClassicalAcceleration``: what ``WholeBodyID.update``
    cannot go below with these algorithms.
    """
    robot = example_robot_data.load(name)
    model = robot.model
    data = model.createData()
    fids = [model.getFrameId(f) for f in feet]
    rng = np.random.default_rng(1)
    qs = [pin.integrate(model, robot.q0, rng.normal(scale=0.01, size=model.nv)) for _ in range(64)]
    vs = rng.normal(scale=0.05, size=(64, model.nv))
    lwa, acc = pin.LOCAL_WORLD_ALIGNED, pin.KinematicLevel.ACCELERATION
    t = np.empty(ticks)
    for k in range(ticks):
        q, v = qs[k % 64], vs[k % 64]
        t0 = time.perf_counter()
        pin.computeAllTerms(model, data, q, v)
        pin.centerOfMass(model, data, acc, False)
        for fid in fids:
            pin.getFrameJacobian(model, data, fid, lwa)
            pin.getFrameClassicalAcceleration(model, data, fid, lwa)
        t[k] = time.perf_counter() - t0
    return float(np.median(t) * 1e6)


def bench_zmp(ticks: int, variables: str = "jerk") -> Timing:
    model = cart_table()
    N = 160
    qp = PreviewZmpQP(model, N, variables=variables)
    plan = footstep_plan(8)
    state = {"x": np.zeros(3), "u": 0.0}

    def args(k: int) -> tuple:
        w = plan.window(k % (plan.t.shape[0] - 1), N)
        return state["x"], state["u"], w.x_ref, w.x_min, w.x_max

    def step(x: np.ndarray) -> None:
        state["u"] = qp.first_jerk(x)
        state["x"] = model.A @ state["x"] + model.B * state["u"]

    return run(qp, args, min(ticks, plan.t.shape[0] - 1), step)


def bench_allocation(ticks: int) -> Timing:
    al = WheelAllocation(skid_steer_positions(0.25, 0.2, 0.2), 0.16, 0.6, 30.0)
    N = nominal_normal_forces(120.0, 0.2, 0.2)
    rng = np.random.default_rng(2)
    F = rng.normal(size=(ticks, 3)) * [60.0, 0.0, 15.0]
    return run(al, lambda k: (F[k], N), ticks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000)
    n = parser.parse_args().ticks
    rows = {
        "force distribution (4 contacts)": bench_force(n),
        "whole-body QP solo12": bench_wholebody(
            "solo12", ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"], n
        ),
        "whole-body QP talos": bench_wholebody("talos", ["left_sole_link", "right_sole_link"], n),
        "preview ZMP QP 160 steps (warm)": bench_zmp(n),
        "  same, variables=zmp (bounds)": bench_zmp(n, "zmp"),
        "wheel allocation (4 wheels)": bench_allocation(n),
    }
    print(describe(("daqp",)))
    print(
        f"{'problem':34s} {'update':>7s} {'solver':>7s} {'tick':>7s} {'p95':>7s} "
        f"{'target':>7s} {'solved':>7s}"
    )
    for name, t in rows.items():
        print(
            f"{name:34s} {t.formulation:7.1f} {t.solver:7.1f} {t.total:7.1f} {t.total_p95:7.1f} "
            f"{TARGETS_US[name]:7.0f} {t.solved:7.1%}"
        )
    print("us per tick, medians: update = Formulation.update (Pinocchio included); solver = daqp's")
    print(
        "solve call; tick = update + Backend.update + Backend.solve (validation, residual check)."
    )
    floors = {
        "solo12": pinocchio_floor("solo12", ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"], n),
        "talos": pinocchio_floor("talos", ["left_sole_link", "right_sole_link"], n),
    }
    print(
        "Pinocchio calls alone of a whole-body update (computeAllTerms, centerOfMass, per "
        "contact getFrameJacobian + getFrameClassicalAcceleration): "
        + ", ".join(f"{k} {v:.1f} us" for k, v in floors.items())
    )


if __name__ == "__main__":
    main()
