"""Full pose of the end frame: position rows then orientation rows."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.tasks.base import Task
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.position import PositionTask
from clikqp.trajectories import Trajectory


class PoseTask(Task):
    """Track position (3 rows, m) and orientation (3 rows, rad) of one trajectory."""

    dim = 6

    def __init__(
        self,
        trajectory: Trajectory,
        position_gain: float = 1.0,
        orientation_gain: float = 1.0,
        weight: float = 1.0,
        orientation_weight: float = 1.0,
        error: str = "log",
    ) -> None:
        super().__init__(position_gain, weight)
        self.position = PositionTask(trajectory, gain=position_gain)
        self.orientation = OrientationTask(trajectory, gain=orientation_gain, error=error)
        self.trajectory = trajectory
        # Row scaling: orientation_weight trades metres against radians in weighted QPs.
        self.row_scale = np.sqrt(np.r_[np.ones(3), np.full(3, float(orientation_weight))])

    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, n) and v (6,), orientation rows scaled by sqrt(orientation_weight)."""
        jacobian, velocity = self._buffers(config.nq)
        jacobian[:3], velocity[:3] = self.position.compute(config, t)
        jacobian[3:], velocity[3:] = self.orientation.compute(config, t)
        if self.row_scale[3] != 1.0:
            jacobian *= self.row_scale[:, None]
            velocity *= self.row_scale
        return jacobian, velocity

    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return (position error m, orientation error rad), shape (6,)."""
        return np.r_[self.position.error(config, t), self.orientation.error(config, t)]

    def error_norms(self, config: Configuration, t: float) -> tuple[float, float]:
        """Return (position error norm m, geodesic orientation error rad)."""
        return self.position.error_norms(config, t)[0], self.orientation.error_norms(config, t)[1]
