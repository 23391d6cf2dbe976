"""Orientation of a frame, with the SO(3) log error (default) or Euler angles.

The SO(3) logarithm is the default: it is the geodesic error, has no representation
singularity (ZYX Euler angles lose a degree of freedom at pitch = +-90 deg), does not jump
when an angle wraps through +-pi, and pairs directly with the geometric (world angular
velocity) Jacobian. The Euler-angle difference with the analytical Jacobian is kept because
it is what the paper uses.
"""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.rotations import euler_zyx, euler_zyx_rate_matrix, log3, wrap_angle
from clikqp.tasks.base import (
    Task,
    geodesic_angles,
    is_plain_rotation,
    is_plain_vector,
    target_rotation,
    target_vector,
    write_or_zero,
)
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


def orientation_acceleration(
    rotation: np.ndarray,
    angular_jacobian: np.ndarray,
    config: Configuration,
    frame: str | None,
    target: tuple[np.ndarray, np.ndarray, np.ndarray],
    gains: tuple[np.ndarray, np.ndarray],
    out: np.ndarray,
    scratch: tuple[np.ndarray, np.ndarray],
) -> None:
    """Fill out (3,) with the log rows' acceleration, rad/s^2:
    alpha_d + K_D (omega_d - J_w qdot) + K_P log(R_d R^T) - Jdot_w qdot.

    `target` is (R_d (3, 3), omega_d (3,), alpha_d (3,)), world axes; `gains` (K_P, K_D),
    each (3,); `scratch` buffers (3, 3) and (3,) for R_d R^T and its log.
    """
    rotation_desired, angular_velocity, angular_acceleration = target
    relative, error = scratch
    np.dot(angular_jacobian, config.velocity, out=out)
    np.subtract(angular_velocity, out, out=out)
    out *= gains[1]
    np.matmul(rotation_desired, rotation.T, out=relative)
    kernels.log3(error, relative)
    error *= gains[0]
    out += error
    out += angular_acceleration
    out -= config.frame_drift(frame)[3:]


EULER_AT_ACCELERATION = (
    "orientation_error = 'euler' has no acceleration-level rows (the Euler-rate Jacobian's "
    "derivative is not built); use the default 'log'"
)


def acceleration_problem(kind: str) -> str | None:
    """Return why an orientation error of this kind gives no acceleration rows, or None."""
    return EULER_AT_ACCELERATION if kind == "euler" else None


def check_acceleration_kind(kind: str) -> None:
    """Raise ModelInputError unless the orientation error has acceleration rows (log)."""
    if kind != "log":
        raise ModelInputError(EULER_AT_ACCELERATION)


def check_error_kind(error: str) -> str:
    """Return `error` if it names an orientation error, else raise ModelInputError."""
    if error not in ORIENTATION_ERRORS:
        raise ModelInputError(
            f"orientation error must be one of {ORIENTATION_ERRORS}, got {error!r}"
        )
    return error


class OrientationTask(Task):
    """Bring a frame's orientation to a target rotation, 3 task rows (rad).

    Args:
        frame: the frame to orient; None is the model's end frame.
        gain: K (1/s), a scalar or (3,).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or (3,).
        error: "log" (the SO(3) logarithm log(R_d R^T), default) or "euler" (the paper's ZYX
            Euler-angle difference with the analytical Jacobian).
    """

    dim = 3
    frame_rows = ("rx", "ry", "rz")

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
        self.target_angular_acceleration = np.zeros(3)
        self._scratch = (np.empty((3, 3)), np.empty(3))
        self.target_set = False

    def set_target(
        self,
        rotation: np.ndarray,
        angular_velocity: np.ndarray | None = None,
        angular_acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the target orientation and its feed-forward.

        Args:
            rotation: target rotation to the world (3, 3), orthonormal with det +1 (to
                `ROTATION_TOLERANCE`).
            angular_velocity: world angular velocity (3,) rad/s (None: 0).
            angular_acceleration: world angular acceleration (3,) rad/s^2 (None: 0).

        Raises:
            ModelInputError: naming the argument (wrong shape, not finite, not a rotation);
                the target is then unchanged.
        """
        if not (is_plain_rotation(rotation)
                and (angular_velocity is None or is_plain_vector(angular_velocity, 3))
                and (angular_acceleration is None or is_plain_vector(angular_acceleration, 3))):
            rotation = target_rotation(rotation)
            if angular_velocity is not None:
                angular_velocity = target_vector(angular_velocity, 3, "target angular velocity")
            if angular_acceleration is not None:
                angular_acceleration = target_vector(
                    angular_acceleration, 3, "target angular acceleration")
        self.target[...] = rotation
        write_or_zero(self.target_angular_velocity, angular_velocity)
        write_or_zero(self.target_angular_acceleration, angular_acceleration)
        self.target_set = True

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the frame's current rotation at `config`, at rest."""
        self.target[...] = config.frame_rotation(self.frame)
        self.target_angular_velocity.fill(0.0)
        self.target_angular_acceleration.fill(0.0)
        self.target_set = True

    def _target_arrays(self) -> tuple[np.ndarray, ...]:
        return (self.target,)

    def feed(self, sample: Sample) -> None:
        """Take the sample's rotation, angular velocity and acceleration as target."""
        self.target[...] = sample.rotation
        self.target_set = True
        self.target_angular_velocity[:] = sample.angular_velocity
        self.target_angular_acceleration[:] = sample.angular_acceleration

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

    def acceleration_problem(self) -> str | None:
        """Return why the task gives no acceleration-level rows (Euler errors), or None."""
        return acceleration_problem(self.kind)

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J_w (3, nv), the world angular Jacobian, and a (3,) rad/s^2 (log error)."""
        check_acceleration_kind(self.kind)
        jacobian, acceleration = self._buffers(config.nv)[0], self._acceleration
        jacobian[...] = config.frame_jacobian(self.frame)[3:]
        orientation_acceleration(
            config.frame_rotation(self.frame), jacobian, config, self.frame,
            (self.target, self.target_angular_velocity, self.target_angular_acceleration),
            (self.kp, self.kd), acceleration, self._scratch,
        )
        return self._scaled(jacobian, acceleration)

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
