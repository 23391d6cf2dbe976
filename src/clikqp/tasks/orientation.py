"""Orientation of a frame, with the SO(3) log error (default) or Euler angles.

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
from clikqp.tasks.base import Task, geodesic_angles, target_rotation, target_vector
from clikqp.trajectories import Sample

ORIENTATION_ERRORS = ("log", "euler")


def orientation_error(rotation_desired: np.ndarray, rotation: np.ndarray, kind: str) -> np.ndarray:
    """Return the orientation error (3,) rad: log(R_d R^T) (world frame) or Euler difference."""
    if kind == "log":
        return log3(rotation_desired @ rotation.T)
    return wrap_angle(euler_zyx(rotation_desired) - euler_zyx(rotation))


def orientation_rows(
    kind: str,
    rotation: np.ndarray,
    angular_jacobian: np.ndarray,
    target: np.ndarray,
    target_angular_velocity: np.ndarray,
    gain: np.ndarray,
    jacobian: np.ndarray,
    velocity: np.ndarray,
) -> None:
    """Fill the orientation rows J (3, nv) and v (3,): angular (log) or Euler-rate rows."""
    error = orientation_error(target, rotation, kind)
    if kind == "log":
        jacobian[...] = angular_jacobian
        np.multiply(gain, error, out=velocity)
        velocity += target_angular_velocity
        return
    jacobian[...] = np.linalg.solve(euler_zyx_rate_matrix(euler_zyx(rotation)), angular_jacobian)
    desired_rates = np.linalg.solve(
        euler_zyx_rate_matrix(euler_zyx(target)), target_angular_velocity
    )
    velocity[...] = desired_rates + gain * error


def check_error_kind(error: str) -> str:
    """Return `error` if it names an orientation error, else raise ModelInputError."""
    if error not in ORIENTATION_ERRORS:
        raise ModelInputError(
            f"orientation error must be one of {ORIENTATION_ERRORS}, got {error!r}"
        )
    return error


class OrientationTask(Task):
    """Bring a frame's orientation to a target rotation, 3 task rows (rad)."""

    dim = 3

    def __init__(
        self,
        frame: str | None = None,
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
        error: str = "log",
    ) -> None:
        self.kind = check_error_kind(error)
        super().__init__(gain, weight, cost)
        self.frame = frame
        self.target = np.full((3, 3), np.nan)
        self.target_angular_velocity = np.zeros(3)

    def set_target(self, rotation: np.ndarray, angular_velocity: np.ndarray | None = None) -> None:
        """Set the target rotation (3, 3) and its world angular velocity (3,) rad/s."""
        self.target[...] = target_rotation(rotation)
        self.target_angular_velocity[:] = (
            0.0 if angular_velocity is None
            else target_vector(angular_velocity, 3, "target angular velocity")
        )

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the frame's current rotation, at rest."""
        self.target[...] = config.frame_rotation(self.frame)
        self.target_angular_velocity.fill(0.0)

    def feed(self, sample: Sample) -> None:
        """Take the sample's rotation and angular velocity as target and feed-forward."""
        self.target[...] = sample.rotation
        self.target_angular_velocity[:] = sample.angular_velocity

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (3, nv) and v (3,): angular rows (log) or analytical Euler rows (euler)."""
        jacobian, velocity = self._buffers(config.nv)
        orientation_rows(
            self.kind, config.frame_rotation(self.frame), config.frame_jacobian(self.frame)[3:],
            self.target, self.target_angular_velocity, self.gain, jacobian, velocity,
        )
        if self.row_scale is not None:
            velocity *= self.row_scale
            jacobian *= self.row_scale[:, None]
        return jacobian, velocity

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return the orientation error (3,) rad of the chosen kind."""
        return orientation_error(self.target, config.frame_rotation(self.frame), self.kind)

    def error_norms_many(
        self,
        desired: tuple[np.ndarray, np.ndarray],
        positions: np.ndarray,
        rotations: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return NaN position errors (N,) and geodesic orientation errors (N,) rad."""
        return np.full(len(positions), np.nan), geodesic_angles(desired[1], rotations)
