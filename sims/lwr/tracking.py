"""Line and curve tracking of 002_af88d1007f7aae78.txt, section 4.4.2.3, eqs. (4.10)-(4.44).

The state machine of Fig. 4.14 follows a trajectory (state sfFollow) until the robot is
within ``TOL_DIST`` of the target, then stops. Along the way the forward speed ``v`` is the
profile (4.13) of Fig. 4.15 (``v_nom`` up to ``-l_t`` from the target, then a linear
deceleration to ``v_f``), and the lateral speed ``v_n`` and yaw rate ``omega`` come from

- a line (two points): the P laws (4.17)-(4.18) on ``dist_line`` (4.19) and
  ``e_theta = alpha - theta_r`` (4.20), gains of Table 4.7;
- a curve (three points on a circle, (4.23)-(4.33)): the PD laws (4.35)-(4.36) with the
  feedforward ``omega_nom = v / r d_R`` (4.34) on ``dist_curve`` (4.37)-(4.41) and
  ``e_theta`` of the tangent (4.42)-(4.44), gains of Table 4.8.

Garbled in the extracted text and derived from the definitions: (4.10), (4.16) and (4.37)
read ``sqrt((x_r^2 - x_f^2) + (y_r^2 - y_f^2))``; they are Euclidean norms
``sqrt((x_r - x_f)^2 + (y_r - y_f)^2)`` (the text calls them distances and unit vectors).
The derivative terms of (4.35)-(4.36) are backward differences over the motion period.
Direction of rotation: (4.32)-(4.33) with ``gamma`` in [0, 2 pi); ``gamma_2 > gamma_1``
gives ``d_R = 1``, which the thesis calls clockwise; with the tangent (4.42) and the
feedforward (4.34) it is the counter-clockwise turn of a right-handed x-y frame, and that
is how it is used here (the two agree with each other and with Table 4.12's target
angle -2.608 rad for the curve of Table 4.11).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sims.lwr.plant import PlanarPose
from sims.metrics import wrap_angle
from workbench.errors import ScenarioError

TOL_DIST = 0.03
"""Stop tolerance [m] of the state machine of Fig. 4.14 (3 cm)."""
PATH_TOL = 0.21
"""Tolerance [m] to hand over to the next trajectory of a path (section 4.6.4.1: 21 cm)."""
CAPTURE_GAIN = 1.0
"""Gain of a straight approach to a target [1/s]: speed ``min(v_max, gain * distance)``."""


@dataclass(frozen=True)
class SpeedProfile:
    """The speed profile (4.13) of Fig. 4.15.

    Attributes:
        v_nom: cruise speed [m/s] (0.70).
        v_final: speed on arrival at the target [m/s] (0.20).
    """

    v_nom: float = 0.70
    v_final: float = 0.20

    def __call__(self, e_dist: float, l_t: float) -> float:
        """``v`` [m/s] at distance ``e_dist`` [m] from the target, transition ``l_t`` [m] (< 0)."""
        if e_dist >= -l_t:
            return self.v_nom
        return (self.v_final - self.v_nom) / l_t * e_dist + self.v_final


@dataclass(frozen=True)
class LineGains:
    """Table 4.7: P gains of (4.17)-(4.18) and the transition ``l_t`` of (4.13)."""

    k_vn: float = 7.00
    k_omega: float = 0.80
    l_t: float = -0.20


@dataclass(frozen=True)
class CurveGains:
    """Table 4.8: PD parameters of (4.35)-(4.36) and the transition ``l_t`` of (4.13)."""

    k_vn: float = 2.40
    td_vn: float = 1.70
    k_omega: float = 3.50
    td_omega: float = 1.15
    l_t: float = -0.45


class BodyVelocity(NamedTuple):
    """The speeds the motion control sends to the kinematic model (section 3.3.1).

    Attributes:
        v: forward [m/s].
        v_n: lateral, positive to the left [m/s].
        omega: yaw rate [rad/s].
    """

    v: float
    v_n: float
    omega: float


def toward(pose: PlanarPose, target: np.ndarray, v_max: float, omega: float) -> BodyVelocity:
    """Straight at ``target`` [m] from ``pose`` (the omnidirectional base needs no turn),
    at ``min(v_max, CAPTURE_GAIN * distance)`` [m/s], with yaw rate ``omega`` [rad/s]."""
    to = np.asarray(target, dtype=float) - np.array([pose.x, pose.y])
    dist = float(np.hypot(*to))
    vw = to / max(dist, 1e-9) * min(v_max, CAPTURE_GAIN * dist)
    c, s = np.cos(pose.theta), np.sin(pose.theta)
    return BodyVelocity(float(c * vw[0] + s * vw[1]), float(-s * vw[0] + c * vw[1]), omega)


class TrackingErrors(NamedTuple):
    """The error signals of one trajectory at one instant.

    Attributes:
        e_dist: distance to the target (4.10) [m].
        dist: ``dist_line`` (4.19) or ``dist_curve`` (4.40)-(4.41) [m].
        e_theta: heading error (4.20) or (4.44) [rad], in [-pi, pi).
        alpha: the reference heading (line inclination or tangent angle) [rad].
    """

    e_dist: float
    dist: float
    e_theta: float
    alpha: float


def _point(name: str, p: Sequence[float]) -> np.ndarray:
    arr = np.asarray(p, dtype=float)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise ScenarioError(f"{name} must be a finite (x, y) point [m], got {p!r}")
    return arr


class Trajectory(ABC):
    """A trajectory from ``start`` to ``target`` with its tracking law."""

    start: np.ndarray
    target: np.ndarray
    l_t: float

    @abstractmethod
    def errors(self, pose: PlanarPose) -> TrackingErrors:
        """The error signals at ``pose``."""

    @abstractmethod
    def law(self, v: float, err: TrackingErrors, d_dist: float, d_theta: float
            ) -> BodyVelocity:
        """The body velocity for forward speed ``v`` and the errors and their rates [1/s]."""

    @abstractmethod
    def points(self, n: int = 100) -> np.ndarray:
        """``n`` points along the trajectory, (n, 2) [m] (for plots)."""

    @abstractmethod
    def passed(self, pose: PlanarPose) -> bool:
        """Whether the robot is beyond the target along the trajectory."""

    @property
    @abstractmethod
    def length(self) -> float:
        """Arc length [m]."""


class Line(Trajectory):
    """A line from ``start`` to ``target``, (4.14)-(4.22), tracked by the P laws (4.17)-(4.18).

    Raises:
        ScenarioError: a point that is not finite, or ``start == target``.
    """

    def __init__(self, start: Sequence[float], target: Sequence[float],
                 gains: LineGains = LineGains()) -> None:
        self.start, self.target = _point("start", start), _point("target", target)
        d = self.target - self.start
        n = float(np.hypot(*d))
        if n == 0.0:
            raise ScenarioError(f"a line needs two distinct points, got {start!r} twice")
        self.u = d / n  # (4.16)
        self.alpha = float(np.arctan2(d[1], d[0]))  # (4.14)
        self.gains = gains
        self.l_t = gains.l_t
        self._length = n

    def errors(self, pose: PlanarPose) -> TrackingErrors:
        """(4.10), (4.19), (4.20)."""
        xi, yi = self.start
        ux, uy = self.u
        dist = ((yi - pose.y) * ux - (xi - pose.x) * uy) / (ux * ux + uy * uy)  # (4.19)
        e_theta = float(wrap_angle(self.alpha - pose.theta))  # (4.20)
        e_dist = float(np.hypot(pose.x - self.target[0], pose.y - self.target[1]))  # (4.10)
        return TrackingErrors(e_dist, float(dist), e_theta, self.alpha)

    def law(self, v: float, err: TrackingErrors, d_dist: float, d_theta: float
            ) -> BodyVelocity:
        """(4.17)-(4.18)."""
        g = self.gains
        return BodyVelocity(v, g.k_vn * err.dist, g.k_omega * err.e_theta)

    def passed(self, pose: PlanarPose) -> bool:
        """Beyond the perpendicular to the line through the target."""
        return float((pose.x - self.target[0]) * self.u[0]
                     + (pose.y - self.target[1]) * self.u[1]) > 0.0

    def points(self, n: int = 100) -> np.ndarray:
        """Points on the segment."""
        s = np.linspace(0.0, 1.0, n)[:, None]
        return self.start + s * (self.target - self.start)

    @property
    def length(self) -> float:
        """Segment length [m]."""
        return self._length


class Circle(NamedTuple):
    """A circle: centre and radius [m]."""

    xc: float
    yc: float
    r: float


def circle_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> Circle:
    """The circle through three points, (4.24)-(4.31).

    Raises:
        ScenarioError: the points are collinear (A of (4.28) is zero).
    """
    (x1, y1), (x2, y2), (x3, y3) = p1, p2, p3
    s1, s2, s3 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2, x3 * x3 + y3 * y3
    A = x1 * (y2 - y3) - y1 * (x2 - x3) + x2 * y3 - x3 * y2  # (4.28)
    if abs(A) < 1e-12:
        raise ScenarioError(f"the points {p1}, {p2}, {p3} are collinear: no circle through them")
    B = s1 * (y3 - y2) + s2 * (y1 - y3) + s3 * (y2 - y1)  # (4.29)
    C = s1 * (x2 - x3) + s2 * (x3 - x1) + s3 * (x1 - x2)  # (4.30)
    D = s1 * (x3 * y2 - x2 * y3) + s2 * (x1 * y3 - x3 * y1) + s3 * (x2 * y1 - x1 * y2)  # (4.31)
    xc, yc = -B / (2 * A), -C / (2 * A)  # (4.25)-(4.26)
    r = float(np.sqrt((B * B + C * C - 4 * A * D) / (4 * A * A)))  # (4.27)
    return Circle(float(xc), float(yc), r)


class Curve(Trajectory):
    """An arc from ``start`` through ``via`` to ``target``, (4.23)-(4.44), PD laws (4.35)-(4.36).

    Raises:
        ScenarioError: a point that is not finite, or three collinear points.
    """

    def __init__(self, start: Sequence[float], target: Sequence[float], via: Sequence[float],
                 gains: CurveGains = CurveGains()) -> None:
        self.start, self.target = _point("start", start), _point("target", target)
        self.via = _point("via", via)
        self.circle = circle_through(self.start, self.via, self.target)
        xc, yc, _ = self.circle
        b1, b2, b3 = (float(np.arctan2(p[1] - yc, p[0] - xc))
                      for p in (self.start, self.via, self.target))
        g1 = (b2 - b1) % (2 * np.pi)  # (4.32)
        g2 = (b3 - b1) % (2 * np.pi)  # (4.33)
        self.d_r = 1 if g2 > g1 else -1
        self.beta_start = b1
        self.sweep = g2 if self.d_r == 1 else -(2 * np.pi - g2)
        self.gains = gains
        self.l_t = gains.l_t

    def errors(self, pose: PlanarPose) -> TrackingErrors:
        """(4.10), (4.37)-(4.44)."""
        xc, yc, r = self.circle
        dx, dy = pose.x - xc, pose.y - yc
        rho = float(np.hypot(dx, dy))
        ux, uy = (dx / rho, dy / rho) if rho > 0 else (1.0, 0.0)  # (4.37)
        xp, yp = xc + r * ux, yc + r * uy  # (4.38)
        # (4.40) or (4.41), whichever does not divide by (nearly) zero
        dist = (xp - pose.x) / ux if abs(ux) >= abs(uy) else (yp - pose.y) / uy
        nx, ny = (-uy, ux) if self.d_r == 1 else (uy, -ux)  # (4.42)
        alpha = float(np.arctan2(ny, nx))  # (4.43)
        e_theta = float(wrap_angle(alpha - pose.theta))  # (4.44)
        e_dist = float(np.hypot(pose.x - self.target[0], pose.y - self.target[1]))  # (4.10)
        return TrackingErrors(e_dist, float(dist), e_theta, alpha)

    def law(self, v: float, err: TrackingErrors, d_dist: float, d_theta: float
            ) -> BodyVelocity:
        """(4.34)-(4.36)."""
        g = self.gains
        omega_nom = v / self.circle.r * self.d_r  # (4.34)
        v_n = g.k_vn * (err.dist + g.td_vn * d_dist) * (-self.d_r)  # (4.35)
        omega = omega_nom + g.k_omega * (err.e_theta + g.td_omega * d_theta)  # (4.36)
        return BodyVelocity(v, v_n, omega)

    def passed(self, pose: PlanarPose) -> bool:
        """Beyond the target's radius, in the direction of travel (within half the gap)."""
        xc, yc, _ = self.circle
        beta = float(np.arctan2(pose.y - yc, pose.x - xc))
        progress = ((beta - self.beta_start) * self.d_r) % (2 * np.pi)
        sweep = abs(self.sweep)
        return sweep < progress < sweep + (2 * np.pi - sweep) / 2

    def points(self, n: int = 100) -> np.ndarray:
        """Points along the arc from start to target."""
        xc, yc, r = self.circle
        th = self.beta_start + np.linspace(0.0, self.sweep, n)
        return np.column_stack([xc + r * np.cos(th), yc + r * np.sin(th)])

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return abs(self.sweep) * self.circle.r


