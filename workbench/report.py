"""HTML reports of every folder the workbench writes, solver behaviour on the first screen.

:func:`report` recognises the folder by what it holds and writes ``report.html`` into it:

- runs: ``summary.json`` (``workbench run --out``), or run folders below it, grouped by
  the folder holding them (``workbench compare --out``: one per backend; ``workbench
  demo``: one group per set, one run per controller). Per group: a headline table (status,
  the scenario's key metrics, solve time median / p95 / max, the largest residual,
  missed deadlines, QP failures, fallbacks, real-time factor), the solver figure (per-tick
  solve-time ECDF with the control period drawn, iterations, residuals), the outcome of
  every run overlaid in one figure, the full table (one column per run), then each
  run's videos and its own plots (folded where there are several runs);
- a sweep (``results.csv`` and ``spec.json``): metrics against the swept parameter, one
  line per backend or controller;
- a bench (``results.csv`` of a test set): success rate and shifted geometric mean per
  backend, time ECDF and performance profile;
- a replay (``replay.csv``, ``workbench bench --recorded``): per backend and mode.

Figures and GIFs are embedded (the file stands alone), MP4s up to :data:`EMBED_MAX`
bytes too (larger ones are referenced beside the report); the machine (CPU, every
backend's version) closes the page.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import platform
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import solvers
from workbench import report_figures as figures
from workbench.errors import WorkbenchError
from workbench.machine import cpu_name

KINDS = ("run (summary.json, or run folders below)", "sweep (results.csv with spec.json)",
         "bench (results.csv of a test set)", "replay (replay.csv)")
EMBED_MAX = 16_000_000
"""Largest video [bytes] embedded in the page; larger ones are linked beside it."""

STYLE = """
body { font-family: sans-serif; margin: 0 auto; padding: 8px 24px; max-width: 1360px;
       font-size: 14px; }
