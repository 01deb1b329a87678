"""PNG plots of a quadruped run: trunk tracking, and Figs. 5-7 of 000_98b9b23efc42d050.txt.

Figs. 5-7 of 000 show the torques of the leg (abduction), hip and knee axes over the
gait, with the stance phases visible as square waves; here one figure per joint kind,
one panel per leg, stance phases shaded, the torque limit dashed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Columns = Mapping[str, np.ndarray]
LEGS = ("front-left", "front-right", "hind-left", "hind-right")


def _shade(ax: plt.Axes, t: np.ndarray, on: np.ndarray) -> None:
    """Shade the intervals where ``on`` is true."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="tab:green", alpha=0.12, lw=0)


def torque_figures(
    columns: Columns, title: str, joints: Sequence[str], limits: np.ndarray, out: Path
) -> list[Path]:
    """Figs. 5-7: each joint kind's torque per leg over time, stance shaded.

    Args:
        columns: log columns ``t``, ``tau`` (n, 12, legs in contact order, three joints
            each), ``stance`` (n, 4).
        title: figure title prefix.
        joints: the names of the three joints of a leg.
        limits: torque limits (12,) [N m].
        out: folder.

    Returns:
        The three PNG paths (``fig5_torques_*.png`` to ``fig7_torques_*.png``).
    """
    t, tau, stance = columns["t"], columns["tau"], columns["stance"] > 0.5
    paths = []
    for j, joint in enumerate(joints):
        fig, axes = plt.subplots(4, 1, figsize=(11, 8), sharex=True)
        for leg, ax in enumerate(axes):
            _shade(ax, t, stance[:, leg])
            ax.plot(t, tau[:, 3 * leg + j], lw=0.8, color="tab:blue")
            lim = limits[3 * leg + j]
            ax.axhline(lim, color="k", ls="--", lw=0.6)
            ax.axhline(-lim, color="k", ls="--", lw=0.6)
            ax.set_ylabel(f"{LEGS[leg]}\n[N m]")
        axes[-1].set_xlabel("t [s] (shaded: stance)")
        fig.suptitle(f"{title}: {joint} torques (cf. 000 Fig. {5 + j})")
        fig.tight_layout()
        path = out / f"fig{5 + j}_torques_{joint.split()[0]}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def tracking_figure(columns: Columns, title: str, path: Path) -> Path:
    """Trunk height, roll, pitch, yaw against the reference; trunk path; feet loads and slip."""
    t = columns["t"]
    pos, ref, rpy, rref = (columns[k] for k in ("base_pos", "ref_pos", "base_rpy", "ref_rpy"))
    fig, ax = plt.subplots(2, 3, figsize=(15, 7.5))
    ax[0, 0].plot(t, pos[:, 2], label="trunk z")
    ax[0, 0].plot(t, ref[:, 2], "k--", label="reference")
    ax[0, 0].set(xlabel="t [s]", ylabel="[m]", title="trunk height")
    ax[0, 0].legend()
    for k, name in enumerate(("roll", "pitch", "yaw")):
        line = ax[0, 1].plot(t, rpy[:, k], label=name)[0]
        ax[0, 1].plot(t, rref[:, k], "--", color=line.get_color(), lw=0.8)
    ax[0, 1].set(xlabel="t [s]", ylabel="[rad]", title="trunk attitude (dashed: reference)")
    ax[0, 1].legend()
    ax[0, 2].plot(ref[:, 0], ref[:, 1], "k--", label="reference")
    ax[0, 2].plot(pos[:, 0], pos[:, 1], label="trunk")
    ax[0, 2].plot(columns["com"][:, 0], columns["com"][:, 1], lw=0.6, label="CoM (plant)")
    ax[0, 2].set(xlabel="x [m]", ylabel="y [m]", title="trunk path")
    ax[0, 2].set_aspect("equal", adjustable="datalim")  # a narrow path keeps a full-size panel
    ax[0, 2].legend(fontsize=7)
    for leg in range(4):
        ax[1, 0].plot(t, columns["foot_fn"][:, leg], lw=0.7, label=LEGS[leg])
        ax[1, 1].plot(t, columns["friction_use"][:, leg], lw=0.7, label=LEGS[leg])
    ax[1, 0].set(xlabel="t [s]", ylabel="[N]", title="plant normal force per foot")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].axhline(1.0, color="k", ls="--", lw=0.6)
    ax[1, 1].set(xlabel="t [s]", title="plant friction pyramid use (1 = edge)", ylim=(0, 1.5))
    ax[1, 2].plot(t, columns["support_margin"] * 1e3, lw=0.8, label="CoM support margin")
    ax[1, 2].plot(t, columns["u_rho"], lw=0.8, label="|u_rho| [N m]")
    ax[1, 2].axhline(0.0, color="k", lw=0.6)
    ax[1, 2].set(xlabel="t [s]", title="support margin [mm] (3 feet down); robust term")
    ax[1, 2].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
