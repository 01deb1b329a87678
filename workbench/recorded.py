"""Recorded QP sequences: every QP a closed-loop run solved, saved, and replayed through backends.

Recording: every controller obtains its backends from the run's backend factory; a
:class:`RecordingFactory` wraps it, so each backend is a :class:`RecordingBackend`, which
forwards ``setup``/``update``/``solve`` to the real backend and keeps, per solve, the
fields that changed since the last solve and the solution. Each ``setup`` starts a
sequence; :meth:`RecordingFactory.save` writes every sequence with at least one solve to
``DIR/<prefix>seqNNN.npz`` (one compressed file per sequence, fields stored only at the
ticks they changed).

Replay (:func:`replay`): each sequence through each backend twice, with the workspace
set up once and updated tick by tick as in the loop: ``cold`` solves with
``warm_start=False``, ``warm`` with ``warm_start=True``. The long-format table has one
row per sequence x tick x backend x mode.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

import solvers
from solvers.backend import Backend
from solvers.factory import BackendFactory
from solvers.qp import FIELDS, QP
from solvers.solution import Solution
from workbench.bench import shifted_geometric_mean
from workbench.errors import WorkbenchError
from workbench.testsets import NamedProblem

if TYPE_CHECKING:
    from sims.runner import RunResult

MODES = ("cold", "warm")
"""Replay modes: the workspace is kept in both; ``warm`` also starts from the last solution."""

TIME_SHIFT = 1e-5
"""Shift of the shifted geometric mean of solve times [s]: 10 us, as a control tick's QPs
take tens of microseconds (the static bench's 1 ms would wash their differences out)."""

REPLAY_COLUMNS = (
    "sequence", "tick", "backend", "mode", "status", "found", "recorded_status",
    "iterations", "solve_time", "setup_time", "primal_residual", "dual_residual",
    "duality_gap", "objective", "x_error",
)
"""Columns of the replay table; ``x_error`` is ``max|x - x_recorded|`` (NaN where none)."""


class _Sequence:
    """One backend's problems from one ``setup`` on: fields where they changed, solutions."""

    def __init__(self, backend: Backend, qp: QP) -> None:
        self.backend = backend.name
        self.settings = backend.settings.name
        self.check_psd = qp.check_psd
        self.has_bounds = qp.has_bounds
        self.equilibrated = backend.scaling is not None
        self.pattern = {
            f: (M.indices.copy(), M.indptr.copy(), M.shape)
            for f in ("P", "G", "A")
            if sp.issparse(M := getattr(qp, f))
        }
        self.values: dict[str, list[np.ndarray]] = {}
        self.ticks: dict[str, list[int]] = {}
        self.solutions: list[Solution] = []
        self.warm: list[bool] = []
        self.changed: set[str] = {f for f in FIELDS if self._field(qp, f) is not None}

    def _field(self, qp: QP, name: str) -> Any:
        if name in ("lb", "ub") and not qp.has_bounds:
            return None
        return getattr(qp, name)

    def add(self, qp: QP, sol: Solution, warm_start: bool) -> None:
        """Keep the fields changed since the last solve and the solution."""
        tick = len(self.solutions)
        for f in sorted(self.changed):
            value = self._field(qp, f)
            data = value.data if sp.issparse(value) else value
            self.values.setdefault(f, []).append(np.array(data, dtype=float))
            self.ticks.setdefault(f, []).append(tick)
        self.changed = set()
        self.solutions.append(sol)
        self.warm.append(warm_start)

    def save(self, path: Path) -> Path:
        """Write the sequence to one compressed ``.npz``."""
        meta = {
            "backend": self.backend,
            "settings": self.settings,
            "check_psd": self.check_psd,
            "has_bounds": self.has_bounds,
            "equilibrated": self.equilibrated,
            "fields": sorted(self.values),
            "sparse": {f: list(p[2]) for f, p in self.pattern.items()},
        }
        arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(meta))}
        for f, vals in self.values.items():
            arrays[f] = np.stack(vals)
            arrays[f"{f}_ticks"] = np.array(self.ticks[f], dtype=np.int64)
        for f, (indices, indptr, _) in self.pattern.items():
            arrays[f"{f}_indices"] = indices
            arrays[f"{f}_indptr"] = indptr
        sols = self.solutions
        arrays["x"] = np.stack([s.x for s in sols])
        arrays["status"] = np.array([s.status.value for s in sols])
        arrays["found"] = np.array([s.found for s in sols])
        arrays["iterations"] = np.array([s.iterations for s in sols], dtype=np.int64)
        arrays["solve_time"] = np.array([s.solve_time for s in sols])
        arrays["warm_start"] = np.array(self.warm)
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]  # numpy's stub
        return path


