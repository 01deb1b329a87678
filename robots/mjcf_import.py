"""Robots written in this project as MJCF files (robots/descriptions/*.xml).

Pinocchio reads the same file with ``pinocchio.buildModelFromMJCF``: the ``<freejoint>`` becomes a
free-flyer root, hinges become revolute joints, sites become frames. Every body's inertia is
written explicitly and the compiler option ``inertiafromgeom="false"`` is set, so both libraries
read the same numbers and the geoms carry contact only. Pinocchio ignores joint stiffness and
damping (passive forces); MuJoCo's ``qfrc_bias`` excludes them too.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import mujoco
import pinocchio as pin

from robots.plant import add_world
from robots.robot import Robot, assemble
from workbench.errors import ModelError

DESCRIPTIONS = Path(__file__).parent / "descriptions"
"""Directory of the project's own robot descriptions."""


def load_mjcf(
    name: str,
    contact_frames: Mapping[str, str],
    home_joints: Mapping[str, float],
    notes: tuple[str, ...] = (),
) -> Robot:
    """Load ``robots/descriptions/<name>.xml`` into Pinocchio and MuJoCo.

    Args:
        name: the catalogue name, also the file's stem.
        contact_frames: contact site name (a Pinocchio frame) -> MuJoCo geom touching the ground.
        home_joints: joint angles [rad] of the home pose (others zero).
        notes: modelling choices worth telling a user.

    Returns:
        The robot.

    Raises:
        ModelError: if either library rejects the file, or the two models do not pair up.
    """
    path = DESCRIPTIONS / f"{name}.xml"
    try:
        model = pin.buildModelFromMJCF(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio cannot read the MJCF: {exc}", path=str(path)) from exc

    def base_spec() -> mujoco.MjSpec:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except ValueError as exc:
            raise ModelError(f"MuJoCo cannot read the MJCF: {exc}", path=str(path)) from exc
        add_world(spec)
        return spec

    return assemble(name, path, model, base_spec, contact_frames, home_joints, notes)
