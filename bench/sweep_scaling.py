"""Sweep scaling: 16 short closed-loop runs on 1 worker, then on 2 (target: >= 1.7x on 2 cores).

Each cell is a skid-steer circle (003, C2, daqp) of ``--duration`` simulated seconds,
16 cells (4 friction estimates x 4 seeds). The wall time includes starting the pool
(workers forked from a fork server that imported the workbench once,
before timing). The mean wall time of one
run inside its worker is printed beside it: when it grows from 1 to 2 workers, the two
cores were not free (another process shared them).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/sweep_scaling.py [--duration 20] [--ray]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from workbench.executors import Executor, LocalExecutor, RayExecutor
from workbench.machine import describe
from workbench.sweep import sweep


def spec(duration: float) -> dict:
    """The 16 cells."""
    return {
        "scenario": "skidsteer-circle",
        "controller": "C2",
        "backend": "daqp",
        "duration": duration,
        "grid": {"mu_hat": [0.6, 0.7, 0.8, 0.9], "seed": [0, 1, 2, 3]},
    }


def timed(executor: Executor, duration: float) -> tuple[float, float]:
    """Wall time [s] of the whole sweep into a fresh folder, and the mean run's wall time [s]."""
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        res = sweep(spec(duration), Path(out), executor)
        wall = time.perf_counter() - t0
    if res.ran != 16 or res.errors():
        raise SystemExit(f"sweep did not run 16 clean cells: {res.errors()}")
    runs = [row["wall_time"] for row in res.wide()]
    return wall, sum(runs) / len(runs)


def main() -> None:
    """Print the wall times and the speed-up."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0, help="simulated time per run [s]")
    p.add_argument("--ray", action="store_true", help="also time Ray with 1 and 2 tasks in flight")
    args = p.parse_args()
    report("local", LocalExecutor, args.duration)
    if args.ray:  # after the local figures, so that Ray's daemons do not share their cores
        import ray

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        report("ray", lambda n: RayExecutor(workers=n), args.duration)
        ray.shutdown()


def _identity(x: int) -> int:
    return x


def report(name: str, make: Callable[[int], Executor], duration: float) -> None:
    """Time the sweep on 1 and 2 workers and print the speed-up.

    One throw-away run first starts what both share (the local fork server, or Ray), so
    that neither timing carries it alone.
    """
    print(describe())
    make(2).map(_identity, [(1,), (2,)])
    one, run1 = timed(make(1), duration)
    two, run2 = timed(make(2), duration)
    print(f"{name}: 16 runs of {duration:g} s: 1 worker {one:.2f} s, 2 workers {two:.2f} s, "
          f"speed-up {one / two:.2f}x (one run: {run1:.2f} s, {run2:.2f} s)")


if __name__ == "__main__":
    main()
