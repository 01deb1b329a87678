"""The figures of the HTML reports (matplotlib, Agg): solver behaviour first, then the outcome.

- :func:`solver_figure`: per run, the distribution of per-tick QP solve time (an ECDF on
  a log axis, the whole controller tick dotted, the control period -- each tick's
  deadline -- drawn), iterations per tick, and the workbench's primal / dual residuals
  over time.
- :func:`outcome_figure`: the scenario's outcome columns, one line per run, overlaid.
- :func:`bench_figure`: a static test set's time ECDF and performance profile per backend
  (Dolan and More, as qpbenchmark plots it).
- :func:`sweep_figure`: metrics against a swept parameter, one line per group.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Columns = Mapping[str, np.ndarray]
DPI = 100
WIDTH = 13.4
"""Figure width [in] at :data:`DPI`: 1340 px, the report's page width."""


def colors(labels: Sequence[str]) -> dict[str, str]:
    """One colour of matplotlib's cycle per label, in order."""
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {label: cycle[i % len(cycle)] for i, label in enumerate(labels)}


def _ecdf(ax: plt.Axes, values: np.ndarray, **kw: Any) -> None:
    v = np.sort(values[np.isfinite(values)])
    if v.size:
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", **kw)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _col(cols: Columns, name: str) -> np.ndarray:
    return np.asarray(cols.get(name, np.full(len(cols["t"]), np.nan)), dtype=float)


def solver_figure(runs: Mapping[str, Columns], period: float, path: Path) -> Path:
    """Solve-time ECDF (log axis, control period drawn), iterations and residuals per tick.

    Args:
        runs: label -> flat log columns (``t``, ``solve_time``, ``compute_time``,
            ``iterations``, ``primal_residual``, ``dual_residual``).
        period: the control period [s], the deadline of a tick's computation.
        path: the PNG to write.
    """
    c = colors(list(runs))
    fig, ax = plt.subplots(1, 3, figsize=(WIDTH, 3.8), layout="constrained")
    for label, cols in runs.items():
        _ecdf(ax[0], _col(cols, "solve_time") * 1e6, color=c[label], label=label)
        _ecdf(ax[0], _col(cols, "compute_time") * 1e6, color=c[label], ls=":", lw=1.0)
    ax[0].axvline(period * 1e6, color="k", lw=1.2, ls="--")
    ax[0].text(period * 1e6, 0.03, f" control period {period * 1e3:g} ms\n (tick deadline)",
               fontsize=8, ha="right", va="bottom")
    ax[0].set(xscale="log", xlabel="time per tick [us] (solid: QP solve, dotted: whole tick)",
              ylabel="fraction of ticks", title="QP solve time (ECDF)", ylim=(0, 1.02))
    ax[0].grid(True, which="both", alpha=0.3)
    fig.legend(*ax[0].get_legend_handles_labels(), loc="outside upper center",
               ncol=min(len(runs), 8), fontsize=9, frameon=False)
    any_iterations = False
    for label, cols in runs.items():
        it = _col(cols, "iterations")
        if np.any(it >= 0):
            any_iterations = True
            ax[1].plot(cols["t"], np.where(it >= 0, it, np.nan), color=c[label], lw=0.7,
                       label=label)
    if not any_iterations:
        ax[1].text(0.5, 0.5, "no backend reported iterations", ha="center",
                   transform=ax[1].transAxes)
    ax[1].set(xlabel="t [s]", ylabel="iterations", title="iterations per tick")
    ax[1].grid(True, alpha=0.3)
    for label, cols in runs.items():
        for name, ls in (("primal_residual", "-"), ("dual_residual", "--")):
            r = _col(cols, name)
            ax[2].plot(cols["t"], np.maximum(r, 1e-17), color=c[label], ls=ls, lw=0.7)
    ax[2].set(yscale="log", xlabel="t [s]", ylabel="residual",
              title="residuals (solid primal, dashed dual)")
    ax[2].grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def outcome_figure(runs: Mapping[str, Columns], outcome: Sequence[tuple[str, str]],
                   path: Path) -> Path | None:
    """The outcome columns against time, one line per run (None where no run logs any)."""
    shown = [(k, label) for k, label in outcome if any(k in cols for cols in runs.values())]
    if not shown:
        return None
    c = colors(list(runs))
    ncol = 2 if len(shown) > 1 else 1
    nrow = math.ceil(len(shown) / ncol)
    fig, ax = plt.subplots(nrow, ncol, figsize=(WIDTH, 2.4 * nrow + 0.4), squeeze=False,
                           sharex=True, layout="constrained")
    for i, (key, ylabel) in enumerate(shown):
        a = ax.flat[i]
        series = [np.asarray(cols[key], dtype=float) for cols in runs.values() if key in cols]
        for label, cols in runs.items():
            if key in cols:
                a.plot(cols["t"], np.asarray(cols[key], dtype=float), color=c[label], lw=0.9,
                       label=label)
        n = min(len(v) for v in series)
        a.set(ylabel=ylabel)
        if len(series) > 1 and n:
            spread = float(np.nanmax(np.ptp([v[:n] for v in series], axis=0)))
            a.set_title(f"largest spread across runs {spread:.3g}", fontsize=9)
        a.grid(True, alpha=0.3)
    for a in ax.flat[len(shown):]:
        a.set_visible(False)
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    fig.legend(*ax.flat[0].get_legend_handles_labels(), loc="outside upper center",
               ncol=min(len(runs), 8), fontsize=9, frameon=False)
    return _save(fig, path)


