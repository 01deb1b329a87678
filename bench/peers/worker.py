"""The line protocol of a peer process: ``run N`` (N ticks, timed), ``stats``, ``quit``.

A side implements ``tick(t, q, v) -> (tau, dv)``; :func:`serve` owns the time, the state
(semi-implicit Euler of the QP's accelerations, no physics), the CoM tracking record and
the timing (wall and CPU time of each tick only).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from problems import COMMON, sway

Tick = Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def serve(sizes: dict, tick: Tick, model: pin.Model, q: np.ndarray, problem: dict,
          c0: np.ndarray) -> None:
    """Answer the orchestrator on stdin / stdout until ``quit`` (``c0``: the initial CoM)."""
    out = os.fdopen(os.dup(1), "w")  # the protocol's; what a library prints is dropped
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    dt, data = COMMON["dt"], model.createData()
    v = np.zeros(model.nv)
    k = 0
    err2, n, tau_max, cpu = 0.0, 0, 0.0, 0.0

    def step() -> float:
        nonlocal k, err2, n, tau_max, cpu, q, v
        t = k * dt
        c_start, t0 = time.process_time(), time.perf_counter()
        tau, dv = tick(t, q, v)
        el = time.perf_counter() - t0
        cpu += time.process_time() - c_start
        vm = v + 0.5 * dt * dv
        v = v + dt * dv
        q = pin.integrate(model, q, dt * vm)
        k += 1
        e = pin.centerOfMass(model, data, q) - (c0 + sway(problem, k * dt)[0])
        err2 += float(e @ e)
        n += 1
        tau_max = max(tau_max, float(np.max(np.abs(tau))))
        return el

    for _ in range(COMMON["warmup"]):
        step()
    print(json.dumps({"ready": sizes}), file=out, flush=True)
    for line in sys.stdin:
        cmd = line.split()
        if not cmd or cmd[0] == "quit":
            break
        if cmd[0] == "run":
            cpu = 0.0
            w = [step() for _ in range(int(cmd[1]))]
            print(json.dumps({"median_us": 1e6 * statistics.median(w), "mean_us": 1e6 * sum(w)
                              / len(w), "cpu_us": 1e6 * cpu / len(w)}), file=out, flush=True)
        elif cmd[0] == "stats":
            print(json.dumps({"com_rms_mm": 1e3 * (err2 / max(n, 1)) ** 0.5,
                              "tau_abs_max": tau_max, "ticks": n}), file=out, flush=True)
