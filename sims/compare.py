"""Closed-loop backend comparison: one seeded scenario, run on each QP backend, side by side.

:func:`compare` runs the same scenario (same seed, so the same plant, terrain and
disturbances) once per backend and returns a :class:`Comparison`: per backend the run's
status, its control metrics (whatever the scenario reports: tracking error, falls,
pyramid violations in the plant, ...) and the solver metrics every run has (solve time
median and p95, missed control deadlines, QP failures and fallbacks).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from sims.api import run, scenario_class
from sims.controller import Controller
from sims.runner import RunResult
from workbench.errors import ScenarioError

SOLVER_COLUMNS = (
    ("solve median [us]", "solve_time_median", 1e6),
    ("solve p95 [us]", "solve_time_p95", 1e6),
    ("solve max [us]", "solve_time_max", 1e6),
    ("max primal residual", "primal_residual_max", 1.0),
    ("max dual residual", "dual_residual_max", 1.0),
    ("tick p95 [us]", "compute_time_p95", 1e6),
    ("missed deadlines", "deadline_misses", 1.0),
    ("QP failures", "qp_failures", 1.0),
    ("fallbacks", "fallbacks", 1.0),
    ("realtime factor", "realtime_factor", 1.0),
)
"""Solver metrics of the table: title, metric name, scale."""


class Mapper(Protocol):
    """Runs ``fn(*a)`` for each argument tuple, in order (``workbench.executors.Executor``)."""

    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]) -> list[Any]: ...


class _Serial:
    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]]) -> list[Any]:
        return [fn(*a) for a in args]


def _run(scenario: str, kwargs: dict[str, Any]) -> RunResult:
    """One run of the comparison (module level, so that a process pool can pickle it)."""
    return run(scenario, **kwargs)


@dataclass(frozen=True)
class Comparison:
    """A closed-loop comparison of backends.

    Attributes:
        scenario: the scenario name.
        backends: the backends, in the order run.
        results: backend -> run result.
        control_metrics: the scenario's own metric names shown in the table.
    """

    scenario: str
    backends: tuple[str, ...]
    results: dict[str, RunResult]
    control_metrics: tuple[str, ...]

    def rows(self) -> list[dict[str, Any]]:
        """One flat row per backend: backend, status, reason, control and solver metrics."""
        out = []
        for b in self.backends:
            res = self.results[b]
            row: dict[str, Any] = {"backend": b, "status": res.status, "reason": res.reason}
            for key in self.control_metrics:
                row[key] = res.metrics.get(key, math.nan)
            for _, key, _ in SOLVER_COLUMNS:
                row[key] = res.metrics.get(key, math.nan)
            out.append(row)
        return out

    def markdown(self) -> str:
        """The table in Markdown: one row per backend."""
        titles = ["backend", "status", *self.control_metrics, *(t for t, _, _ in SOLVER_COLUMNS)]
        lines = ["| " + " | ".join(titles) + " |", "|" + "---|" * len(titles)]
        for row in self.rows():
            cells = [row["backend"], row["status"]]
            cells += [_fmt(row[k]) for k in self.control_metrics]
            cells += [_fmt(row[k] * scale) for _, k, scale in SOLVER_COLUMNS]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def _fmt(value: float) -> str:
    return f"{value:.4g}" if isinstance(value, int | float) and math.isfinite(value) else "-"


def compare(
    scenario: str,
    backends: Sequence[str],
    controller: str | Controller | None = None,
    settings: Any = "mid",
    duration: float | None = None,
    seed: int = 0,
    out: Path | str | None = None,
    control_metrics: Sequence[str] | None = None,
    plot: bool = False,
    executor: Mapper | None = None,
    video: bool | str = False,
    log_format: str = "parquet",
    **options: Any,
) -> Comparison:
    """Run one seeded scenario on each backend and tabulate control and solver metrics.

    Args:
        scenario: a registered scenario name.
        backends: QP backend names (``solvers.installed_backends()``), at least one.
        controller: the scenario's controller (None for its default), a
            :class:`~sims.controller.Controller` (reset at each run; give a parallel
            ``executor`` its ``FILE.py:CLASS`` instead, which each worker loads).
        settings: solver accuracy preset or Settings, the same for every backend.
        duration: simulated time [s]; None for the scenario's default.
        seed: the one seed of every run (same plant, terrain, disturbances).
        out: folder; each run is saved in ``out/<backend>`` and the table in
            ``out/comparison.md``. None saves nothing.
        control_metrics: the scenario metrics to show; None for all of them except the
            solver and timing ones, the scenario's ``key_metrics`` first.
        plot: write each run's PNG plots into ``out/<backend>``.
        video: write each run's video into ``out/<backend>`` (:func:`sims.run`).
        log_format: ``parquet`` or ``csv`` (:func:`sims.run`).
        executor: runs the backends' runs (a ``workbench.executors`` pool or Ray); None
            runs them one after the other here.
        **options: scenario options.

    Returns:
        The comparison; ``markdown()`` gives the table.

    Raises:
        ScenarioError: an unknown scenario or option, or no backend given.
        SolverNotFound: an unknown or uninstalled backend (before any run).
    """
    if not backends:
        raise ScenarioError("compare needs at least one backend")
    cls = scenario_class(scenario)
    for b in backends:  # fail on a bad backend or option before the first run
        cls(controller=controller, backend=b, settings=settings, duration=0.0, **options)
    folder = Path(out) if out is not None else None
    jobs = [(scenario, dict(
        controller=controller, backend=b, settings=settings, duration=duration, seed=seed,
        out=None if folder is None else folder / b.replace(":", "_"), plot=plot, video=video,
        log_format=log_format, **options,
    )) for b in backends]
    results: dict[str, RunResult] = {}
    for b, res in zip(backends, (executor or _Serial()).map(_run, jobs), strict=True):
        failures = res.columns["qp_found"] if res.log.n else []
        res.metrics["qp_failures"] = float(sum(1 for f in failures if f == 0))
        results[b] = res
    solver_keys = {k for _, k, _ in SOLVER_COLUMNS} | {
        "solve_time_max", "compute_time_median", "simulated_time", "wall_time"
    }
    if control_metrics is None:  # the scenario's key metrics first
        first = results[backends[0]].metrics
        keys = [k for k in cls.key_metrics if k in first]
        control_metrics = keys + [k for k in first if k not in solver_keys and k not in keys]
    comp = Comparison(scenario, tuple(backends), results, tuple(control_metrics))
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "comparison.md").write_text(
            f"# {scenario}: backends compared (seed {seed})\n\n{comp.markdown()}\n"
        )
    return comp
