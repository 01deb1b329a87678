"""Parameter sweeps: a grid or a random sample over scenario parameters, run in parallel, resumable.

A SPEC is a JSON or TOML file (or a dict) whose top-level keys are the fixed parameters
of every run, plus three optional tables::

    scenario = "skidsteer-circle"      # fixed: any argument of sims.run or scenario option
    duration = 1.0
    controller = "C2"
    samples = 4                        # random draws per grid point (default 0: none)
    sample_seed = 0                    # seed of the draws

    [grid]                             # every combination
    backend = ["daqp", "osqp"]
    seed = [0, 1]

    [random]                           # drawn `samples` times, the same draws at every grid point
    mu_hat = {low = 0.4, high = 1.0}   # uniform float
    push = {low = 0, high = 40, integer = true}
    settings = ["low", "mid"]          # a list: a uniform choice

A parameter is ``scenario``, ``controller``, ``backend``, ``settings``, ``duration``,
``seed`` or an option of the scenario (a field of its ``Params``: payload, friction,
push size, terrain seed, gains, ...). A cell is one combination; its id is a hash of
its parameters. Results go to ``OUT/results.csv``, one row per cell x metric (the
parameters, ``status``, ``reason``, ``metric``, ``value``), appended as each cell
finishes. Running the same spec into the same folder again skips the cells already
there. A cell that raises (an unknown option, a backend that is not installed, ...) is
recorded with status ``error`` and the message as its reason; the sweep goes on.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError
from workbench.executors import Executor, LocalExecutor

ERROR = "error"
"""Status of a cell that raised instead of running."""

RESULTS = "results.csv"
"""The results table in a sweep folder."""

TABLES = ("grid", "random")
META = ("samples", "sample_seed")


@dataclass(frozen=True)
class Spec:
    """A parsed sweep specification.

    Attributes:
        fixed: parameters shared by every cell.
        grid: parameter -> the values of its axis.
        random: parameter -> ``{"low", "high"[, "integer"]}`` or a list to choose from.
        samples: random draws per grid point.
        sample_seed: seed of the draws.
    """

    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    random: dict[str, Any]
    samples: int = 0
    sample_seed: int = 0

    @property
    def parameters(self) -> list[str]:
        """Every parameter name, sorted: the parameter columns of the table."""
        return sorted({*self.fixed, *self.grid, *self.random})


def parse_spec(data: Mapping[str, Any]) -> Spec:
    """A :class:`Spec` from its dict form (see the module).

    Raises:
        WorkbenchError: a malformed spec, with what is wrong and what is valid.
    """
    grid = dict(data.get("grid", {}))
    rand = dict(data.get("random", {}))
    fixed = {k: v for k, v in data.items() if k not in TABLES and k not in META}
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise WorkbenchError(f"sweep grid axis {k!r} must be a non-empty list, got {v!r}")
    for k, v in rand.items():
        if isinstance(v, list):
            if not v:
                raise WorkbenchError(f"sweep random choice {k!r} must be a non-empty list")
        elif not (isinstance(v, dict) and {"low", "high"} <= set(v) <= {"low", "high", "integer"}):
            raise WorkbenchError(
                f"sweep random parameter {k!r} must be a list to choose from or "
                f"{{low = .., high = ..[, integer = true]}}, got {v!r}"
            )
    both = sorted((set(fixed) & set(grid)) | (set(fixed) & set(rand)) | (set(grid) & set(rand)))
    if both:
        raise WorkbenchError(
            f"sweep parameter(s) {', '.join(both)} given more than once (fixed, grid, random)"
        )
    if "scenario" not in fixed and "scenario" not in grid and "scenario" not in rand:
        raise WorkbenchError("sweep spec needs a 'scenario' (fixed, or a grid axis)")
    samples = data.get("samples", 0)
    if not isinstance(samples, int) or samples < 0 or (rand and samples < 1):
        raise WorkbenchError(
            "sweep 'samples' must be a positive integer when there is a [random] table, "
            f"got {samples!r}"
        )
    return Spec(fixed, grid, rand, samples, int(data.get("sample_seed", 0)))


def load_spec(path: Path | str) -> Spec:
    """Read a spec from a ``.json`` or ``.toml`` file.

    Raises:
        WorkbenchError: a missing file, another extension, unparsable text or a malformed spec.
    """
    path = Path(path)
    if not path.is_file():
        raise WorkbenchError(f"sweep spec {path} not found")
    text = path.read_text()
    try:
        if path.suffix == ".json":
            data = json.loads(text)
        elif path.suffix == ".toml":
            data = tomllib.loads(text)
        else:
            raise WorkbenchError(f"sweep spec {path}: expected a .json or .toml file")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise WorkbenchError(f"sweep spec {path} does not parse: {e}") from None
    return parse_spec(data)


def _draw(rng: np.random.Generator, how: Any) -> Any:
    if isinstance(how, list):
        return how[int(rng.integers(len(how)))]
    if how.get("integer", False):
        return int(rng.integers(int(how["low"]), int(how["high"]) + 1))
    return float(rng.uniform(float(how["low"]), float(how["high"])))


def cell_id(params: Mapping[str, Any]) -> str:
    """A cell's id: 12 hex digits of the SHA-1 of its parameters as canonical JSON."""
    return hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:12]


