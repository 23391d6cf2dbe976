"""Tasks: what to track. Each gives rows `J qdot = v` for the current configuration.

A task holds its target (`set_target`, `set_target_from_configuration`, or a trajectory
through `clikqp.Tracking`); its weight and per-row costs weight its residual in a weighted QP.
"""

from clikqp.tasks.base import Task
from clikqp.tasks.com import ComTask
from clikqp.tasks.damping import DampingTask, LowAccelerationTask
from clikqp.tasks.held_frame import HeldFrameTask
from clikqp.tasks.linear_holonomic import JointCouplingTask, LinearHolonomicTask
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tasks.relative_frame import RelativeFrameTask

__all__ = [
    "ComTask",
    "DampingTask",
    "HeldFrameTask",
    "JointCouplingTask",
    "LinearHolonomicTask",
    "LowAccelerationTask",
    "OrientationTask",
    "PoseTask",
    "PositionTask",
    "PostureTask",
    "RelativeFrameTask",
    "Task",
]
