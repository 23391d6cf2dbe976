"""Planar serial arm of revolute joints with closed-form kinematics (the paper's case A)."""

from __future__ import annotations

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.models.base import Vector
from clikqp.models.dh import DHTableArm


class PlanarArm(DHTableArm):
    """n revolute joints about the world z axis, links of the given lengths (m) along x.

    Frames as for every DH-table arm: "base", "link1" ... "linkN" (joint i's centre), "tool".

    Args:
        link_lengths: the link lengths (n,) m.
        lower: joint lower limits (n,) rad.
        upper: joint upper limits (n,) rad.
        velocity_limit: joint velocity limits (n,) rad/s; None: inf.
        name: the model's name.
    """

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
        self.set_limits([f"q{i + 1}" for i in range(n)], lower, upper, velocity_limit)
        # The same arm as a modified-DH table: joint i sits at the end of link i - 1 (a_{i-1}),
        # all axes along z, the last link is the tool offset.
        self.table = np.zeros((n, 5))
        self.table[1:, 1] = lengths[:-1]
        self.tool = np.array((lengths[-1], 0.0, 0.0))
