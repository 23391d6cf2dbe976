"""The task interface every resolver consumes: a Jacobian and a desired task velocity."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError


class Task(ABC):
    """A task of dimension m: rows of J qdot = v, v = xdot_d + K (x_d - x).

    `weight` scales the task's residual in weighted QPs; `gain` is K (1/s), a scalar or one
    value per task row.
    """

    dim: int

    def __init__(self, gain: float | np.ndarray, weight: float = 1.0) -> None:
        gain_array = np.asarray(gain, dtype=float)
        if not np.all(np.isfinite(gain_array)) or np.any(gain_array < 0.0):
            raise ModelInputError(f"task gain K must be finite and >= 0 (1/s), got {gain!r}")
        if gain_array.ndim > 1 or (gain_array.ndim == 1 and gain_array.size != self.dim):
            raise ModelInputError(f"task gain must be a scalar or {self.dim} values, got {gain!r}")
        if not (np.isfinite(weight) and weight > 0.0):
            raise ModelInputError(f"task weight must be positive, got {weight!r}")
        self.gain = gain_array
        self.weight = float(weight)
        self._jacobian: np.ndarray | None = None
        self._velocity = np.empty(self.dim)

    def _buffers(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if self._jacobian is None or self._jacobian.shape[1] != n:
            self._jacobian = np.empty((self.dim, n))
        return self._jacobian, self._velocity

    @abstractmethod
    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the task Jacobian (m, n) and desired task velocity v (m,) at time t (s).

        The arrays are owned by the task and overwritten by the next call.
        """

    @abstractmethod
    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return the task error x_d - x, shape (m,) (m for positions, rad for angles)."""

    def error_norms(self, config: Configuration, t: float) -> tuple[float, float]:
        """Return (position error m, orientation error rad); NaN where the task has none."""
        return float("nan"), float("nan")

    def error_norms_many(
        self, times: np.ndarray, positions: np.ndarray, rotations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m and orientation errors (N,) rad of recorded frames.

        `positions` (N, 3) and `rotations` (N, 3, 3) are the end frame at `times` (N,); a run
        records them and evaluates the errors once at the end, off the control loop.
        """
        nan = np.full(len(times), np.nan)
        return nan, nan.copy()


def geodesic_angles(desired: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """Return the rotation angles (N,) rad of R_d R^T for stacks of rotations (N, 3, 3)."""
    cosine = 0.5 * (np.einsum("nij,nij->n", desired, actual) - 1.0)
    return np.arccos(np.clip(cosine, -1.0, 1.0))
