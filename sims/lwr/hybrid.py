"""Hybrid step climbing of the legged-wheeled robot: legs and wheels together (002, section 3).

002_af88d1007f7aae78.txt defines three locomotion modes, "purely legged, purely wheeled,
and hybrid"; the hybrid one "will combine both gait and wheeled motion to allow surpassing
or avoiding different types of obstacles" (section 3.2), and section 4.6.2 climbs a 6 cm
step, 1.2 times the wheel radius. In wheeled mode the leading wheel of each front leg is
the passive omni wheel, and a step at or above its axle cannot lift a free wheel; the
trailing one of each rear leg is pulled against the face the same way. Here the legs lift
those wheels over the step while the wheels roll:

1. ``lift``: the last link L3 tilts (joints 1 and 2, driving wheel kept under the hip), so
   that the leading wheel of the pair is above the step (``clearance`` over its top);
2. ``place``: with that wheel's centre over the top, L3 tilts back until it rests on the
   top, the other wheel of the leg still on the floor (``dwell`` seconds);
3. ``raise``: L3 tilts past level about the wheel on the top, lifting the other wheel
   clear of the top's height (``dwell`` seconds), and the robot rolls on;
4. ``carry``: the robot rolls on with that wheel held up; once it is over the top too,
   the leg goes back to the wheeled pose.

The front pair does this at each step, then the rear pair; every foot keeps a wheel on the
ground throughout, so the support polygon stays the four feet. Phases advance on the
pose the motion control measures (the step faces and heights are known, as the
obstacles of section 4.6.2 are) and on dwell time, never back: a small change of the
pose shifts a switching time, not the sequence.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sims.lwr.plant import LEGS, WHEEL_RADIUS

L2, L3 = 0.168, 0.130
"""Lengths of links L2 and L3 [m] (Table 4.1); joint 1 turns L2, joint 2 turns L3."""
BAR = 0.11
"""Distance from the driving wheel to the omni wheel along L3's bar [m] (the description)."""
HIP_X = 0.25
"""Hip position ahead of (front) or behind (rear) the body centre [m] (the description)."""
FRONT = np.array([leg[0] == "f" for leg in LEGS])
"""Which legs of :data:`LEGS` are front legs (omni wheel ahead of the driving wheel)."""


def leg_pose(dx: float, phi: float) -> tuple[float, float]:
    """Joint 1 and 2 references [rad] for a wheel ``dx`` [m] ahead of the hip, L3 at ``phi``.

    ``phi`` is L3's angle from the vertical about the leg's y axis (joint 1 plus joint 2):
    negative tilts a front leg's omni wheel up (a rear leg's down), as the joints turn in
    the description. The driving wheel lies ``-L2 sin(j1) - L3 sin(phi)`` ahead of joint 1.
    """
    s = float(np.clip(-(dx + L3 * np.sin(phi)) / L2, -1.0, 1.0))
    a = float(np.arcsin(s))
    return a, phi - a


def leg_height(j1: float, j2: float) -> float:
    """Height of joint 1 over the driving wheel's centre [m] for joint angles [rad]."""
    return float(L2 * np.cos(j1) + L3 * np.cos(j1 + j2))


def crouch(height: float, front: bool) -> tuple[float, float]:
    """Joint 1 and 2 references [rad] that lower joint 1 to ``height`` [m] over the wheel.

    Joint 1 turns by ``a`` and joint 2 by ``-2 a`` (the wheel stays within 4 cm of under the
    hip) in the sense that lifts the omni wheel, so the foot rests on its driving wheel.
    """
    a = float(np.arccos(np.clip(height / (L2 + L3), 0.0, 1.0)))
    a = a if front else -a
    return a, -2.0 * a


class Phase(IntEnum):
    """The phases of one leg pair at one step (module docstring)."""

    ROLL = 0
    LIFT = 1
    PLACE = 2
    RAISE = 3
    CARRY = 4


@dataclass(frozen=True)
class HybridGait:
    """Options of the hybrid climb.

    Attributes:
        clearance: height of the lifted wheel's bottom over the step's top [m].
        lead: distance before the face at which the leading wheel starts to lift [m].
        over: how far a wheel's centre must be over the top before it is set down [m].
        dwell: time in ``place`` and in ``raise`` [s] (the state-space controller
            settles a joint step in about 1.2 s, Fig. 4.23).
        raise_tilt: L3's tilt past level in ``raise`` [rad] (lifts the other wheel by
            ``BAR sin(raise_tilt)`` over the wheel on the top).
        rate: bound on the joint reference change [rad/s] (steps through the state-space
            controller overshoot by 12 %, Fig. 4.22).
        speeds: forward speed [m/s] while a pair rolls, lifts, places, raises and carries
            (the slower pair's is sent).
    """

    clearance: float = 0.02
    lead: float = 0.25
    over: float = 0.02
    dwell: float = 0.5
    raise_tilt: float = 0.12
    rate: float = 2.0
    speeds: tuple[float, float, float, float, float] = (0.45, 0.25, 0.04, 0.04, 0.2)


