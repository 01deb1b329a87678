"""Control problems posed as QPs: each has a matrix form (fast) and a cvxpy reference form."""

from formulations.cvxpy_form import CvxpyForm
from formulations.formulation import Formulation
from formulations.friction_pyramid import ForceCommand, FrictionPyramid, pyramid_rows, wrench_map
from formulations.wheel_allocation import (
    AllocationCommand,
    ClosedForm,
    WheelAllocation,
    closed_form,
    nominal_normal_forces,
    skid_steer_positions,
)

__all__ = [
    "AllocationCommand",
    "ClosedForm",
    "CvxpyForm",
    "ForceCommand",
    "Formulation",
    "FrictionPyramid",
    "WheelAllocation",
    "closed_form",
    "nominal_normal_forces",
    "pyramid_rows",
    "skid_steer_positions",
    "wrench_map",
]
