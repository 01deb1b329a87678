"""``workbench bench``: a test set through backends, a long-format table, a report and a plot."""

from __future__ import annotations

import csv
import dataclasses
import math
import platform
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

import solvers
from workbench.errors import ProblemError, SolverNotFound, WorkbenchError
from workbench.machine import cpu_name
from workbench.testsets import NamedProblem, load_testset

COLUMNS = (
    "problem", "backend", "settings", "status", "found", "objective", "objective_error",
    "primal_residual", "dual_residual", "duality_gap", "setup_time", "solve_time", "iterations",
    "n", "m",
)

SHIFT = 1e-3  # [s] shift of the shifted geometric mean (robot QPs are sub-millisecond)
PENALTY = 10.0  # [s] time charged to a failure in the shifted geometric mean


class BenchReport(NamedTuple):
    """Where a bench run wrote its results, and its Markdown summary."""

    out: Path
    rows: list[dict]
    summary: str


def shifted_geometric_mean(times: Sequence[float], shift: float = SHIFT) -> float:
    """exp(mean(log(t + shift))) - shift, the qpbenchmark summary of solve times."""
    t = np.asarray(times, dtype=float)
    return float(np.exp(np.mean(np.log(t + shift))) - shift) if t.size else math.nan


def solve_row(p: NamedProblem, backend: str, settings: solvers.Settings) -> dict:
    """Set up and solve one problem on one backend; a ProblemError becomes a row too."""
    n = p.problem.q.shape[0]
    m = sum(M.shape[0] for M in (p.problem.G, p.problem.A) if M is not None)
    row = {"problem": p.name, "backend": backend, "settings": settings.name, "n": n, "m": m}
    b = solvers.get_backend(backend, settings)
    try:
        b.setup(p.problem)
    except ProblemError as e:
        return row | {"status": f"rejected: {e}", "found": False}
    sol = b.solve(warm_start=False)
    objective = sol.objective + p.cost_offset
    err = abs(objective - p.optimal_cost) if p.optimal_cost is not None and sol.found else math.nan
    return row | {
        "status": sol.status.value, "found": sol.found, "objective": objective,
        "objective_error": err, "primal_residual": sol.primal_residual,
        "dual_residual": sol.dual_residual, "duality_gap": sol.duality_gap,
        "setup_time": sol.setup_time, "solve_time": sol.solve_time, "iterations": sol.iterations,
    }


def bench(
    testset: str,
    path: Path | str | None = None,
    backends: Sequence[str] | None = None,
    settings: str = "mid",
    out: Path | str = "results/bench",
    progress: bool = False,
    time_limit: float | None = PENALTY,
) -> BenchReport:
    """Run every problem of a test set on every backend; write results.csv, report.md, plot.png.

    Args:
        testset: ``builtin``, ``maros-meszaros`` or ``mpc``.
        path: folder of the test set's files (default ``../shared/testsets/<set>``).
        backends: backend names (default: every installed native backend).
        settings: accuracy preset.
        out: output folder.
        progress: show a progress bar.
        time_limit: per-solve wall-time cap [s] for the backends that take one.

    Raises:
        WorkbenchError: unknown test set, missing folder, unknown settings.
        SolverNotFound: an unknown or uninstalled backend (checked before any solve).
    """
    preset = dataclasses.replace(solvers.get_settings(settings), time_limit=time_limit)
    names = list(backends) if backends else solvers.installed_backends()
    for name in names:
        solvers.get_backend(name)  # fail early, before hours of solving
    problems = load_testset(testset, path)
    if not problems:
        raise WorkbenchError(f"test set {testset!r} has no problems at {path}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    tasks = [(p, b) for b in names for p in problems]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if progress:
            from rich.progress import track

            tasks_iter = track(
                tasks, description=f"{testset}: {len(problems)} problems x {len(names)} backends"
            )
        else:
            tasks_iter = tasks
        for p, b in tasks_iter:
            rows.append(solve_row(p, b, preset))
    write_csv(rows, out / "results.csv")
    summary = markdown_report(rows, testset, settings, names)
    (out / "report.md").write_text(summary)
    plot(rows, names, out / "plot.png")
    return BenchReport(out, rows, summary)


def write_csv(rows: list[dict], path: Path) -> None:
    """The long-format table: one row per problem x backend x settings."""
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})


