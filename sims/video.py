"""Offscreen video of a run: MuJoCo's renderer, frames written as an animated GIF with Pillow.

Pillow comes with matplotlib, so no extra dependency is needed; on a machine without a
display set ``MUJOCO_GL=egl`` (or ``osmesa``) before importing mujoco.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
from PIL import Image

from sims.scenario import Physics

FPS = 10
"""Frames per second of simulated time (a GIF stays small at this rate)."""

WIDTH, HEIGHT = 480, 320


class VideoRecorder:
    """Captures frames from a camera tracking the root body, every ``1 / FPS`` s.

    Args:
        physics: the plant to render.
        control_period: the runner's tick [s]; a frame is taken every
            ``round(1 / (FPS * control_period))`` ticks.
    """

    def __init__(self, physics: Physics, control_period: float) -> None:
        self._renderer = mujoco.Renderer(physics.model, height=HEIGHT, width=WIDTH)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.trackbodyid = 1
        self._camera.distance = 3.0
        self._camera.elevation = -30.0
        self._camera.azimuth = 135.0
        self._every = max(1, round(1.0 / (FPS * control_period)))
        self._tick = 0
        self._frames: list[Image.Image] = []

    def capture(self, physics: Physics) -> None:
        """Render the current state if this tick is a frame tick."""
        if self._tick % self._every == 0:
            self._renderer.update_scene(physics.data, camera=self._camera)
            rgb = self._renderer.render()
            self._frames.append(Image.fromarray(rgb).quantize(colors=128))
        self._tick += 1

    def save(self, path: Path) -> Path:
        """Write the frames as a looping GIF at ``FPS``."""
        first, *rest = self._frames
        first.save(
            path, save_all=True, append_images=rest, duration=int(1000 / FPS), loop=0
        )
        return path

    def close(self) -> None:
        """Free the renderer's GL context."""
        self._renderer.close()
