"""Joint velocity limits."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit


class VelocityLimit(Limit):
    """-scale v_max <= qdot <= scale v_max (rad/s)."""

    name = "velocity"

    def __init__(self, velocity_limit: np.ndarray, scale: float = 1.0) -> None:
        if not (scale > 0.0):
            raise ModelInputError(f"velocity-limit scale must be positive, got {scale}")
        self.bound = scale * np.asarray(velocity_limit, dtype=float)
        if np.any(~(self.bound > 0.0)):
            raise ModelInputError(f"velocity limits must be positive (rad/s): {self.bound}")
        self._negative_bound = -self.bound

    def write(self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray) -> None:
        """Set the bounds (rad/s) to +- the velocity limit."""
        lower[...] = self._negative_bound
        upper[...] = self.bound

    def intersect(
        self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        """Tighten the bounds (rad/s) to +- the velocity limit."""
        np.maximum(lower, self._negative_bound, out=lower)
        np.minimum(upper, self.bound, out=upper)
