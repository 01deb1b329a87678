"""The comparison of 003_bb7750d12d53ccc7.txt's Section IV: C1, C2, C3 on Set 1 and Set 2.

:func:`skidsteer_report` runs every controller on both sets, saves each run (log,
summary, plot) and the comparison figures (Figs. 5-14), and returns a Markdown report:
one metrics table per set, the spread of Set 2 over perturbed runs, and the document's
three findings checked against the simulation (Set 2's on every run).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sims.api import run
from sims.runner import RunResult
from sims.scenario import PERTURBATIONS
from sims.skidsteer.controllers import CONTROLLERS
from sims.skidsteer.plots import set1_figures, set2_figures
from workbench.machine import cpu_name

SETS = {"set1": "skidsteer-circle", "set2": "skidsteer-rotate"}
"""Report section -> scenario name."""

TABLE = (
    ("rms x [mm]", "rms_error_x", 1e3),
    ("rms y [mm]", "rms_error_y", 1e3),
    ("rms heading [mrad]", "rms_error_heading", 1e3),
    ("max x [mm]", "max_error_x", 1e3),
    ("max y [mm]", "max_error_y", 1e3),
    ("max heading [mrad]", "max_error_heading", 1e3),
    ("rms yaw rate [rad/s]", "rms_error_omega", 1.0),
    ("chattering [N m/s]", "chattering_index", 1.0),
    ("peak wheel speed [rad/s]", "peak_wheel_speed", 1.0),
    ("QP median [us]", "solve_time_median", 1e6),
    ("QP p95 [us]", "solve_time_p95", 1e6),
    ("deadline misses", "deadline_misses", 1.0),
    ("fallbacks", "fallbacks", 1.0),
)
"""Column title, metric name, scale of the metrics tables."""


def metrics_table(results: Mapping[str, RunResult]) -> str:
    """A Markdown table: one row per controller, the metrics of :data:`TABLE`."""
    head = "| controller | status | " + " | ".join(t for t, _, _ in TABLE) + " |"
    rule = "|" + "---|" * (len(TABLE) + 2)
    rows = [head, rule]
    for name, res in results.items():
        cells = []
        for _, key, scale in TABLE:
            value = res.metrics.get(key, float("nan")) * scale
            cells.append(f"{value:.3g}" if value == value else "-")
        rows.append(f"| {name} | {res.status} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


RUNAWAY = 3.0
"""Fig. 14's finding holds when C2's peak wheel speed on Set 2 is at least this many times
C3's (6.9-9.7x on the seeded and perturbed 20 s runs measured)."""

SPREAD = (
    ("rms yaw rate [rad/s]", "rms_error_omega", 1.0, "{:.2f}"),
    ("rms heading [mrad]", "rms_error_heading", 1e3, "{:.0f}"),
    ("chattering [N m/s]", "chattering_index", 1.0, "{:.0f}"),
    ("peak wheel speed [rad/s]", "peak_wheel_speed", 1.0, "{:.0f}"),
    ("drift [m]", "max_drift", 1.0, "{:.2f}"),
)
"""Column title, metric, scale, format of the Set 2 spread table."""


