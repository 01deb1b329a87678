"""Body-pose and foot plans of the quadruped: pose sinusoids while standing, and the crawl.

The crawl is the statically stable, one-leg-at-a-time, omnidirectional free gait that
000_98b9b23efc42d050.txt (section 1) claims on irregular terrain. Each quarter cycle has
two phases:

1. shift (four feet down): the trunk moves so that the centre of mass goes to the point
   of the support triangle of the next three stance feet, shrunk by ``margin``, closest to
   the centroid of the four feet (min-jerk interpolation), and turns to the next heading;
2. swing (three feet down): the next leg of the sequence (hind-right, front-right,
   hind-left, front-left) moves to its foothold, the nominal foot offset around the
   progress pose half a cycle ahead (min-jerk in x-y, a bump of ``swing_height`` above
   the higher of lift-off and touch-down in z); the trunk holds.

The progress pose advances by ``velocity * cycle_time`` per cycle (body frame
``(vx, vy, yaw rate)``), so a velocity gives forward, sideways or turning walks.
Footholds are placed on the ground height given by a height map (the terrain), the foot
frame ``foot_z`` above it.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from workbench.compiled import entry_point
from workbench.errors import ScenarioError

SEQUENCE = (3, 1, 2, 0)
"""Swing order as contact indices (FL, FR, HL, HR = 0..3): HR, FR, HL, FL (lateral sequence)."""


_NEW = tuple.__new__  # (a named tuple of all its fields without its constructor's call)


class BodyFootReference(NamedTuple):
    """The plan at one instant (world frame).

    Attributes:
        base_pos: trunk position (3,) [m].
        base_vel: its velocity (3,) [m/s].
        rpy: trunk roll, pitch, yaw (Z-Y-X Euler angles, 000 section 2.1) (3,) [rad].
        rpy_rate: their rates (3,) [rad/s].
        feet: foot positions (4, 3) [m].
        feet_vel: (4, 3) [m/s].
        feet_acc: (4, 3) [m/s^2].
        stance: (4,) True for a foot on the ground.
    """

    base_pos: np.ndarray
    base_vel: np.ndarray
    rpy: np.ndarray
    rpy_rate: np.ndarray
    feet: np.ndarray
    feet_vel: np.ndarray
    feet_acc: np.ndarray
    stance: np.ndarray


def min_jerk(tau: float) -> tuple[float, float, float]:
    """``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its first two derivatives in ``tau``."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


def bump(tau: float) -> tuple[float, float, float]:
    """``b = 64 tau^3 (1 - tau)^3`` (1 at mid-swing, flat at both ends) and two derivatives."""
    tau = min(max(tau, 0.0), 1.0)
    u = 1.0 - tau
    b = 64.0 * tau**3 * u**3
    db = 192.0 * tau**2 * u**2 * (u - tau)
    ddb = 384.0 * tau * u * (u * u - 3.0 * tau * u + tau * tau)
    return b, db, ddb


def polygon_ccw(points: np.ndarray) -> np.ndarray:
    """The points (k, 2) of a convex polygon sorted counter-clockwise around their centroid."""
    c = points.mean(axis=0)
    order = np.argsort(np.arctan2(points[:, 1] - c[1], points[:, 0] - c[0]))
    return points[order]


