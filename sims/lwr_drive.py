"""Wheeled-mode drive of the legged-wheeled robot: body velocity to 16 motor voltages.

The chain of Figs. 3.8 and 4.11 in 002_af88d1007f7aae78.txt: every motion period (40 ms)
the body velocity ``(v, v_n, omega)`` becomes, through the kinematic model (3.9)-(3.12)
(``formulations.OmniKinematics``, with the +-90 deg flip of section 4.4.2.1), the hip angle
and wheel speed references of every leg; every 10 ms the low-level controllers
(:mod:`sims.lwr_lowlevel`) turn them into voltages. The non-rigid joints are held at the
wheeled-mode pose (joints 1 and 2 at 0, see :mod:`sims.lwr_plant`). A body velocity of
exactly zero keeps the last hip angles ((3.12) has no angle for a wheel at rest).
"""

from __future__ import annotations

import numpy as np

from formulations.omni_kinematics import OmniKinematics
from sims.lwr_lowlevel import K_TUNED, LowLevel
from sims.lwr_plant import WHEEL_RADIUS, LwrPlant, wheel_positions
from sims.lwr_tracking import BodyVelocity
from sims.scenario import Physics


class WheeledDrive:
    """Body-velocity commands to voltages, at the low-level and motion periods of 002.

    Args:
        plant: index maps of the compiled plant.
        ss_gains: K of the non-rigid joints ((4.9) by default).
    """

    def __init__(self, plant: LwrPlant, ss_gains: np.ndarray = K_TUNED) -> None:
        self.kinematics = OmniKinematics(wheel_positions(), WHEEL_RADIUS)
        self.low = LowLevel(plant, ss_gains)

    def set_velocity(self, cmd: BodyVelocity) -> None:
        """New hip and wheel references from a body velocity (one motion period)."""
        w = self.kinematics.wheel_commands(cmd.v, cmd.v_n, cmd.omega)
        if cmd.v or cmd.v_n or cmd.omega:
            self.low.hip_ref[:] = w.angle
        self.low.wheel_ref[:] = w.rate

    def __call__(self, physics: Physics) -> np.ndarray:
        """The 16 voltages of this 10 ms period."""
        return self.low(physics)