class TrackerOutput(NamedTuple):
    """One motion-control step.

    Attributes:
        command: the body velocity (zero once stopped).
        errors: the current trajectory's error signals.
        segment: index of the current trajectory in the path.
        done: the final target was reached (Fig. 4.14, state 0).
    """

    command: BodyVelocity
    errors: TrackingErrors
    segment: int
    done: bool


class PathTracker:
    """The state machine of Fig. 4.14 over a sequence of trajectories (Table 4.15's path).

    Each trajectory is followed until the robot is within ``handover`` of its target
    (21 cm in the ward, section 4.6.4.1), then the next begins; the last one stops at
    ``tol`` (TOL_DIST, 3 cm). A single trajectory is a path of one.

    Args:
        path: the trajectories, in order.
        period: the motion-control period [s] (the derivative terms' time step).
        profile: the speed profile (4.13).
        tol: stop tolerance at the final target [m].
        handover: tolerance at intermediate targets [m].
        handover_on_pass: also hand over when the robot is beyond an intermediate target
            (:meth:`Trajectory.passed`), as a robot pushed aside by an obstacle may never
            come within ``handover`` of it (not in the thesis; off by default).
        return_past_end: once beyond the final target (:meth:`Trajectory.passed`), drive
            straight back at it (:func:`toward`, at most ``v_final``) instead of on along
            the trajectory (not in the thesis). Fig. 4.14 stops only within ``tol``: a
            robot whose closest approach was 3.1 cm drove on into the ward's wall while one
            at 2.9 cm stopped, the branch taken by a millimetre of start pose.

    Raises:
        ScenarioError: an empty path, or a non-positive period or tolerance.
    """

    def __init__(self, path: Sequence[Trajectory], period: float,
                 profile: SpeedProfile = SpeedProfile(), tol: float = TOL_DIST,
                 handover: float = PATH_TOL, handover_on_pass: bool = False,
                 return_past_end: bool = True) -> None:
        if not path:
            raise ScenarioError("a path needs at least one trajectory")
        if not (period > 0 and tol > 0 and handover > 0):
            raise ScenarioError(f"period, tol and handover must be > 0, got {period}, {tol}, "
                                f"{handover}")
        self.path = list(path)
        self.period, self.profile, self.tol, self.handover = period, profile, tol, handover
        self.handover_on_pass = handover_on_pass
        self.return_past_end = return_past_end
        self.segment = 0
        self.done = False
        self._prev: TrackingErrors | None = None

    def __call__(self, pose: PlanarPose) -> TrackerOutput:
        """The body velocity at ``pose`` (advancing the segment or stopping as Fig. 4.14)."""
        traj = self.path[self.segment]
        err = traj.errors(pose)
        last = self.segment == len(self.path) - 1
        while not last and (err.e_dist < self.handover
                            or (self.handover_on_pass and traj.passed(pose))):
            self.segment += 1
            self._prev = None
            traj = self.path[self.segment]
            err = traj.errors(pose)
            last = self.segment == len(self.path) - 1
        if self.done or (last and err.e_dist < self.tol):
            self.done = True
            return TrackerOutput(BodyVelocity(0.0, 0.0, 0.0), err, self.segment, True)
        prev = err if self._prev is None else self._prev
        d_dist = (err.dist - prev.dist) / self.period
        d_theta = float(wrap_angle(err.e_theta - prev.e_theta)) / self.period
        self._prev = err
        v = self.profile(err.e_dist, traj.l_t)
        cmd = traj.law(v, err, d_dist, d_theta)
        if last and self.return_past_end and traj.passed(pose):
            cmd = toward(pose, traj.target, self.profile.v_final, cmd.omega)
        return TrackerOutput(cmd, err, self.segment, False)


@dataclass(frozen=True)
class PathReference:
    """A wheeled run's reference: the path and how Fig. 4.14's state machine follows it.

    Attributes:
        path: the trajectories, in order.
        profile: the speed profile (4.13).
        tol: stop tolerance at the final target [m].
        handover_on_pass: hand over also once beyond an intermediate target
            (:class:`PathTracker`).
    """

    path: tuple[Trajectory, ...]
    profile: SpeedProfile = SpeedProfile()
    tol: float = TOL_DIST
    handover_on_pass: bool = False

    def tracker(self, period: float) -> PathTracker:
        """A new :class:`PathTracker` over the path, run every ``period`` [s]."""
        return PathTracker(self.path, period, self.profile, tol=self.tol,
                           handover_on_pass=self.handover_on_pass)
