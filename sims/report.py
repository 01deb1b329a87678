"""The comparison of 003_bb7750d12d53ccc7.txt's Section IV: C1, C2, C3 on Set 1 and Set 2.

:func:`skidsteer_report` runs every controller on both sets, saves each run (log,
summary, plot) and the comparison figures (Figs. 5-14), and returns a Markdown report:
one metrics table per set and the document's three findings checked against the
simulation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from sims.api import run
from sims.plots import set1_figures, set2_figures
from sims.runner import RunResult
from sims.skidsteer_controllers import CONTROLLERS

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


def findings(set1: Mapping[str, RunResult], set2: Mapping[str, RunResult]) -> list[str]:
    """The document's three claims, each with the simulated numbers and a yes/no."""
    m1 = {k: r.metrics for k, r in set1.items()}
    m2 = {k: r.metrics for k, r in set2.items()}
    lines = []
    ex = {k: (m["rms_error_x"], m["rms_error_y"]) for k, m in m1.items()}
    c3_best = all(ex["C3"][0] < ex[k][0] and ex["C3"][1] < ex[k][1] for k in ("C1", "C2"))
    lines.append(
        f"- Set 1, C3 tracks with smaller x and y error than C1 and C2: "
        f"{'yes' if c3_best else 'no'} (rms x/y [mm]: "
        + ", ".join(f"{k} {v[0] * 1e3:.2f}/{v[1] * 1e3:.2f}" for k, v in ex.items()) + ")"
    )
    w2 = {k: m["peak_wheel_speed"] for k, m in m2.items()}
    runaway = w2["C2"] > 3.0 * w2["C3"]
    lines.append(
        f"- Set 2, C2's wheel speed runs away when wheels lift and C3's does not: "
        f"{'yes' if runaway else 'no'} (peak wheel speed [rad/s]: "
        + ", ".join(f"{k} {v:.1f}" for k, v in w2.items())
        + f"; share of ticks with a wheel below 5 N: C2 {m2['C2']['lift_fraction']:.2f})"
    )
    for label, m in (("Set 1", m1), ("Set 2", m2)):
        more = m["C1"]["chattering_index"] > m["C3"]["chattering_index"]
        lines.append(
            f"- {label}, C1 chatters more than C3: {'yes' if more else 'no'} "
            f"(wheel torque variation [N m/s]: C1 {m['C1']['chattering_index']:.0f}, "
            f"C3 {m['C3']['chattering_index']:.0f}; yaw rate variation [rad/s^2]: "
            f"C1 {m['C1']['chattering_yaw_rate']:.2f}, C3 {m['C3']['chattering_yaw_rate']:.2f})"
        )
    return lines


def skidsteer_report(
    out_dir: Path | str,
    duration: float | None = None,
    backend: str = "daqp",
    set2_duration: float | None = None,
    controllers: Sequence[str] = CONTROLLERS,
    seed: int = 0,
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
    figures = set1_figures({c: r.columns for c, r in results["set1"].items()}, out)
    figures += set2_figures({c: r.columns for c, r in results["set2"].items()}, out)
    parts = [
        f"# 003 Section IV in simulation (backend {backend}, seed {seed})",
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
    if set(CONTROLLERS) <= set(controllers):
        parts += ["", "## The document's findings", "", *findings(results["set1"], results["set2"])]
    parts += ["", "Figures: " + ", ".join(p.name for p in figures), ""]
    text = "\n".join(parts)
    (out / "report.md").write_text(text)
    return text
