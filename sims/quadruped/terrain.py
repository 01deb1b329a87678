"""The ground of the quadruped scenarios: the flat floor, or a seeded field of steps.

000_98b9b23efc42d050.txt claims statically stable walking on irregular terrain without
giving the terrain; here it is a MuJoCo heightfield of square blocks of random height
(``0 .. step_height``, on a grid of ``block`` metres), with a flat patch around the start
so that the robot stands on level ground before it walks off. The block edges are
ramps one grid spacing wide (MuJoCo interpolates the heightfield linearly).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from workbench.errors import ScenarioError

KINDS = ("flat", "rough")
"""The valid terrain kinds."""


@dataclass(frozen=True)
class Terrain:
    """A ground for the quadruped.

    Attributes:
        kind: ``"flat"`` (the robots' floor) or ``"rough"`` (the field of steps).
        step_height: largest block height [m] (rough).
        block: block side [m] (rough).
        half_size: half the side of the square field [m] (rough).
        spacing: grid spacing of the heightfield [m] (rough).
        flat_radius: radius of the level patch around the origin [m] (rough).
    """

    kind: str = "flat"
    step_height: float = 0.02
    block: float = 0.12
    half_size: float = 3.0
    spacing: float = 0.02
    flat_radius: float = 0.45

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            valid = ", ".join(KINDS)
            raise ScenarioError(f"unknown terrain {self.kind!r}; valid terrains: {valid}")
        if not (self.step_height >= 0 and self.block > 0 and self.spacing > 0):
            raise ScenarioError("terrain step_height must be >= 0, block and spacing > 0")

    @property
    def cells(self) -> int:
        """Grid points per side of the heightfield."""
        return int(round(2.0 * self.half_size / self.spacing)) + 1

    def heights(self, random_state: np.random.Generator) -> np.ndarray:
        """Heights [m] on the grid (row = y, column = x), drawn from ``random_state``."""
        n = self.cells
        axis = np.linspace(-self.half_size, self.half_size, n)
        idx = np.floor((axis + self.half_size) / self.block).astype(int)
        nb = int(idx.max()) + 1
        blocks = random_state.uniform(0.0, self.step_height, size=(nb, nb))
        h = blocks[idx[:, None], idx[None, :]]
        h[np.hypot(axis[None, :], axis[:, None]) < self.flat_radius] = 0.0
        return h

    def add_to(self, spec: mujoco.MjSpec, random_state: np.random.Generator) -> None:
        """Replace the floor of ``spec`` by the heightfield (nothing for flat ground)."""
        if self.kind == "flat" or self.step_height == 0.0:
            return
        h = self.heights(random_state)
        top = float(h.max())
        spec.delete(spec.geom("floor"))
        spec.add_hfield(
            name="steps",
            size=[self.half_size, self.half_size, top, 0.1],
            nrow=self.cells,
            ncol=self.cells,
            userdata=(h / top).ravel().tolist(),
        )
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="steps",
            rgba=[0.55, 0.5, 0.45, 1.0],
        )
