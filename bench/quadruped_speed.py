"""Speed of the quadruped crawl in closed loop: solo12, 1 kHz control, daqp (issue 7).

Runs ``quadruped-crawl`` (continuous robust term) for a few simulated seconds and prints
the real-time factor (simulated / wall time), the controller's tick time (median, p95)
and the QP solve time. The target is a real-time factor of at least 3.

Usage: ``python bench/quadruped_speed.py [--duration 5] [--backend daqp] [--robot solo12]``.
"""

from __future__ import annotations

import argparse

import sims
from workbench.machine import describe

TARGET_REALTIME = 3.0
"""Simulated seconds per wall second the crawl should reach with daqp."""


def main() -> None:
    """Run the crawl and print its speed figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    parser.add_argument("--backend", default="daqp")
    parser.add_argument("--robot", default="solo12")
    parser.add_argument("--controller", default="continuous")
    args = parser.parse_args()
    res = sims.run("quadruped-crawl", controller=args.controller, backend=args.backend,
                   duration=args.duration, robot=args.robot)
    m = res.metrics
    print(describe((args.backend,)))
    print(f"quadruped-crawl {args.robot} [{args.controller}, {args.backend}]: status {res.status}")
    print(f"  real-time factor   {m['realtime_factor']:.2f} (target >= {TARGET_REALTIME})")
    print(f"  tick median / p95  {m['compute_time_median'] * 1e6:.0f} / "
          f"{m['compute_time_p95'] * 1e6:.0f} us")
    print(f"  QP median / p95    {m['solve_time_median'] * 1e6:.0f} / "
          f"{m['solve_time_p95'] * 1e6:.0f} us")
    print(f"  missed 1 ms ticks  {m['deadline_misses']:.0f} of {m['simulated_time'] * 1e3:.0f}")


if __name__ == "__main__":
    main()
