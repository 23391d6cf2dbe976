"""Orientation of the end frame, with the SO(3) log error (default) or Euler angles.

The SO(3) logarithm is the default: it is the geodesic error, has no representation
singularity (ZYX Euler angles lose a degree of freedom at pitch = +-90 deg), does not jump
when an angle wraps through +-pi, and pairs directly with the geometric (world angular
velocity) Jacobian. The Euler-angle difference with the analytical Jacobian is kept because
it is what the paper uses.
"""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.rotations import euler_zyx, euler_zyx_rate_matrix, log3, wrap_angle
from clikqp.tasks.base import Task, geodesic_angles
from clikqp.trajectories import Trajectory

ORIENTATION_ERRORS = ("log", "euler")


def orientation_error(rotation_desired: np.ndarray, rotation: np.ndarray, kind: str) -> np.ndarray:
    """Return the orientation error (3,) rad: log(R_d R^T) (world frame) or Euler difference."""
    if kind == "log":
        return log3(rotation_desired @ rotation.T)
    return wrap_angle(euler_zyx(rotation_desired) - euler_zyx(rotation))


class OrientationTask(Task):
    """Track the trajectory's orientation, 3 task rows."""

    dim = 3

    def __init__(
        self,
        trajectory: Trajectory,
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        error: str = "log",
    ) -> None:
        if error not in ORIENTATION_ERRORS:
            raise ModelInputError(f"orientation error must be one of {ORIENTATION_ERRORS}")
        super().__init__(gain, weight)
        self.trajectory = trajectory
        self.kind = error

    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return J (3, n) and v (3,): angular rows (log) or analytical Euler rows (euler)."""
        jacobian, velocity = self._buffers(config.nq)
        sample = self.trajectory.evaluate(t)
        error = orientation_error(sample.rotation, config.rotation, self.kind)
        if self.kind == "log":
            jacobian[...] = config.jacobian[3:]
            np.multiply(self.gain, error, out=velocity)
            velocity += sample.angular_velocity
        else:
            angles = euler_zyx(config.rotation)
            jacobian[...] = np.linalg.solve(euler_zyx_rate_matrix(angles), config.jacobian[3:])
            desired_rates = np.linalg.solve(
                euler_zyx_rate_matrix(euler_zyx(sample.rotation)), sample.angular_velocity
            )
            velocity[...] = desired_rates + self.gain * error
        return jacobian, velocity

    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return the orientation error (3,) rad of the chosen kind."""
        return orientation_error(self.trajectory.evaluate(t).rotation, config.rotation, self.kind)

    def error_norms(self, config: Configuration, t: float) -> tuple[float, float]:
        """Return (NaN, geodesic orientation error rad)."""
        rotation_desired = self.trajectory.evaluate(t).rotation
        return float("nan"), float(np.linalg.norm(log3(rotation_desired @ config.rotation.T)))

    def error_norms_many(
        self, times: np.ndarray, positions: np.ndarray, rotations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return NaN position errors (N,) and geodesic orientation errors (N,) rad."""
        _, desired = self.trajectory.evaluate_many(times)
        return np.full(len(times), np.nan), geodesic_angles(desired, rotations)
