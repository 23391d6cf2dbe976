"""The limit interface: hard box bounds on the joint velocity for one step."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from clikqp.configuration import Configuration


class Limit(ABC):
    """A hard bound lower <= qdot <= upper (rad/s), intersected with the other limits."""

    name: str

    @abstractmethod
    def write(self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray) -> None:
        """Overwrite lower (n,) and upper (n,) with this limit's velocity bounds (rad/s)."""

    def intersect(
        self, config: Configuration, dt: float, lower: np.ndarray, upper: np.ndarray
    ) -> None:
        """Tighten lower (n,) and upper (n,) in place with this limit's velocity bounds."""
        own_lower, own_upper = np.empty_like(lower), np.empty_like(upper)
        self.write(config, dt, own_lower, own_upper)
        np.maximum(lower, own_lower, out=lower)
        np.minimum(upper, own_upper, out=upper)
