"""The inpatient unit of 002_af88d1007f7aae78.txt, section 4.6.4.1: floor plan and path.

Table 4.14 gives the dimensions; the floor plan itself (Figs. 4.31, 4.32, 4.34) is only a
picture, so the layout below is reconstructed around the path of Table 4.15 with the
table's widths: walls 0.120 m thick and 2.700 m high; the department corridor 2.960 m wide
as a ring (west, south and east legs and a north leg along the department's entrance)
around a central block of service rooms; the department door (2 x 1.540 m) from the
hospital main corridor (2.150 m wide), with the recess (7.130 x 1.150 m) and the hospital
main door (2 x 1.110 m) on the far side of it; the reception (7.660 x 2.000 m) open to the
east leg of the corridor; two double bedrooms (7.300 x 4.200 m) off the west leg and the
quadruple bedroom (7.300 x 9.000 m) off the south leg. Not in the table, chosen here:
bedroom doors 1.110 m wide, beds 2.100 x 0.900 x 0.600 m, the reception desk.

The path (Table 4.15) starts at (2.635, 10.430) in the main corridor, enters the
department, goes round the ring anticlockwise as seen from above and ends at
(0.710, 4.555) in the east leg; the robot starts at (2.604, 10.444) heading -90 deg.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from sims.lwr.plant import world_geom
from sims.lwr.tracking import Curve, Line, Trajectory

WALL_THICKNESS = 0.120
"""Table 4.14 [m]."""
WALL_HEIGHT = 2.700
"""Table 4.14: ceiling height, the walls' height [m]."""
START = (2.604, 10.444, np.radians(-90.0))
"""The robot's start pose (x [m], y [m], heading [rad]), section 4.6.4.1."""

PATH_POINTS: tuple[tuple[str, tuple[float, float], tuple[float, float],
                         tuple[float, float] | None], ...] = (
    ("curve", (2.635, 10.430), (1.515, 8.780), (2.372, 9.210)),
    ("line", (1.515, 8.780), (-1.840, 9.138), None),
    ("curve", (-1.840, 9.138), (-3.500, 7.705), (-2.800, 8.476)),
    ("line", (-3.500, 7.705), (-3.500, 5.750), None),
    ("curve", (-3.500, 5.750), (-3.500, 0.750), (-2.760, 3.259)),
    ("curve", (-3.500, 0.750), (-3.500, -1.075), (-3.850, 0.405)),
    ("line", (-3.500, -1.075), (1.080, -1.075), None),
    ("curve", (1.080, -1.075), (1.600, 2.605), (2.480, 0.405)),
    ("line", (1.600, 2.605), (1.500, 5.455), None),
    ("curve", (1.500, 5.455), (3.860, 5.455), (2.380, 6.853)),
    ("line", (3.860, 5.455), (0.710, 4.555), None),
)
"""Table 4.15: type, start, end and intermediate point [m] of the 11 trajectories."""


def ward_path() -> list[Trajectory]:
    """The 11 trajectories of Table 4.15 with the gains of Tables 4.7 and 4.8."""
    out: list[Trajectory] = []
    for _kind, a, b, via in PATH_POINTS:
        out.append(Line(a, b) if via is None else Curve(a, b, via))
    return out


# -- the floor plan -----------------------------------------------------------------------
W_X, E_X = -4.90, 4.96
"""West and east outer walls of the department [m]."""
S_Y, N_Y = -2.60, 9.95
"""South outer wall and the department's north wall (on the main corridor) [m]."""
BLOCK = (-1.94, 0.36, 0.00, 6.99)
"""The central block (x0, y0, x1, y1) [m]: the corridor ring around it is 2.960 m wide."""
MAIN_N = N_Y + 2.15
"""North wall of the hospital main corridor (2.150 m wide) [m]."""


Segment = tuple[float, float, float, float]


def _wall(a: tuple[float, float], b: tuple[float, float],
          doors: Sequence[tuple[float, float]] = ()) -> list[Segment]:
    """A straight wall from ``a`` to ``b`` with door openings (centre along the wall, width)."""
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    length = float(np.hypot(*(b_ - a_)))
    u = (b_ - a_) / length
    cuts = sorted((c - w / 2, c + w / 2) for c, w in doors)
    pieces, s = [], 0.0
    for lo, hi in cuts:
        if lo > s:
            pieces.append((s, lo))
        s = hi
    if s < length:
        pieces.append((s, length))
    return [(*(a_ + s0 * u), *(a_ + s1 * u)) for s0, s1 in pieces]


