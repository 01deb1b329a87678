"""The Python API: one function per ``workbench`` subcommand, with the same arguments.

    from workbench import api

    api.run("skidsteer-circle", backend="osqp", duration=5.0, out="results/run", plot=True)
    api.compare("quadruped-stand", ["daqp", "osqp"], duration=1.0, out="results/cmp")
    api.record("skidsteer-circle", "results/rec", controller="C2", duration=2.0)
    api.bench_recorded("results/rec", backends=["daqp", "osqp"], out="results/replay")
    api.sweep("sweep.toml", out="results/sweep", executor="ray")
    api.report("results/sweep")
    log, summary = api.load("results/run")
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import sims
from sims.compare import Comparison
from sims.runner import RunResult
from workbench.errors import WorkbenchError
from workbench.executors import get_executor
from workbench.recorded import ReplayReport, record_run, replay
from workbench.report import report
from workbench.sweep import Spec, SweepResult
from workbench.sweep import sweep as _sweep

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["Loaded", "bench_recorded", "compare", "load", "record", "report", "run", "sweep"]


class Loaded(NamedTuple):
    """A saved run read back (:func:`load`).

    Attributes:
        log: the log as a pyarrow Table, one typed column per logged scalar (vectors as
            ``name[j]``); ``log.to_pandas()`` where pandas is installed.
        summary: ``summary.json``: scenario, controller, backend, status, options, metrics.
    """

    log: pa.Table
    summary: dict[str, Any]


def load(run_dir: Path | str) -> Loaded:
    """Read a run folder (``workbench run --out``): its log as a table and its summary.

    Raises:
        WorkbenchError: the folder holds no ``summary.json``, or no log.
    """
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet as pq

    from sims.log import log_file

    folder = Path(run_dir)
    summary = folder / "summary.json"
    if not summary.is_file():
        raise WorkbenchError(f"load: {folder} holds no summary.json (not a run folder)")
    path = log_file(folder)
    if path is None:
        raise WorkbenchError(f"load: {folder} holds no log.parquet or log.csv")
    table = pq.read_table(path) if path.suffix == ".parquet" else pa.csv.read_csv(path)
    return Loaded(table, json.loads(summary.read_text()))


def run(
    scenario: str,
    controller: str | sims.Controller | None = None,
    backend: str = "daqp",
    settings: Any = "mid",
    duration: float | None = None,
    seed: int = 0,
    out: Path | str | None = None,
    plot: bool = False,
    video: bool | str = False,
    progress: bool = False,
    viewer: bool = False,
    record: Path | str | None = None,
    log_format: str = "parquet",
    **options: Any,
) -> RunResult:
    """``workbench run``: a scenario in closed loop (:func:`sims.run`).

    Args:
        scenario, controller, backend, settings, duration, seed, out, plot, video,
            progress, log_format, options: as :func:`sims.run`.
        viewer: step the run in MuJoCo's interactive viewer (:func:`workbench.viewer.view`).
        record: a folder to save every QP the run solved in
            (:func:`workbench.recorded.record_run`).

    Raises:
        ScenarioError, SolverNotFound: as :func:`sims.run`.
        WorkbenchError: ``viewer`` where no display exists.
    """
    kwargs = dict(controller=controller, backend=backend, settings=settings,
                  duration=duration, seed=seed, out=out, plot=plot, video=video,
                  progress=progress, log_format=log_format, **options)
    run_: Callable[..., RunResult] = sims.run
    if viewer:
        from workbench.viewer import view

        run_ = view
    if record is not None:
        return record_run(scenario, record, run_, **kwargs)[0]
    return run_(scenario, **kwargs)


def record(scenario: str, out: Path | str, **kwargs: Any) -> list[Path]:
    """Run a scenario and save every QP it solved into ``out``; returns the sequence files.

    Args:
        scenario: a scenario name.
        out: the folder of the ``.npz`` sequences.
        **kwargs: arguments of :func:`sims.run`.
    """
    return record_run(scenario, out, **kwargs)[1]


def compare(
    scenario: str,
    backends: Sequence[str],
    executor: str | None = None,
    address: str | None = None,
    workers: int | None = None,
    **kwargs: Any,
) -> Comparison:
    """``workbench compare``: one seeded scenario on each backend (:func:`sims.compare.compare`).

    Args:
        scenario: a scenario name.
        backends: backend names.
        executor: None runs the backends one after the other; ``local`` in a process
            pool; ``ray`` on Ray.
        address: the Ray cluster's address (``ray`` only).
        workers: parallel runs (None: every core, or Ray's scheduling).
        **kwargs: the other arguments of :func:`sims.compare.compare`.
    """
    from sims.compare import compare as _compare

    pool = None if executor is None else get_executor(executor, address, workers)
    return _compare(scenario, backends, executor=pool, **kwargs)


def bench_recorded(
    folder: Path | str,
    backends: Sequence[str] | None = None,
    settings: str | None = None,
    out: Path | str | None = None,
) -> ReplayReport:
    """``workbench bench --recorded DIR``: recorded sequences through backends, cold and warm.

    See :func:`workbench.recorded.replay`.
    """
    return replay(folder, backends=backends, settings=settings, out=out)


def sweep(
    spec: Spec | Mapping[str, Any] | Path | str,
    out: Path | str,
    executor: str = "local",
    address: str | None = None,
    workers: int | None = None,
) -> SweepResult:
    """``workbench sweep SPEC``: every cell of a spec, resumable (:func:`workbench.sweep.sweep`).

    Args:
        spec: a spec file (``.json``/``.toml``), its dict form or a Spec.
        out: the sweep folder.
        executor: ``local`` (a process pool, every core) or ``ray``.
        address: the Ray cluster's address (``ray`` only).
        workers: parallel runs (None: every core, or Ray's scheduling).
    """
    return _sweep(spec, out, get_executor(executor, address, workers))