class StepClimber:
    """Joint references and forward speed of the hybrid climb, every motion period.

    Args:
        steps: the steps in the order met: ``(face x [m], height [m])``, on a path along x.
        period: motion-control period [s].
        gait: the options.
    """

    def __init__(self, steps: Sequence[tuple[float, float]], period: float,
                 gait: HybridGait = HybridGait()) -> None:
        self.steps = [(float(x), float(h)) for x, h in steps]
        self.period = period
        self.gait = gait
        self.phase = {True: Phase.ROLL, False: Phase.ROLL}  # front pair, rear pair
        self.step = {True: 0, False: 0}
        self._since = {True: 0.0, False: 0.0}
        self._target = {True: (0.0, 0.0), False: (0.0, 0.0)}
        self.joint_ref = np.zeros((len(LEGS), 2))

    def _tilts(self, h: float) -> tuple[float, float]:
        """L3's tilt in ``lift`` (leading wheel ``clearance`` over the top) and in ``place``."""
        up = float(np.arcsin(min((h + self.gait.clearance) / BAR, 0.8)))
        return up, float(np.arcsin(min(h / BAR, 0.8)))

    def _advance(self, front: bool, x_body: float) -> None:
        """Move the pair's phase on from the body's x [m] and the time spent in the phase."""
        g = self.gait
        if self.step[front] >= len(self.steps):
            return
        face, h = self.steps[self.step[front]]
        hip = x_body + (HIP_X if front else -HIP_X)
        up, rest = self._tilts(h)
        phase = self.phase[front]
        # the leading wheel: a front leg's omni wheel, a rear leg's driving wheel
        lead_x = hip + (BAR * np.cos(up) if front else 0.0)
        nxt = phase
        if phase == Phase.ROLL and hip + (BAR + 0.05 if front else 0.05) >= face - g.lead:
            nxt = Phase.LIFT
        elif phase == Phase.LIFT and lead_x >= face + g.over:
            nxt = Phase.PLACE
        elif phase in (Phase.PLACE, Phase.RAISE) and self._since[front] >= g.dwell:
            nxt = Phase(phase + 1)
        elif phase == Phase.CARRY:
            # the trailing wheel: a front leg's driving wheel, a rear leg's omni wheel
            trail_x = hip + self._target[front][0] - (0.0 if front else BAR * np.cos(
                self.gait.raise_tilt))
            if trail_x >= face + g.over:
                nxt = Phase.ROLL
                self.step[front] += 1
        if nxt != phase:
            self.phase[front], self._since[front] = nxt, 0.0
            self._target[front] = self._pose(front, nxt, up, rest)
        else:
            self._since[front] += self.period

    def _pose(self, front: bool, phase: Phase, up: float, rest: float) -> tuple[float, float]:
        """``(dx, phi)`` of the pair's legs in ``phase`` (:func:`leg_pose`).

        A driving wheel on the ground or on the top keeps its place under the hip: its
        speed controller holds it to the body's speed, so a pose that moved it along the
        ground would push the leg against it. The omni wheels, free to roll, move: a front
        leg turns about its omni wheel on the top in ``raise`` (its x kept).
        """
        if phase in (Phase.LIFT, Phase.PLACE):
            return 0.0, (-up if phase == Phase.LIFT else -rest)
        if phase in (Phase.RAISE, Phase.CARRY):
            tilt = self.gait.raise_tilt
            dx = BAR * (np.cos(rest) - np.cos(tilt)) if front else 0.0
            return float(dx), tilt
        return 0.0, 0.0

    def _hip_height(self, front: bool) -> float | None:
        """Height of the pair's joint 1 over the floor in its pose [m]; None when it rolls."""
        phase = self.phase[front]
        if phase == Phase.ROLL or self.step[front] >= len(self.steps):
            return None
        h = self.steps[self.step[front]][1]
        dx, phi = self._target[front]
        height = leg_height(*leg_pose(dx, phi))
        if phase == Phase.LIFT:
            # front: the driving wheel on the floor; rear: the omni wheel on it
            return WHEEL_RADIUS + height - (0.0 if front else BAR * float(np.sin(phi)))
        if phase == Phase.PLACE:
            # the driving wheel on the floor (front) or on the top (rear)
            return WHEEL_RADIUS + height + (0.0 if front else h)
        # front: the omni wheel on the top; rear: the driving wheel on it
        return h + WHEEL_RADIUS + height + (BAR * float(np.sin(phi)) if front else 0.0)

    def __call__(self, x_body: float) -> float:
        """Update the phases and ``joint_ref`` (4, 2) for the body at ``x_body`` [m]; the
        forward speed [m/s].

        A rolling pair crouches (:func:`crouch`) to the other pair's hip height, so that the
        body stays level while the other lifts.
        """
        g = self.gait
        for front in (True, False):
            self._advance(front, x_body)
        for front in (True, False):
            goal = leg_pose(*self._target[front])
            other = self._hip_height(not front)
            if self.phase[front] == Phase.ROLL and other is not None:
                if other - WHEEL_RADIUS < L2 + L3:
                    goal = crouch(other - WHEEL_RADIUS, front)
            rows = FRONT if front else ~FRONT
            cur = self.joint_ref[rows]
            step = g.rate * self.period
            self.joint_ref[rows] = cur + np.clip(np.array(goal) - cur, -step, step)
        return min(g.speeds[self.phase[True]], g.speeds[self.phase[False]])
