"""Control laws that are not QPs: closed forms the QP formulations and the controllers build on.

- :mod:`~formulations.laws.robust_terms`: 000's bounded-gain robust terms, (10)-(11) and (24)-(25).
- :mod:`~formulations.laws.adaptive_robust`: 003's adaptive robust control with projection (16).
- :mod:`~formulations.laws.preview_control`: 001's cart-table model and LQ preview gains.
- :mod:`~formulations.laws.omni_kinematics`: 002's omni-wheel table kinematics.
- :mod:`~formulations.laws.footstep_plan`: footstep plans and their ZMP references.
"""

from formulations.laws.adaptive_robust import AdaptiveRobustControl, ArcOutput, projection
from formulations.laws.footstep_plan import ZmpPlan, footstep_plan
from formulations.laws.omni_kinematics import OmniKinematics, WheelCommands, table_positions
from formulations.laws.preview_control import (
    CartTable,
    PreviewController,
    PreviewGains,
    augmented_system,
    cart_table,
    gains_from_riccati,
    preview_gains,
)
from formulations.laws.robust_terms import (
    RobustTerms,
    RobustTrackingLaw,
    boundary_layer_terms,
    discontinuous_terms,
    uncertainty_basis,
)

__all__ = [
    "AdaptiveRobustControl",
    "ArcOutput",
    "CartTable",
    "OmniKinematics",
    "PreviewController",
    "PreviewGains",
    "RobustTerms",
    "RobustTrackingLaw",
    "WheelCommands",
    "ZmpPlan",
    "augmented_system",
    "boundary_layer_terms",
    "cart_table",
    "discontinuous_terms",
    "footstep_plan",
    "gains_from_riccati",
    "preview_gains",
    "projection",
    "table_positions",
    "uncertainty_basis",
]
