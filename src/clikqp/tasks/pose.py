"""Full pose of a frame: position rows (m) then orientation rows (rad)."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.tasks.base import (
    ROTATION_TOLERANCE,
    Task,
    geodesic_angles,
    is_plain_rotation,
    is_plain_vector,
    target_rotation,
    target_vector,
    write_or_zero,
)
from clikqp.tasks.orientation import (
    acceleration_problem,
    check_acceleration_kind,
    check_error_kind,
    orientation_error,
    orientation_rows,
)
from clikqp.trajectories import Sample

_ZERO_TWIST = np.zeros(6)  # the feed-forward of a target set without one (read, never written)
_ZERO_TWIST.flags.writeable = False


def three_values(value: float | np.ndarray, what: str) -> np.ndarray:
    """Return a scalar or 3 values as an array (3,), or raise ModelInputError naming them."""
    array = np.asarray(value, dtype=float)
    if array.ndim > 1 or (array.ndim == 1 and array.size != 3):
        raise ModelInputError(f"{what} must be a scalar or 3 values, got shape {array.shape}")
    return np.broadcast_to(array, (3,))


class PoseTask(Task):
    """Bring a frame to a target placement: 3 position rows (m), 3 orientation rows (rad).

    `position_cost` and `orientation_cost` (scalars or 3 values) weight the two kinds of
    rows apart in weighted QPs (rad against m), as pink's and mink's frame tasks do.

    Args:
        frame: the frame to place; None is the model's end frame.
        position_gain: K of the 3 position rows (1/s).
        orientation_gain: K of the 3 orientation rows (1/s).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        position_cost: weight (>= 0) of the position rows' squared residuals, scalar or (3,).
        orientation_cost: weight (>= 0) of the orientation rows' squared residuals, scalar or (3,).
        error: "log" (default) or "euler", as for :class:`OrientationTask`.
    """

    dim = 6
    frame_rows = ("x", "y", "z", "rx", "ry", "rz")

    def __init__(
        self,
        frame: str | None = None,
        position_gain: float = 1.0,
        orientation_gain: float = 1.0,
        weight: float = 1.0,
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
        error: str = "log",
    ) -> None:
        self.kind = check_error_kind(error)
        cost = np.concatenate((
            three_values(position_cost, "position cost"),
            three_values(orientation_cost, "orientation cost"),
        ))
        gains = np.array([position_gain] * 3 + [orientation_gain] * 3, dtype=float)
        super().__init__(gains, weight, cost)
        self.frame = frame
        self.position_gain = float(self.gain[0])
        self.orientation_gain = float(self.gain[3])
        self.target_position = np.full(3, np.nan)
        self.target_rotation = np.full((3, 3), np.nan)
        self.target_twist = np.zeros(6)  # [linear; angular] velocity, world axes
        self.target_acceleration = np.zeros(6)  # [linear m/s^2; angular rad/s^2], world axes
        # Log error with unit costs: the task Jacobian is the frame Jacobian itself.
        self._direct = self.kind == "log" and self.row_scale is None
        self.target_set = False

    def set_target(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        twist: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the target placement and its feed-forward.

        Args:
            position: target origin (3,), m, world axes.
            rotation: target rotation to the world (3, 3), orthonormal with det +1 (to
                `ROTATION_TOLERANCE`).
            twist: target [linear m/s; angular rad/s] velocity (6,), world axes (None: 0).
            acceleration: its rate (6,) [m/s^2; rad/s^2] (None: 0).

        Raises:
            ModelInputError: naming the argument, for a wrong shape, a value that is not
                finite or a matrix that is not a rotation; the target is then unchanged.

        Float64 arrays of the right shapes take a fast path: one compiled call checks that
        every entry is finite and the rotation's orthonormality residual (a few dozen flops),
        then copies them, no allocation (without the compiled kernels: the same checks in
        Python); anything else (or a refused value) takes the full checks, which name the
        argument.
        """
        if kernels.COMPILED:  # (the numpy reference kernel is slower than the checks below)
            try:
                if kernels.pose_target(
                    self.target_position, self.target_rotation, self.target_twist,
                    self.target_acceleration, position, rotation,
                    _ZERO_TWIST if twist is None else twist,
                    _ZERO_TWIST if acceleration is None else acceleration, ROTATION_TOLERANCE,
                ):
                    self.target_set = True
                    return
            except (TypeError, ValueError):  # not float64 arrays of these shapes: below
                pass
        if not (is_plain_vector(position, 3) and is_plain_rotation(rotation)
                and (twist is None or is_plain_vector(twist, 6))
                and (acceleration is None or is_plain_vector(acceleration, 6))):
            position = target_vector(position, 3, "target position")
            rotation = target_rotation(rotation)
            if twist is not None:
                twist = target_vector(twist, 6, "target twist")
            if acceleration is not None:
                acceleration = target_vector(acceleration, 6, "target acceleration")
        self.target_position[:] = position
        self.target_rotation[...] = rotation
        write_or_zero(self.target_twist, twist)
        write_or_zero(self.target_acceleration, acceleration)
        self.target_set = True

    def set_target_transform(
        self, transform: np.ndarray, twist: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the target from a homogeneous placement.

        Args:
            transform: (4, 4) [[R, p], [0, 0, 0, 1]] (R rotation to the world, p m), or any
                object with a `homogeneous` (4, 4) attribute (a pinocchio.SE3).
            twist, acceleration: as :meth:`set_target` (None: 0).

        Raises:
            ModelInputError: a wrong shape, a last row other than [0, 0, 0, 1], or as
                :meth:`set_target`.
        """
        matrix = getattr(transform, "homogeneous", transform)
        if matrix.__class__ is not np.ndarray or matrix.dtype != np.float64:
            try:
                matrix = np.array(matrix, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ModelInputError(
                    f"target transform must be a 4 x 4 matrix, got {transform!r}") from exc
        if matrix.shape != (4, 4):
            raise ModelInputError(f"target transform must be 4 x 4, got shape {matrix.shape}")
        if not matrix[3].tolist() == [0.0, 0.0, 0.0, 1.0]:
            raise ModelInputError(
                f"target transform's last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
        self.set_target(matrix[:3, 3], matrix[:3, :3], twist, acceleration)

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the frame's current placement at `config`, at rest."""
        self.target_position[:] = config.frame_position(self.frame)
        self.target_rotation[...] = config.frame_rotation(self.frame)
        self.target_twist.fill(0.0)
        self.target_acceleration.fill(0.0)
        self.target_set = True

    def _target_arrays(self) -> tuple[np.ndarray, ...]:
        return (self.target_position, self.target_rotation)

    def feed(self, sample: Sample) -> None:
        """Take the sample's pose and twist as target and feed-forward."""
        self.target_position[:] = sample.position
        self.target_rotation[...] = sample.rotation
        self.target_set = True
        if sample.twist is not None:
            self.target_twist[:] = sample.twist
        else:
            self.target_twist[:3], self.target_twist[3:] = sample.velocity, sample.angular_velocity
        self.target_acceleration[:3] = sample.acceleration
        self.target_acceleration[3:] = sample.angular_acceleration

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, nv) and v (6,); do not modify J (it may be the configuration's own)."""
        position, rotation, frame_jacobian = config.frame_placement(self.frame)
        if self._direct:
            kernels.pose_velocity(
                self._velocity, position, rotation, self.target_position, self.target_rotation,
                self.target_twist, self.position_gain, self.orientation_gain,
            )
            return frame_jacobian, self._velocity
        jacobian, velocity = self._buffers(config.nv)
        jacobian[:3] = frame_jacobian[:3]
        np.subtract(self.target_position, position, out=velocity[:3])
        velocity[:3] *= self.gain[:3]
        velocity[:3] += self.target_twist[:3]
        orientation_rows(
            self.kind, rotation, frame_jacobian[3:], self.target_rotation, self.target_twist[3:],
            self.gain[3:], jacobian[3:], velocity[3:],
        )
        if self.row_scale is not None:
            velocity *= self.row_scale
            jacobian *= self.row_scale[:, None]
        return jacobian, velocity

    def acceleration_problem(self) -> str | None:
        """Return why the task gives no acceleration-level rows (Euler errors), or None."""
        return acceleration_problem(self.kind)

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, nv), the frame's world-aligned Jacobian, and a (6,)
        [m/s^2; rad/s^2]: position rows then log-error angular rows."""
        check_acceleration_kind(self.kind)
        frame_jacobian = config.frame_jacobian(self.frame)
        acceleration = self._acceleration
        kernels.pose_acceleration(
            acceleration, frame_jacobian, config.velocity, config.frame_position(self.frame),
            config.frame_rotation(self.frame), self.target_position, self.target_rotation,
            self.target_twist, self.target_acceleration, config.frame_drift(self.frame),
            self.kp, self.kd,
        )
        if self.row_scale is None:
            return frame_jacobian, acceleration
        jacobian, _ = self._buffers(config.nv)
        jacobian[...] = frame_jacobian
        return self._scaled(jacobian, acceleration)

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return (position error m, orientation error rad), shape (6,)."""
        return np.r_[
            self.target_position - config.frame_position(self.frame),
            orientation_error(self.target_rotation, config.frame_rotation(self.frame), self.kind),
        ]

    def error_norms_many(
        self,
        desired: tuple[np.ndarray, np.ndarray],
        positions: np.ndarray,
        rotations: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m and geodesic orientation errors (N,) rad."""
        return (
            np.linalg.norm(desired[0] - positions, axis=1),
            geodesic_angles(desired[1], rotations),
        )
