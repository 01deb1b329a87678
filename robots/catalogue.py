"""The catalogue of robots: names, cached loading, and the rows of ``workbench list robots``."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from robots.mjcf_import import load_mjcf
from robots.robot import Robot
from robots.urdf_import import ContactPoint, load_urdf
from workbench.errors import ModelError


def _skidsteer4wd() -> Robot:
    """The skid-steer robot of 003_bb7750d12d53ccc7.txt (Section IV parameters)."""
    wheels = ("fl", "fr", "rl", "rr")
    return load_mjcf(
        "skidsteer4wd",
        contact_frames={f"{w}_wheel_center": f"{w}_wheel" for w in wheels},
        home_joints={},
        notes=("wheel mass, width and torque limit are not in 003; chosen in the description",),
    )


def _lwr() -> Robot:
    """The legged-wheeled quadruped of 002_af88d1007f7aae78.txt; contact at 8 wheel centres."""
    legs = ("fl", "fr", "rl", "rr")
    contacts = {f"{leg}_{w}_center": f"{leg}_{w}" for leg in legs for w in ("wheel", "omni")}
    return load_mjcf(
        "lwr",
        contact_frames=contacts,
        home_joints={},
        notes=(
            "Pinocchio has no joint springs: the non-rigid joints' spring-dampers (Table 4.2) act "
            "in the MuJoCo plant only, as passive forces outside the bias forces",
            "omni wheels: passive roller + spin joints with a sphere, not anisotropic friction",
        ),
    )


def _minihumanoid() -> Robot:
    """The Bioloid-scale biped of 001_f61f3f659a58f28f.txt; contact at the sole corners of (12)."""
    corners = [f"{side}_sole_f{i}" for side in ("l", "r") for i in range(1, 5)]
    return load_mjcf(
        "minihumanoid",
        contact_frames={c: c for c in corners},
        home_joints={},
        notes=(
            "link lengths, masses and inertias are not in 001; chosen for m = 1.5 kg, zc = 0.18 m",
        ),
    )


def _feet(names: tuple[str, ...], radius: float, sphere_z: float = 0.0) -> list[ContactPoint]:
    """Point feet: a sphere of ``radius`` at each foot frame (centre ``sphere_z`` above it)."""
    return [ContactPoint(n, n, radius, sphere_offset=(0.0, 0.0, sphere_z)) for n in names]


def _solo12() -> Robot:
    """ODRI Solo12; torque limit 2.7 N m (0.025 N m/A x 9:1 gear x 12 A), the URDF says 1000."""
    feet = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    return load_urdf("solo12", "solo12", _feet(feet, 0.016), "standing", torque_limit=2.7)


def _go2() -> Robot:
    """Unitree Go2; foot spheres of radius 0.022 m at the foot frames."""
    feet = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
    return load_urdf("go2", "go2", _feet(feet, 0.022), "standing")


def _anymal() -> Robot:
    """ANYmal B; the URDF's own foot spheres (radius 0.031 m, centre 0.02325 m above the frame)."""
    feet = ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT")
    return load_urdf("anymal", "anymal", _feet(feet, 0.031, 0.02325), "standing")


TALOS_SOLE_CORNERS = ((0.10, 0.062), (0.10, -0.062), (-0.11, 0.062), (-0.11, -0.062))
"""Sole corner positions (x, y) [m] in Talos' sole frames: inside the footprint of the foot mesh
(x from -0.116 to 0.105 m, y +-0.067 m, measured on the leg_*_6_link mesh)."""


def _talos() -> Robot:
    """PAL Talos (reduced URDF); four spheres of radius 5 mm inside each sole's corners."""
    radius = 0.005
    corners = [
        ContactPoint(
            f"{side}_sole_{tag}",
            f"{side}_sole_link",
            radius,
            offset=(x, y, 0.0),
            sphere_offset=(0.0, 0.0, radius),
        )
        for side in ("left", "right")
        for tag, (x, y) in zip(("fl", "fr", "rl", "rr"), TALOS_SOLE_CORNERS, strict=True)
    ]
    return load_urdf("talos", "talos", corners, "half_sitting")


_BUILDERS: dict[str, Callable[[], Robot]] = {
    "anymal": _anymal,
    "go2": _go2,
    "lwr": _lwr,
    "minihumanoid": _minihumanoid,
    "skidsteer4wd": _skidsteer4wd,
    "solo12": _solo12,
    "talos": _talos,
}


def names() -> list[str]:
    """The catalogue's robot names, sorted."""
    return sorted(_BUILDERS)


@cache
def _load(name: str) -> Robot:
    return _BUILDERS[name]()


def load(name: str) -> Robot:
    """Load a robot of the catalogue (built once per process, then shared).

    Args:
        name: a name from :func:`names`.

    Returns:
        The robot. It is shared: copy ``model``/``data`` before changing them.

    Raises:
        ModelError: if ``name`` is not in the catalogue (the message lists it), or the
            description cannot be loaded.
    """
    if name not in _BUILDERS:
        raise ModelError(f"unknown robot {name!r}; the catalogue is: {', '.join(names())}")
    return _load(name)


def catalogue_table() -> list[dict]:
    """One row per robot for ``workbench list robots``: name, dof (nv), mass [kg], contact frames.

    Returns:
        Rows ``{"name", "dof", "mass", "contact_frames"}``, in :func:`names` order.
    """
    rows = []
    for name in names():
        robot = load(name)
        rows.append(
            {
                "name": name,
                "dof": robot.model.nv,
                "mass": robot.mass,
                "contact_frames": list(robot.contact_frames),
            }
        )
    return rows
