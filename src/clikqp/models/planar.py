"""Planar serial arm of revolute joints with closed-form kinematics (the paper's case A)."""

from __future__ import annotations

import numpy as np

from clikqp import kernels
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
        # The same arm as a modified-DH table: joint i sits at the end of link i - 1 (a_{i-1}),
        # all axes along z, the last link is the tool offset.
        self.table = np.zeros((n, 5))
        self.table[1:, 1] = lengths[:-1]
        self.tool = np.array((lengths[-1], 0.0, 0.0))

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tip position (3,) m, rotation about z (3, 3) and Jacobian (6, n) at q."""
        kernels.dh_kinematics(position, rotation, jacobian, q, self.table, self.tool)
