"""Desired end-frame trajectories: position, orientation and their time derivatives."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.rotations import exp3


@dataclass
class Sample:
    """A trajectory at one time: position (3,) m, velocity (3,) m/s, rotation (3, 3), angular
    velocity (3,) rad/s in the world frame."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray


class Trajectory(ABC):
    """A desired end-frame motion; `period` is None unless the motion is closed.

    `evaluate(t)` is the hot path: it may return one Sample object, overwritten in place at
    each new t (tasks call it several times per step, so implementations cache the last t).
    `sample(t)` returns an independent copy.
    """

    period: float | None = None

    @abstractmethod
    def evaluate(self, t: float) -> Sample:
        """Return the desired pose and twist at time t (s), possibly a shared, reused object."""

    def sample(self, t: float) -> Sample:
        """Return an independent copy of the desired pose and twist at time t (s)."""
        s = self.evaluate(t)
        return Sample(
            s.position.copy(), s.velocity.copy(), s.rotation.copy(), s.angular_velocity.copy()
        )


class ClosedCurve(Trajectory):
    """A closed Fourier curve with the given period, optionally with a periodic rotation.

    p(t) = center + sum_k cos_k cos(k w t) + sin_k sin(k w t), w = 2 pi / period;
    R(t) = R0 exp(axis * amplitude * sin(w t)).
    """

    def __init__(
        self,
        period: float,
        center: Sequence[float],
        cos: Sequence[Sequence[float]] = (),
        sin: Sequence[Sequence[float]] = (),
        rotation: np.ndarray | None = None,
        rotation_axis: Sequence[float] = (0.0, 0.0, 1.0),
        rotation_amplitude: float = 0.0,
    ) -> None:
        if not (np.isfinite(period) and period > 0.0):
            raise ModelInputError(f"period must be positive (s), got {period}")
        self.period = float(period)
        self.omega = 2.0 * np.pi / self.period
        self.center = _vector3(center, "center")
        harmonics = max(len(cos), len(sin))
        self.cos = np.zeros((harmonics, 3))
        self.sin = np.zeros((harmonics, 3))
        for k, row in enumerate(cos):
            self.cos[k] = _vector3(row, f"cos[{k}]")
        for k, row in enumerate(sin):
            self.sin[k] = _vector3(row, f"sin[{k}]")
        self.k = np.arange(1, harmonics + 1, dtype=float)
        self.rotation0 = np.eye(3) if rotation is None else np.array(rotation, dtype=float)
        if self.rotation0.shape != (3, 3) or not np.allclose(
            self.rotation0 @ self.rotation0.T, np.eye(3), atol=1e-9
        ):
            raise ModelInputError("rotation must be a (3, 3) rotation matrix")
        axis = _vector3(rotation_axis, "rotation_axis")
        norm = np.linalg.norm(axis)
        if norm == 0.0:
            raise ModelInputError("rotation_axis must not be zero")
        self.axis = axis / norm
        self.amplitude = float(rotation_amplitude)
        if not np.isfinite(self.amplitude):
            raise ModelInputError(f"rotation_amplitude must be finite, got {rotation_amplitude}")
        # Rows: center, cos_1..cos_K, sin_1..sin_K. One (2, 1 + 2K) coefficient matrix times
        # this basis gives position and velocity together: the hot path is one product.
        self._basis = np.vstack((self.center, self.cos, self.sin))
        self._coefficients = np.zeros((2, 1 + 2 * harmonics))
        self._coefficients[0, 0] = 1.0
        self._both = np.empty((2, 3))
        self._world_axis = self.rotation0 @ self.axis
        self._time = np.nan
        self._sample = Sample(self._both[0], self._both[1], self.rotation0.copy(), np.zeros(3))

    def evaluate(self, t: float) -> Sample:
        """Return the desired pose and twist at time t (s), a reused object cached by t."""
        if t == self._time:
            return self._sample
        coefficients, harmonics, omega = self._coefficients, self.k.size, self.omega
        for k in range(1, harmonics + 1):
            c, s = math.cos(k * omega * t), math.sin(k * omega * t)
            coefficients[0, k], coefficients[0, harmonics + k] = c, s
            coefficients[1, k], coefficients[1, harmonics + k] = -k * omega * s, k * omega * c
        np.dot(coefficients, self._basis, out=self._both)
        sample = self._sample
        if self.amplitude != 0.0:
            swing = self.amplitude * math.sin(omega * t)
            np.dot(self.rotation0, exp3(self.axis * swing), out=sample.rotation)
            np.multiply(
                self._world_axis, self.amplitude * omega * math.cos(omega * t),
                out=sample.angular_velocity,
            )
        self._time = t
        return sample


def _vector3(values: object, what: str) -> np.ndarray:
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be 3 finite numbers, got {values!r}") from exc
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ModelInputError(f"{what} must be 3 finite numbers, got {values!r}")
    return array
