"""Joint position limits as velocity bounds over one step."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit


class PositionLimit(Limit):
    """gain (q_min + margin - q) / dt <= qdot <= gain (q_max - margin - q) / dt.

    gain in (0, 1] is the fraction of the remaining distance a step may cover (1 lets the
    joint reach the limit in one step); margin (rad) keeps the joint that far inside.
    """

    name = "position"

    def __init__(
        self, lower: np.ndarray, upper: np.ndarray, gain: float = 1.0, margin: float = 0.0
    ) -> None:
        if not (0.0 < gain <= 1.0):
            raise ModelInputError(f"position-limit gain must be in (0, 1], got {gain}")
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if margin < 0.0 or np.any(upper - lower <= 2.0 * margin):
            raise ModelInputError(f"position-limit margin must be >= 0 and leave a range: {margin}")
        self.lower = lower + margin
        self.upper = upper - margin
        self.gain = float(gain)
        self._scratch = np.empty_like(self.lower)

    def write(self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray) -> None:
        """Set the bounds (rad/s) that keep q + qdot dt within [q_min, q_max]."""
        scale = self.gain / dt
        np.subtract(self.lower, config.q, out=lower)
        lower *= scale
        np.subtract(self.upper, config.q, out=upper)
        upper *= scale

    def intersect(
        self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        """Tighten the bounds (rad/s) so that q + qdot dt stays within [q_min, q_max]."""
        scale, scratch = self.gain / dt, self._scratch
        np.subtract(self.lower, config.q, out=scratch)
        scratch *= scale
        np.maximum(lower, scratch, out=lower)
        np.subtract(self.upper, config.q, out=scratch)
        scratch *= scale
        np.minimum(upper, scratch, out=upper)
