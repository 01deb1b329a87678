"""PNG figures of the lwr runs, after Figs. 4.22-4.23, 4.29-4.30 and 4.35 of 002.

- :func:`joint_step_figure`: a non-rigid joint's angle against its step reference
  (Figs. 4.22, 4.23), with the +-2 % band;
- :func:`tracking_figures`: the 2D position over the trajectory and the heading against
  its reference (Fig. 4.29), and the errors ``dist`` and ``e_theta`` against time
  (Fig. 4.30);
- :func:`ward_figure`: the path followed over the floor plan of the inpatient unit
  (Fig. 4.35), with obstacles and the robot's footprint where the safety filter acted;
- :func:`climb_figure`: snapshots of the obstacle climb at timestamps (Fig. 4.25).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sims.lwr.tracking import Trajectory  # noqa: E402
from sims.scenario import Physics  # noqa: E402

Columns = Mapping[str, np.ndarray]


def joint_step_figure(columns: Columns, gains: str, path: Path) -> Path:
    """Figs. 4.22 / 4.23: absolute joint angle, reference and 2 % band against time."""
    t = columns["t"]
    ref = columns["ref"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, columns["theta_abs"], label=r"$\theta_{abs}$ (joint 1)")
    ax[0].plot(t, columns["theta_rel"], lw=0.8, label=r"$\theta_{rel}$ (motor side)")
    ax[0].plot(t, ref, "k:", label="reference")
    top = float(np.max(ref))
    ax[0].fill_between(t, 0.98 * top, 1.02 * top, color="0.85", label="2 % band")
    ax[0].set(ylabel="angle [rad]", title=f"Non-rigid joint step, K of ({gains})")
    ax[0].legend(loc="lower right")
    ax[1].plot(t, columns["voltage"], label="motor voltage [V]")
    ax[1].set(xlabel="t [s]", ylabel="[V]")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _draw_path(ax: plt.Axes, path: Sequence[Trajectory]) -> None:
    for k, traj in enumerate(path):
        pts = traj.points()
        ax.plot(pts[:, 0], pts[:, 1], "b--", lw=1.2, label="trajectory" if k == 0 else None)
        ax.plot(*traj.start, "bo", ms=3)
    ax.plot(*path[-1].target, "bx", ms=8, label="target")


def tracking_figures(columns: Columns, path: Sequence[Trajectory], title: str,
                     out: Path) -> list[Path]:
    """Figs. 4.29 (position, heading) and 4.30 (errors) of one tracking run."""
    t = columns["t"]
    pose = columns["pose"]
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    _draw_path(ax[0], path)
    ax[0].plot(pose[:, 0], pose[:, 1], "r", label="robot")
    ax[0].plot(pose[0, 0], pose[0, 1], "ro", label="start")
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title=f"{title}: 2D position (Fig. 4.29)",
              aspect="equal")
    ax[0].legend()
    ax[1].plot(t, pose[:, 2], "r", label=r"$\theta_r$")
    ax[1].plot(t, np.unwrap(pose[:, 2] + columns["e_theta"]), "b--", label="reference heading")
    ax[1].set(xlabel="t [s]", ylabel="[rad]", title="angular position")
    ax[1].legend()
    fig.tight_layout()
    p1 = out / "position.png"
    fig.savefig(p1, dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, columns["dist"], label="dist to trajectory [m]")
    ax.plot(t, columns["e_theta"], label=r"$e_\theta$ [rad]")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set(xlabel="t [s]", title=f"{title}: errors (Fig. 4.30)")
    ax.legend()
    fig.tight_layout()
    p2 = out / "errors.png"
    fig.savefig(p2, dpi=90)
    plt.close(fig)
    return [p1, p2]


def ward_figure(columns: Columns, path: Sequence[Trajectory], walls: np.ndarray,
                rooms: Mapping[str, tuple[float, float]], title: str, out: Path,
                obstacles: Mapping[str, np.ndarray] | None = None) -> Path:
    """Fig. 4.35: the robot's path over the floor plan.

    Args:
        columns: the run's log.
        path: the planned trajectories (Table 4.15).
        walls: wall segments (n, 4) ``(x1, y1, x2, y2)`` [m].
        rooms: label -> (x, y) of its text.
        title: figure title.
        out: output folder.
        obstacles: optional log columns of obstacle positions: name -> (ticks, 3) rows
            ``(x, y, radius)``; drawn as their first position and track.
    """
    fig, ax = plt.subplots(figsize=(9, 11))
    for x1, y1, x2, y2 in walls:
        ax.plot([x1, x2], [y1, y2], color="0.2", lw=2.5, solid_capstyle="butt")
    for label, (x, y) in rooms.items():
        ax.text(x, y, label, ha="center", va="center", fontsize=8, color="0.4")
    _draw_path(ax, path)
    pose = columns["pose"]
    ax.plot(pose[:, 0], pose[:, 1], "r", lw=1.5, label="robot")
    if "filter_active" in columns:
        act = columns["filter_active"] > 0
        ax.plot(pose[act, 0], pose[act, 1], ".", color="orange", ms=2, label="CBF active")
    for name, track in (obstacles or {}).items():
        ax.plot(track[:, 0], track[:, 1], ":", color="purple", lw=0.8)
        x0, y0, r0 = (float(v) for v in track[0, :3])
        ax.add_patch(plt.Circle((x0, y0), r0, color="purple", alpha=0.4))
        ax.text(track[0, 0], track[0, 1], name, fontsize=6, ha="center")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    p = out / "ward_path.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def climb_figure(columns: Columns, physics: Physics,
                 obstacles: Sequence[tuple[float, float]], path: Path,
                 n_shots: int = 8) -> Path:
    """Like Fig. 4.25: snapshots of the climb at timestamps ``t``, then x, roll and pitch.

    The snapshots replay the logged ``qpos`` in ``physics`` (MuJoCo's offscreen renderer,
    a side view following the robot), evenly spaced from the front wheels 0.3 m before the
    first obstacle to the rear wheels leaving the last one (or the end of the run).
    """
    import mujoco

    t = columns["t"]
    qpos = columns["qpos"]
    x = columns["pose"][:, 0]
    beyond = x - 0.41 > obstacles[-1][0] + 0.2
    last = int(np.argmax(beyond)) if beyond.any() else len(t) - 1
    first = min(int(np.argmax(x + 0.41 > obstacles[0][0] - 0.3)), last)
    shots = np.linspace(first, last, n_shots).round().astype(int)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = 1.5, -6.0, 90.0
    renderer = mujoco.Renderer(physics.model, height=240, width=320)
    images = []
    try:
        for i in shots:
            physics.data.qpos[:] = qpos[i]
            mujoco.mj_forward(physics.model, physics.data)
            cam.lookat[:] = (qpos[i][0], 0.0, 0.2)
            renderer.update_scene(physics.data, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    cols = n_shots // 2
    fig = plt.figure(figsize=(3.2 * cols, 8.4))
    grid = fig.add_gridspec(3, cols, height_ratios=[1, 1, 1.1])
    for k, (i, img) in enumerate(zip(shots, images, strict=True)):
        ax = fig.add_subplot(grid[k // cols, k % cols])
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(f"t = {t[i]:.1f} s", fontsize=9)
    ax = fig.add_subplot(grid[2, :])
    ax.plot(t, columns["pose"][:, 0], label="x [m]")
    ax.plot(t, np.degrees(columns["roll"]) / 10, label="roll [10 deg]")
    ax.plot(t, np.degrees(columns["pitch"]) / 10, label="pitch [10 deg]")
    for k, (ox, h) in enumerate(obstacles, start=1):
        ax.axhline(ox, color="0.6", lw=0.6, ls=":")
        ax.text(t[0], ox, f"obstacle {k} ({100 * h:.0f} cm)", fontsize=7, va="bottom")
    ax.set(xlabel="t [s]", title="climb (Fig. 4.25): body x, roll and pitch")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
