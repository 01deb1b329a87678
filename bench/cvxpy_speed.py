"""Formulations written in cvxpy, compiled once, against the hand-written matrix forms.

Side by side in one run, same backend (daqp, osqp), per control tick [us, median]:

- ``matrix``: the hand-written formulation: ``update`` (its numba kernel) + ``Backend.update``
  + ``Backend.solve`` + ``command``;
- ``cvxpy``: its cvxpy form compiled by :class:`solvers.CvxpyModel`: the tick's Parameter
  values as a user computes them (the force QP: ``W = wrench_map(feet)``, ``w_des``; the
  ZMP QP: the state, last jerk and ZMP reference and bounds as they come; the allocation,
  whose Parameters are the matrix form's numbers: its ``update`` and ``cvxpy_values``),
  ``CvxpyModel.update`` (the compiled map), ``Backend.update`` + ``Backend.solve``, and the
  solution mapped back to the matrix form's ``x``;
- ``cvxpy-own``: cvxpy's own Parameter re-solve (``problem.solve`` with new values) with the
  same solver, for reference;

for the 12-variable friction-pyramid force QP, the skid-steer wheel allocation and the
160-step preview ZMP QP, with the compile time. The ticks compared are timed in alternating
blocks of consecutive ticks (:func:`paired_us`), so that a shared machine's load falls on
both alike. Then the README's ``VelocityIK`` as a user
writes it: ``Backend.update`` + ``Backend.solve`` (daqp) against ``daqp.solve`` on the same
arrays (DAQP's native stateless solve). Prints the CPU, cores and versions.

    python bench/cvxpy_speed.py [--ticks 300]
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import daqp
import numpy as np
import solver_overhead  # bench/, on the path when run as a script

import solvers
from formulations.examples import VelocityIK, torque_limited_forces
from formulations.friction_pyramid import FrictionPyramid, wrench_map
from formulations.laws.preview_control import cart_table
from formulations.preview_zmp_qp import PreviewZmpQP
from formulations.wheel_allocation import WheelAllocation, skid_steer_positions
from workbench.machine import describe

FEET = np.array([[0.2, 0.15, -0.3], [0.2, -0.15, -0.3], [-0.2, 0.15, -0.3], [-0.2, -0.15, -0.3]])


def median_us(tick: Callable[[int], object], ticks: int, warmup: int = 20) -> float:
    """Median of ``tick(k)`` [us] after ``warmup`` untimed calls (solver_overhead's timer)."""
    for k in range(warmup):
        tick(k)
    return solver_overhead.median_us(tick, ticks)


def paired_us(
    ticks_of: list[Callable[[int], object]], ticks: int, blocks: int = 6, warmup: int = 20
) -> list[float]:
    """Medians [us] of each ``tick(k)``, k = 0 .. ticks-1, timed in alternating blocks of
    consecutive ticks (so a shared machine's load falls on all alike; each still sees
    its ticks in order, warm starts included), after ``warmup`` untimed calls each."""
    for tick in ticks_of:
        for k in range(warmup):
            tick(k)
        tick(0)  # the sequence starts again at 0
    samples: list[list[float]] = [[] for _ in ticks_of]
    bounds = np.linspace(0, ticks, blocks + 1).astype(int)
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        for tick, out in zip(ticks_of, samples, strict=True):
            for k in range(lo, hi):
                t0 = time.perf_counter()
                tick(k)
                out.append(time.perf_counter() - t0)
    return [float(np.median(t) * 1e6) for t in samples]


class Case:
    """A formulation, a way to build it, the inputs of each tick and the Parameter values
    of its cvxpy form for them (``values(formulation, k)``)."""

    def __init__(
        self,
        name: str,
        make: Callable[[], Any],
        inputs: Callable[[int], tuple],
        values: Callable[[Any, int], dict],
    ) -> None:
        self.name, self.make, self.inputs, self.values = name, make, inputs, values


def cases(ticks: int) -> list[Case]:
    rng = np.random.default_rng(0)
    n = ticks + 40
    wrenches = [np.array([5.0, -3.0, 120.0, 1.0, -2.0, 0.5]) + rng.normal(size=6) for _ in range(n)]
    feet = [FEET + rng.normal(scale=0.005, size=FEET.shape) for _ in range(n)]
    fdes = [np.array([80.0, 0.0, 15.0]) + rng.normal(scale=[20.0, 0.0, 5.0]) for _ in range(n)]
    normal = [np.array([250.0, 300.0, 260.0, 310.0]) + rng.normal(scale=10.0, size=4)
              for _ in range(n)]
    model = cart_table(zc=0.8, g=9.81, T=0.005)
    N = 160
    steps = np.where((np.arange(N + n) // 80) % 2 == 0, 0.05, -0.05)

    def zmp(k: int) -> tuple:
        ref = steps[k : k + N]
        x = np.array([0.01 * np.sin(0.05 * k), 0.0, 0.0])
        return (x, 0.0, ref, ref - 0.04, ref + 0.04)

    W = np.zeros((6, 12))

    def allocation_values(f: Any, k: int) -> dict:
        f.update(fdes[k], normal[k])
        return f.cvxpy_values()

    def zmp_values(f: Any, k: int) -> dict:
        x, u, ref, lo, hi = zmp(k)
        return {"x0": x, "u_prev": u, "p_ref": ref, "p_min": lo, "p_max": hi}

    return [
        Case("force QP (12 var)", lambda: FrictionPyramid(4, 0.6, 5.0, 150.0),
             lambda k: (wrenches[k], feet[k]),
             lambda f, k: {"W": wrench_map(feet[k], W), "w_des": wrenches[k]}),
        Case("wheel allocation (4 var)",
             lambda: WheelAllocation(skid_steer_positions(0.25, 0.2, 0.2), 0.1, 0.7, 8.0),
             lambda k: (fdes[k], normal[k]), allocation_values),
        Case("ZMP QP (160 steps)", lambda: PreviewZmpQP(model, N, Qe=1.0, R=1e-6), zmp,
             zmp_values),
    ]


def hand_tick(case: Case, backend: str) -> tuple[Callable[[int], np.ndarray], Any]:
    f = case.make()
    f.update(*case.inputs(0))
    b = solvers.get_backend(backend, settings="mid", check_psd=False)  # PSD by construction
    b.setup(f.problem)

    def tick(k: int) -> np.ndarray:
        b.update(f.update(*case.inputs(k)))
        x = b.solve().x
        f.command(x)
        return x

    return tick, f


def cvxpy_tick(case: Case, backend: str) -> tuple[Callable[[int], np.ndarray], float, Any]:
    f = case.make()
    f.update(*case.inputs(0))
    form = f.cvxpy_form()
    t0 = time.perf_counter()
    model = solvers.CvxpyModel(form.problem, keep=form.x)
    compile_s = time.perf_counter() - t0
    b = solvers.get_backend(backend, settings="mid", check_psd=False)  # P convex by DCP
    b.setup(model.problem)

    def tick(k: int) -> np.ndarray:
        b.update(model.update(case.values(f, k)))
        x = model.value(form.x, b.solve().x)
        f.command(x)  # the same work as the matrix form's tick (its numbers may be stale)
        return x

    return tick, compile_s, model


def cvxpy_own_tick(case: Case, backend: str) -> Callable[[int], object]:
    f = case.make()
    f.update(*case.inputs(0))
    form = f.cvxpy_form()
    solver = {"daqp": "DAQP", "osqp": cp.OSQP}[backend]

    def tick(k: int) -> object:
        f.update(*case.inputs(k))
        for name, v in f.cvxpy_values().items():
            form.params[name].value = v
        form.problem.solve(solver=solver, warm_start=True)
        return form.x.value

    return tick


def torque_limited(ticks: int, backend: str) -> tuple[float, float, float, float]:
    """The README's worked example: the force QP with torque limits written only in cvxpy
    (:func:`formulations.examples.torque_limited_forces`) against the hand-written
    ``FrictionPyramid(torque_limits=...)``: (matrix tick, cvxpy tick [us], compile [s],
    largest force difference [N])."""
    rng = np.random.default_rng(2)
    T = rng.normal(scale=0.2, size=(12, 12))
    tau = np.full(12, 8.0)
    feet = [FEET + rng.normal(scale=0.005, size=FEET.shape) for _ in range(ticks + 40)]
    w = [np.array([20.0, -10.0, 150.0, 2.0, -3.0, 1.0]) + rng.normal(size=6)
         for _ in range(ticks + 40)]
    fp = FrictionPyramid(4, 0.6, 5.0, 150.0, torque_limits=(-tau, tau))
    fp.update(w[0], feet[0], T)
    hb = solvers.get_backend(backend, settings="mid", check_psd=False)
    hb.setup(fp.problem)
    t0 = time.perf_counter()
    form = torque_limited_forces(4, 0.6, 5.0, 150.0, tau)
    form.params["W"].value, form.params["w_des"].value = wrench_map(feet[0]), w[0]
    form.params["T"].value = T
    model = solvers.CvxpyModel(form.problem)
    compile_s = time.perf_counter() - t0
    cb = solvers.get_backend(backend, settings="mid", check_psd=False)
    cb.setup(model.problem)
    W = np.zeros((6, 12))

    def hand(k: int) -> np.ndarray:
        hb.update(fp.update(w[k], feet[k], T))
        return fp.command(hb.solve().x).forces

    def cvx(k: int) -> np.ndarray:
        cb.update(model.update(W=wrench_map(feet[k], W), w_des=w[k], T=T))
        return model.value(form.x, cb.solve().x)

    diff = max(float(np.abs(hand(k).ravel() - cvx(k)).max()) for k in range(5))
    t_hand, t_cvx = paired_us([hand, cvx], ticks)
    return t_hand, t_cvx, compile_s, diff


def velocity_ik(ticks: int) -> tuple[float, float, float]:
    """(Backend.update, Backend.solve, native daqp.solve) of the README's VelocityIK [us]."""
    rng = np.random.default_rng(1)
    ik = VelocityIK(7, 1e-2, np.full(7, 0.5))
    seq = [{k: v.copy() for k, v in ik.update(rng.standard_normal((6, 7)),
            2.0 * rng.standard_normal(6)).items()} for _ in range(200)]
    b: Any = solvers.get_backend("daqp", settings="mid")  # as a user writes it: PSD check on
    b.setup(ik.problem)

    def update(k: int) -> object:
        return b.update(seq[k % 200])

    def both(k: int) -> object:
        b.update(seq[k % 200])
        return b.solve()

    A, bu, bl, sense = b.A, b.bu, b.bl, b.sense

    def native(k: int) -> object:  # the tick's own P, as a native loop passes it (no copy)
        return daqp.solve(seq[k % 200]["P"], seq[k % 200]["q"], A, bu, bl, sense)

    up, total, t_native = paired_us([update, both, native], ticks)
    return up, total - up, t_native


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--own-ticks", type=int, default=40, help="ticks of cvxpy's own path")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    print(describe(("daqp", "osqp")))
    print(f"{'problem':26s} {'backend':7s} {'matrix':>8s} {'cvxpy':>8s} {'ratio':>6s} "
          f"{'cvxpy-own':>10s} {'compile':>9s} {'QP (n, m)':>12s} {'max |dx|':>10s}")
    for case in cases(args.ticks):
        for backend in ("daqp", "osqp"):
            hand, f = hand_tick(case, backend)
            comp, compile_s, compiled = cvxpy_tick(case, backend)
            t_hand, t_cvx = paired_us([hand, comp], args.ticks)
            t_own = median_us(cvxpy_own_tick(case, backend), args.own_ticks, warmup=3)
            diff = max(float(np.abs(hand(k) - comp(k)).max()) for k in range(5))
            p = compiled.problem
            m = sum(0 if M is None else M.shape[0] for M in (p.G, p.A))
            print(f"{case.name:26s} {backend:7s} {t_hand:8.1f} {t_cvx:8.1f} "
                  f"{t_cvx / t_hand:6.2f} {t_own:10.0f} {compile_s * 1e3:7.0f}ms "
                  f"{str((p.P.shape[0], m)):>12s} {diff:10.1e}")
    for backend in ("daqp", "osqp"):
        t_hand, t_cvx, compile_s, diff = torque_limited(args.ticks, backend)
        print(f"{'force QP + torque limits*':26s} {backend:7s} {t_hand:8.1f} {t_cvx:8.1f} "
              f"{t_cvx / t_hand:6.2f} {'':>10s} {compile_s * 1e3:7.0f}ms {'':>12s} "
              f"{diff:10.1e}")
    print("* written only in cvxpy (formulations.examples.torque_limited_forces); the cvxpy tick "
          "includes computing W = wrench_map(feet)")
    up, solve, native = velocity_ik(args.ticks * 5)
    print(f"VelocityIK (7 var), daqp: Backend.update {up:.1f} us + Backend.solve {solve:.1f} us "
          f"= {up + solve:.1f} us; native daqp.solve {native:.1f} us; "
          f"ratio {(up + solve) / native:.2f}")


if __name__ == "__main__":
    main()
