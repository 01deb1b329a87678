"""Real-time factor of 003's Set 1 (the full circle (42), 62.8 s simulated) on this machine.

Run: ``PYTHONPATH=. .venv/bin/python bench/skidsteer_speed.py [--repeat N]
[--backends daqp,quadprog,osqp] [--controllers C1,C2,C3] [--out results.csv]``.

Each run is one closed-loop ``sims.run("skidsteer-circle")``: the MuJoCo plant (1 free
body, 4 wheels, elliptic friction cones, 2 ms step), the 12 ms control tick and, for C2
and C3, one allocation QP per tick on the named backend. The real-time factor is
simulated time over wall time; issue 5's target is >= 20 with daqp, quadprog and osqp.
Medians over ``--repeat`` runs, with the per-tick QP solve time and the whole
controller tick; the load of other processes on the machine counts against it, so the
load average is printed with the results. Results go to a long-format CSV, one row per
run.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

import numpy as np

import sims
from workbench.machine import describe

FIELDS = ("controller", "backend", "repeat", "simulated_time", "wall_time", "realtime_factor",
          "solve_time_median", "solve_time_p95", "compute_time_median", "rms_error_x",
          "rms_error_y", "fallbacks", "load")


def main() -> None:
    """Print one row per (controller, backend): medians of the real-time factor and timings."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--backends", default="daqp,quadprog,osqp")
    ap.add_argument("--controllers", default="C1,C2,C3")
    ap.add_argument("--duration", type=float, default=None, help="[s], default the full circle")
    ap.add_argument("--out", type=Path, default=None, help="long-format CSV of every run")
    args = ap.parse_args()
    backends = args.backends.split(",")
    print(describe(tuple(backends)), f"load {os.getloadavg()[0]:.2f}")
    print(f"{'controller':10s} {'backend':9s} {'sim [s]':>8s} {'wall [s]':>9s} {'rt factor':>10s} "
          f"{'QP med [us]':>12s} {'QP p95 [us]':>12s} {'tick med [us]':>14s}")
    rows = []
    for controller in args.controllers.split(","):
        # C1 solves no QP: one backend is enough.
        for backend in backends[:1] if controller == "C1" else backends:
            runs = []
            for k in range(args.repeat):
                m = sims.run("skidsteer-circle", controller=controller, backend=backend,
                             duration=args.duration).metrics
                load = os.getloadavg()[0]
                runs.append(m)
                rows.append({"controller": controller, "backend": backend, "repeat": k,
                             "load": load, **{f: m[f] for f in FIELDS if f in m}})
            med = {key: float(np.median([r[key] for r in runs])) for key in runs[0]}
            print(f"{controller:10s} {backend if controller != 'C1' else '-':9s} "
                  f"{med['simulated_time']:8.1f} {med['wall_time']:9.2f} "
                  f"{med['realtime_factor']:10.1f} {med['solve_time_median'] * 1e6:12.1f} "
                  f"{med['solve_time_p95'] * 1e6:12.1f} "
                  f"{med['compute_time_median'] * 1e6:14.1f}")
    if args.out is not None:
        with args.out.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
