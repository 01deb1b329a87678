"""Speed of preview-ZMP walking (001): real-time factor of level walking per robot and planner.

Run: ``.venv/bin/python bench/walking_speed.py [--duration S] [--robots minihumanoid talos]
[--repeat N] [--contacts corners soles]``. Prints one row per robot x planner x contacts:
status, simulated time, wall time, real-time factor (simulated / wall), median and p95
controller time per 1 ms tick, and the ZMP tracking error, as a long-format CSV on
stdout; with ``--repeat N`` the fastest of N runs (on a shared machine the others
measure the neighbours' load). The walk has
``--n-steps`` steps (4), of 0.6 s on minihumanoid and 0.8 s on talos (CoM plan at T = 10
and 5 ms), after a stand of 0.5 and 1.2 s. BLAS is pinned to one thread: on a
loaded 2-core machine a multithreaded BLAS made one 1300 x 481 matrix-vector product
(the residual check of the 160-step ZMP QP) 50x slower.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import sys  # noqa: E402

import sims  # noqa: E402
from workbench.machine import describe

FIELDS = ("robot", "planner", "contacts", "backend", "status", "simulated_time", "wall_time",
          "realtime_factor", "compute_time_median", "compute_time_p95", "rms_zmp_error_x",
          "rms_zmp_error_y", "fell")


def main() -> None:
    """Run the level walk for each robot and planner and print the table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--robots", nargs="+", default=["minihumanoid", "talos"])
    ap.add_argument("--planners", nargs="+", default=["lq", "qp"])
    ap.add_argument("--backend", default="daqp")
    ap.add_argument("--repeat", type=int, default=1, help="runs per row; the fastest is kept")
    ap.add_argument("--n-steps", type=int, default=4)
    ap.add_argument("--contacts", nargs="+", default=["corners"],
                    help="sole contacts of the whole-body QP: corners and / or soles")
    args = ap.parse_args()
    print(describe((args.backend,)), file=sys.stderr)
    out = csv.DictWriter(sys.stdout, FIELDS)
    out.writeheader()
    for robot in args.robots:
        for planner in args.planners:
            for contacts in args.contacts:
                runs = [
                    sims.run("humanoid-walk", controller=planner, backend=args.backend,
                             duration=args.duration, robot=robot, n_steps=args.n_steps,
                             contacts=contacts)
                    for _ in range(max(args.repeat, 1))
                ]
                res = max(runs, key=lambda r: r.metrics.get("realtime_factor", 0.0))
                m = res.metrics
                row = {"robot": robot, "planner": planner, "contacts": contacts,
                       "backend": args.backend, "status": res.status}
                row.update({k: f"{m.get(k, float('nan')):.4g}" for k in FIELDS[5:]})
                out.writerow(row)
                sys.stdout.flush()


if __name__ == "__main__":
    main()
