"""The limit interface: hard constraints on the joint velocity for one step.

A limit gives a joint box lower <= qdot <= upper (`write`, the fast path every solver takes
as bounds), general inequality rows G qdot <= h (`inequalities`), or both. Resolvers
intersect the boxes of all their limits and stack the rows.
"""

from __future__ import annotations

from abc import ABC

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError


class Limit(ABC):
    """A hard bound on qdot (rad/s) for the step of length dt from a configuration.

    Boxes travel as one (2, nv) array, row 0 the lower and row 1 the upper bound, so that a
    limit updates both sides in one array operation. A limit with a box sets `has_box`; one
    with rows overrides `inequalities`.
    """

    name: str
    has_box: bool = True

    def __repr__(self) -> str:
        """Return e.g. PositionLimit('position', joints=7, gain=1), with the scalar settings
        the limit has (gain, margin, distances)."""
        parts = [repr(getattr(self, "name", type(self).__name__))]
        sizes = [getattr(self, a).size for a in ("lower", "bound", "limit")
                 if isinstance(getattr(self, a, None), np.ndarray)]
        if sizes:
            parts.append(f"joints={sizes[0]}")
        for attribute in ("gain", "margin", "safety_distance", "influence_distance"):
            value = getattr(self, attribute, None)
            if isinstance(value, int | float) and not isinstance(value, bool):
                parts.append(f"{attribute}={value:g}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Overwrite bounds (2, nv) with this limit's (lower, upper) velocity bounds, rad/s."""
        bounds[0].fill(-np.inf)
        bounds[1].fill(np.inf)

    def intersect(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Tighten bounds (2, nv) in place with this limit's velocity bounds."""
        own = np.empty_like(bounds)
        self.write(config, dt, own)
        kernels.clamp_bounds(bounds, own)

    def inequalities(
        self, config: Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return rows (G (r, nv), h (r,)) with G qdot <= h, or None when none is active."""
        return None

    @property
    def gives_rows(self) -> bool:
        """Return True if the limit may give inequality rows (it overrides `inequalities`)."""
        return type(self).inequalities is not Limit.inequalities

    def check_model(self, nv: int) -> None:  # noqa: B027 - limits without sizes need not check
        """Raise ModelInputError if the limit was built for a model of another size."""


def check_joint_count(limit: str, size: int, nv: int) -> None:
    """Raise ModelInputError if a limit of `size` joints is used on a model of nv joints."""
    if size != nv:
        raise ModelInputError(f"{limit} limit was built for {size} joints, the model has {nv}")
