"""Desired end-frame trajectories: position, orientation and their time derivatives."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.models.base import Vector
from clikqp.rotations import skew

__all__ = ["ClosedCurve", "Sample", "Trajectory"]


@dataclass
class Sample:
    """A trajectory at one time: position (3,) m, velocity (3,) m/s, rotation (3, 3), angular
    velocity (3,) rad/s, acceleration (3,) m/s^2 and angular acceleration (3,) rad/s^2, all in
    the world frame (the accelerations zero unless the trajectory gives them)."""

    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    twist: np.ndarray | None = None  # (6,) [velocity; angular_velocity], when stored so
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))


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

    def evaluate_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return positions (N, 3) m and rotations (N, 3, 3) at the times (N,) s."""
        positions, rotations = np.empty((len(times), 3)), np.empty((len(times), 3, 3))
        for i, t in enumerate(times):
            sample = self.evaluate(float(t))
            positions[i], rotations[i] = sample.position, sample.rotation
        return positions, rotations

    def sample(self, t: float) -> Sample:
        """Return an independent copy of the desired pose, twist and accelerations at t (s)."""
        s = self.evaluate(t)
        return Sample(
            s.position.copy(), s.velocity.copy(), s.rotation.copy(), s.angular_velocity.copy(),
            np.concatenate((s.velocity, s.angular_velocity)),
            s.acceleration.copy(), s.angular_acceleration.copy(),
        )