class RecordingBackend:
    """A backend that keeps every problem it solved; forwards everything to ``inner``.

    Args:
        inner: the real backend.
        sequences: where each ``setup`` appends its new sequence.
    """

    def __init__(self, inner: Backend, sequences: list[_Sequence]) -> None:
        self.inner = inner
        self._sequences = sequences
        self._current: _Sequence | None = None

    def setup(self, problem: qpsolvers.Problem | QP) -> None:
        """Set up the inner backend and start a new sequence."""
        self.inner.setup(problem)
        self._current = _Sequence(self.inner, self.inner._require_qp())
        self._sequences.append(self._current)

    def update(self, fields: Mapping[str, Any] | None = None, /, **named: Any) -> None:
        """Update the inner backend (:meth:`solvers.Backend.update`'s arguments); the fields
        are saved with the next solve."""
        self.inner.update(fields, **named)
        if self._current is not None:
            self._current.changed |= named.keys() | (fields or {}).keys()

    def solve(self, warm_start: bool = True) -> Solution:
        """Solve with the inner backend and keep the problem and the solution."""
        sol = self.inner.solve(warm_start)
        if self._current is not None:
            self._current.add(self.inner._require_qp(), sol, warm_start)
        return sol

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class RecordingFactory:
    """A backend factory whose backends keep every problem they solve.

    Pass it as the run's ``backends`` (``sims.run(..., backends=factory)``); each backend
    it makes forwards to one of ``inner``'s, and each ``setup`` starts a sequence.

    Args:
        inner: the factory of the real backends (default: daqp, ``mid``).
    """

    def __init__(self, inner: BackendFactory | None = None) -> None:
        self.inner: BackendFactory = solvers.Backends() if inner is None else inner
        self.sequences: list[_Sequence] = []

    def __call__(
        self, name: str | None = None, *, settings: Any = None, **options: Any
    ) -> Backend:
        """A recording backend around ``inner(name, settings=settings, **options)``."""
        inner = self.inner(name, settings=settings, **options)
        return RecordingBackend(inner, self.sequences)  # type: ignore[return-value]  # duck-typed

    def save(self, out: Path | str, prefix: str = "") -> list[Path]:
        """Write every sequence with at least one solve to ``out/<prefix>seqNNN.npz``."""
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        solved = [s for s in self.sequences if s.solutions]
        return [s.save(folder / f"{prefix}seq{i:03d}.npz") for i, s in enumerate(solved)]


def record_run(
    scenario: str,
    folder: Path | str,
    run: Callable[..., RunResult] | None = None,
    name: str | None = None,
    **kwargs: Any,
) -> tuple[RunResult, list[Path]]:
    """Run a scenario with a :class:`RecordingFactory` and save its sequences into ``folder``.

    Args:
        scenario: a scenario name.
        folder: the folder of the ``.npz`` sequences (``<name>-seqNNN.npz``).
        run: what runs it (:func:`sims.run` by default; the viewer's ``view``), called as
            ``run(scenario, backends=factory, **kwargs)``.
        name: the files' prefix (default the scenario's name).
        **kwargs: arguments of :func:`sims.run` (``backend``, ``settings`` are the
            recorded backends').

    Returns:
        The run's result and the files written (written also when the run raised).
    """
    if run is None:
        import sims

        run = sims.run
    factory = RecordingFactory(
        solvers.Backends(kwargs.get("backend", "daqp"), kwargs.get("settings", "mid"))
    )
    try:
        result = run(scenario, backends=factory, **kwargs)
    finally:
        files = factory.save(folder, prefix=f"{name or scenario}-")
    return result, files


