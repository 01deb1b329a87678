"""Real-time factor of the lwr ward runs (002, section 4.6.4.1) on this machine.

Run: ``PYTHONPATH=. .venv/bin/python bench/lwr_speed.py [--repeat N] [--timestep DT]``.

Each row is one closed-loop run through ``sims.run``: the MuJoCo plant (38 dof, walls,
furniture), the 10 ms low level and the 40 ms motion control (and, for
``lwr-ward-avoid``, one CBF QP per motion period on daqp). The real-time factor is
simulated time over wall time; the target of issue 6 is >= 10 for the 60 s ward run.
Medians over ``--repeat`` runs; the CPU load of other processes counts against it.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import sims
from workbench.machine import describe


def main() -> None:
    """Print one row per scenario: median real-time factor, wall time, reached."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--timestep", type=float, default=0.002)
    args = ap.parse_args()
    print(describe(), f"load {os.getloadavg()[0]:.2f}")
    print(f"{'scenario':16s} {'sim [s]':>8s} {'wall [s]':>9s} {'rt factor':>10s} {'reached':>8s}")
    for name, duration in (("lwr-ward", 60.0), ("lwr-ward-avoid", 90.0)):
        rts, walls, reached = [], [], []
        for _ in range(args.repeat):
            m = sims.run(name, duration=duration, timestep=args.timestep).metrics
            rts.append(m["realtime_factor"])
            walls.append(m["wall_time"])
            reached.append(m["reached"])
        print(f"{name:16s} {duration:8.1f} {np.median(walls):9.2f} {np.median(rts):10.1f} "
              f"{np.mean(reached):8.2f}")


if __name__ == "__main__":
    main()
