"""Convex MPC QP per tick: condensed on dense backends, sparse on sparse ones, warm-started.

Run: ``PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/mpc_speed.py [--ticks N]``.

A solo12-sized single rigid body trots (diagonal pairs, 0.15 s per phase) at 0.5 m/s
while turning at 0.3 rad/s; each tick the measured state drifts, the reference and the
schedule shift by one step, and the QP is refilled (``ConvexMpc.update``) and solved
through the workbench backend (``Backend.update`` + ``Backend.solve``, warm-started,
residuals checked). Medians over the ticks [us]; the same sequence on every backend.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import solvers
from formulations.convex_mpc import NX, ConvexMpc
from workbench.machine import describe

MASS, INERTIA = 2.5, np.diag([0.03, 0.06, 0.08])
FEET = np.array([[0.19, 0.15, -0.24], [0.19, -0.15, -0.24], [-0.19, 0.15, -0.24],
                 [-0.19, -0.15, -0.24]])
Q = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 50.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0]) * 100.0
DT = 0.03
BACKENDS = {
    "condensed": ("daqp", "quadprog", "proxqp", "piqp", "osqp"),
    "sparse": ("osqp", "proxqp_sparse", "piqp_sparse", "clarabel"),
}


def sequence(horizon: int, ticks: int) -> list[dict]:
    """The per-tick arguments of :meth:`ConvexMpc.update` along a trot."""
    rng = np.random.default_rng(0)
    out = []
    for t in range(ticks):
        k = np.arange(1, horizon + 1) + t
        pair = (k // 5) % 2 == 0
        ref = np.zeros((horizon, NX))
        ref[:, 2], ref[:, 3], ref[:, 5] = 0.3 * DT * k, 0.5 * DT * k, 0.24
        ref[:, 8], ref[:, 9] = 0.3, 0.5
        x0 = ref[0] - [0, 0, 0.3 * DT, 0.5 * DT, 0, 0, 0, 0, 0, 0, 0, 0]
        x0 = x0 + rng.normal(scale=[0.02] * 3 + [0.005] * 3 + [0.1] * 3 + [0.05] * 3)
        feet = FEET + rng.normal(scale=0.01, size=FEET.shape)
        out.append({"x0": x0, "x_ref": ref, "contacts": np.stack([pair, ~pair, ~pair, pair], 1),
                    "feet": feet})
    return out


def run(shape: str, backend: str, horizon: int, ticks: int) -> tuple[float, float, float]:
    """Median update, solve [us] and the solved fraction over the sequence."""
    mpc = ConvexMpc(4, horizon, DT, MASS, INERTIA, 0.6, 60.0, Q, 1e-4, shape=shape)
    seq = sequence(horizon, ticks)
    mpc.update(**seq[0])
    b = solvers.get_backend(backend, "mid")
    b.setup(solvers.QP(mpc.problem, check_psd=False))
    b.solve()
    upd, sol_t, found = [], [], 0
    for args in seq[1:]:
        t0 = time.perf_counter()
        changed = mpc.update(**args)
        t1 = time.perf_counter()
        b.update(changed)
        sol = b.solve(warm_start=True)
        t2 = time.perf_counter()
        upd.append(t1 - t0)
        sol_t.append(t2 - t1)
        found += sol.found
    return 1e6 * float(np.median(upd)), 1e6 * float(np.median(sol_t)), found / len(upd)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--horizons", default="10,16")
    args = ap.parse_args()
    names = tuple(dict.fromkeys(b for bs in BACKENDS.values() for b in bs))
    print(describe(names))
    print(f"{'N':>3s} {'shape':10s} {'backend':14s} {'n':>4s} {'update':>8s} {'solve':>8s} "
          f"{'solved':>7s}")
    for horizon in map(int, args.horizons.split(",")):
        for shape, backends in BACKENDS.items():
            n = horizon * 12 + (horizon * NX if shape == "sparse" else 0)
            for backend in backends:
                u, s, ok = run(shape, backend, horizon, args.ticks)
                print(f"{horizon:3d} {shape:10s} {backend:14s} {n:4d} {u:8.1f} {s:8.1f} "
                      f"{ok:7.1%}")


if __name__ == "__main__":
    main()
