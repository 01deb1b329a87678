"""Omnidirectional wheel kinematics of the legged-wheeled robot, Table 3.1 and (3.9)-(3.12) of 002.

Source: 002_af88d1007f7aae78.txt, section 3.3.1. A body velocity ``(v, v_n, omega)``
(forward [m/s], lateral [m/s], yaw rate [rad/s]) gives each wheel, at ``(x, y)`` from the
body centre, the ground velocity (3.9)-(3.10)::

    v_x = v - omega y,   v_y = v_n + omega x

and its speed and steering angle (3.11)-(3.12) ``v_wheel = |(v_x, v_y)|``,
``theta_wheel = atan2(v_y, v_x)``. Table 3.1 places the legs at ``(a, -b), (a, b),
(-a, b), (-a, -b)`` (legs 0-3). The hip (steering) joint only turns within +-90 deg
(section 3.2.1): an angle outside ``[-pi/2, pi/2]`` is brought back by pi and the wheel
speed changes sign (002, section 4.4.2: "normalised back to this range, while
omega_ref is updated to its opposite").
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formulations._checks import array, positive


class WheelCommands(NamedTuple):
    """Steering angles and wheel speeds for one body velocity.

    Attributes:
        vx: wheel ground velocity along the body x axis (3.9) [m/s].
        vy: along the body y axis (3.10) [m/s].
        angle: hip steering angle within [-pi/2, pi/2] [rad].
        speed: signed wheel ground speed [m/s] (negative when the angle was flipped).
        rate: wheel spin rate ``speed / wheel_radius`` [rad/s].
        flipped: True where (3.12)'s angle was outside the hip range and was flipped.
    """

    vx: np.ndarray
    vy: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    rate: np.ndarray
    flipped: np.ndarray


def table_positions(a: float, b: float) -> np.ndarray:
    """The leg positions of Table 3.1: legs 0-3 at (a, -b), (a, b), (-a, b), (-a, -b) [m]."""
    a, b = positive("a", a), positive("b", b)
    return np.array([[a, -b], [a, b], [-a, b], [-a, -b]])


class OmniKinematics:
    """Body velocity to steering angle and wheel speed per leg, (3.9)-(3.12).

    Args:
        positions: wheel contact points from the body centre (n, 2) [m]
            (:func:`table_positions` for 002's four legs).
        wheel_radius: driving wheel radius [m] (0.05 for 002's 0.1 m wheels).
        hip_limit: steering range ``+-hip_limit`` [rad] (pi/2 in 002).
    """

    def __init__(self, positions: np.ndarray, wheel_radius: float = 0.05,
                 hip_limit: float = np.pi / 2) -> None:
        self.positions = array("positions", positions, (None, 2)).copy()
        self.wheel_radius = positive("wheel_radius", wheel_radius)
        self.hip_limit = positive("hip_limit", hip_limit)

    def wheel_commands(self, v: float, v_n: float, omega: float) -> WheelCommands:
        """Each wheel's angle and speed for the body velocity ``(v, v_n, omega)``.

        Args:
            v: forward speed [m/s].
            v_n: lateral (normal) speed [m/s], positive to the left.
            omega: yaw rate [rad/s], positive counter-clockwise.
        """
        x, y = self.positions[:, 0], self.positions[:, 1]
        vx = v - omega * y  # (3.9)
        vy = v_n + omega * x  # (3.10)
        speed = np.hypot(vx, vy)  # (3.11)
        angle = np.arctan2(vy, vx)  # (3.12)
        flipped = np.abs(angle) > self.hip_limit
        angle = np.where(flipped, angle - np.sign(angle) * np.pi, angle)
        speed = np.where(flipped, -speed, speed)
        return WheelCommands(vx, vy, angle, speed, speed / self.wheel_radius, flipped)

    def body_velocity(self, angle: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """The least-squares ``(v, v_n, omega)`` that wheel angles and speeds realise.

        The inverse of :meth:`wheel_commands` when the wheels agree (rigid-body motion).
        """
        x, y = self.positions[:, 0], self.positions[:, 1]
        n = x.shape[0]
        A = np.zeros((2 * n, 3))
        A[:n, 0], A[:n, 2] = 1.0, -y
        A[n:, 1], A[n:, 2] = 1.0, x
        rhs = np.concatenate([speed * np.cos(angle), speed * np.sin(angle)])
        return np.linalg.lstsq(A, rhs, rcond=None)[0]