def walls() -> np.ndarray:
    """Wall centre lines ``(x1, y1, x2, y2)`` [m], (n, 4)."""
    segs: list[Segment] = []
    dept_door = (2.55 - W_X, 2 * 1.540)  # centre along the wall from its west end, width
    segs += _wall((W_X, N_Y), (E_X, N_Y), [dept_door])
    segs += _wall((W_X, S_Y), (E_X, S_Y), [(-2.0 - W_X, 1.110)])  # quadruple bedroom door
    segs += _wall((W_X, S_Y), (W_X, N_Y), [(7.00 - S_Y, 1.110), (2.80 - S_Y, 1.110)])
    segs += _wall((E_X, S_Y), (E_X, N_Y))
    x0, y0, x1, y1 = BLOCK
    segs += [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    # hospital main corridor: west end, north wall with the recess and the main door
    rec0, rec1, door_c = -4.00, -4.00 + 7.130, 4.80
    segs += [(W_X, N_Y, W_X, MAIN_N)]
    segs += [(W_X, MAIN_N, rec0, MAIN_N), (rec0, MAIN_N, rec0, MAIN_N + 1.150),
             (rec0, MAIN_N + 1.150, rec1, MAIN_N + 1.150), (rec1, MAIN_N + 1.150, rec1, MAIN_N)]
    segs += _wall((rec1, MAIN_N), (E_X + 1.5, MAIN_N), [(door_c - rec1, 2 * 1.110)])
    # double bedrooms (7.300 x 4.200) west of the department, quadruple (7.300 x 9.000) south
    bw = W_X - 7.300
    segs += [(bw, 1.55, bw, 9.95), (bw, 9.95, W_X, 9.95), (bw, 5.75, W_X, 5.75),
             (bw, 1.55, W_X, 1.55)]
    qs = S_Y - 7.300
    segs += [(W_X, S_Y, W_X, qs), (W_X, qs, W_X + 9.0, qs), (W_X + 9.0, qs, W_X + 9.0, S_Y)]
    return np.array(segs)


class Box(NamedTuple):
    """A rectangular piece of furniture or obstacle on the floor.

    Attributes:
        name: geom name.
        x0, y0, x1, y1: footprint [m].
        height: [m].
    """

    name: str
    x0: float
    y0: float
    x1: float
    y1: float
    height: float

    def segments(self) -> np.ndarray:
        """The footprint's four edges ``(x1, y1, x2, y2)`` [m], (4, 4)."""
        a, b, c, d = (self.x0, self.y0), (self.x1, self.y0), (self.x1, self.y1), (self.x0, self.y1)
        return np.array([(*a, *b), (*b, *c), (*c, *d), (*d, *a)])


def furniture() -> list[Box]:
    """Beds in the bedrooms and the reception desk (not on the path)."""
    beds = []
    for i, yc in enumerate((8.6, 6.9, 4.4, 2.7)):  # two double bedrooms, head to the west wall
        beds.append(Box(f"bed{i}", W_X - 7.2, yc - 0.45, W_X - 5.1, yc + 0.45, 0.6))
    for i, xc in enumerate((-3.6, -1.2, 1.2, 3.3)):  # the quadruple bedroom, head to the south
        beds.append(Box(f"bed{4 + i}", xc - 0.45, S_Y - 7.2, xc + 0.45, S_Y - 5.1, 0.6))
    return [*beds, Box("reception_desk", 4.30, 1.00, 4.60, 5.00, 1.1)]


ROOMS = {
    "hospital main corridor": (-1.0, N_Y + 1.07),
    "recess": (-0.4, MAIN_N + 0.58),
    "double bedroom": (W_X - 3.6, 7.85),
    "double bedroom ": (W_X - 3.6, 3.65),
    "quadruple bedroom": (0.0, S_Y - 3.6),
    "service rooms": (-0.97, 3.7),
    "reception": (3.96, 3.0),
}
"""Room labels and where to print them [m]."""


def add_ward(spec: mujoco.MjSpec, extra: Sequence[Box] = ()) -> None:
    """Add the walls, the furniture and ``extra`` boxes to a spec as collision geometry."""
    wall_rgba = [0.85, 0.85, 0.8, 1.0]
    for i, (x1, y1, x2, y2) in enumerate(walls()):
        length = float(np.hypot(x2 - x1, y2 - y1)) + WALL_THICKNESS
        geom = world_geom(spec, spec.worldbody, f"wall{i}",
                          [length / 2, WALL_THICKNESS / 2, WALL_HEIGHT / 2],
                          [(x1 + x2) / 2, (y1 + y2) / 2, WALL_HEIGHT / 2], wall_rgba)
        angle = float(np.arctan2(y2 - y1, x2 - x1))
        geom.quat = [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]
    for box in (*furniture(), *extra):
        world_geom(spec, spec.worldbody, box.name,
                   [(box.x1 - box.x0) / 2, (box.y1 - box.y0) / 2, box.height / 2],
                   [(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2, box.height / 2],
                   [0.55, 0.7, 0.85, 1.0])
