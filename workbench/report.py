"""HTML reports of a results folder: a run, a backend comparison, a sweep or a replay.

:func:`report` recognises the folder by what it holds: ``summary.json`` (a run, from
``workbench run --out``), ``comparison.md`` beside one run folder per backend (``workbench
compare --out``), ``results.csv`` with ``spec.json`` (``workbench sweep``) or
``replay.csv`` (``workbench bench --recorded``). It writes ``report.html`` into the
folder: the tables, the PNG plots embedded (the file stands alone), other media linked,
and the machine: the CPU and the version of every backend.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import solvers
from workbench.errors import WorkbenchError
from workbench.machine import cpu_name

KINDS = ("run (summary.json)", "comparison (comparison.md)", "sweep (results.csv)",
         "replay (replay.csv)")  # fmt: skip

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 1400px; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #eee; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; margin: 0.5em 0; border: 1px solid #ddd; }
.failed, .error { color: #b00; }
"""


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "-"
    return "-" if v is None else str(v)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    out = ["<table><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in head) + "</tr>"]
    for row in rows:
        cells = "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row)
        bad = any(v in ("failed", "error") for v in row)
        out.append(f'<tr class="{"failed" if bad else ""}">{cells}</tr>')
    out.append("</table>")
    return "\n".join(out)


def _machine() -> str:
    versions = [(name, solvers.version(name) or "not installed") for name in solvers.BACKENDS]
    return ("<h2>Machine</h2>" + _table(["", ""], [
        ("CPU", f"{cpu_name()}, {os.cpu_count()} cores"),
        ("Python", platform.python_version()), ("platform", platform.platform()),
    ]) + "<h3>Backends</h3>" + _table(["backend", "version"], versions))  # fmt: skip


def _media(folder: Path, root: Path) -> str:
    """The folder's PNGs embedded, its GIFs and videos linked (relative to ``root``)."""
    parts = []
    for png in sorted(folder.glob("*.png")):
        data = base64.b64encode(png.read_bytes()).decode()
        parts.append(f'<figure><img src="data:image/png;base64,{data}" alt="{png.name}">'
                     f"<figcaption>{html.escape(png.name)}</figcaption></figure>")  # fmt: skip
    for media in sorted([*folder.glob("*.gif"), *folder.glob("*.mp4")]):
        rel = media.relative_to(root)
        parts.append(f'<p><a href="{html.escape(str(rel))}">{html.escape(str(rel))}</a></p>')
    return "\n".join(parts)


def _summary(folder: Path) -> dict[str, Any]:
    path = folder / "summary.json"
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise WorkbenchError(f"{path} is not valid JSON: {e}") from None
    return data


def _run_body(folder: Path) -> str:
    s = _summary(folder)
    keys = ("scenario", "controller", "backend", "settings", "seed", "status", "reason",
            "duration", "control_period", "timestep")  # fmt: skip
    return (
        f"<h1>Run: {html.escape(str(s.get('scenario')))}</h1>"
        + _table(["", ""], [(k, s.get(k)) for k in keys])
        + "<h2>Metrics</h2>" + _table(["metric", "value"], sorted(s.get("metrics", {}).items()))
        + "<h2>Options</h2>" + _table(["option", "value"], sorted(s.get("options", {}).items()))
        + "<h2>Plots</h2>" + _media(folder, folder)
    )


def _comparison_body(folder: Path) -> str:
    runs = sorted(d for d in folder.iterdir() if (d / "summary.json").is_file())
    summaries = [_summary(d) for d in runs]
    names = list(dict.fromkeys(k for s in summaries for k in s.get("metrics", {})))
    head = ["backend", "status", "reason", *names]
    rows = [[s.get("backend"), s.get("status"), s.get("reason"),
             *(s.get("metrics", {}).get(k) for k in names)] for s in summaries]  # fmt: skip
    title = summaries[0].get("scenario") if summaries else folder.name
    body = [f"<h1>Comparison: {html.escape(str(title))}</h1>", _table(head, rows)]
    for d, s in zip(runs, summaries, strict=True):
        media = _media(d, folder)
        if media:
            body.append(f"<h2>{html.escape(str(s.get('backend')))}</h2>{media}")
    return "\n".join(body)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _sweep_body(folder: Path) -> str:
    from workbench.sweep import ERROR, SweepResult

    rows = _read_csv(folder / "results.csv")
    wide = SweepResult(folder, 0, 0, 0, rows).wide()
    spec = json.loads((folder / "spec.json").read_text())
    params = sorted({*spec["fixed"], *spec["grid"], *spec["random"]})
    metrics = list(dict.fromkeys(k for r in wide for k in r if k not in
                                 {"cell", "status", "reason", *params}))  # fmt: skip
    head = ["cell", *params, "status", *metrics]
    table = _table(head, [[r.get(k) for k in head] for r in wide])
    errors = [(r["cell"], r["reason"]) for r in wide if r["status"] in (ERROR, "failed")]
    body = [f"<h1>Sweep: {len(wide)} cells</h1>", "<h2>Spec</h2>",
            f"<pre>{html.escape(json.dumps(spec, indent=2))}</pre>", "<h2>Results</h2>", table]
    if errors:
        body += ["<h2>Failed cells</h2>", _table(["cell", "reason"], errors)]
    return "\n".join(body)


def _replay_body(folder: Path) -> str:
    from workbench.recorded import summarise

    rows: list[dict[str, Any]] = _read_csv(folder / "replay.csv")
    for r in rows:
        r["found"] = r["found"] == "True"
        r["x_error"] = float(r["x_error"])
        for k in ("solve_time", "iterations"):
            r[k] = float(r[k])
    head = ["backend", "mode", "ticks", "found", "median [us]", "p95 [us]", "max [us]",
            "sgm [us]", "iterations", "max x error"]  # fmt: skip
    table = [[s.backend, s.mode, s.ticks, s.found, s.solve_median * 1e6, s.solve_p95 * 1e6,
              s.solve_max * 1e6, s.solve_sgm * 1e6, s.iterations_median, s.x_error_max]
             for s in summarise(rows)]  # fmt: skip
    n_seq = len({r["sequence"] for r in rows})
    return f"<h1>Recorded sequences replayed: {n_seq} sequences</h1>" + _table(head, table)


def report(folder: Path | str) -> Path:
    """Write ``folder/report.html`` for a run, comparison, sweep or replay folder.

    Returns:
        The HTML file.

    Raises:
        WorkbenchError: ``folder`` is not a folder, or holds none of the results above.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise WorkbenchError(f"report: {folder} is not a folder")
    if (folder / "summary.json").is_file():
        body = _run_body(folder)
    elif (folder / "comparison.md").is_file():
        body = _comparison_body(folder)
    elif (folder / "results.csv").is_file() and (folder / "spec.json").is_file():
        body = _sweep_body(folder)
    elif (folder / "replay.csv").is_file():
        body = _replay_body(folder)
    else:
        raise WorkbenchError(
            f"report: {folder} holds no results; expected a {', '.join(KINDS[:-1])} "
            f"or {KINDS[-1]}"
        )
    title = html.escape(folder.name)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>"
            f"<style>{STYLE}</style></head><body>{body}{_machine()}</body></html>\n")  # fmt: skip
    path = folder / "report.html"
    path.write_text(page)
    return path
