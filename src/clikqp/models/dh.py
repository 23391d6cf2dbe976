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
    """One row of a modified DH table: alpha_{i-1} (rad), a_{i-1} (m), d_i (m), theta offset.

    Args:
        alpha: alpha_{i-1} (rad), the twist about the previous x axis.
        a: a_{i-1} (m), the length along the previous x axis.
        d: d_i (m), the offset along z (the joint variable of a prismatic joint, added to it).
        theta_offset: constant added to the joint angle theta_i (rad).
        prismatic: True for a prismatic joint (the variable is d_i, m), else revolute.
    """

    alpha: float
    a: float
    d: float = 0.0
    theta_offset: float = 0.0
    prismatic: bool = False


class DHTableArm(RobotModel):
    """An arm whose kinematics is a modified-DH table (n, 5) and a tool offset (3,).

    Its frames: "base" (the world), "link1" ... "linkN" (frame i sits on joint i's axis and
    moves with link i) and "tool" (the end frame: the last link's frame moved by the tool
    offset). Link i spans from the origin of "link<i>" to that of the next frame.
    """

    table: np.ndarray
    tool: np.ndarray
    end_frame = "tool"

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Return ("base", "link1", ..., "linkN", "tool")."""
        return ("base", *(f"link{i + 1}" for i in range(self.nq)), "tool")

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the tool-tip position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""
        kernels.dh_kinematics(position, rotation, jacobian, q, self.table, self.tool)

    def frame_kinematics(
        self,
        q: np.ndarray,
        frame: str,
        position: np.ndarray,
        rotation: np.ndarray,
        jacobian: np.ndarray,
    ) -> None:
        """Fill a frame's position (3,) m, rotation (3, 3) and world-aligned Jacobian (6, n)."""
        if frame == "tool":
            self.kinematics(q, position, rotation, jacobian)
            return
        index = self._frame_index(frame)  # 0 = base, i = link i
        placements = self._placements_at(q)
        position[...] = placements[index, :3, 3]
        rotation[...] = placements[index, :3, :3]
        jacobian[...] = 0.0
        moving = slice(0, index)  # joints 1..index move frame `index`
        axes, origins = placements[1 : index + 1, :3, 2], placements[1 : index + 1, :3, 3]
        prismatic = self.table[moving, 4] != 0.0
        linear = _cross_rows(axes, position - origins)
        jacobian[:3, moving] = np.where(prismatic, axes.T, linear.T)
        jacobian[3:, moving] = np.where(prismatic, 0.0, axes.T)

    def frame_drift(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None, out: np.ndarray
    ) -> None:
        """Write Jdot qdot (6,) [m/s^2; rad/s^2] of a frame (None: "tool"), world-aligned.

        Closed form from the frame's Jacobian (the kinematics kernel's for "tool") by the
        kernel `serial_drift` (the formula of :class:`SerialDrift`); a frame's columns are
        those of joints 1..i, in chain order.
        """
        self.check_drift_arguments(q, qdot, out)
        scratch = self.__dict__.get("_drift_scratch")
        if scratch is None:
            scratch = self._drift_scratch = _DriftScratch(self.nq)
        if frame is None or frame == "tool":
            kernels.dh_kinematics(
                scratch.position, scratch.rotation, scratch.jacobian, q, self.table, self.tool
            )
        else:
            self._frame_index(frame)  # raises ModelInputError for an unknown frame
            self.frame_kinematics(q, frame, scratch.position, scratch.rotation, scratch.jacobian)
        kernels.serial_drift(out, scratch.jacobian, qdot)

    def _frame_index(self, frame: str) -> int:
        indices = self.__dict__.get("_frame_indices")
        if indices is None:
            indices = self._frame_indices = {name: i for i, name in enumerate(self.frame_names)}
        index = indices.get(frame)
        if index is None:
            self.check_frame(frame)  # raises, naming the frames
            raise AssertionError(frame)  # not reached: check_frame raised
        return int(index)

    def _placements_at(self, q: np.ndarray) -> np.ndarray:
        """Return link_placements(q), computed once per q for all the frames asked at it."""
        cached = self.__dict__.get("_placements_cache")
        if cached is None or not np.array_equal(cached[0], q):
            cached = self._placements_cache = (q.copy(), self.link_placements(q))
        return cached[1]

    def link_placements(self, q: np.ndarray) -> np.ndarray:
        """Return the homogeneous transforms (n + 1, 4, 4) of "base", "link1" ... "linkN"."""
        table = self.table
        prismatic = table[:, 4] != 0.0
        theta = table[:, 3] + np.where(prismatic, 0.0, q)
        d = table[:, 2] + np.where(prismatic, q, 0.0)
        ca, sa = np.cos(table[:, 0]), np.sin(table[:, 0])
        ct, st = np.cos(theta), np.sin(theta)
        links = np.zeros((q.size, 4, 4))
        links[:, 0] = np.stack((ct, -st, np.zeros_like(ct), table[:, 1]), axis=1)
        links[:, 1] = np.stack((st * ca, ct * ca, -sa, -sa * d), axis=1)
        links[:, 2] = np.stack((st * sa, ct * sa, ca, ca * d), axis=1)
        links[:, 3, 3] = 1.0
        placements = np.empty((q.size + 1, 4, 4))
        placements[0] = np.eye(4)
        for i in range(q.size):
            placements[i + 1] = placements[i] @ links[i]
        return placements


class ModifiedDHArm(DHTableArm):
    """T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i), then the tool.

    Args:
        links: the DH rows, one per joint.
        lower: joint lower limits (n,) rad (m for prismatic joints).
        upper: joint upper limits (n,) rad (m).
        tool: the tool frame's offset (3,) m in the last link's frame.
        velocity_limit: joint velocity limits (n,) rad/s; None: inf.
        name: the model's name.
    """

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
        self.set_limits([f"q{i + 1}" for i in range(len(links))], lower, upper, velocity_limit)
        # One row per joint: [alpha, a, d, theta offset, prismatic], the kinematics kernel's table.
        self.table = np.array(
            [[link.alpha, link.a, link.d, link.theta_offset, float(link.prismatic)]
             for link in self.links]
        )


class _DriftScratch:
    """The buffers of :meth:`DHTableArm.frame_drift`: one frame's kinematics."""

    def __init__(self, nv: int) -> None:
        self.position = np.empty(3)
        self.rotation = np.empty((3, 3))
        self.jacobian = np.empty((6, nv))


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the row-wise cross products (k, 3) of a (k, 3) and b (k, 3).

    np.cross costs about 40 us on a few rows (axis handling); three products are enough.
    """
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out
