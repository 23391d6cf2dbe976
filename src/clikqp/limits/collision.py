"""Collision avoidance as velocity-damper rows (Faverjon and Tournassoud, 1987).

For every checked pair closer than the influence distance d_i, the distance may shrink no
faster than a rate that falls to zero at the safety distance d_s:

    d_dot >= -xi (d - d_s) / (d_i - d_s),    d_dot = grad d(q)^T qdot,

one row G qdot <= h with G = -grad d^T and h = xi (d - d_s) / (d_i - d_s) (rad/s times
m/rad = m/s). The rate xi / (d_i - d_s) (1/s) is capped at 1 / dt, so that even a large
gain never asks a step to cover more than the remaining gap d - d_s to first order.

Below d_s the bound turns positive and pushes the pair apart, at rate (d_s - d) xi /
(d_i - d_s) capped at xi (m/s): a deep penetration is not asked to clear faster than the
approach speed, which joint velocity bounds could make infeasible.

The guarantee is per step and to first order: a pair beyond d_i has no row, so no body may
move more than d_i - d_s in one step (bound the joint velocities), and the curvature of d
leaves an O(|qdot|^2 dt^2) slack below d_s (the tests find under 1e-5 m at dt = 1 ms).
"""

from __future__ import annotations

import math

import numpy as np

from clikqp.collision.bodies import CollisionGeometry
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit


class CollisionLimit(Limit):
    """One velocity-damper row per pair of `geometry` within `influence_distance` (m).

    safety_distance d_s (m, >= 0) is the distance the pairs keep, influence_distance d_i
    (m, > d_s) where a pair starts to count, gain xi (m/s, > 0) the approach speed allowed
    at d_i. `distances(config)` and `min_distance(config)` give the metrics' view.

    Args:
        geometry: the bodies and obstacles to keep apart
            (:func:`~clikqp.collision.make_collision_geometry`).
        safety_distance: d_s (m, >= 0), the distance every pair keeps.
        influence_distance: d_i (m, > d_s), the distance below which a pair has a row.
        gain: xi (m/s, > 0), the approach speed allowed at d_i.
    """

    name = "collision"
    has_box = False

    def __init__(
        self,
        geometry: CollisionGeometry,
        safety_distance: float = 0.01,
        influence_distance: float = 0.05,
        gain: float = 0.5,
    ) -> None:
        if not isinstance(geometry, CollisionGeometry):
            raise ModelInputError(
                f"geometry must be a CollisionGeometry, got {type(geometry).__name__}"
            )
        for name, value in (("safety_distance", safety_distance),
                            ("influence_distance", influence_distance), ("gain", gain)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating) \
                    or not math.isfinite(value):
                raise ModelInputError(f"{name} must be a finite number, got {value!r}")
        if safety_distance < 0.0:
            raise ModelInputError(f"safety_distance must be >= 0 (m), got {safety_distance}")
        if influence_distance <= safety_distance:
            raise ModelInputError(
                f"influence_distance must be > safety_distance ({safety_distance} m), "
                f"got {influence_distance}"
            )
        if gain <= 0.0:
            raise ModelInputError(f"gain must be > 0 (m/s), got {gain}")
        self.geometry = geometry
        self.safety_distance = float(safety_distance)
        self.influence_distance = float(influence_distance)
        self.gain = float(gain)
        self._rate = self.gain / (self.influence_distance - self.safety_distance)
        n = geometry.model.nv
        self._G = np.empty((geometry.size, n))
        self._h = np.empty(geometry.size)

    def check_model(self, nv: int) -> None:
        """Raise ModelInputError if the geometry was built for a model of another size."""
        if self.geometry.model.nv != nv:
            raise ModelInputError(
                f"collision limit: geometry built for {self.geometry.model.nv} joints, "
                f"the model has {nv}"
            )

    def inequalities(
        self, config: Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (G (r, nv), h (r,)) m/s for the r pairs closer than d_i, or None if none are.

        The arrays are the limit's own buffers, valid until the next call.
        """
        distances = self.geometry.update(config)
        close = np.flatnonzero(distances < self.influence_distance)
        if not close.size:
            return None
        rate = min(self._rate, 1.0 / dt)
        G, h = self._G, self._h
        for row, pair in enumerate(close):
            self.geometry.gradient(int(pair), config, G[row])
        r = close.size
        np.negative(G[:r], out=G[:r])
        np.subtract(distances[close], self.safety_distance, out=h[:r])
        h[:r] *= rate
        np.maximum(h[:r], -self.gain, out=h[:r])  # push out of a penetration at most at xi
        return G[:r], h[:r]

    def distances(self, config: Configuration) -> np.ndarray:
        """Return every checked pair's signed distance (n_pairs,) m at config (a copy)."""
        return self.geometry.update(config).copy()

    def min_distance(self, config: Configuration) -> float:
        """Return the smallest signed distance (m) over the checked pairs (inf: no pair)."""
        return self.geometry.min_distance(config)
