"""Plots of a walking run: ZMP on x and y (Figs. 6, 7 of 001_f61f3f659a58f28f.txt), torques."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Columns = Mapping[str, np.ndarray]


def zmp_figure(columns: Columns, title: str, path: Path) -> Path:
    """ZMP along x and y against time: reference, measured (12), plant check, plan, support.

    The plan (``zmp_plan``) is drawn where the controller logged it."""
    t = columns["t"]
    fig, ax = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    sup = columns["support"]
    for j, axis in enumerate("xy"):
        a = ax[j]
        a.fill_between(t, sup[:, 2 * j], sup[:, 2 * j + 1], color="0.9", label="support interval")
        a.plot(t, columns["zmp_ref"][:, j], "k--", lw=1.2, label="reference")
        if "zmp_plan" in columns:
            a.plot(t, columns["zmp_plan"][:, j], color="tab:green", lw=0.8,
                   label="planned (C x)")
        a.plot(t, columns["zmp"][:, j], color="tab:blue", lw=0.9, label="measured, eq. (12)")
        a.plot(t, columns["zmp_contact"][:, j], color="tab:red", lw=0.6, ls=":",
               label="plant contact forces")
        a.set(ylabel=f"ZMP {axis} [m]")
    ax[0].legend(fontsize=8, ncol=5, loc="upper left")
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def torque_figure(columns: Columns, title: str, path: Path, joints: tuple[int, ...] = (2, 3, 4, 5)
                  ) -> Path:
    """Commanded against servo-output torque of a few joints (left leg by default)."""
    t = columns["t"]
    fig, ax = plt.subplots(len(joints), 1, figsize=(11, 2.2 * len(joints)), sharex=True)
    for a, j in zip(ax, joints, strict=True):
        a.plot(t, columns["tau_d"][:, j], "k--", lw=1.0, label="commanded (whole-body QP)")
        a.plot(t, columns["tau"][:, j], color="tab:blue", lw=0.8, label="servo output")
        a.set(ylabel=f"joint {j} [N m]")
    ax[0].legend(fontsize=8)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
