"""The whole-body QP composed of tasks, contacts and limits (pink / mink / TSID style)."""

from formulations.wbc.contacts import Contact, PointContact, SurfaceContact
from formulations.wbc.limits import JointLimits, TorqueLimits
from formulations.wbc.tasks import ComTask, FrameTask, MomentumTask, PostureTask, Task
from formulations.wbc.whole_body_qp import FORMULATIONS, WholeBodyQP, WholeBodySolution

__all__ = [
    "FORMULATIONS",
    "ComTask",
    "Contact",
    "FrameTask",
    "JointLimits",
    "MomentumTask",
    "PointContact",
    "PostureTask",
    "SurfaceContact",
    "Task",
    "TorqueLimits",
    "WholeBodyQP",
    "WholeBodySolution",
]
