"""Metrics of a closed-loop run, computed from its log columns."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def rms(x: np.ndarray) -> float:
    """Root mean square over the ticks (NaN for an empty series)."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def max_abs(x: np.ndarray) -> float:
    """Largest absolute value over the ticks (NaN for an empty series)."""
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float("nan")


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def chattering_index(u: np.ndarray, dt: float) -> float:
    """Total variation of a command per second, summed over its channels.

    Args:
        u: command per tick, (n_ticks,) or (n_ticks, n_channels).
        dt: the tick period [s].

    Returns:
        ``sum_k |u[k+1] - u[k]|`` summed over channels, divided by the duration
        ``(n_ticks - 1) * dt`` [command units / s]; 0 for fewer than two ticks.
    """
    u = np.asarray(u, dtype=float)
    if u.shape[0] < 2:
        return 0.0
    return float(np.abs(np.diff(u, axis=0)).sum() / ((u.shape[0] - 1) * dt))


def solver_metrics(columns: Mapping[str, np.ndarray], period: float) -> dict[str, float]:
    """QP timing and failure metrics shared by every scenario.

    Args:
        columns: log columns with ``solve_time``, ``compute_time`` and ``fallback``.
        period: the control period [s], the deadline of one tick's computation.

    Returns:
        ``solve_time_median``, ``solve_time_p95``, ``solve_time_max`` [s] over ticks with a QP
        (NaN without), ``compute_time_median``, ``compute_time_p95`` [s] (the whole
        controller tick), ``deadline_misses`` (ticks whose controller took longer than
        the period), ``fallbacks`` (ticks whose QP failed and the fallback was applied),
        ``primal_residual_max`` and ``dual_residual_max`` (the workbench's residuals of the
        tick QPs, NaN where the scenario reports none).
    """
    solve = np.asarray(columns["solve_time"], dtype=float)
    solve = solve[np.isfinite(solve)]
    compute = np.asarray(columns["compute_time"], dtype=float)
    out = {
        "solve_time_median": float(np.median(solve)) if solve.size else float("nan"),
        "solve_time_p95": float(np.percentile(solve, 95)) if solve.size else float("nan"),
        "solve_time_max": float(np.max(solve)) if solve.size else float("nan"),
        "compute_time_median": float(np.median(compute)) if compute.size else float("nan"),
        "compute_time_p95": float(np.percentile(compute, 95)) if compute.size else float("nan"),
        "deadline_misses": float(np.sum(compute > period)),
        "fallbacks": float(np.sum(np.asarray(columns["fallback"]) != 0)),
    }
    for name in ("primal_residual", "dual_residual"):  # the workbench's, over ticks with a QP
        r = np.asarray(columns.get(name, []), dtype=float)
        r = r[np.isfinite(r)]
        out[f"{name}_max"] = float(np.max(r)) if r.size else float("nan")
    return out
