"""Offscreen video of a run: MuJoCo's renderer, a camera tracking the robot, MP4 (H.264) or GIF.

The camera is MuJoCo's tracking camera on the robot's root body (the heaviest child of
the world), at a distance scaled to the robot's size; flat floors get a checker pattern
(dark tiles drawn into the scene, so the plant's model is not touched) that shows the
robot's motion; the scenario, controller, backend and simulated time are burnt into the
top-left corner. MP4 frames are streamed to the H.264 encoder that imageio-ffmpeg ships
(no system ffmpeg needed), so a long run does not hold its frames in memory. Frames are
taken on the simulated clock (a frame every ``1 / fps`` s), so the video plays in real
time whatever the control period. Without a display set ``MUJOCO_GL=egl`` (or
``osmesa``) before importing mujoco.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sims.scenario import Physics, Scenario
from workbench.errors import ScenarioError

FORMATS = ("mp4", "gif")
WIDTH, HEIGHT, FPS = 1280, 720, 30
"""The MP4's size [px] and rate [frames per simulated second]."""
GIF_WIDTH, GIF_HEIGHT, GIF_FPS = 640, 360, 15
"""A GIF's (its frames are kept in memory until saved)."""
TILES = 14
"""Checker tiles drawn on each side of the robot."""


def root_body(model: mujoco.MjModel) -> int:
    """The robot's root: the child of the world body with the largest subtree mass."""
    children = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    if not children:
        raise ScenarioError("video: the model has no body to track")
    return max(children, key=lambda b: float(model.body_subtreemass[b]))


def robot_size(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> float:
    """Radius [m] of the robot's geoms around the root body (its visible size)."""
    sub = [b for b in range(model.nbody) if _in_subtree(model, b, body)]
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in sub]
    if not geoms:
        return 0.5
    d = np.linalg.norm(data.geom_xpos[geoms] - data.xpos[body], axis=1) + model.geom_rbound[geoms]
    return float(np.max(d))


def _in_subtree(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(model.body_parentid[b])
    return False


class VideoRecorder:
    """Renders a run from a camera tracking the robot, frames on the simulated clock.

    Args:
        physics: the plant to render.
        control_period: the runner's tick [s] (unused beyond checking it is positive).
        scenario: the run's scenario (name, controller, backend for the caption).
        fmt: ``mp4`` (or True) or ``gif``.

    Raises:
        ScenarioError: an unknown format.
    """

    def __init__(self, physics: Physics, control_period: float, scenario: Scenario,
                 fmt: bool | str = "mp4") -> None:
        fmt = "mp4" if fmt is True else fmt
        if fmt not in FORMATS or control_period <= 0:
            raise ScenarioError(f"unknown video format {fmt!r}; valid: {', '.join(FORMATS)}")
        self.fmt = str(fmt)
        self.fps = FPS if fmt == "mp4" else GIF_FPS
        width, height = (WIDTH, HEIGHT) if fmt == "mp4" else (GIF_WIDTH, GIF_HEIGHT)
        model = physics.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._renderer = mujoco.Renderer(model, height=height, width=width, max_geom=20000)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self._renderer.scene.flags[flag] = 0  # 3x faster in software GL (EGL without GPU)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.trackbodyid = root_body(model)
        self._camera.elevation = -25.0
        self._camera.azimuth = 135.0
        self._caption = f"{scenario.name}  {scenario.controller} / {scenario.backend}"
        self._font = ImageFont.load_default(size=max(14, height // 28))
        self._floors = [g for g in range(model.ngeom)
                        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
        self._tile = 0.0
        self._next = 0.0
        self._frames: list[Image.Image] = []
        self._tmp = Path(tempfile.mkdtemp(prefix="workbench-video-"))
        self._writer: Any = None
        if fmt == "mp4":
            import imageio_ffmpeg

            self._writer = imageio_ffmpeg.write_frames(
                str(self._tmp / "video.mp4"), (width, height), fps=self.fps, codec="libx264",
                pix_fmt_out="yuv420p", quality=7, macro_block_size=8,
                output_params=["-preset", "veryfast"],
            )
            self._writer.send(None)
        self.frames = 0

    def capture(self, physics: Physics) -> None:
        """Render the plant every ``1 / fps`` s of simulated time (repeated for a longer tick)."""
        t = float(physics.data.time)
        if t + 1e-9 < self._next:
            return
        if not self._tile:  # the first frame: size the camera and the tiles to the robot
            size = robot_size(physics.model, physics.data, self._camera.trackbodyid)
            self._camera.distance = max(1.0, 3.5 * size)
            self._tile = 0.25 if size < 0.5 else 0.5
        self._renderer.update_scene(physics.data, camera=self._camera)
        self._checker(physics)
        image = Image.fromarray(self._renderer.render())
        self._stamp(image, t)
        while self._next <= t + 1e-9:
            self._emit(image)
            self._next += 1.0 / self.fps

    def _checker(self, physics: Physics) -> None:
        """Dark tiles 1 mm above each flat floor, around the tracked body (a checker board)."""
        scene = self._renderer.scene
        centre = physics.data.subtree_com[self._camera.trackbodyid]
        a = self._tile
        rgba = np.array([0.45, 0.47, 0.5, 1.0], dtype=np.float32)
        for g in self._floors:
            rot = physics.data.geom_xmat[g].reshape(3, 3)
            origin = physics.data.geom_xpos[g]
            local = rot.T @ (centre - origin)
            i0, j0 = int(np.floor(local[0] / a)), int(np.floor(local[1] / a))
            for i in range(i0 - TILES, i0 + TILES):
                for j in range(j0 - TILES, j0 + TILES):
                    if (i + j) % 2 or scene.ngeom >= scene.maxgeom:
                        continue
                    pos = origin + rot @ np.array([(i + 0.5) * a, (j + 0.5) * a, 0.001])
                    mujoco.mjv_initGeom(
                        scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                        np.array([a / 2, a / 2, 0.0005]), pos, rot.flatten(), rgba,
                    )
                    scene.ngeom += 1

    def _stamp(self, image: Image.Image, t: float) -> None:
        """Scenario, controller / backend and simulated time in the top-left corner."""
        draw = ImageDraw.Draw(image, "RGBA")
        text = f"{self._caption}\nt = {t:6.2f} s"
        box = draw.multiline_textbbox((12, 10), text, font=self._font, spacing=4)
        draw.rectangle((box[0] - 8, box[1] - 6, box[2] + 8, box[3] + 6), fill=(0, 0, 0, 150))
        draw.multiline_text((12, 10), text, font=self._font, fill=(255, 255, 255), spacing=4)

    def _emit(self, image: Image.Image) -> None:
        if self._writer is not None:
            self._writer.send(np.ascontiguousarray(np.asarray(image)))
        else:
            self._frames.append(image.quantize(colors=128))
        self.frames += 1

    def save(self, folder: Path) -> Path:
        """Finish the video and write it as ``folder/video.mp4`` or ``folder/video.gif``."""
        path = folder / f"video.{self.fmt}"
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            shutil.move(self._tmp / "video.mp4", path)
        else:
            first, *rest = self._frames
            first.save(path, save_all=True, append_images=rest,
                       duration=round(1000 / self.fps), loop=0)
        return path

    def close(self) -> None:
        """Free the renderer's GL context, the encoder and the temporary folder."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self._renderer.close()
        shutil.rmtree(self._tmp, ignore_errors=True)