@dataclass(frozen=True)
class Recorded:
    """A recorded sequence, loaded.

    Attributes:
        name: the file's stem.
        backend: the backend that solved it in the loop.
        settings: that backend's preset name.
        check_psd: whether the loop's QP checked P for positive semidefiniteness.
        equilibrated: whether the loop's backend worked on the equilibrated QP (its scale
            factors from the problem it was set up with; a replay equilibrates from its
            own first problem, so it agrees to the solver's accuracy, not bit for bit).
        problems: the full problem of every tick.
        changed: per tick the fields that changed since the previous tick.
        x: the recorded solutions (n_ticks, n).
        status: the recorded status names.
        found: the recorded residual checks.
    """

    name: str
    backend: str
    settings: str
    check_psd: bool
    equilibrated: bool
    problems: tuple[qpsolvers.Problem, ...]
    changed: tuple[tuple[str, ...], ...]
    x: np.ndarray
    status: tuple[str, ...]
    found: np.ndarray


def load(path: Path | str) -> Recorded:
    """Read one recorded ``.npz`` sequence.

    Raises:
        WorkbenchError: the file is missing or is not a recorded sequence.
    """
    path = Path(path)
    if not path.is_file():
        raise WorkbenchError(f"recorded sequence {path} not found")
    with np.load(path, allow_pickle=False) as z:
        if "meta" not in z:
            raise WorkbenchError(f"{path} is not a recorded QP sequence (no 'meta' entry)")
        meta = json.loads(str(z["meta"]))
        data = {k: z[k] for k in z.files}
    n_ticks = data["x"].shape[0]
    fields = meta["fields"]
    current: dict[str, Any] = {}
    problems, changed = [], []
    pos = {f: 0 for f in fields}
    for t in range(n_ticks):
        now = []
        for f in fields:
            ticks = data[f"{f}_ticks"]
            if pos[f] < ticks.size and ticks[pos[f]] == t:
                values = data[f][pos[f]]
                if f in meta["sparse"]:
                    shape = tuple(meta["sparse"][f])
                    values = sp.csc_matrix(
                        (values, data[f"{f}_indices"], data[f"{f}_indptr"]), shape=shape
                    )
                current[f] = values
                pos[f] += 1
                now.append(f)
        problems.append(qpsolvers.Problem(**{f: current.get(f) for f in FIELDS}))  # type: ignore[arg-type]
        changed.append(tuple(now))
    return Recorded(
        name=path.stem,
        backend=meta["backend"],
        settings=meta["settings"],
        check_psd=bool(meta["check_psd"]),
        equilibrated=bool(meta.get("equilibrated", False)),
        problems=tuple(problems),
        changed=tuple(changed),
        x=data["x"],
        status=tuple(str(s) for s in data["status"]),
        found=data["found"],
    )


def _files(folder: Path | str) -> list[Path]:
    folder = Path(folder)
    files = sorted(folder.rglob("*.npz")) if folder.is_dir() else []
    if not files:
        raise WorkbenchError(
            f"no recorded sequences (*.npz) in {folder}; record some with "
            "`workbench run SCENARIO --record DIR` or workbench.recorded.record_builtin(DIR)"
        )
    return files


def sequences(folder: Path | str) -> Iterator[Recorded]:
    """Every recorded sequence under ``folder`` (searched recursively), by file name."""
    for f in _files(folder):
        yield load(f)