def backend_summary(rows: list[dict], name: str) -> dict[str, float]:
    """Success rate, time statistics and residual medians of one backend's rows."""
    mine = [r for r in rows if r["backend"] == name]
    ok = [r for r in mine if r["found"]]
    t_ok = [r["setup_time"] + r["solve_time"] for r in ok]
    t_all = [r["setup_time"] + r["solve_time"] if r["found"] else PENALTY for r in mine]
    med = lambda key: float(np.median([r[key] for r in ok])) if ok else math.nan  # noqa: E731
    return {
        "success": len(ok) / len(mine) if mine else math.nan,
        "median": float(np.median(t_ok)) if ok else math.nan,
        "p95": float(np.percentile(t_ok, 95)) if ok else math.nan,
        "sgm": shifted_geometric_mean(t_all),
        "primal": med("primal_residual"),
        "dual": med("dual_residual"),
        "gap": med("duality_gap"),
    }


def markdown_report(rows: list[dict], testset: str, settings: str, names: Sequence[str]) -> str:
    """The Markdown summary: versions, CPU, success rate, times, shifted geometric mean."""
    stats = {b: backend_summary(rows, b) for b in names}
    best = min((s["sgm"] for s in stats.values() if not math.isnan(s["sgm"])), default=math.nan)
    n_problems = len({r["problem"] for r in rows})
    lines = [
        f"# bench: {testset}, settings {settings}",
        "",
        f"{time.strftime('%Y-%m-%d')}, {cpu_name()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}; {n_problems} problems. `found` means the workbench's own "
        f"residuals are within the preset's tolerances. Times are set-up plus solve, per "
        f"problem, cold; the shifted geometric mean (shift {SHIFT * 1e3:g} ms) charges "
        f"{PENALTY:g} s to each failure and is given relative to the best backend.",
        "",
        "| backend | version | success | median [ms] | p95 [ms] | shifted geo. mean | "
        "primal res. | dual res. | gap |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for b, s in sorted(stats.items(), key=lambda kv: kv[1]["sgm"]):
        lines.append(
            f"| {b} | {solvers.version(b)} | {s['success']:.0%} | {s['median'] * 1e3:.3f} | "
            f"{s['p95'] * 1e3:.3f} | {s['sgm'] / best:.2f} | {s['primal']:.1e} | "
            f"{s['dual']:.1e} | {s['gap']:.1e} |"
        )
    wrong = [r for r in rows if r["found"] and not math.isnan(r.get("objective_error", math.nan))
             and r["objective_error"] > 1e-4 * max(1.0, abs(r["objective"]))]
    if wrong:
        lines += [
            "",
            "Found, but objective differs from the published optimum by more than 1e-4 (relative):",
        ]
        lines += [
            f"- {r['problem']} on {r['backend']}: error {r['objective_error']:.3g}" for r in wrong
        ]
    rejected = sorted(
        {(r["problem"], r["status"]) for r in rows if str(r["status"]).startswith("rejected")}
    )
    if rejected:
        lines += ["", "Rejected by validation (on every backend):"]
        lines += [f"- {p}: {s[len('rejected: ') :]}" for p, s in rejected]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], names: Sequence[str], path: Path) -> None:
    """Success rate and median time per backend, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = {b: backend_summary(rows, b) for b in names}
    order = sorted(names, key=lambda b: stats[b]["sgm"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 0.45 * len(order) + 1.5))
    a1.barh(order, [stats[b]["success"] * 100 for b in order], color="tab:green")
    a1.set_xlabel("found (residual-checked) [%]")
    a1.set_xlim(0, 100)
    a1.invert_yaxis()
    a2.barh(order, [stats[b]["median"] * 1e3 for b in order], color="tab:blue")
    a2.set_xscale("log")
    a2.set_xlabel("median set-up + solve time of found problems [ms]")
    a2.invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["BenchReport", "SolverNotFound", "bench", "shifted_geometric_mean"]
