"""Re-solve cost of a fixed-structure QP: native calls vs the workbench vs qpsolvers, side by side.

Run: ``.venv/bin/python bench/solver_overhead.py [--ticks N]`` (or ``make bench``).

Two control-loop QPs from this project's formulations, with new numbers every tick:
the 12-variable friction-pyramid force distribution (P and q change) and the
whole-body inverse-dynamics QP of solo12 (P, q, A, b, G, h and the bounds change).
Per tick and per backend it times

- native: the solver's own fastest re-solve path, given the numbers already in its
  own format (daqp: ``daqp.solve`` on preallocated arrays; osqp: set up once, then
  ``update`` + ``solve``; proxqp: ``init`` once, then ``update`` + ``solve``);
- workbench: ``Backend.update(changed)`` + ``Backend.solve()``, which also validates
  the new numbers and computes the residuals that decide ``found``;
- qpsolvers: the stateless ``qpsolvers.solve_problem`` (rebuilds the solver each call).

It prints medians [us] and the ratios workbench/native and workbench/qpsolvers, all
measured in one run (the machine is shared: compare ratios, not absolute figures).
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import daqp
import example_robot_data
import numpy as np
import osqp
import pinocchio as pin
import qpsolvers
import scipy.sparse as sp
from proxsuite import proxqp

import solvers
from formulations.friction_pyramid import FrictionPyramid
from formulations.whole_body_id import WholeBodyID, pd_tasks
from workbench.builtin_problems import copy_problem
from workbench.machine import describe

# the workbench's "mid" preset for OSQP, given to the native and qpsolvers paths too
OSQP_SETTINGS = {"eps_abs": 1e-7, "eps_rel": 1e-7, "check_termination": 10}

warnings.filterwarnings("ignore", message="Converted")  # qpsolvers' dense-to-sparse notices


def force_sequence(ticks: int) -> tuple[qpsolvers.Problem, list[dict[str, np.ndarray]]]:
    """The friction-pyramid QP and, per tick, the fields its update changed (copied)."""
    rng = np.random.default_rng(0)
    pos = np.array(
        [[0.2, 0.15, -0.25], [0.2, -0.15, -0.25], [-0.2, 0.15, -0.25], [-0.2, -0.15, -0.25]]
    )
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0)
    fp.update(np.array([0.0, 0, 200, 0, 0, 0]), pos)
    first = copy_problem(fp.problem)
    seq = []
    for _ in range(ticks):
        w = rng.normal(size=6) * [10, 10, 5, 1, 1, 1] + [0, 0, 200, 0, 0, 0]
        ch = fp.update(w, pos + rng.normal(scale=0.01, size=(4, 3)))
        seq.append({k: np.array(v) for k, v in ch.items()})
    return first, seq


def wholebody_sequence(ticks: int) -> tuple[qpsolvers.Problem, list[dict[str, np.ndarray]]]:
    """The solo12 whole-body QP at perturbed states, with the changed fields per tick."""
    robot = example_robot_data.load("solo12")
    model = robot.model
    feet = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
    wb = WholeBodyID(model, feet)
    rng = np.random.default_rng(1)
    q0 = robot.q0
    stance = np.ones(4, dtype=bool)
    wb.update(q0, np.zeros(model.nv), wb.zero_tasks(), stance)
    tasks = pd_tasks(wb, q0, np.zeros(model.nv), wb.data.com[0].copy(), np.eye(3), q0)
    first = copy_problem(wb.problem)
    seq = []
    for _ in range(ticks):
        q = pin.integrate(model, q0, rng.normal(scale=0.01, size=model.nv))
        ch = wb.update(q, rng.normal(scale=0.05, size=model.nv), tasks, stance)
        seq.append({k: np.array(v) for k, v in ch.items()})
    return first, seq


def apply(p: qpsolvers.Problem, fields: dict[str, np.ndarray]) -> None:
    for k, v in fields.items():
        np.copyto(getattr(p, k), v)


def median_us(f: Callable[[int], object], ticks: int) -> float:
    t = np.empty(ticks)
    for k in range(ticks):
        t0 = time.perf_counter()
        f(k)
        t[k] = time.perf_counter() - t0
    return float(np.median(t) * 1e6)


# -- native paths: the numbers are handed over in the solver's own format -------------
def native_daqp(first: qpsolvers.Problem, seq: list[dict]) -> Callable[[int], object]:
    b = solvers.get_backend("daqp")
    b.setup(first)  # reuse its array layout: [bounds; G; A] rows, equalities flagged
    H, A, bu, bl, sense, qp = b.H, b.A, b.bu, b.bl, b.sense, b.qp
    nb, mi = b._nb, qp.m_ineq

    def tick(k: int) -> object:
        f = seq[k]
        if "P" in f:
            np.copyto(H, f["P"])
        if "G" in f:
            A[:mi] = f["G"]
        if "A" in f:
            A[mi:] = f["A"]
        if "h" in f:
            bu[nb : nb + mi] = f["h"]
        if "b" in f:
            bu[nb + mi :] = f["b"]
            bl[nb + mi :] = f["b"]
        if "lb" in f:
            bl[:nb] = f["lb"]
        if "ub" in f:
            bu[:nb] = f["ub"]
        return daqp.solve(H, f.get("q", qp.q), A, bu, bl, sense)

    return tick


def _osqp_data(p: qpsolvers.Problem):
    n = p.q.shape[0]
    rows = [M for M in (p.G, p.A) if M is not None]
    lo = [np.full(p.G.shape[0], -np.inf)] if p.G is not None else []
    hi = [p.h] if p.G is not None else []
    if p.A is not None:
        lo.append(p.b)
        hi.append(p.b)
    if p.lb is not None:
        rows.append(np.eye(n))
        lo.append(p.lb)
        hi.append(p.ub)
    C = np.vstack(rows)
    return C, np.concatenate(lo), np.concatenate(hi)


def native_osqp(first: qpsolvers.Problem, seq: list[dict]) -> Callable[[int], object]:
    n = first.q.shape[0]
    C, lo, hi = _osqp_data(first)
    # full patterns (zeros stored), so that every later number fits: (row, col) in CSC order
    cp, rp = np.nonzero(np.triu(np.ones((n, n))).T)
    cc, rc = np.nonzero(np.ones_like(C).T)
    indptr = lambda cols, k: np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=k))])  # noqa: E731
    P0 = sp.csc_matrix((np.asarray(first.P)[rp, cp], rp, indptr(cp, n)), shape=(n, n))
    C0 = sp.csc_matrix((C[rc, cc], rc, indptr(cc, n)), shape=C.shape)
    s = osqp.OSQP()
    s.setup(P0, first.q, C0, lo, hi, verbose=False, **OSQP_SETTINGS)
    cur = copy_problem(first)

    def tick(k: int) -> object:
        f = seq[k]
        apply(cur, f)
        kw: dict = {}
        if "P" in f:
            kw["Px"] = cur.P[rp, cp]
        if "q" in f:
            kw["q"] = cur.q
        if {"G", "A", "h", "b", "lb", "ub"} & f.keys():
            C2, lo2, hi2 = _osqp_data(cur)
            if {"G", "A"} & f.keys():
                kw["Ax"] = C2[rc, cc]
            kw["l"], kw["u"] = lo2, hi2
        s.update(**kw)
        return s.solve()

    return tick


def native_proxqp(first: qpsolvers.Problem, seq: list[dict]) -> Callable[[int], object]:
    n = first.q.shape[0]
    me = 0 if first.A is None else first.A.shape[0]
    mi = 0 if first.G is None else first.G.shape[0]
    box = first.lb is not None
    s = proxqp.dense.QP(n, me, mi, box)
    s.settings.eps_abs = 1e-7
    s.settings.eps_rel = 0.0
    s.settings.verbose = False
    lin = np.full(mi, -np.inf)
    s.init(first.P, first.q, first.A, first.b, first.G, lin, first.h,
           **({"l_box": first.lb, "u_box": first.ub} if box else {}))
    s.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    names = {
        "P": "H",
        "q": "g",
        "A": "A",
        "b": "b",
        "G": "C",
        "h": "u",
        "lb": "l_box",
        "ub": "u_box",
    }

    def tick(k: int) -> object:
        s.update(**{names[key]: v for key, v in seq[k].items()})
        return s.solve()

    return tick


def workbench(name: str, first: qpsolvers.Problem, seq: list[dict]) -> Callable[[int], object]:
    b = solvers.get_backend(name, settings="mid", check_psd=False)
    b.setup(first)
    b.solve()
    stats = {"found": 0}

    def tick(k: int) -> object:
        b.update(seq[k])
        sol = b.solve()
        stats["found"] += sol.found
        return sol

    tick.stats = stats  # type: ignore[attr-defined]
    return tick


def stateless(name: str, first: qpsolvers.Problem, seq: list[dict]) -> Callable[[int], object]:
    cur = copy_problem(first)
    opts = {"osqp": OSQP_SETTINGS,
            "proxqp": {"eps_abs": 1e-7, "eps_rel": 0.0}}.get(name, {})

    def tick(k: int) -> object:
        apply(cur, seq[k])
        return qpsolvers.solve_problem(cur, name, **opts)

    return tick


NATIVE = {"daqp": native_daqp, "osqp": native_osqp, "proxqp": native_proxqp}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    ticks = parser.parse_args().ticks
    print(describe(tuple(NATIVE)))
    print(f"{'problem':22s} {'backend':8s} {'native':>8s} {'workbench':>10s} {'qpsolvers':>10s} "
          f"{'wb/native':>10s} {'wb/qpsolv':>10s} {'found':>6s}")
    for label, make in (
        ("force QP (n=12)", force_sequence),
        ("solo12 whole-body", wholebody_sequence),
    ):
        first, seq = make(ticks)
        label = f"{label.split(' (')[0]} (n={first.q.shape[0]})"
        for name in NATIVE:
            t_native = median_us(NATIVE[name](first, seq), ticks)
            wb = workbench(name, first, seq)
            t_wb = median_us(wb, ticks)
            t_qps = median_us(stateless(name, first, seq), ticks)
            found = wb.stats["found"] / ticks
            print(
                f"{label:22s} {name:8s} {t_native:8.1f} {t_wb:10.1f} {t_qps:10.1f} "
                f"{t_wb / t_native:10.2f} {t_wb / t_qps:10.2f} {found:6.0%}"
            )
    print(
        "medians [us] per tick; workbench = Backend.update + Backend.solve "
        "(validated, residual-checked)"
    )


if __name__ == "__main__":
    main()
