"""Trajectories feeding tasks: the target and feed-forward velocity of each step."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.tasks.base import Task
from clikqp.trajectories import Trajectory

__all__ = ["Tracking"]


@dataclass(frozen=True)
class Tracking:
    """A task following a trajectory: at time t the task's target is the trajectory's.

    Args:
        task: the task whose target the trajectory sets (its position and/or rotation).
        trajectory: the trajectory (:class:`~clikqp.trajectories.ClosedCurve` or any
            :class:`~clikqp.trajectories.Trajectory`).
    """

    task: Task
    trajectory: Trajectory

    def __post_init__(self) -> None:
        if not isinstance(self.task, Task):
            raise ModelInputError(f"Tracking needs a Task, got {self.task!r}")
        if not isinstance(self.trajectory, Trajectory):
            raise ModelInputError(f"Tracking needs a Trajectory, got {self.trajectory!r}")

    def update(self, t: float) -> None:
        """Set the task's target and feed-forward velocity to the trajectory's at t (s)."""
        self.task.feed(self.trajectory.evaluate(t))

    def desired_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the desired positions (N, 3) m and rotations (N, 3, 3) at times (N,) s."""
        return self.trajectory.evaluate_many(times)


def as_trackings(tracking: Tracking | Sequence[Tracking]) -> tuple[Tracking, ...]:
    """Return one or several trackings as a non-empty tuple, or raise ModelInputError."""
    if isinstance(tracking, Tracking):
        return (tracking,)
    items = tuple(tracking) if isinstance(tracking, list | tuple) else ()
    if not items or not all(isinstance(item, Tracking) for item in items):
        raise ModelInputError(f"expected one or more Tracking(task, trajectory), got {tracking!r}")
    return items
