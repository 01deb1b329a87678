"""Wheeled-mode drive of the legged-wheeled robot: body velocity to 16 motor voltages.

The chain of Figs. 3.8 and 4.11 in 002_af88d1007f7aae78.txt: every motion period (40 ms)
the body velocity ``(v, v_n, omega)`` becomes, through the kinematic model (3.9)-(3.12)
(``formulations.OmniKinematics``, with the +-90 deg flip of section 4.4.2.1), the hip angle
and wheel speed references of every leg; every 10 ms the low-level controllers
(:mod:`sims.lwr.lowlevel`) turn them into voltages. The non-rigid joints are held at the
wheeled-mode pose (joints 1 and 2 at 0, see :mod:`sims.lwr.plant`). A body velocity of
exactly zero keeps the last hip angles ((3.12) has no angle for a wheel at rest).

Two options, not in the thesis, for commands that change quickly (``lwr-ward-avoid``):

- ``hysteresis``: the hip PD of Table 4.5 steers slowly (a time constant of about 0.7 s:
  4 V/rad against the motor's back-emf ``k^2 / R = 4.8 N m s``); the hip angle keeps the
  representation (``theta`` or ``theta -+ pi`` with the wheel speed reversed, the latter
  held at the +-90 deg limit when within ``FLIP_HYSTERESIS`` of it) nearest the present
  reference, so that a lateral command whose ``v_x`` changes sign does not swing a wheel
  through 180 deg while it keeps driving;
- ``accel``: the wheels' ground-speed references change by at most ``accel`` [m/s^2].
  A step of a wheel reference goes through the feedforward Kf straight to the motor:
  0.3 m/s (6 rad/s) is 3.3 V, 0.9 N m at the wheel, 17 N at the contact and about 5 N m on
  the non-rigid joints above it, beyond their springs' range (0.35 rad x 11.92 N m/rad =
  4.2 N m); repeated, the joints' controllers saturate, the legs fold and the robot tips.
"""

from __future__ import annotations

import numpy as np

from formulations.laws.omni_kinematics import OmniKinematics
from sims.lwr.lowlevel import K_TUNED, LowLevel
from sims.lwr.plant import CONTROL_PERIOD, WHEEL_RADIUS, wheel_positions
from sims.lwr.setup import LwrJoints
from sims.lwr.tracking import BodyVelocity

FLIP_HYSTERESIS = 0.35
"""How far beyond the +-90 deg hip limit [rad] a wheel direction may be and still be
held at the limit rather than flipped by 180 deg (``hysteresis``)."""


class WheeledDrive:
    """Body-velocity commands to voltages, at the low-level and motion periods of 002.

    Args:
        joints: the joints' places in the measured ``q`` and ``v`` (Pinocchio's).
        ss_gains: K of the non-rigid joints ((4.9) by default).
        hysteresis: keep the hip representation nearest the present reference.
        accel: bound on the change of a wheel's ground-speed reference [m/s^2], applied
            every 10 ms (None: steps, as the thesis).
    """

    def __init__(self, joints: LwrJoints, ss_gains: np.ndarray = K_TUNED,
                 hysteresis: bool = False, accel: float | None = None) -> None:
        self.kinematics = OmniKinematics(wheel_positions(), WHEEL_RADIUS)
        self.low = LowLevel(joints, ss_gains)
        self.hysteresis = hysteresis
        self._step = None if accel is None else accel * CONTROL_PERIOD / WHEEL_RADIUS
        self._target = np.zeros(len(self.kinematics.positions))
        x, y = self.kinematics.positions.T
        n = len(x)
        A = np.zeros((2 * n, 3))  # OmniKinematics.body_velocity's least squares, once
        A[:n, 0], A[:n, 2] = 1.0, -y
        A[n:, 1], A[n:, 2] = 1.0, x
        self._pinv = np.linalg.pinv(A)

    def plan(self, cmd: BodyVelocity) -> tuple[np.ndarray, np.ndarray]:
        """The hip angle and wheel rate references [rad, rad/s] a body velocity gives."""
        w = self.kinematics.wheel_commands(cmd.v, cmd.v_n, cmd.omega)
        if not (cmd.v or cmd.v_n or cmd.omega):
            return self.low.hip_ref.copy(), w.rate
        if not self.hysteresis:
            return w.angle, w.rate
        lim = self.kinematics.hip_limit
        other = w.angle - np.where(w.angle >= 0, np.pi, -np.pi)  # the same line, reversed
        held = np.clip(other, -lim, lim)
        cur = self.low.hip_ref
        use = (np.abs(other - held) <= FLIP_HYSTERESIS) & (
            np.abs(held - cur) < np.abs(w.angle - cur)
        )
        return np.where(use, held, w.angle), np.where(use, -w.rate, w.rate)

    def realized(self, cmd: BodyVelocity, hip: np.ndarray) -> np.ndarray:
        """The body velocity ``(v, v_n, omega)`` the wheels give right after ``cmd``.

        The wheels spin up in a few periods but turn in about a second: they run at the
        commanded rates along the directions ``hip`` they point now (least squares over
        the four wheels, ``OmniKinematics.body_velocity``).
        """
        _, rate = self.plan(cmd)
        speed = rate * self.kinematics.wheel_radius
        return self._pinv @ np.concatenate([speed * np.cos(hip), speed * np.sin(hip)])

    def set_velocity(self, cmd: BodyVelocity, speed_scale: float = 1.0) -> None:
        """New hip and wheel references from a body velocity (one motion period).

        ``speed_scale`` (0 to 1) scales the wheel rates only: the hips still turn towards
        ``cmd``.
        """
        angle, rate = self.plan(cmd)
        self.low.hip_ref[:] = angle
        self._target[:] = rate * speed_scale
        if self._step is None:
            self.low.wheel_ref[:] = self._target

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The 16 voltages of this 10 ms period for the measured ``q``, ``v``."""
        if self._step is not None:
            ref = self.low.wheel_ref
            ref += np.clip(self._target - ref, -self._step, self._step)
        return self.low(q, v)
