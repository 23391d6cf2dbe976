"""Tasks: what to track. Each gives rows `J qdot = v` for the current configuration.

A task holds its target (`set_target`, `set_target_from_configuration`, or a trajectory
through `clikqp.Tracking`); its weight and per-row costs weight its residual in a weighted QP.
"""

from clikqp.tasks.base import Task
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask

__all__ = ["OrientationTask", "PoseTask", "PositionTask", "PostureTask", "Task"]