h1 { font-size: 20px; margin: 4px 0; } h2 { font-size: 17px; margin: 14px 0 4px; }
h3 { font-size: 15px; margin: 10px 0 4px; } p.sub { margin: 2px 0 6px; color: #444; }
table { border-collapse: collapse; margin: 4px 0 8px; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #eee; font-weight: 600; } td:first-child, th:first-child { text-align: left; }
table.headline th { max-width: 96px; white-space: normal; }
img { max-width: 100%; margin: 2px 0; display: block; }
.failed, .error { color: #b00; } .bad { background: #fdd; }
.videos { display: flex; flex-wrap: wrap; gap: 8px; }
.videos figure { margin: 0; } video { width: 660px; max-width: 100%; }
details { margin: 6px 0; } .wide { overflow-x: auto; } summary { cursor: pointer; color: #225; }
"""

SOLVER_METRICS = (
    "solve_time_median", "solve_time_p95", "solve_time_max", "compute_time_median",
    "compute_time_p95", "deadline_misses", "fallbacks", "primal_residual_max",
    "dual_residual_max", "simulated_time", "wall_time", "realtime_factor",
)
RUN_KEYS = ("backend", "controller", "settings", "seed")
"""What may tell the runs of a group apart (the first that differs labels them)."""


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float | np.floating):
        return f"{v:.4g}" if math.isfinite(v) else "-"
    return "-" if v is None else str(v)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]], cls: str = "") -> str:
    """An HTML table; a row holding ``failed`` or ``error`` is marked."""
    attr = f' class="{cls}"' if cls else ""
    out = [f"<table{attr}><tr>" + "".join(f"<th>{html.escape(str(h).replace('_', ' '))}</th>"
                                          for h in head)
           + "</tr>"]
    for row in rows:
        cells = "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row)
        bad = any(isinstance(v, str) and v in ("failed", "error") for v in row)
        out.append(f'<tr class="{"failed" if bad else ""}">{cells}</tr>')
    out.append("</table>")
    text = "\n".join(out)
    return f'<div class="wide">{text}</div>' if cls == "full" else text


def _machine() -> str:
    versions = [(name, solvers.version(name) or "not installed") for name in solvers.BACKENDS]
    return ("<h2>Machine</h2>" + _table(["", ""], [
        ("CPU", f"{cpu_name()}, {os.cpu_count()} cores"),
        ("Python", platform.python_version()), ("platform", platform.platform()),
    ]) + "<h3>Backends</h3>" + _table(["backend", "version"], versions))


def _png(path: Path | None, cls: str = "", alt: str = "") -> str:
    if path is None:
        return ""
    data = base64.b64encode(path.read_bytes()).decode()
    attr = f' class="{cls}"' if cls else ""
    return f'<img{attr} src="data:image/png;base64,{data}" alt="{html.escape(alt or path.name)}">'


def _videos(folders: Sequence[tuple[str, Path]], root: Path) -> str:
    """Each run's ``video.mp4`` (a player) or ``video.gif`` (an image), captioned."""
    parts = []
    for label, folder in folders:
        for media in sorted([*folder.glob("*.mp4"), *folder.glob("*.gif")]):
            size = media.stat().st_size
            if media.suffix == ".gif":
                src = "data:image/gif;base64," + base64.b64encode(media.read_bytes()).decode()
                tag = f'<img src="{src}" alt="{html.escape(media.name)}">'
            else:
                src = ("data:video/mp4;base64," + base64.b64encode(media.read_bytes()).decode()
                       if size <= EMBED_MAX else html.escape(str(media.relative_to(root))))
                tag = f'<video controls muted loop preload="metadata" src="{src}"></video>'
            parts.append(f"<figure>{tag}<figcaption>{html.escape(label)}: "
                         f"{html.escape(media.name)}</figcaption></figure>")
    return f'<h3>Videos</h3><div class="videos">{"".join(parts)}</div>' if parts else ""


def _summary(folder: Path) -> dict[str, Any]:
    path = folder / "summary.json"
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise WorkbenchError(f"{path} is not valid JSON: {e}") from None
    return data


def _log(folder: Path) -> dict[str, np.ndarray]:
    from sims.log import load, log_file

    path = log_file(folder)
    return load(path) if path is not None else {"t": np.zeros(0)}


def _scenario_names(summary: Mapping[str, Any]) -> tuple[list[str], list[tuple[str, str]]]:
    """The run's key metrics and outcome columns: its summary's, else its scenario class's."""
    keys, outcome = summary.get("key_metrics"), summary.get("outcome")
    if keys is None or outcome is None:
        import sims

        cls = sims.SCENARIOS.get(str(summary.get("scenario")))
        keys = list(getattr(cls, "key_metrics", ())) if keys is None else keys
        outcome = list(getattr(cls, "outcome", ())) if outcome is None else outcome
    metrics = summary.get("metrics", {})
    if not keys:  # a scenario that names none: its first own metrics
        keys = [k for k in metrics if k not in SOLVER_METRICS][:4]
    return [k for k in keys if k in metrics], [tuple(o) for o in outcome]  # type: ignore[misc]


def _labels(summaries: Sequence[Mapping[str, Any]], folders: Sequence[Path]) -> list[str]:
    """Per run what differs in the group (backend, controller, ...), else its folder's name."""
    differ = [k for k in RUN_KEYS if len({str(s.get(k)) for s in summaries}) > 1]
    if not differ:
        return [str(s.get("backend")) if len(summaries) == 1 else f.name
                for s, f in zip(summaries, folders, strict=True)]
    return [" / ".join(str(s.get(k)) for k in differ) for s in summaries]


def _failures(cols: Mapping[str, np.ndarray]) -> int:
    found = cols.get("qp_found")
    return 0 if found is None else int(np.sum(np.asarray(found, dtype=float) == 0))


def _runs_section(title: str, folders: Sequence[Path], root: Path, tmp: Path, index: int) -> str:
    """Headline table, solver figure, outcome overlay, full table and media of a run group.

    The first group's headline table and solver figure carry the classes ``headline`` and
    ``solve-time`` (what a reader sees first); later groups' ``headline-more`` and
    ``solve-time-more``.
    """
    first = index == 0
    summaries = [_summary(d) for d in folders]
    logs = [_log(d) for d in folders]
    labels = _labels(summaries, folders)
    keys, outcome = _scenario_names(summaries[0])
    s0 = summaries[0]
    head = ["run", "status", *keys, "solve median [us]", "solve p95 [us]", "solve max [us]",
            "max residual", "missed deadlines", "QP failures", "fallbacks",
            "real-time factor"]
    rows = []
    for label, s, cols in zip(labels, summaries, logs, strict=True):
        m = {k: (math.nan if v is None else v) for k, v in s.get("metrics", {}).items()}
        us = lambda k: m.get(k, math.nan) * 1e6  # noqa: B023, E731
        residual = max(m.get("primal_residual_max", math.nan), m.get("dual_residual_max", math.nan))
        rows.append([label, s.get("status"), *(m.get(k) for k in keys), us("solve_time_median"),
                     us("solve_time_p95"), us("solve_time_max"), residual,
                     m.get("deadline_misses"), _failures(cols), m.get("fallbacks"),
                     m.get("realtime_factor")])
    idx = f"-{index}"
    runs = dict(zip(labels, logs, strict=True))
    solver = figures.solver_figure(runs, float(s0.get("control_period") or math.nan),
                                   tmp / f"solver{idx}.png")
    outcome_png = figures.outcome_figure(runs, outcome, tmp / f"outcome{idx}.png")
    what = (f"{s0.get('scenario')}: {len(folders)} run(s), {s0.get('duration')} s simulated, "
            f"control period {float(s0.get('control_period') or math.nan) * 1e3:g} ms, "
            f"settings {s0.get('settings')}, seed {s0.get('seed')}")
    reasons = [(label, s.get("reason")) for label, s in zip(labels, summaries, strict=True)
               if s.get("reason")]
    parts = [title, f'<p class="sub">{html.escape(what)}</p>',
             _table(head, rows, "headline" if first else "headline-more"),
             _png(solver, "solve-time" if first else "solve-time-more", "solve time")]
    if reasons:
        parts.insert(3, _table(["run", "why it failed"], reasons))
    parts += ["<h3>Control outcome, one line per run</h3>",
              _png(outcome_png, "outcome", "control outcome"),
              _videos(list(zip(labels, folders, strict=True)), root), "<h3>All metrics</h3>",
              _full_table(labels, summaries, logs)]
    fold = " open" if len(folders) == 1 else ""  # one run: its plots shown
    for label, d in zip(labels, folders, strict=True):
        pngs = sorted(d.glob("*.png"))
        if pngs:
            parts.append(f"<details{fold}><summary>{html.escape(label)}: the scenario's plots "
                         f"({len(pngs)})</summary>{''.join(_png(p) for p in pngs)}</details>")
    return "\n".join(parts)


def _full_table(labels: Sequence[str], summaries: Sequence[Mapping[str, Any]],
                logs: Sequence[Mapping[str, np.ndarray]]) -> str:
    """Every metric and setting, one column per run (a row whose runs differ is marked)."""
    info = ("scenario", "controller", "backend", "settings", "seed", "status", "reason",
            "duration", "control_period", "timestep")
    names = list(dict.fromkeys(k for s in summaries for k in s.get("metrics", {})))
    options = list(dict.fromkeys(k for s in summaries for k in s.get("options", {})))
    rows: list[list[Any]] = [[k, *(s.get(k) for s in summaries)] for k in info]
    rows += [["qp_failures", *(_failures(c) for c in logs)]]
    rows += [[k, *(s.get("metrics", {}).get(k) for s in summaries)] for k in names]
    rows += [[f"option {k}", *(json.dumps(s.get("options", {}).get(k)) for s in summaries)]
             for k in options]
    return _table(["", *labels], rows, "full")


def _run_groups(folder: Path) -> list[tuple[Path, list[Path]]]:
    """(group folder, its run folders): runs grouped by the folder that holds them."""
    if (folder / "summary.json").is_file():
        return [(folder, [folder])]
    runs = sorted(p.parent for p in folder.rglob("summary.json")
                  if len(p.relative_to(folder).parts) <= 4)
    groups: dict[Path, list[Path]] = {}
    for r in runs:
        groups.setdefault(r.parent, []).append(r)
    return sorted(groups.items())


def _runs_body(folder: Path, tmp: Path) -> str:
    groups = _run_groups(folder)
    single = len(groups) == 1 and groups[0][1] == [folder]
    parts = []
    for i, (group, runs) in enumerate(groups):
        name = _summary(runs[0]).get("scenario")
        where = "" if group == folder else f" ({group.relative_to(folder)})"
        kind = "Run" if single else "Comparison"
        tag = "h1" if i == 0 else "h2"
        title = f"<{tag}>{kind}: {html.escape(str(name))}{html.escape(where)}</{tag}>"
        parts.append(_runs_section(title, runs, folder, tmp, i))
    extra = sorted(folder.glob("*.png"))
    if extra and not single:
        parts.append("<h2>Figures of the folder</h2>" + "".join(_png(p) for p in extra))
    notes = folder / "report.md"
    if notes.is_file():
        parts.append(f"<h2>report.md</h2><pre>{html.escape(notes.read_text())}</pre>")
    return "\n".join(parts)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _sweep_body(folder: Path, tmp: Path) -> str:
    from workbench.sweep import ERROR, SweepResult

    rows = _read_csv(folder / "results.csv")
    wide = SweepResult(folder, 0, 0, 0, rows).wide()
    spec = json.loads((folder / "spec.json").read_text())
    params = sorted({*spec["fixed"], *spec["grid"], *spec["random"]})
    metrics = list(dict.fromkeys(k for r in wide for k in r if k not in
                                 {"cell", "status", "reason", *params}))
    varying = [p for p in params if len({r.get(p) for r in wide}) > 1]
    numeric = [p for p in varying
               if p != "seed" and all(math.isfinite(_num(r.get(p))) for r in wide)]
    x = numeric[0] if numeric else ("seed" if "seed" in varying else None)
    groups = [p for p in varying if p != x]
    scenario = str(spec["fixed"].get("scenario", ""))
    import sims

    cls = sims.SCENARIOS.get(scenario)
    keys = [k for k in getattr(cls, "key_metrics", ()) if k in metrics][:4]
    keys = keys or [k for k in metrics if k not in SOLVER_METRICS][:4]
    ok = [r for r in wide if r["status"] == "ok"]
    body = [f"<h1>Sweep: {len(wide)} cells</h1>",
            f'<p class="sub">{html.escape(scenario)}: swept {", ".join(varying) or "nothing"}'
            f"{'; x axis ' + x if x else ''}</p>"]
    label_of = lambda r: ", ".join(str(r.get(g)) for g in groups) or "all cells"  # noqa: E731
    labels = list(dict.fromkeys(label_of(r) for r in wide))
    head = ["group", "cells", "ok", "failed", *(f"median {k}" for k in keys), "solve median [us]"]
    table = []
    for label in labels:
        mine = [r for r in wide if label_of(r) == label]
        good = [r for r in mine if r["status"] == "ok"]
        med = lambda k: float(np.nanmedian([_num(r.get(k)) for r in good])) if good else math.nan  # noqa: B023, E731
        table.append([label, len(mine), len(good), len(mine) - len(good), *(med(k) for k in keys),
                      med("solve_time_median") * 1e6])
    body.append(_table(head, table, "headline"))
    if ok:
        shown = [(k, k, 1.0) for k in keys] + [("solve_time_median", "solve median [us]", 1e6)]
        path = figures.sweep_figure(ok, x, groups, shown, tmp / "sweep.png")
        body.append(_png(path, "solve-time", "metrics against the swept parameter"))
    head = ["cell", *params, "status", *metrics]
    body += ["<h2>Results</h2>", _table(head, [[r.get(k) for k in head] for r in wide], "full")]
    errors = [(r["cell"], r["reason"]) for r in wide if r["status"] in (ERROR, "failed")]
    if errors:
        body += ["<h2>Failed cells</h2>", _table(["cell", "reason"], errors)]
    body += ["<h2>Spec</h2>", f"<pre>{html.escape(json.dumps(spec, indent=2))}</pre>"]
    return "\n".join(body)


def _bench_body(folder: Path, tmp: Path) -> str:
    from workbench.bench import backend_summary

    rows: list[dict[str, Any]] = _read_csv(folder / "results.csv")
    for r in rows:
        r["found"] = r["found"] == "True"
        for k in ("setup_time", "solve_time", "primal_residual", "dual_residual", "duality_gap"):
            r[k] = _num(r[k])
    names = list(dict.fromkeys(r["backend"] for r in rows))
    stats = {b: backend_summary(rows, b) for b in names}
    best = min((s["sgm"] for s in stats.values() if math.isfinite(s["sgm"])), default=math.nan)
    order = sorted(names, key=lambda b: stats[b]["sgm"])
    n = len({r["problem"] for r in rows})
    head = ["backend", "version", "solved", "success [%]", "shifted geo. mean (x best)",
            "sgm [ms]", "median [ms]", "p95 [ms]", "median primal res.",
            "median dual res."]
    table = [[b, solvers.version(b) or "-",
              f"{sum(r['found'] for r in rows if r['backend'] == b)}/{n}",
              stats[b]["success"] * 100, stats[b]["sgm"] / best, stats[b]["sgm"] * 1e3,
              stats[b]["median"] * 1e3, stats[b]["p95"] * 1e3, stats[b]["primal"],
              stats[b]["dual"]] for b in order]
    times = {b: {r["problem"]: (r["setup_time"] + r["solve_time"] if r["found"] else math.inf)
                 for r in rows if r["backend"] == b} for b in order}
    path = figures.bench_figure(times, tmp / "bench.png")
    settings = ", ".join(sorted({r["settings"] for r in rows}))
    head_full = ["problem", "backend", "status", "found", "solve time [us]", "iterations",
                 "primal residual", "dual residual"]
    full = [[r["problem"], r["backend"], r["status"], r["found"], r["solve_time"] * 1e6,
             r["iterations"], r["primal_residual"], r["dual_residual"]] for r in rows]
    return "\n".join([
        f"<h1>Bench: {n} problems x {len(names)} backends</h1>",
        f'<p class="sub">settings {html.escape(settings)}; found = the workbench\'s residuals '
        "within the preset's tolerances; the shifted geometric mean charges a failure the "
        "time limit</p>",
        _table(head, table, "headline"), _png(path, "solve-time", "solve times"),
        "<h2>Every solve</h2>", _table(head_full, full, "full"),
    ])


def _replay_body(folder: Path, tmp: Path) -> str:
    from workbench.recorded import summarise

    rows: list[dict[str, Any]] = _read_csv(folder / "replay.csv")
    for r in rows:
        r["found"] = r["found"] == "True"
        r["x_error"] = float(r["x_error"])
        for k in ("solve_time", "iterations"):
            r[k] = float(r[k])
    head = ["backend", "mode", "ticks", "found", "median [us]", "p95 [us]", "max [us]",
            "sgm [us]", "iterations", "max x error"]
    table = [[s.backend, s.mode, s.ticks, s.found, s.solve_median * 1e6, s.solve_p95 * 1e6,
              s.solve_max * 1e6, s.solve_sgm * 1e6, s.iterations_median, s.x_error_max]
             for s in summarise(rows)]
    groups: dict[str, list[float]] = {}
    for r in rows:
        groups.setdefault(f"{r['backend']} ({r['mode']})", []).append(r["solve_time"] * 1e6)
    path = figures.ecdf_figure({k: np.array(v) for k, v in groups.items()}, tmp / "replay.png",
                               "solve time per tick [us]", "replayed QPs: solve time (ECDF)")
    n_seq = len({r["sequence"] for r in rows})
    return (f"<h1>Recorded sequences replayed: {n_seq} sequences</h1>"
            + _table(head, table, "headline") + _png(path, "solve-time", "solve times"))


def _is_bench(path: Path) -> bool:
    with path.open(newline="") as fh:
        return "problem" in next(csv.reader(fh), [])


def _kind(folder: Path) -> Callable[[Path, Path], str] | None:
    if (folder / "replay.csv").is_file():
        return _replay_body
    if (folder / "results.csv").is_file():
        if (folder / "spec.json").is_file():
            return _sweep_body
        if _is_bench(folder / "results.csv"):
            return _bench_body
    if _run_groups(folder):
        return _runs_body
    return None


def report(folder: Path | str) -> Path:
    """Write ``folder/report.html`` for a run, comparison, demo, sweep, bench or replay folder.

    Returns:
        The HTML file.

    Raises:
        WorkbenchError: ``folder`` is not a folder, or holds none of the results above.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise WorkbenchError(f"report: {folder} is not a folder")
    body_of = _kind(folder)
    if body_of is None:
        hint = ""
        if any(folder.rglob("*.npz")):
            hint = (f"; it holds recorded QP sequences: replay them with workbench bench "
                    f"--recorded {folder} --out OUT, then report OUT")
        raise WorkbenchError(
            f"report: {folder} holds no results; expected a {', '.join(KINDS[:-1])} "
            f"or {KINDS[-1]}{hint}"
        )
    with tempfile.TemporaryDirectory(prefix="workbench-report-") as tmp:
        body = body_of(folder, Path(tmp))
    title = html.escape(folder.name)
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>"
            f"<style>{STYLE}</style></head><body>{body}{_machine()}</body></html>\n")
    path = folder / "report.html"
    path.write_text(page)
    return path
