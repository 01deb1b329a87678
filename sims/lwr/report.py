"""The thesis's numbers beside the simulation's for the lwr experiments of 002.

:func:`lwr_report` runs ``lwr-joint-step`` (both gain sets), ``lwr-line``, ``lwr-curve``
and ``lwr-ward`` and writes ``lwr_report.md``: one row per figure of sections 4.6.1 and
4.6.4 (Tables 4.12, 4.13 and the ward text), the thesis's value and the measured one.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from sims.api import run


class Row(NamedTuple):
    """One compared figure.

    Attributes:
        experiment: scenario and controller.
        quantity: what is compared, with its unit.
        thesis: the value in 002.
        simulation: the measured value.
    """

    experiment: str
    quantity: str
    thesis: float
    simulation: float


THESIS: tuple[tuple[str, str | None, str, str, float], ...] = (
    ("lwr-joint-step", "4.45", "overshoot", "overshoot [%] (Fig. 4.22)", 14.7),
    ("lwr-joint-step", "4.9", "overshoot", "overshoot [%] (Fig. 4.23)", 7.53),
    ("lwr-line", None, "final_e_dist", "final e_dist [m] (Table 4.12)", 0.009),
    ("lwr-line", None, "final_e_theta", "final e_theta [rad] (Table 4.12)", 0.015),
    ("lwr-line", None, "mean_dist", "mean dist_line [m] (Table 4.13)", 0.004),
    ("lwr-line", None, "mean_e_theta", "mean e_theta [rad] (Table 4.13)", -0.013),
    ("lwr-line", None, "max_abs_dist", "max abs dist_line [m] (section 4.6.4)", 0.639),
    ("lwr-curve", None, "final_e_dist", "final e_dist [m] (Table 4.12)", 0.012),
    ("lwr-curve", None, "final_e_theta", "final e_theta [rad] (Table 4.12)", 0.026),
    ("lwr-curve", None, "mean_dist", "mean dist_curve [m] (Table 4.13)", -0.025),
    ("lwr-curve", None, "mean_e_theta", "mean e_theta [rad] (Table 4.13)", -0.024),
    ("lwr-curve", None, "max_abs_dist", "max abs dist_curve [m] (section 4.6.4)", 0.565),
    ("lwr-ward", None, "time_to_target", "time to target [s] (section 4.6.4.1)", 60.0),
    ("lwr-ward", None, "final_e_dist", "final e_dist [m] (section 4.6.4.1)", 0.005),
    ("lwr-ward", None, "final_e_theta", "final e_theta [rad] (section 4.6.4.1)", -0.027),
)
"""(scenario, controller, metric, label, the thesis's value)."""


def lwr_report(out: Path | str, backend: str = "daqp") -> list[Row]:
    """Run the compared scenarios and write ``lwr_report.md`` into ``out``.

    Args:
        out: folder for the table (created if needed).
        backend: QP backend name for the runs.

    Returns:
        The rows, in :data:`THESIS` order.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    cache: dict[tuple[str, str | None], dict[str, float]] = {}
    rows = []
    for name, controller, metric, label, value in THESIS:
        key = (name, controller)
        if key not in cache:
            cache[key] = run(name, controller=controller, backend=backend).metrics
        exp = name if controller is None else f"{name} ({controller})"
        rows.append(Row(exp, label, value, cache[key][metric]))
    lines = ["| experiment | quantity | thesis (002) | simulation |", "|---|---|---:|---:|"]
    lines += [f"| {r.experiment} | {r.quantity} | {r.thesis:g} | {r.simulation:.4g} |"
              for r in rows]
    (folder / "lwr_report.md").write_text("\n".join(lines) + "\n")
    return rows