def _span(values: Sequence[float], fmt: str = "{:.2f}") -> str:
    """``lo-hi`` of ``values`` (one value alone)."""
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def spread_table(runs: Sequence[Mapping[str, RunResult]]) -> str:
    """A Markdown table: per controller, the range of :data:`SPREAD`'s metrics over ``runs``."""
    head = "| controller | " + " | ".join(title for title, _, _, _ in SPREAD) + " |"
    rows = [head, "|" + "---|" * (len(SPREAD) + 1)]
    for name in runs[0]:
        cells = [_span([r[name].metrics[key] * scale for r in runs], fmt)
                 for _, key, scale, fmt in SPREAD]
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def findings(set1: Mapping[str, RunResult], set2: Sequence[Mapping[str, RunResult]]) -> list[str]:
    """The document's three claims, each with the simulated numbers and a yes/no.

    Set 2 (rough ground, wheels lifting) is chaotic: a perturbation far above floating-point
    noise, or another CPU, gives other figures. Its claims are checked on every run of
    ``set2`` (the seeded run, then perturbed runs) and hold only if they hold on all; the
    numbers are ranges over them.
    """
    m1 = {k: r.metrics for k, r in set1.items()}
    m2 = [{k: r.metrics for k, r in runs.items()} for runs in set2]
    n = len(m2)
    lines = []
    ex = {k: (m["rms_error_x"], m["rms_error_y"]) for k, m in m1.items()}
    c3_best = all(ex["C3"][0] < ex[k][0] and ex["C3"][1] < ex[k][1] for k in ("C1", "C2"))
    lines.append(
        f"- Set 1, C3 tracks with smaller x and y error than C1 and C2: "
        f"{'yes' if c3_best else 'no'} (rms x/y [mm]: "
        + ", ".join(f"{k} {v[0] * 1e3:.2f}/{v[1] * 1e3:.2f}" for k, v in ex.items()) + ")"
    )
    w2 = {k: [m[k]["peak_wheel_speed"] for m in m2] for k in m2[0]}
    ratio = [c2 / c3 for c2, c3 in zip(w2["C2"], w2["C3"], strict=True)]
    held = sum(r > RUNAWAY for r in ratio)
    lines.append(
        f"- Set 2, C2's wheel speed runs away when wheels lift and C3's does not "
        f"(C2 > {RUNAWAY:g}x C3): {'yes' if held == n else 'no'} on {held} of {n} runs "
        "(peak wheel speed [rad/s]: "
        + ", ".join(f"{k} {_span(v, '{:.0f}')}" for k, v in w2.items())
        + f"; C2/C3 {_span(ratio, '{:.1f}')}x; share of ticks with a wheel below 5 N: "
        f"C2 {_span([m['C2']['lift_fraction'] for m in m2])})"
    )
    for label, runs in (("Set 1", [m1]), ("Set 2", m2)):
        c1 = [m["C1"]["chattering_index"] for m in runs]
        c3 = [m["C3"]["chattering_index"] for m in runs]
        held = sum(a > b for a, b in zip(c1, c3, strict=True))
        on = f" on {held} of {len(runs)} runs" if len(runs) > 1 else ""
        lines.append(
            f"- {label}, C1 chatters more than C3: {'yes' if held == len(runs) else 'no'}{on} "
            f"(wheel torque variation [N m/s]: C1 {_span(c1, '{:.0f}')}, C3 {_span(c3, '{:.0f}')}; "
            f"C1/C3 {_span([a / b for a, b in zip(c1, c3, strict=True)], '{:.1f}')}x; "
            f"yaw rate variation [rad/s^2]: "
            f"C1 {_span([m['C1']['chattering_yaw_rate'] for m in runs])}, "
            f"C3 {_span([m['C3']['chattering_yaw_rate'] for m in runs])})"
        )
    return lines


def skidsteer_report(
    out_dir: Path | str,
    duration: float | None = None,
    backend: str = "daqp",
    set2_duration: float | None = None,
    controllers: Sequence[str] = CONTROLLERS,
    seed: int = 0,
    perturbations: Mapping[str, Mapping[str, Any]] = PERTURBATIONS,
) -> str:
    """Run C1, C2, C3 on Set 1 and Set 2 and write the comparison of Section IV.

    Args:
        out_dir: folder for ``report.md``, the comparison PNGs (Figs. 5-14) and one
            sub-folder per run (log, summary, plot).
        duration: Set 1 duration [s]; None for the full circle (62.8 s).
        backend: QP backend of C2 and C3.
        set2_duration: Set 2 duration [s]; None for the scenario's default (20 s).
        controllers: the controllers to compare (all three for the findings).
        seed: seed of every run (Set 2's heightfield).
        perturbations: run options of Set 2's extra runs (not saved): its figures and
            findings are given over the seeded run and these.

    Returns:
        The report as Markdown (also written to ``out_dir/report.md``).
    """
    out = Path(out_dir)
    results: dict[str, dict[str, RunResult]] = {}
    for key, scenario in SETS.items():
        dur = duration if key == "set1" else set2_duration
        results[key] = {
            c: run(scenario, controller=c, backend=backend, duration=dur, seed=seed,
                   out=out / key / c, plot=True)
            for c in controllers
        }
    set2 = [results["set2"]] + [
        {c: run(SETS["set2"], controller=c, backend=backend, duration=set2_duration, seed=seed,
                **options) for c in controllers}
        for options in perturbations.values()
    ]
    figures = set1_figures({c: r.columns for c, r in results["set1"].items()}, out)
    figures += set2_figures({c: r.columns for c, r in results["set2"].items()}, out)
    parts = [
        f"# 003 Section IV in simulation (backend {backend}, seed {seed}; {cpu_name()}, "
        f"{os.cpu_count()} cores)",
        "",
        f"## Set 1: circle (42) on flat ground, "
        f"{results['set1'][controllers[0]].metrics['simulated_time']:.1f} s",
        "",
        metrics_table(results["set1"]),
        "",
        f"## Set 2: rotation on the spot on rough ground, "
        f"{results['set2'][controllers[0]].metrics['simulated_time']:.1f} s",
        "",
        metrics_table(results["set2"]),
    ]
    if perturbations:
        parts += [
            "",
            f"Set 2 is chaotic (wheels lift and land): the range over the seeded run and "
            f"{len(perturbations)} perturbed ones ({'; '.join(perturbations)}):",
            "",
            spread_table(set2),
        ]
    if set(CONTROLLERS) <= set(controllers):
        parts += ["", "## The document's findings", "", *findings(results["set1"], set2)]
    parts += ["", "Figures: " + ", ".join(p.name for p in figures), ""]
    text = "\n".join(parts)
    (out / "report.md").write_text(text)
    return text
