"""Bounds on a floating base's linear (m/s) and angular (rad/s) velocity in the world."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit


def _axis_bounds(value: object, what: str) -> np.ndarray:
    """Return a number or 3 numbers as bounds (3,) > 0 (inf allowed), or raise naming them."""
    try:
        array = np.broadcast_to(np.array(value, dtype=float), (3,))
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be a number or 3 numbers, got {value!r}") from exc
    if np.isnan(array).any() or np.any(array <= 0.0):
        raise ModelInputError(f"{what} must be > 0 (inf: no bound), got {value!r}")
    return array


class FloatingBaseVelocityLimit(Limit):
    """``|v_base,i| <= linear`` (m/s), ``|omega_base,i| <= angular`` (rad/s), world axes.

    `linear` and `angular` are a number or one bound per world axis (3,), inf for none.

    Rows G qdot <= h with G = [J; -J] of the base frame's world-aligned Jacobian J (the
    root joint's frame unless `frame` names another) and h the bounds: each world axis of
    the base's velocity is bounded apart (a box in the world, whichever way the base
    faces). None leaves that part free. Rows that no joint moves (a planar base's z, roll
    and pitch) are dropped. `frame` default: the model's root joint (`root_joint`).

    Args:
        linear: the bound (m/s) on each world axis of the base's linear velocity, or one per
            axis (3,); None: no bound.
        angular: the bound (rad/s) on each world axis of its angular velocity, or (3,).
        frame: the base's frame; None: the model's root joint.
    """

    name = "floating_base_velocity"
    has_box = False

    def __init__(
        self,
        linear: float | Sequence[float] | np.ndarray | None = None,
        angular: float | Sequence[float] | np.ndarray | None = None,
        frame: str | None = None,
    ) -> None:
        if linear is None and angular is None:
            raise ModelInputError("floating_base_velocity limit: give linear and/or angular")
        bound = np.full(6, np.inf)
        for part, value, what in ((slice(0, 3), linear, "linear (m/s)"),
                                  (slice(3, 6), angular, "angular (rad/s)")):
            if value is not None:
                bound[part] = _axis_bounds(value, f"floating_base_velocity limit {what}")
        self.linear, self.angular, self.frame = linear, angular, frame
        self._bound = bound

    def __repr__(self) -> str:
        """Return the bounds."""
        return (f"FloatingBaseVelocityLimit(linear={self.linear} m/s, "
                f"angular={self.angular} rad/s)")

    def inequalities(
        self, config: Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return ([J; -J] (r, nv), [bound; bound] (r,)) on the bounded, moving axes."""
        frame = self.frame if self.frame is not None else config.model.root_joint
        if frame is None:
            raise ModelInputError(
                f"floating_base_velocity limit: model {config.model.name!r} has no floating "
                "root joint; pass the base's frame"
            )
        jacobian = config.frame_jacobian(frame)
        rows = np.flatnonzero(np.isfinite(self._bound) & np.any(jacobian != 0.0, axis=1))
        if not rows.size:
            return None
        selected = jacobian[rows]
        return np.vstack((selected, -selected)), np.tile(self._bound[rows], 2)
