"""The trot of a quadruped: contact schedule, Raibert footholds, swing trajectories.

Diagonal pairs alternate: FL + HR (contacts 0, 3) stand while FR + HL (1, 2) swing, then
the other way round, each phase ``phase_time`` long, after ``start_time`` on four feet
(the pace alternates the lateral pairs, the bound the front and the hind pair: ``gait``).
The commanded body velocity ``(vx, vy, yaw rate)`` ramps up over ``ramp_time``.

Footholds (Raibert's heuristic with the capture-point correction, as in Di Carlo et al.
2018, section V, and Bledt et al.'s Cheetah 3 software)::

    p_foot = p_hip(t_td) + v T_stance / 2 + k (v - v_des)

with ``p_hip(t_td)`` the foot's nominal position under its hip at the touch-down time
(trunk moved on at the commanded velocity and yaw rate), ``v`` the measured trunk velocity
(plus the commanded yaw rate's velocity at the hip), ``k = sqrt(z0 / g)`` times
``capture_gain``. A swing goes from the lift-off point to the foothold: min-jerk in x, y
and z between the two heights, plus a bump of ``swing_height`` in z
(:func:`sims.quadruped.gait.bump`, flat at both ends).

Contact detection (:meth:`TrotGait.step` given the measured contacts; the event-based
part of Bledt et al.'s Cheetah 3 contact estimation, on the plant's foot force sensors):
a swing foot that touches the ground after ``early_after`` of its swing is down early
(stance from then on, held where it touched); a foot whose stance has begun but that has
not touched keeps reaching down below its foothold at ``reach_speed`` (at most
``reach_depth``) until it does. A foot once down stays down until its scheduled lift-off.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sims.quadruped.gait import BodyFootReference, bump, min_jerk
from workbench.errors import ScenarioError

PAIRS = (np.array([True, False, False, True]), np.array([False, True, True, False]))
"""Stance flags of the two trot phases (contacts FL, FR, HL, HR)."""

GAITS = {
    "trot": PAIRS,
    "pace": (np.array([True, False, True, False]), np.array([False, True, False, True])),
    "bound": (np.array([True, True, False, False]), np.array([False, False, True, True])),
}
"""The two-beat gaits by name: the stance flags of their two phases (FL, FR, HL, HR):
diagonal pairs, lateral pairs (left, right), front and hind pairs."""


def check_gait(name: str) -> str:
    """``name`` if it is in :data:`GAITS`.

    Raises:
        ScenarioError: an unknown gait (the message lists the valid ones).
    """
    if name not in GAITS:
        raise ScenarioError(f"unknown gait {name!r}; valid gaits: {', '.join(GAITS)}")
    return name

_ALL = np.ones(4, dtype=bool)  # four feet down, before the trot starts


class TrotReference(NamedTuple):
    """The trot's reference at one instant: the commanded motion and the schedule (world frame).

    Attributes:
        command: commanded ``(vx, vy)`` in the heading frame [m/s] and yaw rate [rad/s] (3,).
        base_pos: commanded trunk position (3,) [m].
        base_vel: its velocity (3,) [m/s].
        rpy: commanded roll, pitch, yaw (3,) [rad].
        rpy_rate: their rates (3,) [rad/s].
        stance: the contact schedule (4,), True for a foot planned on the ground.
    """

    command: np.ndarray
    base_pos: np.ndarray
    base_vel: np.ndarray
    rpy: np.ndarray
    rpy_rate: np.ndarray
    stance: np.ndarray


class SwingPoint(NamedTuple):
    """A swing foot's target at one instant (world frame).

    Attributes:
        pos: (3,) [m].
        vel: (3,) [m/s].
        acc: (3,) [m/s^2].
    """

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


def swing_point(start: np.ndarray, end: np.ndarray, height: float, tau: float,
                duration: float, xy_fraction: float = 1.0) -> SwingPoint:
    """Min-jerk from ``start`` to ``end`` plus a bump of ``height`` in z at phase ``tau``;
    x-y arrive at ``xy_fraction`` of the swing (then the foot comes straight down).

    (Plain floats on the 3-vectors: it runs for every swing foot each control tick.)
    """
    s, ds, dds = min_jerk(tau)
    f = xy_fraction
    sxy, dsxy, ddsxy = min_jerk(min(tau / f, 1.0))
    dsxy, ddsxy = dsxy / f, ddsxy / (f * f)
    b, db, ddb = bump(tau)
    p0 = start.tolist()
    d = [q - p for p, q in zip(p0, end.tolist(), strict=True)]
    dd = duration * duration
    x, y, z = p0
    dx, dy, dz = d
    return SwingPoint(
        np.array([x + sxy * dx, y + sxy * dy, z + s * dz + b * height]),
        np.array([dsxy * dx / duration, dsxy * dy / duration, (ds * dz + db * height) / duration]),
        np.array([ddsxy * dx / dd, ddsxy * dy / dd, (dds * dz + ddb * height) / dd]),
    )


@dataclass
class TrotGait:
    """The schedule, the commanded motion and the footholds (module docstring).

    Args:
        base0: trunk position at the start (3,) [m].
        feet0: foot positions at the start (4, 3) [m]; their x-y offsets from the trunk
            are the nominal footholds under the hips.
        velocity: commanded ``(vx, vy)`` in the trunk's heading frame [m/s] and yaw rate
            [rad/s].
        phase_time: length of one trot phase (stance = swing time) [s].
        swing_height: apex of the swing bump [m].
        start_time: four feet down before the first lift-off [s].
        ramp_time: the commanded velocity ramps from 0 over this time after the start [s].
        capture_gain: multiplies ``sqrt(z0 / g)`` in the foothold correction [-].
        height_map: ground height at (x, y) [m] (flat 0 if None).
        early_after: fraction of a swing after which a measured touch is a touch-down [-].
        reach_speed: downward speed of a late foot's target [m/s].
        reach_depth: how far below its foothold a late foot reaches at most [m].
        touch_depth: how far below the ground a swing aims when contacts are measured [m].
        xy_fraction: the part of such a swing over which the foot moves in x-y [-].
        gait: the phases' pairs, a name in :data:`GAITS` (``trot``, ``pace``, ``bound``).

    Raises:
        ScenarioError: a non-positive phase time or a negative swing height.
    """

    base0: np.ndarray
    feet0: np.ndarray
    velocity: tuple[float, float, float]
    phase_time: float = 0.15
    swing_height: float = 0.06
    start_time: float = 0.2
    ramp_time: float = 0.5
    capture_gain: float = 1.0
    height_map: Callable[[float, float], float] | None = None
    early_after: float = 0.5
    reach_speed: float = 1.0
    reach_depth: float = 0.04
    touch_depth: float = 0.006
    gait: str = "trot"
    xy_fraction: float = 0.8

    def __post_init__(self) -> None:
        if not (self.phase_time > 0 and self.swing_height >= 0 and self.ramp_time >= 0):
            raise ScenarioError("phase_time must be > 0, swing_height and ramp_time >= 0")
        self._pairs = GAITS[check_gait(self.gait)]
        if not (0.0 <= self.early_after <= 1.0 and self.reach_speed >= 0
                and self.reach_depth >= 0):
            raise ScenarioError("early_after must be in [0, 1], reach_speed and reach_depth "
                                ">= 0")
        self.base0 = np.asarray(self.base0, dtype=float)
        self.feet0 = np.asarray(self.feet0, dtype=float)
        self._velocity3 = tuple(float(c) for c in self.velocity)
        self.hips = self.feet0[:, :2] - self.base0[:2]  # nominal footholds, trunk frame (yaw 0)
        self._hips = self.hips.tolist()
        self.foot_z = float(np.mean(self.feet0[:, 2]) - self._ground(*self.base0[:2]))
        self.z0 = float(self.base0[2] - np.mean(self.feet0[:, 2]))
        self.k_capture = self.capture_gain * math.sqrt(self.z0 / 9.81)
        self.lift = self.feet0.copy()  # every foot's lift-off point (set at lift-off)
        self.feet = self.feet0.copy()  # the current footholds (stance) or targets (swing)
        self.target = self.feet0.copy()  # every foot's last planned foothold
        self.down = _ALL.copy()  # feet on the ground (the schedule, or as measured)
        self._last_stance = _ALL
        self._pose = (self.start_time, float(self.base0[0]), float(self.base0[1]))  # last pose()

    def __call__(self, t: float) -> BodyFootReference:
        """The commanded trunk and the feet as last planned (no re-planning)."""
        return self.reference(t, self.stance(t), np.zeros((4, 3)), np.zeros((4, 3)))

    def _ground(self, x: float, y: float) -> float:
        return 0.0 if self.height_map is None else float(self.height_map(x, y))

    # -- schedule ------------------------------------------------------------------
    def stance(self, t: float) -> np.ndarray:
        """(4,) stance flags at time ``t`` [s]."""
        return self._schedule(t).copy()

    def _schedule(self, t: float) -> np.ndarray:
        """:meth:`stance`, the module's own arrays (not to be written)."""
        if t < self.start_time:
            return _ALL
        k = int(math.floor((t - self.start_time) / self.phase_time + 1e-9))
        return self._pairs[k % 2]

    def phase(self, t: float) -> float:
        """Fraction of the current trot phase elapsed (0 before the start)."""
        if t < self.start_time:
            return 0.0
        x = (t - self.start_time) / self.phase_time + 1e-9
        return x - math.floor(x)

    def touchdown_time(self, t: float) -> float:
        """When the feet swinging at ``t`` land (the end of the current phase) [s]."""
        k = math.floor((max(t, self.start_time) - self.start_time) / self.phase_time + 1e-9)
        return self.start_time + (k + 1) * self.phase_time

    # -- commanded motion -------------------------------------------------------------
    def command(self, t: float) -> np.ndarray:
        """``(vx, vy, yaw rate)`` commanded at ``t`` (heading frame) after the ramp."""
        return np.array(self._command(t))

    def _command(self, t: float) -> tuple[float, float, float]:
        """:meth:`command` as floats."""
        if t <= self.start_time:
            return 0.0, 0.0, 0.0
        r = 1.0 if self.ramp_time == 0 else min((t - self.start_time) / self.ramp_time, 1.0)
        vx, vy, wz = self._velocity3
        return r * vx, r * vy, r * wz

    def _yaw(self, tau: float) -> float:
        """Commanded yaw [rad] ``tau`` after the start: quadratic over the ramp, then linear."""
        wz, T = self.velocity[2], self.ramp_time
        return 0.5 * wz * tau * tau / T if tau < T else wz * (tau - 0.5 * T)

    def _world_velocity(self, tau: float) -> tuple[float, float]:
        """Commanded x-y velocity in the world [m/s] ``tau`` after the start."""
        vx, vy, _ = self.velocity
        r = min(tau / self.ramp_time, 1.0) if self.ramp_time > 0 else 1.0
        yaw = self._yaw(tau)
        c, s = math.cos(yaw), math.sin(yaw)
        return r * (c * vx - s * vy), r * (s * vx + c * vy)

    def pose(self, t: float) -> tuple[np.ndarray, float]:
        """Commanded trunk ``(x, y)`` [m] and yaw [rad] at ``t``: the yaw in closed form, x-y
        by the trapezoidal rule (steps <= 5 ms) on from the last call's time."""
        t0 = self.start_time
        if t <= t0:
            return self.base0[:2].copy(), 0.0
        if t < self._pose[0]:
            self._pose = (t0, float(self.base0[0]), float(self.base0[1]))
        ta, x, y = self._pose
        n = max(1, int(math.ceil((t - ta) / 0.005)))
        h = (t - ta) / n
        va = self._world_velocity(ta - t0)
        for k in range(1, n + 1):
            vb = self._world_velocity(ta + k * h - t0)
            x += 0.5 * h * (va[0] + vb[0])
            y += 0.5 * h * (va[1] + vb[1])
            va = vb
        self._pose = (t, x, y)
        return np.array([x, y]), self._yaw(t - t0)

    # -- footholds and swings ------------------------------------------------------------
    def foothold(self, i: int, t: float, t_td: float, base_xy: np.ndarray, yaw: float,
                 v_xy: np.ndarray) -> np.ndarray:
        """Raibert's foothold with the capture-point correction for foot ``i`` landing at
        ``t_td`` as planned at ``t`` (module docstring), on the ground."""
        cmd = self._command(t)
        dt = t_td - t
        c, s = math.cos(yaw), math.sin(yaw)
        vdx, vdy = c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]
        yaw_td = yaw + cmd[2] * dt
        c, s = math.cos(yaw_td), math.sin(yaw_td)
        hx0, hy0 = self._hips[i]
        hx, hy = c * hx0 - s * hy0, s * hx0 + c * hy0
        half, k = 0.5 * self.phase_time, self.k_capture
        bx, by = float(base_xy[0]), float(base_xy[1])
        vx, vy = float(v_xy[0]), float(v_xy[1])
        x = bx + vdx * dt + hx + (vx - cmd[2] * hy) * half + k * (vx - vdx)
        y = by + vdy * dt + hy + (vy + cmd[2] * hx) * half + k * (vy - vdy)
        return np.array([x, y, self._ground(x, y) + self.foot_z])

    def step(self, t: float, feet_now: np.ndarray, base_xy: np.ndarray, yaw: float,
             v_xy: np.ndarray, touched: np.ndarray | None = None) -> BodyFootReference:
        """The tick's plan: lift-off points recorded, swing targets re-planned from the
        measured trunk (x-y [m], yaw [rad], x-y velocity [m/s]), stance feet held.

        ``touched`` (4,) bool, the measured contacts: feet down early or late as the module
        docstring says, and the returned ``stance`` is the feet down; None: the schedule's.
        """
        stance = self._schedule(t)
        down = self.down
        if stance is not self._last_stance:  # a new phase: a foot lifted or landed
            lifted = self._last_stance & ~stance
            self.lift[lifted] = feet_now[lifted]
            down[lifted] = False
            if touched is None:
                landed = ~self._last_stance & stance
                self.feet[landed] = feet_now[landed]
                down[landed] = True
            self._last_stance = stance
        vel, acc = np.zeros((4, 3)), np.zeros((4, 3))
        tau, t_td = self.phase(t), self.touchdown_time(t)
        if touched is not None:
            new = touched & ~down & (stance | (tau >= self.early_after))
            self.feet[new] = feet_now[new]
            down |= new
        for i in range(4):
            if down[i]:
                continue
            if stance[i]:  # late: reach down below the foothold until the foot touches
                depth = self.reach_speed * tau * self.phase_time
                self.feet[i] = self.target[i]
                if depth < self.reach_depth:
                    self.feet[i, 2] -= depth
                    vel[i, 2] = -self.reach_speed
                else:
                    self.feet[i, 2] -= self.reach_depth
                continue
            target = self.foothold(i, t, t_td, base_xy, yaw, v_xy)
            if touched is not None:  # aim below the ground: the touch ends the swing
                target[2] -= self.touch_depth
            self.target[i] = target
            sp = swing_point(self.lift[i], target, self.swing_height, tau, self.phase_time,
                             1.0 if touched is None else self.xy_fraction)
            self.feet[i], vel[i], acc[i] = sp
        return self.reference(t, down.copy(), vel, acc)

    def commanded(self, t: float) -> TrotReference:
        """The commanded trunk pose and velocity and the schedule at ``t``."""
        xy, yaw_ref = self.pose(t)
        vx, vy, wz = self._command(t)
        cmd = np.array([vx, vy, wz])
        x, y = xy.tolist()
        c, s = math.cos(yaw_ref), math.sin(yaw_ref)
        base = np.array([x, y, self._ground(x, y) + self.foot_z + self.z0])
        v3 = np.array([c * vx - s * vy, s * vx + c * vy, 0.0])
        return TrotReference(cmd, base, v3, np.array([0.0, 0.0, yaw_ref]),
                             np.array([0.0, 0.0, wz]), self.stance(t))

    def reference(self, t: float, stance: np.ndarray, vel: np.ndarray,
                  acc: np.ndarray) -> BodyFootReference:
        """The commanded trunk pose and velocity at ``t`` with the current feet."""
        c = self.commanded(t)
        return BodyFootReference(c.base_pos, c.base_vel, c.rpy, c.rpy_rate, self.feet.copy(),
                                 vel, acc, stance)