def recorded_problems(folder: Path | str) -> Iterator[NamedProblem]:
    """Every tick's QP under ``folder`` as a static test set (``<sequence>/<tick>``)."""
    for seq in sequences(folder):
        for t, problem in enumerate(seq.problems):
            yield NamedProblem(f"{seq.name}/{t:05d}", problem)


@dataclass(frozen=True)
class ReplaySummary:
    """One backend x mode over all the replayed ticks.

    Attributes:
        backend: backend name.
        mode: ``cold`` or ``warm``.
        ticks: number of solves.
        found: solves that passed the residual check.
        solve_median: median solve time [s].
        solve_p95: 95th percentile [s].
        solve_max: largest [s].
        solve_sgm: shifted geometric mean, shift :data:`TIME_SHIFT` [s].
        iterations_median: median iteration count (-1 where the backend reports none).
        x_error_max: largest ``max|x - x_recorded|`` over ticks recorded as found.
    """

    backend: str
    mode: str
    ticks: int
    found: int
    solve_median: float
    solve_p95: float
    solve_max: float
    solve_sgm: float
    iterations_median: float
    x_error_max: float


@dataclass(frozen=True)
class ReplayReport:
    """The replay of recorded sequences.

    Attributes:
        rows: the long-format table (:data:`REPLAY_COLUMNS`).
        summaries: one per backend x mode.
        out: the folder written (``replay.csv``, ``replay.md``), or None.
    """

    rows: list[dict[str, Any]]
    summaries: list[ReplaySummary]
    out: Path | None

    def markdown(self) -> str:
        """The summary as a Markdown table (times in microseconds)."""
        head = ("backend", "mode", "found", "median [us]", "p95 [us]", "max [us]",
                "sgm [us]", "iterations", "max x error")
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for s in self.summaries:
            cells = [s.backend, s.mode, f"{s.found}/{s.ticks}",
                     *(f"{v * 1e6:.1f}" for v in (s.solve_median, s.solve_p95, s.solve_max,
                                                  s.solve_sgm)),
                     f"{s.iterations_median:g}", f"{s.x_error_max:.2g}"]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def _replay_one(seq: Recorded, backend: str, settings: str, mode: str) -> list[dict[str, Any]]:
    """One sequence through one backend in one mode, workspace kept as in the loop."""
    b = solvers.get_backend(backend, settings=settings, check_psd=seq.check_psd)
    rows = []
    for t, problem in enumerate(seq.problems):
        if t == 0:
            b.setup(problem)
        elif seq.changed[t]:
            b.update(**{f: getattr(problem, f) for f in seq.changed[t]})
        sol = b.solve(warm_start=mode == "warm")
        err = float(np.max(np.abs(sol.x - seq.x[t]), initial=0.0)) if seq.found[t] else math.nan
        rows.append({
            "sequence": seq.name, "tick": t, "backend": backend, "mode": mode,
            "status": sol.status.value, "found": sol.found, "recorded_status": seq.status[t],
            "iterations": sol.iterations, "solve_time": sol.solve_time,
            "setup_time": sol.setup_time, "primal_residual": sol.primal_residual,
            "dual_residual": sol.dual_residual, "duality_gap": sol.duality_gap,
            "objective": sol.objective, "x_error": err,
        })
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[ReplaySummary]:
    """One summary per backend x mode of replay rows (:data:`REPLAY_COLUMNS`)."""
    keys = list(dict.fromkeys((r["backend"], r["mode"]) for r in rows))
    out = []
    for backend, mode in keys:
        mine = [r for r in rows if r["backend"] == backend and r["mode"] == mode]
        t = np.array([r["solve_time"] for r in mine])
        errs = np.array([r["x_error"] for r in mine], dtype=float)
        errs = errs[np.isfinite(errs)]
        out.append(ReplaySummary(
            backend=backend, mode=mode, ticks=len(mine), found=sum(bool(r["found"]) for r in mine),
            solve_median=float(np.median(t)), solve_p95=float(np.percentile(t, 95)),
            solve_max=float(t.max()), solve_sgm=shifted_geometric_mean(t.tolist(), TIME_SHIFT),
            iterations_median=float(np.median([r["iterations"] for r in mine])),
            x_error_max=float(errs.max()) if errs.size else math.nan,
        ))
    return out


