"""Position of the end frame on any subset of the world axes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.tasks.base import Task
from clikqp.trajectories import Trajectory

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


class PositionTask(Task):
    """Track the trajectory's position on the chosen axes (the paper's x-y and x-z tasks)."""

    def __init__(
        self,
        trajectory: Trajectory,
        axes: Sequence[str] = ("x", "y", "z"),
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
    ) -> None:
        self.rows = axis_indices(axes)
        self.axes = tuple(axes)
        self.dim = len(self.rows)
        super().__init__(gain, weight)
        self.trajectory = trajectory
        self._error = np.empty(3)
        # The gain spread over x, y, z, so the feedback is computed on all three at once.
        self._gain3 = np.zeros(3)
        self._gain3[self.rows] = self.gain
        self._gains = np.broadcast_to(self.gain, (self.dim,)).astype(float)
        # Increasing, evenly spaced axes (x, y, z, xy, xz, ...) are a slice: the task's
        # Jacobian is then a view of the configuration's, and one kernel call makes v.
        step = int(self.rows[1] - self.rows[0]) if self.dim > 1 else 1
        self._slice: tuple[int, int] | None = None
        if step > 0 and np.array_equal(self.rows, self.rows[0] + step * np.arange(self.dim)):
            self._slice = (int(self.rows[0]), step)
            self._axes = slice(self.rows[0], self.rows[-1] + 1, step)

    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, n), rows of the linear Jacobian (do not modify it: it may be a view of
        the configuration's), and v = pdot_d + K (p_d - p), (m,)."""
        sample = self.trajectory.evaluate(t)
        if self._slice is not None:
            start, step = self._slice
            kernels.axis_velocity(
                self._velocity, sample.velocity, sample.position, config.position, self._gains,
                start, step,
            )
            return config.jacobian[self._axes], self._velocity
        jacobian, velocity = self._buffers(config.nq)
        error = self._error
        np.subtract(sample.position, config.position, out=error)
        error *= self._gain3
        error += sample.velocity
        np.take(error, self.rows, out=velocity)
        np.take(config.jacobian, self.rows, axis=0, out=jacobian)
        return jacobian, velocity

    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return p_d - p on the task axes, shape (m,), metres."""
        return self.trajectory.sample(t).position[self.rows] - config.position[self.rows]

    def error_norms(self, config: Configuration, t: float) -> tuple[float, float]:
        """Return (position error norm m, NaN)."""
        return float(np.linalg.norm(self.error(config, t))), float("nan")

    def error_norms_many(
        self, times: np.ndarray, positions: np.ndarray, rotations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m on the task axes and NaN orientation errors (N,)."""
        desired, _ = self.trajectory.evaluate_many(times)
        error = np.linalg.norm((desired - positions)[:, self.rows], axis=1)
        return error, np.full(len(times), np.nan)