class ClosedCurve(Trajectory):
    """A closed Fourier curve with the given period, optionally with a periodic rotation.

    p(t) = center + sum_k cos_k cos(k w t) + sin_k sin(k w t), w = 2 pi / period;
    R(t) = R0 exp(axis * amplitude * sin(w t)). Velocities and accelerations in closed form.

    Args:
        period: T (s, > 0).
        center: the constant term (3,) m.
        cos: the cosine coefficients cos_k (3,) m for k = 1, 2, ...
        sin: the sine coefficients sin_k (3,) m for k = 1, 2, ...
        rotation: R0 (3, 3); None: the identity.
        rotation_axis: the swing's axis (3,), normalised.
        rotation_amplitude: the swing's amplitude (rad).
    """

    def __init__(
        self,
        period: float,
        center: Vector,
        cos: Sequence[Vector] = (),
        sin: Sequence[Vector] = (),
        rotation: np.ndarray | None = None,
        rotation_axis: Vector = (0.0, 0.0, 1.0),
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
        self._basis = self._stacked_basis()
        self._coefficients = np.empty(self._basis.shape[0])
        self._out = np.empty(_BUFFER_SIZE)
        self._time = np.nan
        self._sample = _split(self._out)

    def _stacked_basis(self) -> np.ndarray:
        """Rows whose weighted sum is [p (3), R (9, row-major), pdot (3), omega (3), pddot (3),
        omegadot (3)].

        The twist [pdot; omega] is contiguous, so a pose task adds it in one operation; so is
        the acceleration [pddot; omegadot].

        Rodrigues about a fixed unit axis: exp(a [u]x) = I + sin(a) [u]x + (1 - cos a) [u]x^2,
        so R(t) = R0 + sin(a) R0 [u]x + (1 - cos a) R0 [u]x^2, omega = R0 u adot and (the
        axis R0 u fixed in the world) omegadot = R0 u addot. Harmonic k's second derivative is
        -(k w)^2 times its own term, so it shares the position rows (coefficient cos or sin).
        """
        harmonics = self.cos.shape[0]
        curvature = -((np.arange(1, harmonics + 1) * self.omega) ** 2)[:, None]  # -(k w)^2
        basis = np.zeros((4 * harmonics + 6, _BUFFER_SIZE))
        basis[0, 0:3] = self.center
        basis[1 : 1 + harmonics, 0:3] = self.cos
        basis[1 : 1 + harmonics, 18:21] = curvature * self.cos
        basis[1 + harmonics : 1 + 2 * harmonics, 0:3] = self.sin
        basis[1 + harmonics : 1 + 2 * harmonics, 18:21] = curvature * self.sin
        basis[1 + 2 * harmonics : 1 + 3 * harmonics, 12:15] = self.cos
        basis[1 + 3 * harmonics : 1 + 4 * harmonics, 12:15] = self.sin
        cross = skew(self.axis)
        row = 1 + 4 * harmonics
        basis[row, 3:12] = self.rotation0.ravel()
        basis[row + 1, 3:12] = (self.rotation0 @ cross).ravel()
        basis[row + 2, 3:12] = (self.rotation0 @ cross @ cross).ravel()
        basis[row + 3, 15:18] = self.rotation0 @ self.axis
        basis[row + 4, 21:24] = self.rotation0 @ self.axis
        return basis

    def _coefficients_at(self, t: float) -> list[float] | tuple[float, ...]:
        omega, harmonics = self.omega, self.cos.shape[0]
        if harmonics == 1:  # the common ellipse or circle, without building lists
            c, s = math.cos(omega * t), math.sin(omega * t)
            swing = self.amplitude * s
            return (1.0, c, s, -omega * s, omega * c, 1.0, math.sin(swing),
                    1.0 - math.cos(swing), self.amplitude * omega * c,
                    -self.amplitude * omega * omega * s)
        cosines = [math.cos(k * omega * t) for k in range(1, harmonics + 1)]
        sines = [math.sin(k * omega * t) for k in range(1, harmonics + 1)]
        rates_cos = [-k * omega * sk for k, sk in enumerate(sines, start=1)]
        rates_sin = [k * omega * ck for k, ck in enumerate(cosines, start=1)]
        swing = self.amplitude * math.sin(omega * t)
        swing_rate = self.amplitude * omega * math.cos(omega * t)
        swing_acceleration = -self.amplitude * omega * omega * math.sin(omega * t)
        return [1.0, *cosines, *sines, *rates_cos, *rates_sin,
                1.0, math.sin(swing), 1.0 - math.cos(swing), swing_rate, swing_acceleration]

    def evaluate(self, t: float) -> Sample:
        """Return the desired pose, twist and accelerations at t (s), a reused object cached
        by t."""
        if t != self._time:
            self._coefficients[:] = self._coefficients_at(t)
            np.dot(self._coefficients, self._basis, out=self._out)
            self._time = t
        return self._sample

    def _coefficients_many(self, times: np.ndarray) -> np.ndarray:
        """Return the coefficient rows (N, 4 harmonics + 6) of `_coefficients_at` at times (N,)."""
        times = np.asarray(times, dtype=float)
        omega, harmonics = self.omega, self.cos.shape[0]
        rates = np.arange(1, harmonics + 1) * omega  # k omega, as in _coefficients_at
        cosines, sines = np.cos(np.outer(times, rates)), np.sin(np.outer(times, rates))
        swing = self.amplitude * np.sin(omega * times)
        ones = np.ones((times.size, 1))
        return np.hstack((
            ones, cosines, sines, -rates * sines, rates * cosines, ones,
            np.sin(swing)[:, None], (1.0 - np.cos(swing))[:, None],
            (self.amplitude * omega * np.cos(omega * times))[:, None],
            (-self.amplitude * omega * omega * np.sin(omega * times))[:, None],
        ))

    def evaluate_many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return positions (N, 3) m and rotations (N, 3, 3) at the times (N,) s."""
        out = self._coefficients_many(times) @ self._basis
        return out[:, 0:3], out[:, 3:12].reshape(-1, 3, 3)


# [p (3), R (9), pdot (3), omega (3), pddot (3), omegadot (3)]: ClosedCurve's evaluation.
_BUFFER_SIZE = 24


def _split(out: np.ndarray) -> Sample:
    """Return a Sample whose arrays are views into one (24,) buffer."""
    return Sample(out[0:3], out[12:15], out[3:12].reshape(3, 3), out[15:18], out[12:18],
                  out[18:21], out[21:24])


def _vector3(values: object, what: str) -> np.ndarray:
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be 3 finite numbers, got {values!r}") from exc
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ModelInputError(f"{what} must be 3 finite numbers, got {values!r}")
    return array
