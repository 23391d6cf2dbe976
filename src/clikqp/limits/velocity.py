"""Joint velocity limits."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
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
        self._bounds = np.vstack((-self.bound, self.bound))

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Set bounds (2, n) to (-v_max, v_max), rad/s."""
        bounds[...] = self._bounds

    def intersect(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Tighten bounds (2, n) to within +- v_max."""
        kernels.clamp_bounds(bounds, self._bounds)
