"""Control problems posed as QPs: each has a matrix form (fast) and a cvxpy reference form.

The control laws that are not QPs (robust terms, adaptive robust control, LQ preview,
omni-wheel kinematics, footstep plans) are in :mod:`formulations.laws`.
"""

from formulations.cbf_safety_filter import CbfSafetyFilter, SafeVelocity, closest_on_segments
from formulations.cvxpy_form import CvxpyForm
from formulations.examples import VelocityIK, velocity_ik_cvxpy
from formulations.formulation import Formulation
from formulations.friction_pyramid import ForceCommand, FrictionPyramid, pyramid_rows, wrench_map
from formulations.preview_zmp_qp import PreviewZmpQP, ZmpCommand, condensed_matrices
from formulations.robust_clf_qp import ClfCommand, RobustClfQP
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
    "AllocationCommand",
    "CbfSafetyFilter",
    "ClfCommand",
    "ClosedForm",
    "CvxpyForm",
    "ForceCommand",
    "Formulation",
    "FrictionPyramid",
    "PreviewZmpQP",
    "RobustClfQP",
    "SafeVelocity",
    "TaskWeights",
    "Tasks",
    "VelocityIK",
    "WheelAllocation",
    "WholeBodyCommand",
    "WholeBodyID",
    "ZmpCommand",
    "closed_form",
    "closest_on_segments",
    "condensed_matrices",
    "nominal_normal_forces",
    "pd_tasks",
    "pyramid_rows",
    "skid_steer_positions",
    "velocity_ik_cvxpy",
    "wrench_map",
]
