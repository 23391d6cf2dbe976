"""The centre of mass kept over a convex support polygon (a humanoid's feet)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.barrier import MarginLimit


class ComPolygonLimit(MarginLimit):
    """The centre of mass's ground projection (x, y) kept inside a convex polygon (m, world).

    `vertices` (k, 2) m, k >= 3, in either order, make a convex polygon; `margin` (m, >= 0)
    keeps the centre of mass that far inside every edge. Margin i is the distance of
    (c_x, c_y) inside edge i, n_i . (c - v_i) - margin with n_i the edge's inward unit
    normal, its gradient n_i^T J_com[x, y] (rows of ``pin.jacobianCenterOfMass``). The
    smallest margin over the edges is the signed distance to the polygon's boundary
    (negative outside). See :class:`MarginLimit` for `form`, `gain` and
    `influence_distance`. Needs a model with masses.

    Args:
        vertices: the polygon's corners (k, 2) m, world x and y, k >= 3, either order.
        margin: distance (m, >= 0) kept inside every edge.
        form: "damper" or "barrier" (see :class:`MarginLimit`).
        gain: xi (m/s) of a damper, gamma (1/s) of a barrier.
        influence_distance: d_i (m) of a damper.
        class_k: alpha of a barrier; None: identity.
    """

    name = "com_polygon"

    def __init__(
        self,
        vertices: np.ndarray | Sequence[Sequence[float]],
        margin: float = 0.0,
        form: str = "damper",
        gain: float = 0.5,
        influence_distance: float = 0.05,
        class_k: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        super().__init__(form, gain, influence_distance, class_k)
        try:
            points = np.array(vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"com_polygon limit: vertices must be numbers (k, 2) m, got "
                                  f"{vertices!r}") from exc
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3 \
                or not np.isfinite(points).all():
            raise ModelInputError(f"com_polygon limit: vertices must be k >= 3 finite points "
                                  f"(k, 2) m, got shape {points.shape}")
        if not (np.isfinite(margin) and margin >= 0.0):
            raise ModelInputError(f"com_polygon limit: margin must be >= 0 (m), got {margin!r}")
        area = 0.5 * float(np.sum(points[:, 0] * np.roll(points[:, 1], -1)
                                  - np.roll(points[:, 0], -1) * points[:, 1]))
        if area < 0.0:  # clockwise: turn it counter-clockwise, the inside on the left
            points = points[::-1].copy()
        edges = np.roll(points, -1, axis=0) - points
        lengths = np.linalg.norm(edges, axis=1)
        turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(
            edges, -1, axis=0)[:, 0]
        if area == 0.0 or np.any(lengths == 0.0) or np.any(turns < 0.0):
            raise ModelInputError("com_polygon limit: the vertices do not make a convex polygon "
                                  f"(no repeated points): {points.tolist()}")
        self.vertices = points
        self.margin = float(margin)
        # Inward unit normals of the counter-clockwise edges: the edge turned left.
        self._normals = np.column_stack((-edges[:, 1], edges[:, 0])) / lengths[:, None]
        self._offsets = np.einsum("ij,ij->i", self._normals, points) + self.margin
        self._position = np.empty(3)
        self._jacobian = np.empty((3, 0))

    def margins(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return each edge's margin (k,) m and its gradient (k, nv)."""
        if self._jacobian.shape[1] != config.nv:
            self._jacobian = np.empty((3, config.nv))
        config.model.center_of_mass(config.q, self._position, self._jacobian)
        values = self._normals @ self._position[:2] - self._offsets
        return values, self._normals @ self._jacobian[:2]

    def support_margin(self, config: Configuration) -> float:
        """Return the centre of mass's signed distance inside the polygon (m; < 0 outside),
        less `margin`."""
        return float(self.margins(config)[0].min())
