"""Serial arm from a modified (Craig) Denavit-Hartenberg table with a tool offset."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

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
        # The constant part RotX(alpha) TransX(a) of each link, computed once.
        self._fixed = []
        for link in self.links:
            ca, sa = np.cos(link.alpha), np.sin(link.alpha)
            t = np.eye(4)
            t[:3, :3] = ((1.0, 0.0, 0.0), (0.0, ca, -sa), (0.0, sa, ca))
            t[0, 3] = link.a
            self._fixed.append(t)
        self._axes = np.empty((len(links), 3))
        self._origins = np.empty((len(links), 3))
        self._prismatic = np.array([link.prismatic for link in self.links])

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tool-tip position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""
        frame = np.eye(4)
        joint = np.eye(4)
        for i, link in enumerate(self.links):
            theta = link.theta_offset + (0.0 if link.prismatic else q[i])
            d = link.d + (q[i] if link.prismatic else 0.0)
            c, s = np.cos(theta), np.sin(theta)
            joint[0, 0], joint[0, 1], joint[1, 0], joint[1, 1] = c, -s, s, c
            joint[2, 3] = d
            frame = frame @ self._fixed[i] @ joint
            self._axes[i] = frame[:3, 2]
            # The joint axis passes through the frame origin before the d_i translation.
            self._origins[i] = frame[:3, 3] - d * frame[:3, 2]
        rotation[:] = frame[:3, :3]
        position[:] = frame[:3, 3] + frame[:3, :3] @ self.tool
        lever = position - self._origins
        revolute = ~self._prismatic
        jacobian[:3] = np.where(revolute, np.cross(self._axes, lever).T, self._axes.T)
        jacobian[3:] = np.where(revolute, self._axes.T, 0.0)