def cells(spec: Spec) -> list[dict[str, Any]]:
    """Every cell's parameters: the grid's product times the random draws."""
    rng = np.random.default_rng(spec.sample_seed)
    draws = [{k: _draw(rng, spec.random[k]) for k in sorted(spec.random)}
             for _ in range(spec.samples)] or [{}]
    axes = sorted(spec.grid)
    out = []
    for combo in itertools.product(*(spec.grid[k] for k in axes)):
        for draw in draws:
            out.append({**spec.fixed, **dict(zip(axes, combo, strict=True)), **draw})
    return out


def run_cell(params: dict[str, Any]) -> dict[str, Any]:
    """Run one cell; never raises: a failure becomes status ``error`` with its message.

    Returns:
        ``{"status", "reason", "metrics"}``.
    """
    import sims

    kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                              for k, v in params.items()}
    try:
        res = sims.run(kwargs.pop("scenario"), **kwargs)
    except Exception as e:  # noqa: BLE001 - a failing cell is recorded, not fatal
        return {"status": ERROR, "reason": f"{type(e).__name__}: {e}", "metrics": {}}
    return {"status": res.status, "reason": res.reason, "metrics": dict(res.metrics)}


@dataclass(frozen=True)
class SweepResult:
    """A sweep's outcome.

    Attributes:
        out: the sweep folder.
        cells: number of cells in the spec.
        ran: cells run this time.
        skipped: cells already in the results and not run again.
        rows: the whole long table (every cell, this time's and before).
    """

    out: Path
    cells: int
    ran: int
    skipped: int
    rows: list[dict[str, str]]

    def wide(self) -> list[dict[str, Any]]:
        """One row per cell: parameters, status, reason and one column per metric."""
        by_cell: dict[str, dict[str, Any]] = {}
        for r in self.rows:
            row = by_cell.setdefault(
                r["cell"], {k: v for k, v in r.items() if k not in ("metric", "value")}
            )
            if r["metric"]:
                row[r["metric"]] = float(r["value"]) if r["value"] else math.nan
        return list(by_cell.values())

    def errors(self) -> list[tuple[str, str]]:
        """``(cell, reason)`` of every cell that raised."""
        return [(r["cell"], r["reason"]) for r in self.wide() if r["status"] == ERROR]


def _read(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """The header and rows of a results table.

    A sweep killed while writing a cell leaves a torn last line: that cell's rows are
    dropped (from the file too), so that a resumed sweep runs it again.
    """
    text = path.read_text()
    if text and not text.endswith("\n"):
        cut = text.rfind("\n") + 1
        torn = text[cut:].split(",", 1)[0]
        lines = text[:cut].splitlines(keepends=True)
        text = "".join(line for line in lines if not line.startswith(f"{torn},"))
        path.write_text(text)
    reader = csv.DictReader(text.splitlines())
    rows = list(reader)
    return list(reader.fieldnames or []), rows


def _cell_rows(cid: str, params: dict[str, Any], result: dict[str, Any]) -> list[list[Any]]:
    keys = sorted(params)
    base = [cid, *(json.dumps(params[k]) if isinstance(params[k], list) else params[k]
                   for k in keys), result["status"], result["reason"]]
    metrics = result["metrics"]
    if not metrics:
        return [[*base, "", ""]]
    return [[*base, k, repr(float(v))] for k, v in sorted(metrics.items())]


def sweep(
    spec: Spec | Mapping[str, Any] | Path | str,
    out: Path | str,
    executor: Executor | None = None,
) -> SweepResult:
    """Run every cell of a spec not already in ``out/results.csv``.

    Args:
        spec: a :class:`Spec`, its dict form, or a ``.json``/``.toml`` file.
        out: the sweep folder (``results.csv``, ``spec.json``); created.
        executor: where the cells run; None for a local pool on every core.

    Returns:
        The counts and the whole table.

    Raises:
        WorkbenchError: a malformed spec, or ``out`` holds the results of a sweep over
            other parameters.
    """
    if not isinstance(spec, Spec):
        spec = parse_spec(spec) if isinstance(spec, Mapping) else load_spec(spec)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    header = ["cell", *spec.parameters, "status", "reason", "metric", "value"]
    path = folder / RESULTS
    done: set[str] = set()
    if path.exists():
        old, rows = _read(path)
        if old != header:
            raise WorkbenchError(
                f"{path} holds a sweep over other parameters ({', '.join(old[1:-4])}); "
                "use another --out folder"
            )
        done = {r["cell"] for r in rows}
    else:
        with path.open("w", newline="") as fh:
            csv.writer(fh).writerow(header)
    (folder / "spec.json").write_text(json.dumps(vars(spec), indent=2) + "\n")

    todo = {}
    for params in cells(spec):
        cid = cell_id(params)
        if cid not in done:
            todo[cid] = params
    ids = list(todo)
    runner = executor if executor is not None else LocalExecutor()
    with path.open("a", newline="") as fh:
        writer = csv.writer(fh)
        for i, result in runner.imap(run_cell, [(todo[c],) for c in ids]):
            writer.writerows(_cell_rows(ids[i], todo[ids[i]], result))
            fh.flush()
    _, rows = _read(path)
    n = len({cell_id(p) for p in cells(spec)})
    return SweepResult(folder, n, len(ids), n - len(ids), rows)
