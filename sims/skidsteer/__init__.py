"""The skid-steer family (003): the four-wheel robot's plant, controllers C1-C3, report."""

from sims.skidsteer.controllers import (
    ArcReference,
    Gains,
    PlanarState,
    Reference,
    SkidSteerController,
    SkidsteerSetup,
    planar_state,
)

__all__ = [
    "ArcReference",
    "Gains",
    "PlanarState",
    "Reference",
    "SkidSteerController",
    "SkidsteerSetup",
    "planar_state",
]
