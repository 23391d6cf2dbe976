"""A frame's pose, position or orientation expressed in another frame (a hand in the torso)."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.rotations import log3
from clikqp.tasks.base import Task, target_rotation, target_vector
from clikqp.tasks.pose import three_values

RELATIVE_KINDS = ("pose", "position", "orientation")


def skew(vector: np.ndarray) -> np.ndarray:
    """Return the matrix (3, 3) of the cross product vector x (.)."""
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class RelativeFrameTask(Task):
    """Bring frame A (`frame`) to a target placement in frame B (`root`), axes of B.

    With p_A, p_B the world positions, R_A, R_B the rotations and J_A, J_B the world-aligned
    Jacobians (linear Jv, angular Jw), the relative position p = R_B^T (p_A - p_B) m and
    rotation R = R_B^T R_A move as::

        pdot = R_B^T (Jv_A - Jv_B + [p_A - p_B]x Jw_B) qdot,
        omega = R_B^T (Jw_A - Jw_B) qdot   (R's angular velocity, axes of B),

    so the rows are J qdot = v with v = K e, e = p_d - p (m) and log(R_d R^T) (rad, axes of
    B). `kind` keeps the "pose" (6 rows), "position" or "orientation" (3 rows). Both frames
    may move (a hand relative to a moving torso); the task constrains only their relative
    motion. Costs weight position and orientation rows apart as in :class:`PoseTask`.
    No acceleration-level rows (the relative drift is not built): the acceleration level
    refuses the task.

    Args:
        frame: frame A, whose placement is controlled.
        root: frame B, in whose axes A's placement is measured ("universe": the world).
        kind: "pose" (6 rows), "position" or "orientation" (3 rows).
        position_gain: K of the position rows (1/s).
        orientation_gain: K of the orientation rows (1/s).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        position_cost: weight (>= 0) of the position rows, a scalar or 3 values.
        orientation_cost: weight (>= 0) of the orientation rows, a scalar or 3 values.
    """

    def __init__(
        self,
        frame: str,
        root: str,
        kind: str = "pose",
        position_gain: float = 1.0,
        orientation_gain: float = 1.0,
        weight: float = 1.0,
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
    ) -> None:
        if kind not in RELATIVE_KINDS:
            raise ModelInputError(f"relative frame task: kind must be one of {RELATIVE_KINDS}, "
                                  f"got {kind!r}")
        for what, name in (("frame", frame), ("root", root)):
            if not isinstance(name, str):
                raise ModelInputError(f"relative frame task: {what} must be a frame name, "
                                      f"got {name!r}")
        if frame == root:
            raise ModelInputError(f"relative frame task: frame and root are both {frame!r}")
        self.kind = kind
        self.frame, self.root = frame, root
        self._rows = {"pose": slice(0, 6), "position": slice(0, 3),
                      "orientation": slice(3, 6)}[kind]
        self.dim = 6 if kind == "pose" else 3
        costs = np.concatenate((three_values(position_cost, "position cost"),
                                three_values(orientation_cost, "orientation cost")))
        gains = np.array([position_gain] * 3 + [orientation_gain] * 3, dtype=float)
        super().__init__(gains[self._rows], weight, costs[self._rows])
        self.target_position = np.full(3, np.nan)
        self.target_rotation = np.full((3, 3), np.nan)
        self._full = np.empty((6, 0))

    def __repr__(self) -> str:
        """Return the frames, kind and gains."""
        return (f"RelativeFrameTask(frame={self.frame!r}, root={self.root!r}, "
                f"kind={self.kind!r}, gain={self.gain.tolist()}, cost={self.cost.tolist()}, "
                f"target_position={self.target_position.tolist()} m)")

    def set_target(self, position: np.ndarray | None = None,
                   rotation: np.ndarray | None = None) -> None:
        """Set the target position (3,) m and/or rotation (3, 3) of the frame in the root's
        axes (None keeps that part)."""
        if position is not None:
            self.target_position[:] = target_vector(position, 3, "target relative position")
        if rotation is not None:
            self.target_rotation[...] = target_rotation(rotation, "target relative rotation")

    def relative_placement(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the frame's position (3,) m and rotation (3, 3) in the root's axes."""
        rotation_root = config.frame_rotation(self.root)
        offset = config.frame_position(self.frame) - config.frame_position(self.root)
        return rotation_root.T @ offset, rotation_root.T @ config.frame_rotation(self.frame)

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the frame's current placement in the root."""
        self.target_position[:], self.target_rotation[...] = self.relative_placement(config)

    def _relative_rows(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the full relative Jacobian (6, nv) and error (6,) [m; rad], axes of B."""
        rotation_root = config.frame_rotation(self.root)
        jacobian_frame = config.frame_jacobian(self.frame)
        jacobian_root = config.frame_jacobian(self.root)
        offset = config.frame_position(self.frame) - config.frame_position(self.root)
        if self._full.shape[1] != config.nv:
            self._full = np.empty((6, config.nv))
        full = self._full
        transposed = rotation_root.T
        full[:3] = transposed @ (jacobian_frame[:3] - jacobian_root[:3]
                                 + skew(offset) @ jacobian_root[3:])
        full[3:] = transposed @ (jacobian_frame[3:] - jacobian_root[3:])
        error = np.empty(6)
        error[:3] = self.target_position - transposed @ offset
        relative = transposed @ config.frame_rotation(self.frame)
        error[3:] = log3(self.target_rotation @ relative.T) if self.kind != "position" else 0.0
        return full, error

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and v = K e (m,) [m/s; rad/s], axes of the root frame."""
        full, error = self._relative_rows(config)
        jacobian, velocity = self._buffers(config.nv)
        jacobian[...] = full[self._rows]
        np.multiply(error[self._rows], self.gain, out=velocity)
        return self._scaled(jacobian, velocity)

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return e (m,): p_d - p (m) and/or log(R_d R^T) (rad), axes of the root frame."""
        return self._relative_rows(config)[1][self._rows].copy()
