"""Desired end-frame trajectories: position, orientation and their time derivatives."""

from __future__ import annotations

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
    """A desired end-frame motion; `period` is None unless the motion is closed."""

    period: float | None = None

    @abstractmethod
    def sample(self, t: float) -> Sample:
        """Return the desired pose and twist at time t (s)."""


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
        axis = _vector3(rotation_axis, "rotation_axis")
        norm = np.linalg.norm(axis)
        if norm == 0.0:
            raise ModelInputError("rotation_axis must not be zero")
        self.axis = axis / norm
        self.amplitude = float(rotation_amplitude)

    def sample(self, t: float) -> Sample:
        """Return the desired pose and twist at time t (s)."""
        phase = self.k * (self.omega * t)
        c, s = np.cos(phase), np.sin(phase)
        position = self.center + c @ self.cos + s @ self.sin
        velocity = (self.k * self.omega * c) @ self.sin - (self.k * self.omega * s) @ self.cos
        if self.amplitude == 0.0:
            return Sample(position, velocity, self.rotation0, np.zeros(3))
        angle = self.amplitude * np.sin(self.omega * t)
        rate = self.amplitude * self.omega * np.cos(self.omega * t)
        rotation = self.rotation0 @ exp3(self.axis * angle)
        return Sample(position, velocity, rotation, self.rotation0 @ (self.axis * rate))


def _vector3(values: object, what: str) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ModelInputError(f"{what} must be 3 finite numbers, got {values!r}")
    return array
