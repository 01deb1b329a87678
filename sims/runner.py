"""The closed-loop runner: steps a :class:`~sims.scenario.Scenario`, catches faults, logs, reports.

Per control tick: ``advance`` moves the world besides the robot, the scenario's
observation goes to the controller, whose ``step``
computes the command (timed: the tick's compute time);
if its QP failed, the scenario's fallback replaces it and the tick is counted; ``disturb``
writes external forces; the physics advances ``control_period / timestep`` steps; the
runner checks MuJoCo's warning counters and the state for NaN; ``after_step`` returns
the log row. MuJoCo's automatic reset on a bad state is disabled (``mjDSBL_AUTORESET``),
so a divergence ends the run as ``failed`` with its reason instead of silently
restarting the episode. A scenario's :class:`~sims.scenario.Perturbation` (options
``perturb_pose``, ``timestep_scale``) scales the physics step before the episode starts and
offsets the start state after it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numba import njit

from sims.log import FORMATS, Log
from sims.metrics import solver_metrics
from sims.scenario import Fallback, Physics, Scenario
from sims.video import VideoRecorder
from solvers.factory import BackendFactory
from workbench.compiled import entry_point
from workbench.errors import ScenarioError

OK = "ok"
FAILED = "failed"

WARNING_ORDER = ("BADQACC", "BADQVEL", "BADQPOS", "BADCTRL", "CONTACTFULL", "CNSTRFULL", "INERTIA")
"""MuJoCo's warnings (``mjWARN_*``), the cause of a divergence first; every one ends a run."""

WARNINGS = tuple(
    (name, int(mujoco.mjtWarning.__members__[f"mjWARN_{name}"])) for name in WARNING_ORDER
)


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run.

    Attributes:
        scenario: registry name.
        controller: controller name.
        backend: QP backend name.
        seed: the random seed.
        status: ``"ok"`` or ``"failed"``.
        reason: why a failed run ended (empty when ok).
        metrics: flat named metrics (tracking, chattering, solver timing, fallbacks).
        out: the output folder, or None when nothing was saved.
        log: the time series.
        files: files written (log, summary, plots, video).
    """

    scenario: str
    controller: str
    backend: str
    seed: int
    status: str
    reason: str
    metrics: dict[str, float]
    out: Path | None
    log: Log
    files: tuple[Path, ...] = field(default=())

    @property
    def columns(self) -> dict[str, np.ndarray]:
        """The log's columns."""
        return self.log.columns


def substeps(control_period: float, timestep: float) -> int:
    """Physics steps per control tick.

    Raises:
        ScenarioError: the control period is not a whole multiple of the timestep.
    """
    ratio = control_period / timestep
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(ratio, 1.0):
        raise ScenarioError(
            f"control period {control_period} s is not a whole multiple of the physics "
            f"timestep {timestep} s"
        )
    return n


def _fault(physics: Physics) -> str:
    """The reason the plant state is unusable, or ``""``."""
    data = physics.data
    counts = data.warning.number  # every warning's count in one call (a view of MjData's)
    raised = [name for name, index in WARNINGS if counts[index] > 0] if counts.any() else []
    if raised:
        also = f" (also {', '.join(raised[1:])})" if len(raised) > 1 else ""
        return f"MuJoCo warning {raised[0]}{also} at t = {data.time:.3f} s"
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        return f"non-finite state (NaN or inf in qpos/qvel) at t = {data.time:.3f} s"
    return ""


