"""The catalogue of robots: names, cached loading, and the rows of ``workbench list robots``."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from robots.mjcf_import import load_mjcf
from robots.robot import Robot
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


_BUILDERS: dict[str, Callable[[], Robot]] = {
    "skidsteer4wd": _skidsteer4wd,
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
