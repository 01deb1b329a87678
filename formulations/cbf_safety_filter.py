"""A control-barrier-function safety filter for the omnidirectional base of 002.

002_af88d1007f7aae78.txt steers its legged-wheeled robot with body velocities
``(v, v_n, omega)`` (Table 3.1, (3.9)-(3.12)) and leaves obstacle avoidance as future
work. This filter changes a nominal body velocity as little as possible so that the
robot (a disc of radius ``robot_radius``) keeps a margin from circular obstacles and
wall segments::

    minimise    1/2 (u - u_nom)' W (u - u_nom)
    subject to  grad h_i' R(phi) (v, v_n) >= -alpha h_i    (every obstacle i)
                |v|, |v_n| <= v_max,  |omega| <= omega_max

with ``h_i = dist(p, obstacle_i) - (radius_i + robot_radius + margin)`` [m] and
``R(phi)`` the body-to-world rotation. The distance to a convex set (a disc, a
segment) is convex in ``p``, so ``h(p + dt pdot) >= h(p) + dt grad h' pdot``: with the
constraint above and ``alpha dt <= 1`` a discrete-time single integrator keeps
``h >= 0`` exactly, not only in the continuous-time limit. ``u = 0`` always meets the
constraints while ``h >= 0``, so the QP stays feasible.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

from formulations._checks import array, positive
from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from workbench.errors import ProblemError


class SafeVelocity(NamedTuple):
    """The filtered body velocity.

    Attributes:
        v: forward speed [m/s].
        v_n: lateral speed [m/s].
        omega: yaw rate [rad/s].
        barriers: ``h_i`` at the current pose [m] (circles first, then segments).
        modified: True if the command differs from the nominal one (beyond 1e-9).
    """

    v: float
    v_n: float
    omega: float
    barriers: np.ndarray
    modified: bool


def closest_on_segments(p: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """The closest point to ``p`` on each segment ``(x1, y1, x2, y2)``, shape (m, 2) [m]."""
    a, b = segments[:, :2], segments[:, 2:]
    d = b - a
    L2 = np.einsum("ij,ij->i", d, d)
    t = np.where(L2 > 0, np.einsum("ij,ij->i", p - a, d) / np.where(L2 > 0, L2, 1.0), 0.0)
    return a + np.clip(t, 0.0, 1.0)[:, None] * d


class CbfSafetyFilter(Formulation):
    """Minimal change of a body velocity that keeps discs and segments at a margin.

    Args:
        n_circles: number of circular obstacles (fixed structure).
        n_segments: number of wall segments (fixed structure).
        robot_radius: radius of the disc that covers the robot [m] (002's body is
            0.610 x 0.405 m: about 0.365 m).
        margin: extra clearance [m].
        alpha: class-K gain of the barrier condition [1/s]; keep ``alpha dt <= 1``.
        v_max: bound on ``|v|`` and ``|v_n|`` [m/s].
        omega_max: bound on ``|omega|`` [rad/s].
        weights: diagonal of ``W`` for ``(v, v_n, omega)``.

    Raises:
        ProblemError: no obstacle, or a value outside its valid range.
    """

    def __init__(
        self,
        n_circles: int,
        n_segments: int = 0,
        robot_radius: float = 0.365,
        margin: float = 0.05,
        alpha: float = 5.0,
        v_max: float = 1.0,
        omega_max: float = 2.0,
        weights: np.ndarray | None = None,
    ) -> None:
        if n_circles < 0 or n_segments < 0 or n_circles + n_segments == 0:
            raise ProblemError(
                f"n_circles = {n_circles}, n_segments = {n_segments}; need >= 0 each and at "
                "least one obstacle",
                field="n_circles",
            )
        self.n_circles, self.n_segments = int(n_circles), int(n_segments)
        m = self.n_circles + self.n_segments
        self.robot_radius = positive("robot_radius", robot_radius, allow_zero=True)
        self.margin = positive("margin", margin, allow_zero=True)
        self.alpha = positive("alpha", alpha)
        self.W = np.ones(3) if weights is None else array("weights", weights, (3,))
        if (self.W <= 0).any():
            raise ProblemError("weights must be > 0", field="weights")
        vm, om = positive("v_max", v_max), positive("omega_max", omega_max)
        self._P = np.diag(self.W)
        self._q = np.zeros(3)
        self._G = np.zeros((m, 3))
        self._h = np.zeros(m)
        self._lb = np.array([-vm, -vm, -om])
        self._ub = -self._lb
        self._u_nom = np.zeros(3)
        self._barriers = np.zeros(m)
        self._problem = qpsolvers.Problem(
            self._P, self._q, self._G, self._h, lb=self._lb, ub=self._ub
        )

    @property
    def problem(self) -> qpsolvers.Problem:
        """The filter QP (arrays owned by this object, refilled by :meth:`update`)."""
        return self._problem

    def barriers(self, position: np.ndarray, circles: np.ndarray, segments: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """``h_i`` [m] and their gradients (m, 2) at a position."""
        clear = self.robot_radius + self.margin
        pts = np.vstack([circles[:, :2], closest_on_segments(position, segments)])
        rad = np.concatenate([circles[:, 2], np.zeros(segments.shape[0])])
        diff = position - pts
        dist = np.hypot(diff[:, 0], diff[:, 1])
        grad = diff / np.maximum(dist, 1e-12)[:, None]
        return dist - rad - clear, grad

    def update(
        self,
        pose: np.ndarray,
        u_nominal: np.ndarray,
        circles: np.ndarray | None = None,
        segments: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Refill the QP for a pose, a nominal command and the obstacles.

        Args:
            pose: ``(x, y, phi)`` in the world [m, m, rad].
            u_nominal: ``(v, v_n, omega)`` [m/s, m/s, rad/s].
            circles: (n_circles, 3) rows ``(cx, cy, radius)`` [m].
            segments: (n_segments, 4) rows ``(x1, y1, x2, y2)`` [m].

        Returns:
            The changed fields ``q``, ``G``, ``h``.
        """
        pose = array("pose", pose, (3,))
        np.copyto(self._u_nom, array("u_nominal", u_nominal, (3,)))
        C = array("circles", np.zeros((0, 3)) if circles is None else circles, (self.n_circles, 3))
        S = array(
            "segments", np.zeros((0, 4)) if segments is None else segments, (self.n_segments, 4)
        )
        h, grad = self.barriers(pose[:2], C, S)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        # grad' R(phi) (v, v_n), R = [[c, -s], [s, c]]
        self._G[:, 0] = -(grad[:, 0] * c + grad[:, 1] * s)
        self._G[:, 1] = -(-grad[:, 0] * s + grad[:, 1] * c)
        np.multiply(self.alpha, h, out=self._h)
        self._barriers[:] = h
        np.multiply(-self.W, self._u_nom, out=self._q)
        return {"q": self._q, "G": self._G, "h": self._h}

    def command(self, x: np.ndarray) -> SafeVelocity:
        """The filtered velocity of a QP solution."""
        mod = bool(np.max(np.abs(x - self._u_nom)) > 1e-9)
        return SafeVelocity(float(x[0]), float(x[1]), float(x[2]), self._barriers.copy(), mod)

    def cvxpy_form(self) -> CvxpyForm:
        """The same QP in cvxpy (Parameters from the last :meth:`update`)."""
        import cvxpy as cp

        m = self._h.shape[0]
        u = cp.Variable(3, name="u")
        u_nom = cp.Parameter(3, name="u_nominal", value=self._u_nom.copy())
        J = cp.Parameter((m, 3), name="barrier_jacobian", value=-self._G.copy())  # grad h' R
        h = cp.Parameter(m, name="h", value=self._barriers.copy())
        cost = 0.5 * cp.sum(cp.multiply(self.W, cp.square(u - u_nom)))
        cons = [J @ u >= -self.alpha * h, u >= self._lb, u <= self._ub]  # dh/dt >= -alpha h
        return CvxpyForm(
            cp.Problem(cp.Minimize(cost), cons),
            u,
            {"u_nominal": u_nom, "barrier_jacobian": J, "h": h},
        )
