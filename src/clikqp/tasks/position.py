"""Position of a frame's origin on any subset of the world axes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.tasks.base import Task, is_plain_vector, target_vector, write_or_zero
from clikqp.trajectories import Sample

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_indices(axes: Sequence[str]) -> np.ndarray:
    """Return the row indices (0, 1, 2) of axis names like ("x", "z")."""
    try:
        rows = [AXIS_INDEX[a] for a in axes]
    except (KeyError, TypeError) as exc:
        raise ModelInputError(f"axes must be a subset of x, y, z, got {axes!r}") from exc
    if not rows or len(set(rows)) != len(rows):
        raise ModelInputError(f"axes must be a non-empty subset of x, y, z, got {axes!r}")
    return np.array(rows)


class PointTarget:
    """A target point (3,) m with its velocity (3,) m/s and acceleration (3,) m/s^2, world
    axes: the target of the position and centre-of-mass tasks."""

    target: np.ndarray
    target_velocity: np.ndarray
    target_acceleration: np.ndarray
    target_set: bool

    def set_target(
        self,
        position: np.ndarray,
        velocity: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the target and its feed-forward (all three axes, the task uses its own).

        Args:
            position: target position (3,), m, world axes.
            velocity: target velocity (3,) m/s (None: 0).
            acceleration: target acceleration (3,) m/s^2 (None: 0).

        Raises:
            ModelInputError: naming the argument (wrong shape, not finite); the target is
                then unchanged.
        """
        if not (is_plain_vector(position, 3)
                and (velocity is None or is_plain_vector(velocity, 3))
                and (acceleration is None or is_plain_vector(acceleration, 3))):
            position = target_vector(position, 3, "target position")
            if velocity is not None:
                velocity = target_vector(velocity, 3, "target velocity")
            if acceleration is not None:
                acceleration = target_vector(acceleration, 3, "target acceleration")
        self.target[:] = position
        write_or_zero(self.target_velocity, velocity)
        write_or_zero(self.target_acceleration, acceleration)
        self.target_set = True

    def hold(self, position: np.ndarray) -> None:
        """Set the target to `position` (3,) m, at rest."""
        self.target[:] = position
        self.target_velocity.fill(0.0)
        self.target_acceleration.fill(0.0)
        self.target_set = True

    def feed(self, sample: Sample) -> None:
        """Take the sample's position, velocity and acceleration as target and feed-forward."""
        self.target[:] = sample.position
        self.target_set = True
        self.target_velocity[:] = sample.velocity
        self.target_acceleration[:] = sample.acceleration


