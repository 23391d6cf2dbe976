"""Joint velocity limits."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit, check_joint_count
from clikqp.limits.position import joint_vector


class VelocityLimit(Limit):
    """-scale v_max <= qdot <= scale v_max (rad/s).

    Args:
        velocity_limit: v_max (nv,) rad/s (m/s for prismatic joints; inf: none).
        scale: factor (> 0) applied to v_max.
    """

    name = "velocity"

    def __init__(self, velocity_limit: np.ndarray, scale: float = 1.0) -> None:
        if not (np.isfinite(scale) and scale > 0.0):
            raise ModelInputError(f"velocity-limit scale must be positive and finite, got {scale}")
        self.bound = scale * joint_vector(velocity_limit, "velocity limits")
        if np.any(~(self.bound > 0.0)):
            raise ModelInputError(f"velocity limits must be positive (rad/s): {self.bound}")
        self._bounds = np.vstack((-self.bound, self.bound))

    def check_model(self, nv: int) -> None:
        """Raise ModelInputError unless the limit has nv joints."""
        check_joint_count(self.name, self.bound.size, nv)

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Set bounds (2, n) to (-v_max, v_max), rad/s."""
        bounds[...] = self._bounds

    def intersect(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Tighten bounds (2, n) to within +- v_max."""
        kernels.clamp_bounds(bounds, self._bounds)