def run_scenario(
    scenario: Scenario,
    seed: int = 0,
    out: Path | str | None = None,
    plot: bool = False,
    video: bool | str = False,
    progress: bool = False,
    on_tick: Callable[[Physics], bool] | None = None,
    log_format: str = "parquet",
    backends: BackendFactory | None = None,
) -> RunResult:
    """Run a configured scenario in closed loop.

    Args:
        scenario: the scenario (one instance per run).
        seed: seeds the one ``np.random.Generator`` passed through every hook.
        out: folder for ``log.parquet``/``log.csv``, ``summary.json``, plots and video;
            None writes nothing.
        plot: write the scenario's PNG plots to ``out``.
        video: write a video (:class:`sims.video.VideoRecorder`) to ``out``: True or
            ``mp4`` (H.264), ``gif``.
        progress: show a rich progress bar.
        on_tick: called with the plant after each tick (an interactive viewer); returning
            False ends the run there (status ok).
        log_format: ``parquet`` (typed columns) or ``csv``.
        backends: the factory the controller obtains its backends from; default the
            scenario's backend and settings (a recording wraps it).

    Returns:
        The result; ``status`` is ``"failed"`` with a reason when the plant diverged.

    Raises:
        ScenarioError: the control period is not a whole multiple of the physics step, or
            plot/video were asked without ``out``.
    """
    if (plot or video) and out is None:
        raise ScenarioError("plot and video need an output folder (out)")
    if log_format not in FORMATS:
        raise ScenarioError(f"unknown log format {log_format!r}; valid: {', '.join(FORMATS)}")
    episode = _Episode(scenario, seed, scenario.backends if backends is None else backends)
    recorder = None
    if video:
        recorder = VideoRecorder(episode.physics, episode.period, scenario, fmt=video)
    bar = _progress(progress, scenario, episode.n_ticks)
    try:
        log, reason, wall = episode.run(recorder, bar, on_tick)
    finally:
        if bar is not None:
            bar.close()
    metrics = _metrics(scenario, log, episode.period, wall)
    status = FAILED if reason else OK
    files: list[Path] = []
    folder = Path(out) if out is not None else None
    if folder is not None:
        files = _save(folder, episode, log, status, reason, metrics, seed, log_format, plot,
                      recorder)
    if recorder is not None:
        recorder.close()
    return RunResult(
        scenario=scenario.name,
        controller=scenario.controller,
        backend=scenario.backend,
        seed=seed,
        status=status,
        reason=reason,
        metrics=metrics,
        out=folder,
        log=log,
        files=tuple(files),
    )


class _Health:
    """The per-tick test of :func:`_fault` in one compiled call (:func:`_healthy`) on views of
    the plant's buffers; :func:`_fault` names the reason only where the test fails."""

    def __init__(self, physics: Physics) -> None:
        data = physics.data
        self.physics = physics
        self.counts = data.warning.number  # views of MjData's fixed buffers
        self.qpos, self.qvel = data.qpos, data.qvel
        # compiled or loaded here, not in the loop; its entry point (the same arrays each tick)
        self._healthy = entry_point(_healthy, self.counts, self.qpos, self.qvel)

    def fault(self) -> str:
        """The reason the plant state is unusable, or ``""``."""
        if self._healthy(self.counts, self.qpos, self.qvel):
            return ""
        return _fault(self.physics)