class PositionTask(PointTarget, Task):
    """Bring a frame's origin to a target position on the chosen world axes (m).

    The paper's tasks are the x-y (case A) and x-z (case B) positions of the end frame.
    The target starts as NaN: set it (`set_target`, `set_target_from_configuration`, or a
    trajectory through `feed`) before the first step.

    Args:
        frame: the frame whose origin moves; None is the model's end frame.
        axes: the world axes of the rows, a non-empty subset of ("x", "y", "z").
        gain: K (1/s), a scalar or one value per axis.
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or one value per axis.
    """

    def __init__(
        self,
        frame: str | None = None,
        axes: Sequence[str] = ("x", "y", "z"),
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
    ) -> None:
        if frame is not None and not isinstance(frame, str):
            raise ModelInputError(f"frame must be a frame name or None, got {frame!r}")
        self.frame = frame
        self.rows = axis_indices(axes)
        self.axes = tuple(axes)
        self.frame_rows = self.axes
        self.dim = len(self.rows)
        super().__init__(gain, weight, cost)
        self.target = np.full(3, np.nan)
        self.target_velocity = np.zeros(3)
        self.target_acceleration = np.zeros(3)
        self.target_set = False
        self._error = np.empty(3)
        self._full = np.empty(3)  # the acceleration on x, y, z before the axes are taken
        # The gain spread over x, y, z, so the feedback is computed on all three at once.
        self._gain3 = np.zeros(3)
        self._gain3[self.rows] = self.gain
        self._gains = np.broadcast_to(self.gain, (self.dim,)).astype(float)
        # Increasing, evenly spaced axes (x, y, z, xy, xz, ...) are a slice: the task's
        # Jacobian is then a view of the configuration's, and one kernel call makes v.
        step = int(self.rows[1] - self.rows[0]) if self.dim > 1 else 1
        self._slice: tuple[int, int] | None = None
        if self.row_scale is None and step > 0 and np.array_equal(
            self.rows, self.rows[0] + step * np.arange(self.dim)
        ):
            self._slice = (int(self.rows[0]), step)
            self._axes = slice(self.rows[0], self.rows[-1] + 1, step)

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the frame's current position at `config`, at rest."""
        self.hold(config.frame_position(self.frame))

    def _target_arrays(self) -> tuple[np.ndarray, ...]:
        return (self.target,)

    def _describe(self) -> str:
        return f"axes={''.join(self.axes)!r}, " + super()._describe()

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv), rows of the frame's linear Jacobian, and v = pdot_d + K (p_d - p)."""
        if config.is_end_frame(self.frame):
            position, frame_jacobian = config.position, config.jacobian
        else:
            position = config.frame_position(self.frame)
            frame_jacobian = config.frame_jacobian(self.frame)
        if self._slice is not None:
            start, step = self._slice
            kernels.axis_velocity(
                self._velocity, self.target_velocity, self.target, position, self._gains,
                start, step,
            )
            return frame_jacobian[self._axes], self._velocity
        jacobian, velocity = self._buffers(config.nv)
        error = self._error
        np.subtract(self.target, position, out=error)
        error *= self._gain3
        error += self.target_velocity
        np.take(error, self.rows, out=velocity)
        np.take(frame_jacobian, self.rows, axis=0, out=jacobian)
        if self.row_scale is not None:
            velocity *= self.row_scale
            jacobian *= self.row_scale[:, None]
        return jacobian, velocity

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and a = pddot_d + K_D (pdot_d - J qdot) + K_P (p_d - p) - Jdot qdot
        on the task axes (m/s^2)."""
        frame_jacobian = config.frame_jacobian(self.frame)
        arguments = (
            frame_jacobian, config.velocity, config.frame_position(self.frame), self.target,
            self.target_velocity, self.target_acceleration, config.frame_drift(self.frame),
        )
        acceleration = self._acceleration
        if self._slice is not None:  # the task's rows straight from the kernel
            kernels.position_acceleration(acceleration, *arguments, self.kp, self.kd,
                                          *self._slice)
            return frame_jacobian[self._axes], acceleration
        full = self._full  # x, y, z (zero gains off the task axes), then the task's rows
        kernels.position_acceleration(full, *arguments, self._kp3, self._kd3, 0, 1)
        full.take(self.rows, out=acceleration)
        jacobian, _ = self._buffers(config.nv)
        frame_jacobian[:3].take(self.rows, axis=0, out=jacobian)
        return self._scaled(jacobian, acceleration)

    def set_acceleration_gains(
        self, kp: float | np.ndarray | None = None, kd: float | np.ndarray | None = None
    ) -> None:
        """Set K_P (1/s^2) and K_D (1/s) of the acceleration level (None: K^2, 2 K)."""
        super().set_acceleration_gains(kp, kd)
        # Spread over x, y, z (zero off the task axes): the feedback is one 3-vector operation.
        self._kp3, self._kd3 = np.zeros(3), np.zeros(3)
        self._kp3[self.rows], self._kd3[self.rows] = self.kp, self.kd

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return p_d - p on the task axes, shape (m,), metres."""
        return self.target[self.rows] - config.frame_position(self.frame)[self.rows]

    def error_norms_many(
        self,
        desired: tuple[np.ndarray, np.ndarray],
        positions: np.ndarray,
        rotations: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m on the task axes and NaN orientation errors (N,)."""
        error = np.linalg.norm((desired[0] - positions)[:, self.rows], axis=1)
        return error, np.full(len(positions), np.nan)
