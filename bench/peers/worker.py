"""The line protocol of a peer process: ``run N`` (N ticks, timed), ``stats``, ``quit``.

A side implements ``tick(t) -> (tau, dv)`` and ``com() -> (3,)``; :func:`serve` owns the
time, the state integration and the timing (wall and CPU time of each tick only).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np


def serve(sizes: dict, tick: Callable[[float], tuple[np.ndarray, np.ndarray]],
          integrate: Callable[[np.ndarray], None], com: Callable[[], np.ndarray],
          com_ref: Callable[[float], np.ndarray], dt: float, warmup: int) -> None:  # fmt: skip
    """Answer the orchestrator on stdin / stdout until ``quit``."""
    k = 0
    err2, n, tau_max, cpu = 0.0, 0, 0.0, 0.0

    def step() -> float:
        nonlocal k, err2, n, tau_max, cpu
        t = k * dt
        c0, t0 = time.process_time(), time.perf_counter()
        tau, dv = tick(t)
        el = time.perf_counter() - t0
        cpu += time.process_time() - c0
        integrate(dv)
        k += 1
        e = com() - com_ref(k * dt)
        err2 += float(e @ e)
        n += 1
        tau_max = max(tau_max, float(np.max(np.abs(tau))))
        return el

    for _ in range(warmup):
        step()
    print(json.dumps({"ready": sizes}), flush=True)
    for line in sys.stdin:
        cmd = line.split()
        if not cmd or cmd[0] == "quit":
            break
        if cmd[0] == "run":
            cpu = 0.0
            w = [step() for _ in range(int(cmd[1]))]
            print(json.dumps({"median_us": 1e6 * statistics.median(w), "mean_us": 1e6 * sum(w)
                              / len(w), "cpu_us": 1e6 * cpu / len(w)}), flush=True)  # fmt: skip
        elif cmd[0] == "stats":
            print(json.dumps({"com_rms_mm": 1e3 * (err2 / max(n, 1)) ** 0.5,
                              "tau_abs_max": tau_max, "ticks": n}), flush=True)  # fmt: skip
