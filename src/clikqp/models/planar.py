"""Planar serial arm of revolute joints with closed-form kinematics (the paper's case A)."""

from __future__ import annotations

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel, Vector


class PlanarArm(RobotModel):
    """n revolute joints about the world z axis, links of the given lengths (m) along x."""

    def __init__(
        self,
        link_lengths: Vector,
        lower: Vector,
        upper: Vector,
        velocity_limit: Vector | None = None,
        name: str = "planar",
    ) -> None:
        lengths = np.array(link_lengths, dtype=float)
        if lengths.ndim != 1 or lengths.size < 1 or not np.all(np.isfinite(lengths)):
            raise ModelInputError(f"link lengths must be a non-empty list of numbers: {lengths}")
        if np.any(lengths <= 0.0):
            raise ModelInputError(f"link lengths must be positive (m): {lengths.tolist()}")
        self.name = name
        self.link_lengths = lengths
        n = lengths.size
        self._set_limits([f"q{i + 1}" for i in range(n)], lower, upper, velocity_limit)
        self._cos = np.empty(n)
        self._sin = np.empty(n)

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tip position (3,) m, rotation about z (3, 3) and Jacobian (6, n) at q."""
        theta = np.cumsum(q)
        np.cos(theta, out=self._cos)
        np.sin(theta, out=self._sin)
        lc = self.link_lengths * self._cos
        ls = self.link_lengths * self._sin
        # Joint j moves every link from j on: suffix sums give the Jacobian columns.
        jacobian[:] = 0.0
        jacobian[0] = -np.cumsum(ls[::-1])[::-1]
        jacobian[1] = np.cumsum(lc[::-1])[::-1]
        jacobian[5] = 1.0
        position[0] = jacobian[1, 0]
        position[1] = -jacobian[0, 0]
        position[2] = 0.0
        c, s = self._cos[-1], self._sin[-1]
        rotation[:] = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