def support_margin(point: np.ndarray, feet_xy: np.ndarray) -> float:
    """Signed distance [m] from ``point`` (2,) to the edges of the support polygon.

    Positive inside, negative outside; the polygon is the convex one through ``feet_xy``
    (k >= 3, each a vertex, as for three or four feet of a crawl). NaN for fewer than
    three feet. (Compiled: it runs twice per control tick on three or four points.)
    """
    pts = np.asarray(feet_xy, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 3:
        return float("nan")
    return float(_support_margin(float(point[0]), float(point[1]), pts))


@njit(cache=True)
def _support_margin(px: float, py: float, pts: np.ndarray) -> float:  # pragma: no cover
    """:func:`support_margin` of ``(px, py)`` in the polygon through ``pts`` (k >= 3, 2+)."""
    n = pts.shape[0]
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += pts[i, 0]
        cy += pts[i, 1]
    cx /= n
    cy /= n
    angle = np.empty(n)
    for i in range(n):
        angle[i] = math.atan2(pts[i, 1] - cy, pts[i, 0] - cx)
    order = np.argsort(angle, kind="mergesort")  # counter-clockwise (a stable sort)
    best = math.inf
    for k in range(n):
        i, j = order[k], order[(k + 1) % n]
        x0, y0 = pts[i, 0], pts[i, 1]
        ex, ey = pts[j, 0] - x0, pts[j, 1] - y0
        best = min(best, (ex * (py - y0) - ey * (px - x0)) / math.hypot(ex, ey))  # inward
    return best


class StanceMargins(NamedTuple):
    """The CoM's support margins of one tick (:func:`stance_margins`).

    Attributes:
        planned: the margin [m] in the triangle of the planned stance feet when three are
            planned (a swing), else NaN.
        loaded: the margin [m] in the polygon of the planned stance feet that carry load
            (NaN for fewer than three).
        n_loaded: how many planned stance feet carry load.
    """

    planned: float
    loaded: float
    n_loaded: int


def stance_margins(
    point: np.ndarray, feet_xy: np.ndarray, stance: np.ndarray, loaded: np.ndarray
) -> StanceMargins:
    """:func:`support_margin` of ``point`` (2,) over the planned stance feet (when three)
    and over those of them that are ``loaded``, in one compiled call (twice a tick).
    ``feet_xy`` (4, 2), or (4, 3) positions of which x and y are read."""
    return StanceMargins(*_stance_margins(float(point[0]), float(point[1]),
                                          np.asarray(feet_xy, dtype=np.float64),
                                          np.asarray(stance, dtype=np.bool_),
                                          np.asarray(loaded, dtype=np.bool_)))


@njit(cache=True)
def _stance_margins(
    px: float, py: float, feet_xy: np.ndarray, stance: np.ndarray, loaded: np.ndarray
) -> tuple[float, float, int]:  # pragma: no cover - numba
    down = stance & loaded
    n_down = int(np.count_nonzero(down))
    planned = math.nan
    if np.count_nonzero(stance) == 3:
        planned = _support_margin(px, py, feet_xy[stance])
    margin = _support_margin(px, py, feet_xy[down]) if n_down >= 3 else math.nan
    return planned, margin, n_down


def closest_in_shrunk_triangle(point: np.ndarray, tri: np.ndarray, margin: float) -> np.ndarray:
    """The point of the triangle ``tri`` (3, 2), shrunk inward by ``margin``, closest to ``point``.

    The inward offset of all edges by ``margin`` is the homothety about the incentre with
    ratio ``(r - margin) / r`` (``r`` the inradius).

    Raises:
        ScenarioError: the margin is not smaller than the inradius.
    """
    a = np.linalg.norm(tri[1] - tri[2])
    b = np.linalg.norm(tri[2] - tri[0])
    c = np.linalg.norm(tri[0] - tri[1])
    incentre = (a * tri[0] + b * tri[1] + c * tri[2]) / (a + b + c)
    area = 0.5 * abs(
        (tri[1, 0] - tri[0, 0]) * (tri[2, 1] - tri[0, 1])
        - (tri[2, 0] - tri[0, 0]) * (tri[1, 1] - tri[0, 1])
    )
    r = 2.0 * area / (a + b + c)
    if margin >= r:
        raise ScenarioError(
            f"stability margin {margin:.3f} m is not below the support triangle's inradius "
            f"{r:.3f} m; use a smaller margin or wider footholds"
        )
    shrunk = incentre + (tri - incentre) * (r - margin) / r
    if support_margin(point, shrunk) >= 0.0:
        return np.array(point, dtype=float)
    best, dist = shrunk[0], np.inf
    for i in range(3):
        p0, p1 = shrunk[i], shrunk[(i + 1) % 3]
        d = p1 - p0
        s = float(np.clip((point - p0) @ d / (d @ d), 0.0, 1.0))
        cand = p0 + s * d
        dc = float(np.linalg.norm(point - cand))
        if dc < dist:
            best, dist = cand, dc
    return best


def _rot2(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class PoseSinusoids:
    """Stand and track a body pose: height, roll, pitch and yaw sinusoids, feet fixed.

    Attributes:
        base0: trunk position at rest (3,) [m].
        feet0: foot positions (4, 3) [m].
        amplitude: (height [m], roll, pitch, yaw [rad]).
        frequency: (height, roll, pitch, yaw) [Hz].
        start: time the motion starts [s] (a smooth ramp of the amplitude over 0.5 s).
    """

    base0: np.ndarray
    feet0: np.ndarray
    amplitude: tuple[float, float, float, float] = (0.02, 0.08, 0.08, 0.1)
    frequency: tuple[float, float, float, float] = (0.5, 0.7, 0.6, 0.4)
    start: float = 0.2

    def __call__(self, t: float) -> BodyFootReference:
        """The reference at ``t`` [s]."""
        tt = max(t - self.start, 0.0)
        ramp, dramp, _ = min_jerk(tt / 0.5)
        w = 2.0 * np.pi * np.asarray(self.frequency)
        a = np.asarray(self.amplitude)
        val = ramp * a * np.sin(w * tt)
        rate = a * (dramp / 0.5 * np.sin(w * tt) + ramp * w * np.cos(w * tt))
        zeros = np.zeros((4, 3))
        return BodyFootReference(
            self.base0 + np.array([0.0, 0.0, val[0]]), np.array([0.0, 0.0, rate[0]]),
            val[1:].copy(), rate[1:].copy(), self.feet0, zeros, zeros, np.ones(4, dtype=bool),
        )


class _Phase(NamedTuple):
    t0: float
    t1: float
    leg: int  # -1 for a shift phase
    base0: np.ndarray  # (x, y, z, yaw)
    base1: np.ndarray
    feet: np.ndarray  # footholds at the start of the phase (4, 3)
    foot1: np.ndarray  # touch-down point of the swing leg (3,)
    height: float  # swing bump height [m]


class CrawlGait:
    """The crawl plan (see the module docstring).

    Args:
        base0: trunk position at rest (3,) [m] (heading 0).
        feet0: foot positions at rest (4, 3) [m].
        com_offset: centre of mass minus trunk position in the trunk frame, x-y (2,) [m].
        velocity: ``(vx, vy, yaw rate)`` in the body frame [m/s, m/s, rad/s].
        cycles: number of gait cycles (four steps each).
        shift_time: duration of a shift phase [s].
        swing_time: duration of a swing phase [s].
        swing_height: foot clearance [m].
        margin: stability margin of the CoM target inside the support triangle [m].
        height_map: ground height [m] at a world ``(x, y)``.
        start: time the first shift starts [s].

    Raises:
        ScenarioError: non-positive durations or a margin the triangles cannot hold.
    """

    def __init__(
        self,
        base0: np.ndarray,
        feet0: np.ndarray,
        com_offset: np.ndarray,
        velocity: tuple[float, float, float],
        cycles: int,
        shift_time: float = 0.3,
        swing_time: float = 0.3,
        swing_height: float = 0.04,
        margin: float = 0.03,
        height_map: Callable[[float, float], float] = lambda x, y: 0.0,
        start: float = 0.3,
    ) -> None:
        if shift_time <= 0 or swing_time <= 0 or cycles < 1:
            raise ScenarioError("shift_time and swing_time must be > 0 and cycles >= 1")
        self.feet0 = np.array(feet0, dtype=float)
        self.base0 = np.array(base0, dtype=float)
        self.com_offset = np.asarray(com_offset, dtype=float)
        self.offsets = self.feet0[:, :2] - self.base0[:2]
        self.foot_z = float(self.feet0[:, 2].mean() - height_map(*self.base0[:2]))
        self.height = float(self.base0[2] - self.feet0[:, 2].mean())
        self.margin = margin
        self.swing_height = swing_height
        self.height_map = height_map
        step = np.asarray(velocity, dtype=float) * (shift_time + swing_time)  # per quarter
        # progress poses P(j), j quarter cycles
        n_phase = 4 * cycles
        poses = [np.array([self.base0[0], self.base0[1], 0.0])]
        for _ in range(n_phase + 2):
            x, y, yaw = poses[-1]
            mid = yaw + 0.5 * step[2]
            dxy = _rot2(mid) @ step[:2]
            poses.append(np.array([x + dxy[0], y + dxy[1], yaw + step[2]]))
        self.poses = poses
        self.phases: list[_Phase] = []
        feet = self.feet0.copy()
        base = np.array([*self.base0, 0.0])
        t = start
        for k in range(n_phase):
            leg = SEQUENCE[k % 4]
            yaw = poses[k + 1][2]
            target = self._shift_target(feet, [i for i in range(4) if i != leg], yaw)
            self.phases.append(_Phase(t, t + shift_time, -1, base, target, feet.copy(),
                                      feet[leg].copy(), 0.0))
            t += shift_time
            base = target
            p = poses[k + 2]
            xy = p[:2] + _rot2(p[2]) @ self.offsets[leg]
            foot1 = np.array([xy[0], xy[1], height_map(*xy) + self.foot_z])
            h = swing_height + max(0.0, foot1[2] - feet[leg, 2])
            self.phases.append(_Phase(t, t + swing_time, leg, base, base, feet.copy(), foot1, h))
            t += swing_time
            feet[leg] = foot1
        final = self._shift_target(feet, [0, 1, 2, 3], poses[n_phase][2])
        self.phases.append(_Phase(t, t + shift_time, -1, base, final, feet.copy(),
                                  feet[0].copy(), 0.0))
        self.end_time = t + shift_time
        self._starts = [ph.t0 for ph in self.phases]
        self._tabulate()
        # the kernel's entry point (the table's arrays keep their types when re-planned)
        self._reference = entry_point(_crawl_reference, 0.0, *self._table, 2.0, 3.0,
                                      np.empty(48), np.empty(4, dtype=np.bool_))
        self.distance = float(np.linalg.norm(final[:2] - self.phases[0].base0[:2]))

    def phase_index(self, t: float) -> int:
        """Index of the phase under way at ``t`` [s] (-1 before the first)."""
        return bisect.bisect_right(self._starts, t) - 1

    def anchor(self, k: int, feet: np.ndarray) -> None:
        """Re-plan the shift phase ``k`` and the swing after it around the measured feet.

        Call it as the shift starts (its start pose is kept, so the reference stays
        continuous): the footholds become ``feet`` (4, 3) [m], where the feet are rather
        than where the plan put them, the CoM target is recomputed in the triangle of
        the measured stance feet, the swing keeps its planned touch-down point, and the
        next shift starts from the new target. Without this a foot that landed short or
        slid leaves the CoM target in the planned triangle, not the real one, and the
        stance feet's references pull against the ground.

        Raises:
            ScenarioError: ``k`` is not a shift phase.
        """
        ph = self.phases[k]
        if ph.leg >= 0:
            raise ScenarioError(f"phase {k} is a swing phase; anchor a shift phase")
        feet = np.array(feet, dtype=float)
        nxt = self.phases[k + 1] if k + 1 < len(self.phases) else None
        leg = -1 if nxt is None else nxt.leg
        target = self._shift_target(feet, [i for i in range(4) if i != leg], float(ph.base1[3]))
        self.phases[k] = ph._replace(base1=target, feet=feet.copy())
        if nxt is not None:
            h = self.swing_height + max(0.0, float(nxt.foot1[2] - feet[leg, 2]))
            self.phases[k + 1] = nxt._replace(base0=target, base1=target, feet=feet.copy(),
                                              height=h)
            if k + 2 < len(self.phases):
                after = self.phases[k + 2]
                landed = feet.copy()
                landed[leg] = nxt.foot1
                self.phases[k + 2] = after._replace(base0=target, feet=landed)
        self._tabulate()

    def _tabulate(self) -> None:
        """The phases as arrays, for :func:`_crawl_reference` (after every change of them)."""
        phases = self.phases
        self._table = _PhaseTable(
            np.array([ph.t0 for ph in phases]), np.array([ph.t1 for ph in phases]),
            np.array([ph.leg for ph in phases], dtype=np.int64),
            np.array([ph.base0 for ph in phases], dtype=float),
            np.array([ph.base1 for ph in phases], dtype=float),
            np.array([ph.feet for ph in phases], dtype=float),
            np.array([ph.foot1 for ph in phases], dtype=float),
            np.array([ph.height for ph in phases], dtype=float),
        )

    def _shift_target(self, feet: np.ndarray, stance: list[int], yaw: float) -> np.ndarray:
        """Trunk (x, y, z, yaw) putting the CoM in the stance triangle (or quad), with margin."""
        centroid = feet[:, :2].mean(axis=0)
        com = (
            closest_in_shrunk_triangle(centroid, feet[stance, :2], self.margin)
            if len(stance) == 3
            else centroid
        )
        xy = com - _rot2(yaw) @ self.com_offset
        ground = float(np.mean([feet[i, 2] for i in range(4)])) - self.foot_z
        return np.array([xy[0], xy[1], ground + self.foot_z + self.height, yaw])

    def __call__(self, t: float) -> BodyFootReference:
        """The reference at ``t`` [s] (holds the first pose before the start, the last after).

        One compiled call (:func:`_crawl_reference`) fills one new buffer; the reference's
        arrays are views of it.
        """
        buf = np.empty(48)
        stance = np.empty(4, dtype=np.bool_)
        self._reference(float(t), *self._table, 2.0, 3.0, buf, stance)  # (flat: _PhaseTable)
        feet = buf[12:].reshape(3, 4, 3)  # (positions, velocities, accelerations)
        return _NEW(BodyFootReference, (buf[0:3], buf[3:6], buf[6:9], buf[9:12], feet[0],
                                        feet[1], feet[2], stance))


class _PhaseTable(NamedTuple):
    """The crawl's phases (:class:`_Phase`) as arrays over the phases (passed to numba as
    separate arrays: its dispatcher types a named tuple's fields in Python, microseconds)."""

    t0: np.ndarray
    t1: np.ndarray
    leg: np.ndarray
    base0: np.ndarray
    base1: np.ndarray
    feet: np.ndarray
    foot1: np.ndarray
    height: np.ndarray


@njit(cache=True)
def _min_jerk(
    tau: float, two: float, three: float
) -> tuple[float, float, float]:  # pragma: no cover - numba
    """:func:`min_jerk` (``x ** n`` as ``pow(x, n)`` on an exponent numba cannot fold, so the
    same libm call as Python's)."""
    tau = min(max(tau, 0.0), 1.0)
    s = math.pow(tau, three) * (10.0 - 15.0 * tau + 6.0 * math.pow(tau, two))
    ds = 30.0 * math.pow(tau, two) * math.pow(1.0 - tau, two)
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@njit(cache=True)
def _bump(
    tau: float, two: float, three: float
) -> tuple[float, float, float]:  # pragma: no cover - numba
    """:func:`bump`, powers as in :func:`_min_jerk`."""
    tau = min(max(tau, 0.0), 1.0)
    u = 1.0 - tau
    b = 64.0 * math.pow(tau, three) * math.pow(u, three)
    db = 192.0 * math.pow(tau, two) * math.pow(u, two) * (u - tau)
    ddb = 384.0 * tau * u * (u * u - 3.0 * tau * u + tau * tau)
    return b, db, ddb


@njit(cache=True)
def _crawl_reference(
    t: float, t0s: np.ndarray, t1s: np.ndarray, legs: np.ndarray, base0: np.ndarray,
    base1: np.ndarray, feet_of: np.ndarray, foot1: np.ndarray, height: np.ndarray,
    two: float, three: float, buf: np.ndarray, stance: np.ndarray,
) -> None:  # pragma: no cover - numba
    """The crawl's reference at ``t`` into ``buf`` (base position, velocity, rpy, rpy rate,
    then feet, their velocities and accelerations, (4, 3) each, row-major) and ``stance``;
    the phases are the fields of :class:`_PhaseTable`.

    The operations, in their order, of the plain-float code it replaced; ``two``, ``three``
    the exponents 2.0 and 3.0 (see :func:`_min_jerk`).
    """
    k = int(np.searchsorted(t0s, t, side="right")) - 1
    buf[:] = 0.0
    stance[:] = True
    leg, tau, j = -1, 0.0, max(k, 0)
    if k < 0:
        for i in range(3):
            buf[i] = base0[0, i]
        buf[8] = base0[0, 3]
    else:
        t0, t1 = t0s[k], t1s[k]
        dur = t1 - t0
        tau = (t - t0) / dur
        s, ds, _ = _min_jerk(tau, two, three)
        for i in range(4):
            p, q = base0[k, i], base1[k, i]
            base, dbase = p + s * (q - p), ds / dur * (q - p)
            if i < 3:
                buf[i], buf[3 + i] = base, dbase
            else:
                buf[8], buf[11] = base, dbase
        if t < t1:
            leg = legs[k]
    feet = feet_of[j]
    for a in range(4):
        for i in range(3):
            buf[12 + 3 * a + i] = feet[a, i]
    if leg >= 0:
        dur = t1s[k] - t0s[k]
        s, ds, dds = _min_jerk(tau, two, three)
        b, db, ddb = _bump(tau, two, three)
        h, kv, ka = height[k], ds / dur, dds / math.pow(dur, two)
        d0 = foot1[k, 0] - feet[leg, 0]
        d1 = foot1[k, 1] - feet[leg, 1]
        d2 = foot1[k, 2] - feet[leg, 2]
        f, v, a = 12 + 3 * leg, 24 + 3 * leg, 36 + 3 * leg
        buf[f], buf[f + 1] = feet[leg, 0] + s * d0, feet[leg, 1] + s * d1
        buf[f + 2] = feet[leg, 2] + s * d2 + h * b
        buf[v], buf[v + 1], buf[v + 2] = kv * d0, kv * d1, kv * d2 + h * db / dur
        buf[a], buf[a + 1] = ka * d0, ka * d1
        buf[a + 2] = ka * d2 + h * ddb / math.pow(dur, two)
        stance[leg] = False
