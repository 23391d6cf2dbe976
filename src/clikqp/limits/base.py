"""The limit interface: hard box bounds on the joint velocity for one step."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration


class Limit(ABC):
    """A hard bound lower <= qdot <= upper (rad/s), intersected with the other limits.

    Bounds travel as one (2, n) array, row 0 the lower and row 1 the upper bound, so that a
    limit updates both sides in one array operation.
    """

    name: str

    @abstractmethod
    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Overwrite bounds (2, n) with this limit's (lower, upper) velocity bounds, rad/s."""

    def intersect(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Tighten bounds (2, n) in place with this limit's velocity bounds."""
        own = np.empty_like(bounds)
        self.write(config, dt, own)
        kernels.clamp_bounds(bounds, own)
