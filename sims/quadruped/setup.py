"""What a quadruped controller is built for: :class:`QuadrupedSetup`, and what it is stepped with.

A quadruped controller (the built-in ones of :mod:`sims.quadruped.controller` and
:mod:`sims.quadruped.trot`, or a user's :class:`sims.Controller`) is reset with a
:class:`QuadrupedSetup` and stepped with :class:`sims.Observation`\\ s whose

- ``q``, ``v`` are the measured state in Pinocchio's conventions for ``setup.robot.model``
  (free flyer: position, quaternion ``x y z w``, joints; base-frame linear velocity);
- ``sensors`` holds :data:`FOOT_FORCE` (each foot's contact normal force [N] from the plant,
  contact order of ``setup.feet``) and :data:`FOOT_CONTACT` (1.0 where that force exceeds
  :data:`CONTACT_FORCE`);
- ``reference`` is the scenario's reference at ``t``: a
  :class:`sims.quadruped.gait.BodyFootReference` (trunk pose and velocity, foot targets,
  stance flags) for stand, push and crawl, a
  :class:`sims.quadruped.trot_gait.TrotReference` (commanded motion and contact schedule)
  for the trot.

A command is the joint torques, ``Command.ctrl`` (na,) [N m] in the order of
``setup.actuators`` (the robot's ``actuated_joints``, the order of ``q[7:]``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from robots import Robot
from sims.controller import Observation, Setup
from sims.quadruped.plant import RobustBounds
from solvers.factory import BackendFactory

FOOT_FORCE = "foot_force"
"""Sensor name: each foot's contact normal force [N] (4,), measured by the plant."""

FOOT_CONTACT = "foot_contact"
"""Sensor name: 1.0 for a foot whose normal force exceeds :data:`CONTACT_FORCE`, else 0.0 (4,)."""

CONTACT_FORCE = 0.5
"""A foot pressing harder than this is in contact [N]."""


def _flat(x: float, y: float) -> float:
    return 0.0


@dataclass(frozen=True)
class QuadrupedSetup(Setup):
    """:class:`sims.Setup` of the quadruped family (module docstring for the observations).

    Attributes:
        robot: the nominal :class:`robots.Robot` (``robot.model`` the Pinocchio model,
            ``robot.q0`` the home configuration); the plant differs from it on purpose.
        feet: the foot frame names of ``robot.model`` in contact order (FL, FR, HL, HR).
        foot_ids: their Pinocchio frame ids.
        mass: the model's total mass [kg].
        torque_limits: (na,) [N m].
        mu: the foot friction coefficient the controller assumes [-].
        mu_pyramid: the coefficient the built-in controllers plan their friction pyramids
            with (``mu * friction_margin``) [-].
        bounds: ``rho``, ``w`` (and the parameter scale) of (2)-(4) of
            000_98b9b23efc42d050.txt covering the plant's mismatch.
        base0: trunk position at home (3,) [m].
        feet0: foot positions at home (4, 3) [m].
        stand_height: trunk height above the feet at home [m].
        height_map: ground height [m] under a world ``(x, y)`` (the terrain map a robot's
            perception would give; 0 on flat ground).
    """

    feet: tuple[str, ...] = ()
    foot_ids: tuple[int, ...] = ()
    mass: float = 0.0
    torque_limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mu: float = 0.6
    mu_pyramid: float = 0.3
    bounds: RobustBounds | None = None
    base0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    feet0: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    stand_height: float = 0.0
    height_map: Callable[[float, float], float] = _flat

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        backends: BackendFactory,
        observation: Observation,
        *,
        control_period: float = 0.001,
        mu: float = 0.6,
        mu_pyramid: float = 0.3,
        bounds: RobustBounds | None = None,
        scenario: str = "",
        params: Any = None,
        height_map: Callable[[float, float], float] = _flat,
    ) -> QuadrupedSetup:
        """The setup of ``robot`` with its home pose, feet, mass and limits filled in."""
        model = robot.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, robot.q0)
        ids = tuple(int(model.getFrameId(f)) for f in robot.contact_frames)
        feet0 = np.array([data.oMf[i].translation for i in ids])
        base0 = robot.q0[:3].copy()
        return cls(
            scenario=scenario, control_period=control_period, backends=backends,
            actuators=tuple(robot.actuated_joints), observation=observation, robot=robot,
            params=params, feet=tuple(robot.contact_frames), foot_ids=ids,
            mass=float(pin.computeTotalMass(model)),
            torque_limits=np.asarray(robot.torque_limits, dtype=float), mu=mu,
            mu_pyramid=mu_pyramid, bounds=bounds, base0=base0, feet0=feet0,
            stand_height=float(base0[2] - feet0[:, 2].mean()), height_map=height_map,
        )
