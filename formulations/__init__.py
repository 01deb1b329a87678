"""Control problems posed as QPs: each has a matrix form (fast) and a cvxpy reference form."""

from formulations.adaptive_robust import AdaptiveRobustControl, ArcOutput, projection
from formulations.cbf_safety_filter import CbfSafetyFilter, SafeVelocity, closest_on_segments
from formulations.cvxpy_form import CvxpyForm
from formulations.examples import VelocityIK, velocity_ik_cvxpy
from formulations.footstep_plan import ZmpPlan, footstep_plan
from formulations.formulation import Formulation
from formulations.friction_pyramid import ForceCommand, FrictionPyramid, pyramid_rows, wrench_map
from formulations.omni_kinematics import OmniKinematics, WheelCommands, table_positions
from formulations.preview_control import (
    CartTable,
    PreviewController,
    PreviewGains,
    augmented_system,
    cart_table,
    gains_from_riccati,
    preview_gains,
)
from formulations.preview_zmp_qp import PreviewZmpQP, ZmpCommand, condensed_matrices
from formulations.robust_clf_qp import ClfCommand, RobustClfQP
from formulations.robust_terms import (
    RobustTerms,
    RobustTrackingLaw,
    boundary_layer_terms,
    discontinuous_terms,
    uncertainty_basis,
)
from formulations.wheel_allocation import (
    AllocationCommand,
    ClosedForm,
    WheelAllocation,
    closed_form,
    nominal_normal_forces,
    skid_steer_positions,
)
from formulations.whole_body_id import Tasks, TaskWeights, WholeBodyCommand, WholeBodyID, pd_tasks

__all__ = [
    "AdaptiveRobustControl",
    "AllocationCommand",
    "ArcOutput",
    "CartTable",
    "CbfSafetyFilter",
    "ClfCommand",
    "ClosedForm",
    "CvxpyForm",
    "ForceCommand",
    "Formulation",
    "FrictionPyramid",
    "OmniKinematics",
    "PreviewController",
    "PreviewGains",
    "PreviewZmpQP",
    "RobustClfQP",
    "RobustTerms",
    "RobustTrackingLaw",
    "SafeVelocity",
    "TaskWeights",
    "Tasks",
    "VelocityIK",
    "WheelAllocation",
    "WheelCommands",
    "WholeBodyCommand",
    "WholeBodyID",
    "ZmpCommand",
    "ZmpPlan",
    "augmented_system",
    "boundary_layer_terms",
    "cart_table",
    "closed_form",
    "closest_on_segments",
    "condensed_matrices",
    "discontinuous_terms",
    "footstep_plan",
    "gains_from_riccati",
    "nominal_normal_forces",
    "pd_tasks",
    "preview_gains",
    "projection",
    "pyramid_rows",
    "skid_steer_positions",
    "table_positions",
    "uncertainty_basis",
    "velocity_ik_cvxpy",
    "wrench_map",
]
