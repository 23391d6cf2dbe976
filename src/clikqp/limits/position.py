"""Joint position limits as velocity bounds over one step."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit, check_joint_count
from clikqp.models.base import unbounded_as_inf


def joint_vector(value: object, what: str) -> np.ndarray:
    """Return a 1-D float array of joint values, or raise ModelInputError naming it."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be numbers (one per joint), got {value!r}") from exc
    if array.ndim != 1 or array.size == 0:
        raise ModelInputError(f"{what} must be a vector (n,) of numbers, got shape {array.shape}")
    if np.isnan(array).any():
        raise ModelInputError(f"{what} contain NaN: {array.tolist()}")
    return unbounded_as_inf(array)  # +-1.8e308 (Pinocchio's unlimited joints): no limit


class PositionLimit(Limit):
    """gain (q_min + margin - q) / dt <= qdot <= gain (q_max - margin - q) / dt.

    gain in (0, 1] is the fraction of the remaining distance a step may cover (1 lets the
    joint reach the limit in one step); margin (rad) keeps the joint that far inside. An
    infinite limit (a continuous or unbounded joint) gives an infinite bound: none that side.
    Limits and bounds are per velocity coordinate (nv,), against the configuration's
    joint positions (q itself unless the model has continuous joints).

    Args:
        lower: joint lower limits (nv,) rad (m for prismatic joints; -inf: none).
        upper: joint upper limits (nv,) rad (m; inf: none).
        gain: fraction in (0, 1] of the remaining distance one step may cover.
        margin: distance (rad, >= 0) the joints keep inside their limits.
    """

    name = "position"

    def __init__(
        self, lower: np.ndarray, upper: np.ndarray, gain: float = 1.0, margin: float = 0.0
    ) -> None:
        if not (0.0 < gain <= 1.0):
            raise ModelInputError(f"position-limit gain must be in (0, 1], got {gain}")
        lower, upper = joint_vector(lower, "lower"), joint_vector(upper, "upper")
        if lower.shape != upper.shape:
            raise ModelInputError(
                f"position-limit lower and upper must have the same shape, got {lower.shape} "
                f"and {upper.shape}"
            )
        if np.any(lower > upper):
            raise ModelInputError("position-limit lower must not exceed upper")
        if not (np.isfinite(margin) and np.isfinite(gain)):
            raise ModelInputError(
                f"position-limit gain and margin must be finite, got {gain} and {margin}"
            )
        if margin < 0.0 or np.any(upper - lower <= 2.0 * margin):
            raise ModelInputError(f"position-limit margin must be >= 0 and leave a range: {margin}")
        self.lower = lower + margin
        self.upper = upper - margin
        self.gain = float(gain)
        self._limits = np.vstack((self.lower, self.upper))

    def check_model(self, nv: int) -> None:
        """Raise ModelInputError unless the limit has nv joints."""
        check_joint_count(self.name, self.lower.size, nv)

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Set bounds (2, n) to gain ([q_min; q_max] - q) / dt, rad/s."""
        kernels.position_bounds(bounds, self._limits, config.joint_positions, self.gain / dt)
