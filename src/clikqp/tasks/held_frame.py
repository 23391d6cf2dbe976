"""A frame held fixed in the world: a foot on the ground, a gripper on a handle."""

from __future__ import annotations

import math

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.tasks.pose import PoseTask
from clikqp.trajectories import Sample

#: The default weight of a held frame in a weighted QP: it dominates unit-weight tasks.
HELD_WEIGHT = 1e3


class HeldFrameTask(PoseTask):
    """Keep a frame's pose where it is: 6 rows, target = the pose it had when first seen.

    The target is taken from the configuration at the first step (or by
    :meth:`set_target_from_configuration` / `set_target`), with zero feed-forward; the rows
    J qdot = K e then cancel the frame's velocity and correct any drift. In a hierarchical QP
    put the task in the top level: there its rows are met exactly whenever they can be (an
    equality level: the lower levels keep J qdot = J qdot*), so the frame does not slip. In a
    weighted QP its `weight` (default 1e3) makes it dominate the other tasks. It follows no
    trajectory. `position_cost` and `orientation_cost` (a number or 3) weight its rows as in
    :class:`PoseTask` (an orientation cost of 0 holds the position alone, a point contact).

    Args:
        frame: the held frame's name.
        gain: K (1/s) of every row: how fast a drift is corrected.
        weight: scale (>= 0) of the task's residual in weighted QPs (default 1e3).
        position_cost: weight (>= 0) of the position rows, a scalar or 3 values.
        orientation_cost: weight (>= 0) of the orientation rows, a scalar or 3 values.
    """

    def __init__(
        self,
        frame: str,
        gain: float = 10.0,
        weight: float = HELD_WEIGHT,
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
    ) -> None:
        if not isinstance(frame, str):
            raise ModelInputError(f"held frame: frame must be a frame name, got {frame!r}")
        super().__init__(frame, position_gain=gain, orientation_gain=gain, weight=weight,
                         position_cost=position_cost, orientation_cost=orientation_cost)

    def __repr__(self) -> str:
        """Return the frame, its held position and the gain."""
        return (f"HeldFrameTask(frame={self.frame!r}, position={self.target_position.tolist()}"
                f" m, gain={self.position_gain}, weight={self.weight:g})")

    def feed(self, sample: Sample) -> None:
        """Refuse: a held frame follows no trajectory."""
        raise ModelInputError(f"held frame {self.frame!r} follows no trajectory")

    def require_target(self, config: Configuration) -> None:
        """Take the frame's current pose as the target if none was set: a held frame always
        has one (resolvers call this when they first see the stack)."""
        self._hold_if_unset(config)
        self.target_set = True

    def _hold_if_unset(self, config: Configuration) -> None:
        if not self.target_set and math.isnan(self.target_position[0]):
            self.set_target_from_configuration(config)

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, nv) and v (6,) [m/s; rad/s] of the pose rows (held where first seen)."""
        self._hold_if_unset(config)
        return super().compute(config)

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (6, nv) and a (6,) [m/s^2; rad/s^2] of the pose rows."""
        self._hold_if_unset(config)
        return super().compute_acceleration(config)

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return the pose error (6,) [m; rad] from the held placement."""
        self._hold_if_unset(config)
        return super().compute_error(config)
