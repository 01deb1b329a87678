"""``quadruped-trot`` in closed loop with each MPC backend: control and solver metrics.

Run: ``PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/trot_speed.py
[--duration 3] [--robot solo12] [--backends daqp,quadprog,clarabel]``.

Dense backends solve the condensed MPC, sparse ones the sparse MPC (``TrotController``);
the whole-body QP runs on DAQP. One run per backend, seed 0, after a 0.3 s warm-up run
(numba's first-call compiling would otherwise land in the first row); times are medians
[us]; ``mpc fail``: MPC solves not found (the last plan kept).
"""

from __future__ import annotations

import argparse

from sims.api import run
from workbench.machine import describe

BACKENDS = "daqp,quadprog,proxqp,piqp,osqp,proxqp_sparse,piqp_sparse,clarabel"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--robot", default="solo12")
    ap.add_argument("--speed", type=float, default=0.5)
    ap.add_argument("--backends", default=BACKENDS)
    args = ap.parse_args()
    names = args.backends.split(",")
    print(describe(("daqp", *names)))
    run("quadruped-trot", duration=0.3, robot=args.robot)  # warm-up
    print(f"{'mpc backend':13s} {'fell':>4s} {'v err':>7s} {'speed':>6s} {'mpc fail':>8s} "
          f"{'mpc solve':>9s} "
          f"{'mpc max':>8s} {'mpc tick':>8s} {'wbc solve':>9s} {'tick':>6s} {'tick p95':>8s} "
          f"{'rt':>5s}")
    for b in names:
        m = run("quadruped-trot", duration=args.duration, robot=args.robot, speed=args.speed,
                mpc_backend=b).metrics
        us = {k: 1e6 * m[k] for k in ("mpc_solve_median", "mpc_solve_max", "mpc_tick_median",
                                      "wbc_solve_median", "compute_time_median",
                                      "compute_time_p95")}
        print(f"{b:13s} {m['fell']:4.0f} {m['rms_velocity_error']:7.4f} {m['mean_speed']:6.3f} "
              f"{m['mpc_failures']:8.0f} "
              f"{us['mpc_solve_median']:9.0f} {us['mpc_solve_max']:8.0f} "
              f"{us['mpc_tick_median']:8.0f} {us['wbc_solve_median']:9.0f} "
              f"{us['compute_time_median']:6.0f} {us['compute_time_p95']:8.0f} "
              f"{m['realtime_factor']:5.2f}", flush=True)


if __name__ == "__main__":
    main()
