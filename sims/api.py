"""The Python entry points the CLI calls: ``names()`` and ``run(...)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sims.controller import Controller
from sims.registry import SCENARIOS
from sims.runner import RunResult, run_scenario
from sims.scenario import Scenario
from solvers.factory import BackendFactory
from workbench.errors import ScenarioError


def names() -> list[str]:
    """The registered scenario names, sorted."""
    return sorted(SCENARIOS)


def scenario_class(name: str) -> type[Scenario]:
    """The scenario class registered under ``name``.

    Raises:
        ScenarioError: an unknown name; the message lists the valid ones.
    """
    cls = SCENARIOS.get(name)
    if cls is None:
        raise ScenarioError(f"unknown scenario {name!r}; valid scenarios: {', '.join(names())}")
    return cls


def run(
    name: str,
    controller: str | Controller | None = None,
    backend: str = "daqp",
    settings: Any = "mid",
    duration: float | None = None,
    seed: int = 0,
    out: Path | str | None = None,
    plot: bool = False,
    video: bool | str = False,
    progress: bool = False,
    log_format: str = "parquet",
    backends: BackendFactory | None = None,
    **options: Any,
) -> RunResult:
    """Run a registered scenario in closed loop.

    Args:
        name: a scenario name (:func:`names`).
        controller: one of the scenario's controllers (None for its default), a
            :class:`~sims.controller.Controller`, or ``path/to/file.py:ClassName``.
        backend: QP backend name (``solvers.installed_backends()``).
        settings: solver accuracy preset (``low``, ``default``, ``mid``, ``high``) or Settings.
        duration: simulated time [s]; None for the scenario's default.
        seed: seed of the one random generator passed through every hook.
        out: folder for the log, ``summary.json``, plots and video; None saves nothing.
        plot: write PNG plots into ``out``.
        video: write a video into ``out``: True or ``mp4`` (H.264), ``gif``.
        progress: show a progress bar.
        log_format: ``parquet`` (typed columns) or ``csv``.
        backends: the factory the controller obtains its backends from (default: ``backend``
            with ``settings``); :class:`workbench.recorded.RecordingFactory` is a recording one.
        **options: scenario options (fields of its ``Params``).

    Returns:
        The run's result (status, reason, metrics, out, log).

    Raises:
        ScenarioError: unknown scenario, controller or option, a negative duration, or a
            control period that is not a whole multiple of the physics step.
        SolverNotFound: an unknown or uninstalled backend.
    """
    scenario = scenario_class(name)(
        controller=controller, backend=backend, settings=settings, duration=duration, **options
    )
    return run_scenario(scenario, seed=seed, out=out, plot=plot, video=video, progress=progress,
                        log_format=log_format, backends=backends)