def replay(
    folder: Path | str,
    backends: Sequence[str] | None = None,
    settings: str | None = None,
    modes: Sequence[str] = MODES,
    out: Path | str | None = None,
) -> ReplayReport:
    """Replay every recorded sequence under ``folder`` through backends, cold and warm.

    Args:
        folder: a folder of recorded ``.npz`` sequences (searched recursively).
        backends: backend names; None for every installed backend.
        settings: accuracy preset; None for the preset each sequence was recorded with.
        modes: a subset of :data:`MODES`.
        out: folder for ``replay.csv`` (the long table) and ``replay.md`` (the summary);
            None writes nothing.

    Returns:
        The long table and the per backend x mode summary.

    Raises:
        WorkbenchError: no sequences in ``folder``, or an unknown mode.
        SolverNotFound: an unknown or uninstalled backend (before any solve).
    """
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise WorkbenchError(
            f"unknown replay mode(s) {', '.join(bad)}; valid modes: {', '.join(MODES)}"
        )
    names = list(backends) if backends is not None else solvers.installed_backends()
    for name in names:
        solvers.get_backend(name)  # SolverNotFound before any work
    rows: list[dict[str, Any]] = []
    for seq in sequences(folder):
        for name in names:
            for mode in modes:
                rows.extend(_replay_one(seq, name, settings or seq.settings, mode))
    report = ReplayReport(rows, summarise(rows), Path(out) if out is not None else None)
    if report.out is not None:
        report.out.mkdir(parents=True, exist_ok=True)
        with (report.out / "replay.csv").open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=REPLAY_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        text = f"# Recorded sequences replayed\n\n{report.markdown()}\n"
        (report.out / "replay.md").write_text(text)
    return report


BUILTIN_RUNS: tuple[tuple[str, str | None, float, dict[str, Any]], ...] = (
    ("skidsteer-circle", "C2", 1.0, {}),
    ("quadruped-stand", None, 0.1, {}),
    ("humanoid-walk", None, 0.1, {}),
    ("lwr-ward-avoid", None, 1.0, {}),
    ("quadruped-trot", None, 0.5, {}),
    ("quadruped-trot", None, 0.5, {"mpc_backend": "piqp_sparse"}),
)
"""The built-in recorded set: scenario, controller, duration [s], options (daqp in the
loop; the trot's 0.5 s hold its whole-body QP and 16 convex-MPC QPs over the first
lift-offs, condensed on daqp, and with ``mpc_backend`` the sparse shape on piqp_sparse).
A run with options is saved as ``<scenario>-<option values>-seqNNN.npz``."""


def builtin_name(scenario: str, options: dict[str, Any]) -> str:
    """The files' prefix of a built-in run (:data:`BUILTIN_RUNS`)."""
    return "-".join([scenario, *map(str, options.values())])


def record_builtin(out: Path | str, backend: str = "daqp") -> list[Path]:
    """Record the built-in sequences from short scenario runs (:data:`BUILTIN_RUNS`).

    Args:
        out: the folder of the sequences (``<scenario>-seqNNN.npz``).
        backend: the backend in the loop.

    Returns:
        The files written.
    """

    files: list[Path] = []
    for scenario, controller, duration, options in BUILTIN_RUNS:
        files += record_run(scenario, out, name=builtin_name(scenario, options),
                            controller=controller, backend=backend, duration=duration,
                            **options)[1]
    return files
