"""The robot-model interface every resolver sees: joint limits and the kinematics of its frames."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from clikqp.errors import ModelInputError

# Anything that converts to a float vector: a list, a tuple or a numpy array.
Vector = Sequence[float] | np.ndarray


class RobotModel(ABC):
    """A serial arm with n joints, named frames and one default end frame.

    Subclasses fill preallocated arrays in :meth:`kinematics` (the end frame, the hot path)
    and :meth:`frame_kinematics` (any frame). Jacobians are expressed in the world frame at
    the frame's origin (rows: linear x, y, z, then angular x, y, z), the convention Pinocchio
    calls LOCAL_WORLD_ALIGNED.
    """

    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    end_frame: str

    def set_limits(
        self,
        names: Sequence[str],
        lower: Vector,
        upper: Vector,
        velocity_limit: Vector | None = None,
    ) -> None:
        """Set the joint names and their position (rad or m) and velocity limits, checked."""
        self.joint_names = tuple(names)
        n = len(self.joint_names)
        self.lower = _finite_vector(lower, n, "lower limits", allow_inf=False)
        self.upper = _finite_vector(upper, n, "upper limits", allow_inf=False)
        if np.any(self.lower >= self.upper):
            bad = [nm for nm, lo, hi in zip(names, self.lower, self.upper, strict=True) if lo >= hi]
            raise ModelInputError(f"empty joint range (lower >= upper) for joints {bad}")
        if velocity_limit is None:
            self.velocity_limit = np.full(n, np.inf)
        else:
            self.velocity_limit = _finite_vector(velocity_limit, n, "velocity limits", True)
            if np.any(self.velocity_limit <= 0.0):
                raise ModelInputError("velocity limits must be positive")

    @property
    def nq(self) -> int:
        """Return the number of joints n."""
        return len(self.joint_names)

    @property
    def nv(self) -> int:
        """Return the number of velocity coordinates (n for arms of 1-DoF joints)."""
        return self.nq

    @property
    @abstractmethod
    def frame_names(self) -> tuple[str, ...]:
        """Return the names of every frame :meth:`frame_kinematics` knows."""

    def check_frame(self, frame: str | None) -> str:
        """Return the frame's name (the end frame for None) or raise ModelInputError."""
        if frame is None:
            return self.end_frame
        if not isinstance(frame, str) or frame not in self.frame_names:
            names = self.frame_names
            shown = ", ".join(names if len(names) <= 12 else (*names[:4], "...", *names[-6:]))
            raise ModelInputError(
                f"unknown frame {frame!r} in model {self.name!r}; its frames: {shown}"
            )
        return frame

    @abstractmethod
    def frame_kinematics(
        self,
        q: np.ndarray,
        frame: str,
        position: np.ndarray,
        rotation: np.ndarray,
        jacobian: np.ndarray,
    ) -> None:
        """Fill a frame's position (3,) m, rotation (3, 3) and world-aligned Jacobian (6, nv)."""

    @property
    def middle(self) -> np.ndarray:
        """Return the middle of each joint range, shape (n,), rad."""
        return 0.5 * (self.lower + self.upper)

    @abstractmethod
    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the end-frame position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array of shape (n,) or raise ModelInputError."""
        return _finite_vector(q, self.nq, "configuration q", allow_inf=False)


def _finite_vector(values: object, n: int, what: str, allow_inf: bool) -> np.ndarray:
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be numbers, got {values!r}") from exc
    if raw.dtype.kind not in "biuf":
        raise ModelInputError(f"{what} must be real numbers, got {values!r} ({raw.dtype})")
    array = raw.astype(float)
    if array.shape != (n,):
        raise ModelInputError(f"{what} must have shape ({n},), got shape {array.shape}")
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if np.any(bad):
        raise ModelInputError(f"{what} contain non-finite values: {array.tolist()}")
    return array
