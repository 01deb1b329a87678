"""PNG plots from run logs (matplotlib, Agg backend): one run, or C1/C2/C3 side by side.

The comparison figures follow Figs. 5-14 of 003_bb7750d12d53ccc7.txt: Set 1 trajectory
(Fig. 5), x, y and heading errors (Figs. 6-8), wheel torques (Fig. 9) and wheel speeds
(Fig. 10); Set 2 yaw rate and its error (Figs. 11-12), wheel torques (Fig. 13) and wheel
speeds (Fig. 14), and the measured wheel loads, which show when a wheel lifts.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Columns = Mapping[str, np.ndarray]
WHEELS = ("1 front-left", "2 front-right", "3 rear-left", "4 rear-right")
COLORS = {"C1": "tab:blue", "C2": "tab:red", "C3": "tab:green"}


def run_figure(columns: Columns, title: str, path: Path) -> Path:
    """One run: trajectory, tracking errors, wheel torques, wheel speeds, wheel loads."""
    t = columns["t"]
    fig, ax = plt.subplots(2, 3, figsize=(15, 8))
    ax[0, 0].plot(columns["ref_pose"][:, 0], columns["ref_pose"][:, 1], "k--", label="reference")
    ax[0, 0].plot(columns["pose"][:, 0], columns["pose"][:, 1], label="robot")
    ax[0, 0].set(xlabel="x [m]", ylabel="y [m]", title="trajectory", aspect="equal")
    ax[0, 0].legend()
    for j, name in enumerate(("x [m]", "y [m]", "heading [rad]")):
        ax[0, 1].plot(t, columns["error"][:, j], label=name)
    ax[0, 1].set(xlabel="t [s]", title="tracking error")
    ax[0, 1].legend()
    ax[0, 2].plot(t, columns["velocity"][:, 2], label="yaw rate")
    ax[0, 2].plot(t, columns["ref_omega"], "k--", label="reference")
    ax[0, 2].set(xlabel="t [s]", ylabel="[rad/s]", title="yaw rate")
    ax[0, 2].legend()
    for k, (key, label) in enumerate(
        (("ctrl", "wheel torque [N m]"), ("wheel_speed", "wheel speed [rad/s]"),
         ("normal", "wheel load [N]"))
    ):
        for i in range(4):
            ax[1, k].plot(t, columns[key][:, i], lw=0.8, label=WHEELS[i])
        ax[1, k].set(xlabel="t [s]", ylabel=label)
    ax[1, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _per_controller(runs: Mapping[str, Columns], key: str, ylabel: str, title: str,
                    path: Path) -> Path:
    """One row per controller, the four wheels' ``key`` against time."""
    fig, ax = plt.subplots(len(runs), 1, figsize=(10, 2.6 * len(runs)), sharex=True, squeeze=False)
    for row, (name, cols) in enumerate(runs.items()):
        a = ax[row, 0]
        for i in range(4):
            a.plot(cols["t"], cols[key][:, i], lw=0.8, label=WHEELS[i])
        a.set(ylabel=ylabel, title=f"{name}")
    ax[0, 0].legend(fontsize=8, ncol=5, loc="upper right")
    ax[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def set1_figures(runs: Mapping[str, Columns], out: Path) -> list[Path]:
    """Figs. 5-10 of 003 for Set 1 (circle (42)), C1/C2/C3 overlaid or stacked."""
    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(runs.values()))
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(first["ref_pose"][:, 0], first["ref_pose"][:, 1], "k--", label="reference (42)")
    for name, cols in runs.items():
        ax.plot(cols["pose"][:, 0], cols["pose"][:, 1], color=COLORS.get(name), label=name)
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="Set 1: trajectory (Fig. 5)")
    ax.legend()
    fig.tight_layout()
    p5 = out / "set1_trajectory.png"
    fig.savefig(p5, dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for j, (label, fig_no) in enumerate((("x error [m]", 6), ("y error [m]", 7),
                                         ("heading error [rad]", 8))):
        for name, cols in runs.items():
            ax[j].plot(cols["t"], cols["error"][:, j], color=COLORS.get(name), lw=0.9, label=name)
        ax[j].set(ylabel=label, title=f"Fig. {fig_no}")
        ax[j].axhline(0.0, color="k", lw=0.5)
    ax[0].legend()
    ax[-1].set_xlabel("t [s]")
    fig.suptitle("Set 1: tracking errors")
    fig.tight_layout()
    p6 = out / "set1_errors.png"
    fig.savefig(p6, dpi=90)
    plt.close(fig)
    p9 = _per_controller(runs, "ctrl", "torque [N m]", "Set 1: wheel torques (Fig. 9)",
                         out / "set1_torques.png")
    p10 = _per_controller(runs, "wheel_speed", "[rad/s]", "Set 1: wheel speeds (Fig. 10)",
                          out / "set1_wheel_speeds.png")
    return [p5, p6, p9, p10]


def set2_figures(runs: Mapping[str, Columns], out: Path) -> list[Path]:
    """Figs. 11-14 of 003 for Set 2 (rotation on rough ground)."""
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    first = next(iter(runs.values()))
    ax[0].plot(first["t"], first["ref_omega"], "k--", label="reference")
    for name, cols in runs.items():
        c = COLORS.get(name)
        ax[0].plot(cols["t"], cols["velocity"][:, 2], color=c, lw=0.9, label=name)
        ax[1].plot(cols["t"], cols["velocity"][:, 2] - cols["ref_omega"], color=c, lw=0.9,
                   label=name)
    ax[0].set(ylabel="yaw rate [rad/s]", title="Fig. 11: angular velocity")
    ax[1].set(ylabel="error [rad/s]", xlabel="t [s]", title="Fig. 12: angular velocity error")
    ax[0].legend()
    fig.suptitle("Set 2: rotation on rough ground")
    fig.tight_layout()
    p11 = out / "set2_yaw_rate.png"
    fig.savefig(p11, dpi=90)
    plt.close(fig)
    p13 = _per_controller(runs, "ctrl", "torque [N m]", "Set 2: wheel torques (Fig. 13)",
                          out / "set2_torques.png")
    p14 = _per_controller(runs, "wheel_speed", "[rad/s]", "Set 2: wheel speeds (Fig. 14)",
                          out / "set2_wheel_speeds.png")
    p_load = _per_controller(runs, "normal", "[N]",
                             "Set 2: measured wheel loads (0: the wheel is off the ground)",
                             out / "set2_wheel_loads.png")
    return [p11, p13, p14, p_load]
