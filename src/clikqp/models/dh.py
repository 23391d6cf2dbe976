"""Serial arm from a modified (Craig) Denavit-Hartenberg table with a tool offset."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from clikqp import kernels
from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel, Vector


@dataclass(frozen=True)
class DHLink:
    """One row of a modified DH table: alpha_{i-1} (rad), a_{i-1} (m), d_i (m), theta offset."""

    alpha: float
    a: float
    d: float = 0.0
    theta_offset: float = 0.0
    prismatic: bool = False


class ModifiedDHArm(RobotModel):
    """T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i), then the tool."""

    def __init__(
        self,
        links: Sequence[DHLink],
        lower: Vector,
        upper: Vector,
        tool: Vector = (0.0, 0.0, 0.0),
        velocity_limit: Vector | None = None,
        name: str = "dh",
    ) -> None:
        if len(links) < 1:
            raise ModelInputError("a DH arm needs at least one link")
        self.name = name
        self.links = tuple(links)
        self.tool = np.array(tool, dtype=float)
        if self.tool.shape != (3,) or not np.all(np.isfinite(self.tool)):
            raise ModelInputError(f"tool offset must be 3 finite numbers (m): {tool!r}")
        self._set_limits([f"q{i + 1}" for i in range(len(links))], lower, upper, velocity_limit)
        # One row per joint: [alpha, a, d, theta offset, prismatic], the kinematics kernel's table.
        self.table = np.array(
            [[link.alpha, link.a, link.d, link.theta_offset, float(link.prismatic)]
             for link in self.links]
        )

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tool-tip position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""
        kernels.dh_kinematics(position, rotation, jacobian, q, self.table, self.tool)
