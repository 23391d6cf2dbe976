"""Joint acceleration limits: a braking-distance velocity box, and the acceleration level's A.

At the velocity level the limit keeps every joint able to stop before its position limits
with deceleration A (rad/s^2): a joint at distance d from a limit may move toward it at most
as fast as a stop within d allows,

    -sqrt(2 A (q - lower)) <= qdot <= sqrt(2 A (upper - q)),

the stopping distance v^2 / (2 A) of constant deceleration. A side with no position limit or
no acceleration limit (inf) has no bound, and a joint beyond a limit gets 0 on that side
(it may not move further out). Intersected with the position and velocity limits, it makes
velocity-level methods (SNS and the QPs alike) keep a joint that could brake. The bound is
the continuous-time one; the acceleration level's own box, exact in discrete time, is
`clikqp.limits.viability`, which reads `AccelerationLimit.acceleration_limit`.

Sources (facts, not code): RethinkRobotics-opensource/sns_ik, sns_ik_lib/src/
sns_velocity_ik.cpp (`shapeJointVelocityBound`): the SNS joint-velocity box is the tightest of
the one-step position bound (limit - q) / T, the velocity limit and this stopping bound
sqrt(2 A_max (limit - q)). stephane-caron/pink, pink/limits/acceleration_limit.py: the same
braking-distance bound (citing Flacco et al. 2015 and Del Prete 2018) next to a
finite-difference acceleration bound against the previous step's velocity, which this limit
does not add (the velocity level has no state velocity; the acceleration level bounds qddot
itself).
"""

from __future__ import annotations

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit, check_joint_count
from clikqp.limits.position import joint_vector
from clikqp.models.base import RobotModel


class AccelerationLimit(Limit):
    """``|qddot| <= acceleration_limit`` (nv,) rad/s^2 (inf: none), as a braking-distance box on
    qdot at the velocity level.

    The position limits are `lower` and `upper` (nv,) rad when given, else those of the
    configuration's model (`config.model.lower` and `.upper`, cached until the model's arrays
    are replaced, as `set_limits` does; an array changed in place is not seen).

    Args:
        acceleration_limit: the bounds of ``|qddot|`` (nv,) rad/s^2 (inf: none).
        lower: joint lower limits (nv,) rad, default the configuration's model's.
        upper: joint upper limits (nv,) rad, default the configuration's model's.
    """

    name = "acceleration"

    def __init__(
        self,
        acceleration_limit: object,
        lower: object | None = None,
        upper: object | None = None,
    ) -> None:
        self.acceleration_limit = joint_vector(acceleration_limit, "acceleration limits")
        if np.any(~(self.acceleration_limit > 0.0)):
            raise ModelInputError(
                f"acceleration limits must be > 0 (rad/s^2; inf: none): "
                f"{self.acceleration_limit.tolist()}"
            )
        if (lower is None) != (upper is None):
            raise ModelInputError("acceleration limit: give both lower and upper, or neither")
        n = self.acceleration_limit.size
        self.lower = self.upper = None
        if lower is not None:
            self.lower = joint_vector(lower, "lower limits")
            self.upper = joint_vector(upper, "upper limits")
            for what, array in (("lower", self.lower), ("upper", self.upper)):
                check_joint_count(f"acceleration limit's {what}", array.size, n)
        limited = np.isfinite(self.acceleration_limit)
        self._two_a = np.vstack([np.where(limited, 2.0 * self.acceleration_limit, 0.0)] * 2)
        self._unlimited = np.vstack([np.where(limited, -np.inf, np.inf)] * 2)
        self._sign = np.array([[1.0], [-1.0]])
        self._prepared_for: tuple[np.ndarray, np.ndarray] | None = None
        self._limits = np.empty((2, n))
        self._no_bound = np.empty((2, n))  # +inf where a side has no bound, else -inf
        self._own = np.empty((2, n))

    def check_model(self, nv: int) -> None:
        """Raise ModelInputError unless the limit has nv joints."""
        check_joint_count(self.name, self.acceleration_limit.size, nv)

    def _prepare(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """Cache the signed finite limits [-lower; upper] and the sides without a bound."""
        limits = np.vstack((-lower, upper))
        finite = np.isfinite(limits)
        self._limits[...] = np.where(finite, limits, 0.0)
        self._no_bound[...] = np.maximum(np.where(finite, -np.inf, np.inf), self._unlimited)
        self._prepared_for = (lower, upper)  # held, so that `is` below cannot meet a reused id

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Set bounds (2, nv) to [-sqrt(2 A (q - lower)); sqrt(2 A (upper - q))], rad/s."""
        if self.lower is not None and self.upper is not None:
            lower, upper = self.lower, self.upper
        else:
            lower, upper = config.model.lower, config.model.upper
        prepared = self._prepared_for
        if prepared is None or prepared[0] is not lower or prepared[1] is not upper:
            self._prepare(lower, upper)
        np.multiply(self._sign, config.joint_positions, out=bounds)
        np.add(self._limits, bounds, out=bounds)  # distance to each limit (rad)
        np.maximum(bounds, 0.0, out=bounds)
        bounds *= self._two_a
        np.sqrt(bounds, out=bounds)
        np.maximum(bounds, self._no_bound, out=bounds)
        np.negative(bounds[0], out=bounds[0])

    def intersect(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Tighten bounds (2, nv) in place with the braking-distance box."""
        self.write(config, dt, self._own)
        kernels.clamp_bounds(bounds, self._own)


def acceleration_limit_of(model: RobotModel, where: str = "") -> AccelerationLimit:
    """Return the AccelerationLimit of a model's `acceleration_limit`, or raise
    ModelInputError when the model declares none (every joint inf).

    Args:
        model: the robot model, with its `acceleration_limit` (nv,) rad/s^2.
        where: a prefix for the error message (e.g. the file and the method).

    Returns:
        The limit, with the model's position limits.
    """
    limit = getattr(model, "acceleration_limit", None)
    if limit is None or not np.isfinite(limit).any():
        prefix = f"{where}: " if where else ""
        raise ModelInputError(
            f"{prefix}limit 'acceleration' needs the robot's acceleration limits, but robot "
            f"{getattr(model, 'name', '?')!r} declares none; set [robot] acceleration_limit "
            "(one value per joint, rad/s^2, or deg/s^2 with angles = \"deg\")"
        )
    return AccelerationLimit(limit, model.lower, model.upper)