@njit(cache=True)
def _healthy(counts: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> bool:  # pragma: no cover
    """No warning counted and every ``qpos``, ``qvel`` finite: :func:`_fault`'s test, whose
    three numpy calls cost a few microseconds a tick."""
    for c in counts:
        if c != 0:
            return False
    for x in qpos:
        if not math.isfinite(x):
            return False
    for x in qvel:
        if not math.isfinite(x):
            return False
    return True


class _Episode:
    """One episode: the plant built and started, the controller reset, the ticks stepped."""

    def __init__(self, scenario: Scenario, seed: int, backends: BackendFactory) -> None:
        self.scenario = scenario
        self.rng = np.random.default_rng(seed)
        physics = self.physics = scenario.build_physics(self.rng)
        self.n_sub = substeps(scenario.control_period, physics.timestep)
        perturbation = scenario.perturbation
        physics.model.opt.timestep *= perturbation.timestep_scale
        physics.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        scenario.initialize_episode(physics, self.rng)
        self.controller = scenario.controller_for_run()
        first = scenario.observe(physics, 0.0)
        self.controller.reset(scenario.setup(physics, backends, first))
        perturbation.apply_pose(physics)  # met by the controller as an error
        for _, index in WARNINGS:
            physics.data.warning[index].number = 0
        self.period = scenario.control_period * perturbation.timestep_scale  # the plant's tick
        self.n_ticks = int(math.floor(scenario.duration / scenario.control_period + 1e-9))

    def run(
        self,
        recorder: VideoRecorder | None,
        bar: _Bar | None,
        on_tick: Callable[[Physics], bool] | None,
    ) -> tuple[Log, str, float]:
        """Step every tick; returns the log, the reason of a divergence (or ``""``), wall [s]."""
        scenario, physics, controller, rng = self.scenario, self.physics, self.controller, self.rng
        data = physics.data
        log = Log(self.n_ticks)
        ctrl_now = data.ctrl  # (a view of MjData's) written each tick; last_ctrl its copy, logged
        last_ctrl = ctrl_now.copy()
        reason = ""
        model, n_sub, period = physics.model, self.n_sub, scenario.control_period
        hold = scenario.fallback is Fallback.HOLD
        health = _Health(physics)
        advance, disturb = _hook(scenario, "advance"), _hook(scenario, "disturb")
        clock = time.perf_counter
        t_wall = clock()
        for k in range(self.n_ticks):
            t = data.time
            if advance is not None:
                advance(physics, rng, k)
            obs = scenario.observe(physics, k * period)
            t0 = clock()
            command = controller.step(obs)
            compute_time = clock() - t0
            found = command.qp_found
            if found:
                ctrl_now[:] = command.ctrl
            else:
                ctrl_now[:] = last_ctrl if hold else scenario.safe_command(physics)
            last_ctrl[:] = ctrl_now
            if disturb is not None:
                disturb(physics, rng)
            mujoco.mj_step(model, data, n_sub)
            reason = health.fault()
            if reason:
                break
            log.append(  # (three rows: as one merged in this order, without the merge)
                {
                    "t": t,
                    "ctrl": last_ctrl,
                    "qp_found": 1.0 if found else 0.0,
                    "qp_status": command.qp_status,
                    "iterations": float(command.iterations),
                    "solve_time": command.solve_time,
                    "primal_residual": command.primal_residual,
                    "dual_residual": command.dual_residual,
                    "compute_time": compute_time,
                    "fallback": 0.0 if found else 1.0,
                },
                command.info,
                scenario.after_step(physics, rng, command),
            )
            if recorder is not None:
                recorder.capture(physics)
            if bar is not None:
                bar.advance()
            if on_tick is not None and not on_tick(physics):
                break
        return log, reason, time.perf_counter() - t_wall


def _hook(scenario: Scenario, name: str) -> Callable[..., None] | None:
    """The scenario's hook ``name``, None where it is :class:`Scenario`'s (which does nothing)."""
    method = getattr(scenario, name)
    return None if getattr(method, "__func__", None) is getattr(Scenario, name) else method


def _metrics(scenario: Scenario, log: Log, period: float, wall: float) -> dict[str, float]:
    """The scenario's metrics, the solver metrics and the run's timing."""
    metrics: dict[str, float] = {}
    if log.n:
        columns = log.columns
        metrics.update(scenario.metrics(columns))
        metrics.update(solver_metrics(columns, period))
    simulated = log.n * period
    metrics["simulated_time"] = simulated
    metrics["wall_time"] = wall
    metrics["realtime_factor"] = simulated / wall if wall > 0 else float("nan")
    return metrics


def _save(
    folder: Path,
    episode: _Episode,
    log: Log,
    status: str,
    reason: str,
    metrics: dict[str, float],
    seed: int,
    log_format: str,
    plot: bool,
    recorder: VideoRecorder | None,
) -> list[Path]:
    """Write the log, ``summary.json``, the plots and the video into ``folder``."""
    scenario = episode.scenario
    folder.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    if log.n:
        files.append(log.save(folder, fmt=log_format))
    summary = {
        "scenario": scenario.name,
        "controller": scenario.controller,
        "backend": scenario.backend,
        "settings": str(getattr(scenario.settings, "name", scenario.settings)),
        "seed": seed,
        "status": status,
        "reason": reason,
        "duration": scenario.duration,
        "control_period": episode.period,
        "timestep": episode.physics.timestep,
        "options": _jsonable(vars(scenario.params)),
        "perturbation": _jsonable(vars(scenario.perturbation)),
        "key_metrics": list(scenario.key_metrics),
        "outcome": [list(o) for o in scenario.outcome],
        "metrics": {k: _finite_or_none(v) for k, v in metrics.items()},
    }
    path = folder / "summary.json"
    path.write_text(json.dumps(summary, indent=2) + "\n")
    files.append(path)
    if plot and log.n:
        files.extend(scenario.plot(log.columns, folder))
    if recorder is not None and log.n:
        files.append(recorder.save(folder))
    return files


def _finite_or_none(v: float) -> float | None:
    """JSON has no NaN: missing metrics become null."""
    return float(v) if math.isfinite(v) else None


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    """Scenario options as JSON values (tuples become lists, others their repr)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, bool | int | float | str) or v is None:
            out[k] = v
        elif isinstance(v, tuple | list):
            out[k] = list(v)
        else:
            out[k] = repr(v)
    return out


class _Bar:
    """A rich progress bar over the ticks of one run."""

    def __init__(self, scenario: Scenario, n_ticks: int) -> None:
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn(f"{scenario.name} [{scenario.controller}, {scenario.backend}]"),
            BarColumn(),
            TextColumn("{task.percentage:>3.0f}%"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
        )
        self._task = self._progress.add_task("run", total=n_ticks)
        self._progress.start()

    def advance(self) -> None:
        self._progress.advance(self._task)

    def close(self) -> None:
        self._progress.stop()


def _progress(enabled: bool, scenario: Scenario, n_ticks: int) -> _Bar | None:
    return _Bar(scenario, n_ticks) if enabled else None
