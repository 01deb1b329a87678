"""What an lwr controller is built with and what it reads from an observation.

Every lwr scenario observes the robot in Pinocchio's conventions of ``robots.load("lwr")``
(``q`` (39,), ``v`` (38,): the free-flyer body, then per leg of :data:`LEGS` the hip, joint 1
and its spring, joint 2 and its spring, the driving wheel, the omni wheel's roll and spin);
the joint-step's body, welded in the air, is observed at its fixed pose with zero velocity.
Sensors by name (each scenario's docstring lists the ones it gives):

- ``pose``: the body's planar pose ``(x [m], y [m], theta [rad])`` in the world, the
  localisation of section 4.4.2.1 (GetRobotX, GetRobotY, GetRobotTheta), wheeled scenarios;
- ``people``: ``(x, y, radius)`` rows of the people the robot sees [m] (``lwr-ward*``);
- ``people_velocity``: their velocities ``(vx, vy)`` [m/s];
- ``segments``: the known walls, furniture and obstacles as segments ``(x1, y1, x2, y2)`` [m];
- ``segment_offsets``: per segment, the distance from it to the face [m] (half a wall's
  thickness for a wall's centre line, 0 for a box's face).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

import robots
from sims.controller import Setup
from sims.lwr.plant import LEGS, ROBOT


@dataclass(frozen=True)
class LwrJoints:
    """Where each joint of the lwr sits in Pinocchio's ``q`` and ``v``, legs in :data:`LEGS` order.

    Attributes:
        hip_q: hip (joint 0) positions in ``q``, (4,).
        wheel_v: driving wheels in ``v``, (4,).
        nr_q: joints 1 and 2 (motor side) in ``q``, (4, 2).
        nr_v: the same in ``v``, (4, 2).
        spring_q: their springs in ``q``, (4, 2).
        spring_v: in ``v``, (4, 2).
    """

    hip_q: np.ndarray
    wheel_v: np.ndarray
    nr_q: np.ndarray
    nr_v: np.ndarray
    spring_q: np.ndarray
    spring_v: np.ndarray

    @classmethod
    def from_model(cls, model: pin.Model) -> LwrJoints:
        """The index maps of the lwr's Pinocchio model, by joint name."""

        def idx(name: str, velocity: bool) -> int:
            joint = model.joints[model.getJointId(name)]
            return int(joint.idx_v if velocity else joint.idx_q)

        def pairs(suffix: str, velocity: bool) -> np.ndarray:
            return np.array([[idx(f"{leg}_{j}{suffix}", velocity) for j in ("j1", "j2")]
                             for leg in LEGS])

        return cls(
            hip_q=np.array([idx(f"{leg}_hip", False) for leg in LEGS]),
            wheel_v=np.array([idx(f"{leg}_wheel", True) for leg in LEGS]),
            nr_q=pairs("", False),
            nr_v=pairs("", True),
            spring_q=pairs("_spring", False),
            spring_v=pairs("_spring", True),
        )

    def hip_angles(self, q: np.ndarray) -> np.ndarray:
        """Hip (steering) joint angles theta_0 [rad], (4,)."""
        return q[self.hip_q]

    def wheel_rates(self, v: np.ndarray) -> np.ndarray:
        """Driving-wheel spin rates omega_3 [rad/s], (4,)."""
        return v[self.wheel_v]

    def nonrigid_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """The controller states of (4.5)-(4.8) for joints 1 and 2 of every leg, each (4, 2).

        Returns:
            ``theta_rel`` (motor side, (4.5)), ``omega_rel`` (4.6), ``theta_abs`` (motor
            plus spring, (4.7)), ``omega_abs`` (4.8) [rad, rad/s].
        """
        th_rel, w_rel = q[self.nr_q], v[self.nr_v]
        return th_rel, w_rel, th_rel + q[self.spring_q], w_rel + v[self.spring_v]


@dataclass(frozen=True)
class LwrSetup(Setup):
    """The lwr controller's :class:`~sims.controller.Setup`: ``robot`` is ``robots.load("lwr")``.

    Attributes:
        joints: the joints' places in the observation's ``q`` and ``v``.
    """

    joints: LwrJoints = field(
        default_factory=lambda: LwrJoints.from_model(robots.load(ROBOT).model)
    )
