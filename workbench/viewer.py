"""``workbench run SCENARIO --viewer``: a closed-loop run shown in MuJoCo's interactive viewer.

The run is the runner's own loop (:func:`sims.run_scenario`); after each tick the
viewer is synchronised and the loop waits for the wall clock, so the robot moves in
real time. Closing the window ends the run. For the legged-wheeled robot (``lwr-*``
wheeled scenarios) the run's controller is :class:`KeyboardDrive`, the manual mode of
section 4.4.2.3 of 002_af88d1007f7aae78.txt: the thesis's drive and low level with the
body velocity from the keys instead of the path tracker: the up and down arrows set
``v``, the left and right arrows ``v_n``; ``omega`` is on Page Up / Page Down, because the
thesis's Tab and Backspace hide the viewer's panel and reset its simulation. End stops.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from sims.api import scenario_class
from sims.controller import Controller, Observation
from sims.lwr.controllers import MotionControl
from sims.lwr.plant import PlanarPose
from sims.lwr.scenarios import LwrWheeled
from sims.lwr.tracking import BodyVelocity, TrackerOutput
from sims.runner import RunResult, run_scenario
from sims.scenario import Physics
from solvers.factory import BackendFactory
from workbench.errors import WorkbenchError

KEY_UP, KEY_DOWN, KEY_LEFT, KEY_RIGHT = 265, 264, 263, 262
KEY_PAGE_UP, KEY_PAGE_DOWN, KEY_END = 266, 267, 269
"""GLFW key codes, as MuJoCo's viewer passes them to ``key_callback``."""

STEPS = {
    KEY_UP: (0.05, 0.0, 0.0), KEY_DOWN: (-0.05, 0.0, 0.0),
    KEY_LEFT: (0.0, 0.05, 0.0), KEY_RIGHT: (0.0, -0.05, 0.0),
    KEY_PAGE_UP: (0.0, 0.0, 0.1), KEY_PAGE_DOWN: (0.0, 0.0, -0.1),
}
"""Key -> change of (v [m/s], v_n [m/s], omega [rad/s]) per press."""

LIMITS = np.array([0.5, 0.5, 1.0])
"""Largest |v| [m/s], |v_n| [m/s], |omega| [rad/s] the keyboard can set."""


def display_available() -> bool:
    """True where an X11 or Wayland display exists (``DISPLAY`` or ``WAYLAND_DISPLAY``)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class KeyboardDrive(MotionControl):
    """The manual mode: arrow and page keys step the body velocity, End stops.

    A :class:`~sims.lwr.controllers.MotionControl` (the wheeled drive and the low level,
    every 40 ms and 10 ms) whose body velocity is the keys', not the path tracker's.
    """

    name = "keyboard"

    def __init__(self) -> None:
        super().__init__()
        self.velocity = np.zeros(3)

    def key(self, keycode: int) -> None:
        """The viewer's ``key_callback``."""
        if keycode == KEY_END:
            self.velocity[:] = 0.0
        elif keycode in STEPS:
            self.velocity = np.clip(self.velocity + STEPS[keycode], -LIMITS, LIMITS)

    def motion(self, obs: Observation, pose: PlanarPose, out: TrackerOutput) -> BodyVelocity:
        """The keyboard's velocity, not the tracker's."""
        v, v_n, omega = self.velocity
        return BodyVelocity(float(v), float(v_n), float(omega))


class ViewerSession:
    """The runner's ``on_tick``: opens the passive viewer on the first tick, then syncs it.

    Args:
        keyboard: the manual drive whose ``key`` receives the viewer's key presses, or None.
    """

    def __init__(self, keyboard: KeyboardDrive | None = None) -> None:
        self.keyboard = keyboard
        self.handle: Any = None
        self._threads: list[threading.Thread] = []
        self.t0 = 0.0

    def __call__(self, physics: Physics) -> bool:
        if self.handle is None:
            import mujoco.viewer

            callback = self.keyboard.key if self.keyboard is not None else None
            before = set(threading.enumerate())
            self.handle = mujoco.viewer.launch_passive(physics.model, physics.data,
                                                       key_callback=callback)
            self._threads = [t for t in threading.enumerate() if t not in before]
            self.t0 = time.perf_counter() - physics.data.time
        if not self.handle.is_running():
            return False
        self.handle.sync()
        ahead = self.t0 + physics.data.time - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
        return True

    def close(self) -> None:
        """Close the window and join the viewer's render thread (up to 5 s).

        ``launch_passive`` runs it as a daemon thread it does not expose; left running into
        interpreter shutdown it raced glfw.terminate and segfaulted the process after a
        finished run (exit 139 on about half the runs under Xvfb).
        """
        if self.handle is not None:
            self.handle.close()
            for t in self._threads:
                t.join(timeout=5.0)


def view(
    scenario: str,
    controller: str | Controller | None = None,
    backend: str = "daqp",
    settings: Any = "mid",
    duration: float | None = None,
    seed: int = 0,
    out: Path | str | None = None,
    plot: bool = False,
    video: bool | str = False,
    progress: bool = False,
    log_format: str = "parquet",
    backends: BackendFactory | None = None,
    **options: Any,
) -> RunResult:
    """Run a scenario in closed loop in MuJoCo's viewer (arguments as :func:`sims.run`).

    A wheeled lwr scenario runs :class:`KeyboardDrive` unless ``controller`` is the user's
    own (a :class:`~sims.controller.Controller` or ``path/to/file.py:ClassName``).

    Raises:
        WorkbenchError: no display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set).
        ScenarioError, SolverNotFound: as :func:`sims.run`.
    """
    if not display_available():
        raise WorkbenchError(
            "--viewer needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "run without --viewer (add --video for a GIF)"
        )
    cls = scenario_class(scenario)
    users = isinstance(controller, Controller) or (isinstance(controller, str)
                                                   and ":" in controller)
    keyboard = KeyboardDrive() if issubclass(cls, LwrWheeled) and not users else None
    chosen: str | Controller | None = controller if keyboard is None else keyboard
    sc = cls(controller=chosen, backend=backend, settings=settings, duration=duration,
             **options)
    session = ViewerSession(keyboard)
    try:
        return run_scenario(sc, seed=seed, out=out, plot=plot, video=video, progress=progress,
                            on_tick=session, log_format=log_format, backends=backends)
    finally:
        session.close()
