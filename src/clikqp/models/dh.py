"""Serial arm from a modified (Craig) Denavit-Hartenberg table with a tool offset."""

from __future__ import annotations

import math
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
        self._trig_alpha = [(math.cos(link.alpha), math.sin(link.alpha)) for link in self.links]
        self._frames = np.empty((len(links), 4, 4))
        self._offsets = np.empty(len(links))
        self._prismatic = np.array([link.prismatic for link in self.links])
        self._revolute = ~self._prismatic
        self._lever = np.empty((len(links), 3))

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tool-tip position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""
        frame = _IDENTITY4
        frames = self._frames
        offsets = self._offsets
        for i, link in enumerate(self.links):
            qi = float(q[i])
            theta = link.theta_offset + (0.0 if link.prismatic else qi)
            d = link.d + (qi if link.prismatic else 0.0)
            offsets[i] = d
            c, s = math.cos(theta), math.sin(theta)
            ca, sa = self._trig_alpha[i]
            # RotX(alpha) TransX(a) RotZ(theta) TransZ(d) in closed form, one product a link.
            frame = np.matmul(frame, np.array((
                (c, -s, 0.0, link.a),
                (s * ca, c * ca, -sa, -sa * d),
                (s * sa, c * sa, ca, ca * d),
                (0.0, 0.0, 0.0, 1.0),
            )), out=frames[i])
        axes = frames[:, :3, 2]
        # The joint axis passes through the frame origin before the d_i translation.
        origins = frames[:, :3, 3] - offsets[:, None] * axes
        rotation[...] = frame[:3, :3]
        position[...] = frame[:3, 3] + frame[:3, :3] @ self.tool
        np.subtract(position, origins, out=self._lever)
        linear = _cross_rows(axes, self._lever)
        jacobian[:3] = np.where(self._revolute, linear.T, axes.T)
        jacobian[3:] = np.where(self._revolute, axes.T, 0.0)


_IDENTITY4 = np.eye(4)
# Levi-Civita symbol: (a x b)_i = eps_ijk a_j b_k. np.cross costs ~20 us on small stacks.
_EPSILON = np.zeros((3, 3, 3))
_EPSILON[0, 1, 2] = _EPSILON[1, 2, 0] = _EPSILON[2, 0, 1] = 1.0
_EPSILON[0, 2, 1] = _EPSILON[2, 1, 0] = _EPSILON[1, 0, 2] = -1.0


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the row-wise cross products of a and b, both (n, 3)."""
    return np.einsum("ijk,nj,nk->ni", _EPSILON, a, b)
