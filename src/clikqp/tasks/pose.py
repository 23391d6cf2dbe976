"""Full pose of the end frame: position rows then orientation rows."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.tasks.base import Task, geodesic_angles
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.position import PositionTask
from clikqp.trajectories import Trajectory


class PoseTask(Task):
    """Track position (3 rows, m) and orientation (3 rows, rad) of one trajectory.

    `orientation_weight` scales the orientation rows' residual (rad against m) in weighted
    QPs: the rows are multiplied by its square root.
    """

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
        self.position_gain = float(position_gain)
        self.orientation_gain = float(orientation_gain)
        self.orientation_scale = float(np.sqrt(orientation_weight))
        self._direct = error == "log" and self.orientation_scale == 1.0

    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, n) and v (6,); do not modify J (it may be the configuration's own)."""
        if not self._direct:
            jacobian, velocity = self._buffers(config.nq)
            jacobian[:3], velocity[:3] = self.position.compute(config, t)
            jacobian[3:], velocity[3:] = self.orientation.compute(config, t)
            jacobian[3:] *= self.orientation_scale
            velocity[3:] *= self.orientation_scale
            return jacobian, velocity
        # Log error with unit weight: the task Jacobian is the frame Jacobian itself.
        sample = self.trajectory.evaluate(t)
        twist = sample.twist
        if twist is None:
            twist = np.concatenate((sample.velocity, sample.angular_velocity))
        kernels.pose_velocity(
            self._velocity, config.position, config.rotation, sample.position, sample.rotation,
            twist, self.position_gain, self.orientation_gain,
        )
        return config.jacobian, self._velocity

    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return (position error m, orientation error rad), shape (6,)."""
        return np.r_[self.position.error(config, t), self.orientation.error(config, t)]

    def error_norms(self, config: Configuration, t: float) -> tuple[float, float]:
        """Return (position error norm m, geodesic orientation error rad)."""
        return self.position.error_norms(config, t)[0], self.orientation.error_norms(config, t)[1]

    def error_norms_many(
        self, times: np.ndarray, positions: np.ndarray, rotations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m and geodesic orientation errors (N,) rad."""
        desired_positions, desired_rotations = self.trajectory.evaluate_many(times)
        return (
            np.linalg.norm(desired_positions - positions, axis=1),
            geodesic_angles(desired_rotations, rotations),
        )