def performance_profile(times: Mapping[str, Mapping[str, float]]) -> dict[str, np.ndarray]:
    """Dolan-More profile: per backend, the ratios ``t / t_best`` of each problem, sorted.

    Args:
        times: backend -> problem -> time [s] (inf where the backend did not solve it).

    Returns:
        backend -> sorted ratios (inf for the unsolved); ``rho(tau)`` is the share <= tau.
    """
    problems = sorted({p for t in times.values() for p in t})
    best = {p: min(t.get(p, math.inf) for t in times.values()) for p in problems}
    return {b: np.sort([t.get(p, math.inf) / best[p] if math.isfinite(best[p]) else math.inf
                        for p in problems]) for b, t in times.items()}


def bench_figure(times: Mapping[str, Mapping[str, float]], path: Path) -> Path:
    """A test set's per-problem time ECDF and performance profile, one line per backend."""
    c = colors(list(times))
    fig, ax = plt.subplots(1, 2, figsize=(WIDTH, 3.8), layout="constrained")
    n = max(len(t) for t in times.values())
    for b, t in times.items():
        v = np.sort([x for x in t.values() if math.isfinite(x)]) * 1e6
        if v.size:
            ax[0].step(v, np.arange(1, v.size + 1) / n, where="post", color=c[b], label=b)
    ax[0].set(xscale="log", xlabel="set-up + solve time [us]", ylabel="share of problems solved",
              title="time to a residual-checked solution (ECDF)", ylim=(0, 1.02))
    for b, r in performance_profile(times).items():
        finite = r[np.isfinite(r)]
        if finite.size:
            x = np.concatenate([finite, [max(finite.max(), 1.0) * 10]])
            y = np.concatenate([np.arange(1, finite.size + 1), [finite.size]]) / r.size
            ax[1].step(x, y, where="post", color=c[b], label=b)
    ax[1].set(xscale="log", xlabel="tau: time / best backend's time on the problem",
              ylabel="share of problems within tau", title="performance profile",
              ylim=(0, 1.02))
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    return _save(fig, path)


def ecdf_figure(groups: Mapping[str, np.ndarray], path: Path, xlabel: str, title: str) -> Path:
    """One ECDF per group (log axis): the solve times of replayed sequences."""
    c = colors(list(groups))
    fig, ax = plt.subplots(figsize=(WIDTH, 3.6), layout="constrained")
    for label, v in groups.items():
        _ecdf(ax, np.asarray(v, dtype=float), color=c[label], label=label)
    ax.set(xscale="log", xlabel=xlabel, ylabel="fraction", title=title, ylim=(0, 1.02))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def sweep_figure(rows: Sequence[Mapping[str, object]], x: str | None, groups: Sequence[str],
                 metrics: Sequence[tuple[str, str, float]], path: Path) -> Path:
    """Each metric against the swept ``x``, one line per combination of ``groups``.

    Args:
        rows: one dict per cell (parameters and metrics).
        x: the numeric parameter on the horizontal axis; None (only categories swept):
            one bar per group, the median of its cells.
        groups: parameters whose values make the lines (backend, controller, ...).
        metrics: ``(metric, axis label, scale)``; cells repeated at one ``x`` (seeds)
            give their median, the spread shown as points.
        path: the PNG.
    """
    keys = sorted({tuple(str(r.get(g)) for g in groups) for r in rows})
    labels = [", ".join(k) or "all cells" for k in keys]
    c = colors(labels)
    ncol = min(len(metrics), 3)
    nrow = math.ceil(len(metrics) / ncol)
    fig, ax = plt.subplots(nrow, ncol, figsize=(WIDTH, (3.3 if x else 2.6) * nrow),
                           squeeze=False, layout="constrained")
    for i, (metric, ylabel, scale) in enumerate(metrics):
        a = ax.flat[i]
        for k, (key, label) in enumerate(zip(keys, labels, strict=True)):
            mine = [r for r in rows if tuple(str(r.get(g)) for g in groups) == key]
            if x is None:
                v = [float(r.get(metric, math.nan)) * scale for r in mine]  # type: ignore[arg-type]
                a.bar(k, float(np.nanmedian(v)), color=c[label], label=label)
                continue
            pts = sorted((float(r[x]), float(r.get(metric, math.nan)) * scale)  # type: ignore[arg-type]
                         for r in mine)
            xs = sorted({p[0] for p in pts})
            med = [float(np.nanmedian([v for u, v in pts if u == xv] or [math.nan])) for xv in xs]
            a.plot([p[0] for p in pts], [p[1] for p in pts], ".", color=c[label], alpha=0.4)
            a.plot(xs, med, "-o", color=c[label], ms=4, label=label)
        a.set(xlabel=x or "", ylabel=ylabel)
        if x is None:
            a.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
        a.grid(True, alpha=0.3)
    for a in ax.flat[len(metrics):]:
        a.set_visible(False)
    ax.flat[0].legend(fontsize=8)
    return _save(fig, path)
