"""The skid-steer plant of 003_bb7750d12d53ccc7.txt in MuJoCo: robot, ground, wheel loads.

The robot is ``robots.load("skidsteer4wd")`` (rigid chassis, no suspension, four wheels
driven by torque motors, wheels 1-4 = front-left, front-right, rear-left, rear-right as
in (4)). The scenario adds the motor and reducer friction of the wheel dynamics (6)
to each wheel joint (viscous ``c_ri`` as joint damping, Coulomb ``A_fi`` as joint
friction loss), with the values identified in Section IV.B, read as N m s/rad and N m
(the document gives them in driver volts; see the report). Two grounds: the flat floor
of ``robots`` (Set 1) or a rough seeded heightfield on which wheels lose contact (Set 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

import robots
from sims.scenario import Physics

ROBOT = "skidsteer4wd"
HALF_WIDTH = 0.25
"""``w`` of (4) [m]: half the distance between left and right wheels."""
LF = 0.2
"""Centre of mass to front axle [m]."""
LR = 0.2
"""Centre of mass to rear axle [m]."""
MASS = 120.0
"""``M`` [kg]."""
YAW_INERTIA = 5.0
"""``J`` [kg m^2]."""
RADIUS = 0.16
"""Wheel radius ``r`` [m]."""
CONTROL_PERIOD = 0.012
"""``Ts`` of Section IV.B [s]."""
WHEEL_DAMPING = (0.27, 0.12, 0.10, 0.16)
"""``c_ri`` of (6), Section IV.B [N m s/rad] (the document's V/(m/s) read as N m s/rad)."""
WHEEL_COULOMB = (1.58, 0.77, 0.60, 0.80)
"""``A_fi`` of (6), Section IV.B [N m] (the document's V read as N m)."""
WHEEL_POSITIONS = np.array(
    [[LF, HALF_WIDTH], [LF, -HALF_WIDTH], [-LR, HALF_WIDTH], [-LR, -HALF_WIDTH]]
)
"""Wheel ground contacts relative to the centre of mass, wheels 1-4 of (4) [m]."""
LEFT = np.array([True, False, True, False])
"""Wheels 1 and 3 are on the left (``omega_di = (v_xd - omega_d w) / r`` in (24))."""


@dataclass(frozen=True)
class Terrain:
    """A rough heightfield: smoothed seeded noise.

    Attributes:
        amplitude: peak-to-peak height [m].
        half_size: half the side of the square field [m].
        cells: grid points per side.
        correlation: standard deviation of the Gaussian smoothing [m] (bump size).
        friction: sliding friction coefficient of the ground; the field has contact priority,
            so it overrides the wheels' coefficient (MuJoCo otherwise takes the larger one).
    """

    amplitude: float = 0.06
    half_size: float = 2.0
    cells: int = 81
    correlation: float = 0.15
    friction: float = 1.0

    def heights(self, random_state: np.random.Generator) -> np.ndarray:
        """Normalised heights in [0, 1], shape (cells, cells), drawn from ``random_state``."""
        noise = random_state.standard_normal((self.cells, self.cells))
        spacing = 2.0 * self.half_size / (self.cells - 1)
        sigma = self.correlation / spacing
        k = np.fft.fftfreq(self.cells)
        gain = np.exp(-2.0 * (np.pi * sigma) ** 2 * (k[:, None] ** 2 + k[None, :] ** 2))
        smooth = np.real(np.fft.ifft2(np.fft.fft2(noise) * gain))
        smooth -= smooth.min()
        return smooth / smooth.max()


class Plant:
    """The wheels' contact geoms in a compiled skid-steer model, and their measured loads.

    Args:
        physics: the compiled plant from :func:`build`.
    """

    def __init__(self, physics: Physics) -> None:
        model = physics.model
        robot = robots.load(ROBOT)
        self.wheel_geoms = np.array(
            [model.geom(robot.mj_contact_geoms[f]).id for f in robot.contact_frames], dtype=int
        )
        self._force = np.zeros(6)
        self._wheel_of_geom = {int(g): i for i, g in enumerate(self.wheel_geoms)}

    def normal_forces(self, physics: Physics) -> np.ndarray:
        """Measured ground normal force on each wheel [N] (0 for a lifted wheel)."""
        model, data = physics.model, physics.data
        out = np.zeros(4)
        lookup = self._wheel_of_geom
        for i, (g1, g2) in enumerate(data.contact.geom.tolist()):
            wheel = lookup.get(g1, lookup.get(g2))
            if wheel is not None:
                mujoco.mj_contactForce(model, data, i, self._force)
                out[wheel] += self._force[0]
        return out


def build(terrain: Terrain | None, random_state: np.random.Generator) -> Physics:
    """Compile the plant: the robot with wheel friction (6) on flat ground or a heightfield.

    Args:
        terrain: None for the flat floor (Set 1), else the rough field (Set 2).
        random_state: draws the heightfield.

    Returns:
        The physics, at the robot's home pose (on a rough field: dropped onto the ground
        by the scenario's ``initialize_episode``).
    """
    spec = robots.load(ROBOT).mj_spec()
    for joint, damping, coulomb in zip(
        robots.load(ROBOT).actuated_joints, WHEEL_DAMPING, WHEEL_COULOMB, strict=True
    ):
        spec.joint(joint).damping = [damping, 0.0, 0.0]
        spec.joint(joint).frictionloss = coulomb
    if terrain is not None:
        spec.delete(spec.geom("floor"))
        heights = terrain.heights(random_state)
        spec.add_hfield(
            name="rough",
            size=[terrain.half_size, terrain.half_size, terrain.amplitude, 0.1],
            nrow=terrain.cells,
            ncol=terrain.cells,
            userdata=heights.ravel().tolist(),
        )
        spec.worldbody.add_geom(
            name="rough",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="rough",
            rgba=[0.55, 0.5, 0.4, 1.0],
            friction=[terrain.friction, 0.005, 0.0001],
            priority=1,
        )
    # Isotropic Coulomb friction at the tyre (an elliptic cone): a pyramid would let a
    # wheel push harder diagonally than along or across its axis.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(robots.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    return Physics(model, data)
