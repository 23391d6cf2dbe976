"""Weighted least norm (Chan and Dubey, IEEE T-RA 1995) with the CLIK task velocity.

qdot = W^-1 J^T (J W^-1 J^T + d^2 I)^-1 v with W = diag(w_i) and the joint-range criterion

    H(q) = sum_i (q_max,i - q_min,i)^2 / (4 (q_max,i - q_i) (q_i - q_min,i)),

which is 1 per joint at the middle of its range and grows without bound at either limit.
w_i = 1 + |dH/dq_i| while |dH/dq_i| grows (the joint moves away from its middle, towards
its nearer limit), else 1: a joint is slowed only on its way into a limit, never on its way
out. "Grows" compares |dH/dq_i| with its value at the previous step (Chan and Dubey's test);
the first step after `reset` has no previous value and uses W = I. (cob_twist_controller's
WLN joint-limit-avoidance solver tests the same thing through the sign of the last joint
velocity and the nearer limit.) Joints without two finite limits keep w_i = 1. d is the
optional damping of the projected gradient (0: the weighted pseudoinverse, full row rank
needed). The method has no hard bounds and no null-space objective: limits and objectives
are refused by name.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.objectives.joint_range import _NormalisedDistance
from clikqp.resolvers.base import (
    Resolver,
    check_dt,
    check_stack,
    check_stack_items,
    refuse_regularisers,
)
from clikqp.resolvers.stacked import StackedTask
from clikqp.tasks.base import Task


class JointRangeCriterion(_NormalisedDistance):
    """Chan and Dubey's H(q) = sum (q_max - q_min)^2 / (4 (q_max - q)(q - q_min)) (joints with
    two finite limits; the others add nothing)."""

    name = "chan_dubey_range"

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        super().__init__(lower, upper)
        self.bounded = np.isfinite(self.range)
        self._lower = np.where(self.bounded, self.lower, -1.0)
        self._upper = np.where(self.bounded, self.upper, 1.0)
        self._range2 = np.where(self.bounded, self.range, 0.0) ** 2

    def value(self, q: np.ndarray) -> float:
        """Return H(q) (dimensionless; +inf at a limit, negative beyond one)."""
        return float(np.sum(self._range2 / (4.0 * (self._upper - q) * (q - self._lower))))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return dH/dq (n,) per rad: r^2 (2q - q_max - q_min) / (4 (q_max - q)^2 (q - q_min)^2)."""
        above, below = self._upper - q, q - self._lower
        return self._range2 * (2.0 * q - self._upper - self._lower) / (
            4.0 * above**2 * below**2
        )

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the (diagonal) Hessian of H (n, n) per rad^2."""
        above, below = self._upper - q, q - self._lower
        # d/dq of (2q - u - l) / (a^2 b^2) with a = u - q, b = q - l.
        numerator = 2.0 * above * below + 2.0 * (2.0 * q - self._upper - self._lower) ** 2
        return np.diag(self._range2 * numerator / (4.0 * above**3 * below**3))


def wln_weights(gradient: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """Return w (n,): 1 + |dH/dq_i| where |dH/dq_i| grew since `previous` (n,), else 1."""
    magnitude = np.abs(gradient)
    if previous is None:
        return np.ones_like(magnitude)
    return np.where(magnitude > np.abs(previous), 1.0 + magnitude, 1.0)


class WeightedLeastNorm(Resolver):
    """qdot = W^-1 J^T (J W^-1 J^T + d^2 I)^-1 v, W from Chan and Dubey's rule on H (above).

    Args:
        tasks: the tasks, stacked into one J (m x nv) and v (m,); every task of the stack.
        damping: d, the damped-least-squares factor (0: the weighted pseudoinverse).
        objectives: must be empty: the joint weights from H are this resolver's objective.
        limits: must be empty: it has no constraints (the weights keep joints off limits).

    Raises:
        ModelInputError: objectives or limits were given.
    """

    name = "weighted_least_norm"
    supports_acceleration = False  # its weights follow the direction of qdot itself

    def __init__(
        self,
        tasks: Sequence[Task],
        damping: float = 0.0,
        objectives: Sequence[object] = (),
        limits: Sequence[object] = (),
    ) -> None:
        if objectives or limits:
            given = [getattr(getattr(item, "objective", item), "name", type(item).__name__)
                     for item in (*objectives, *limits)]
            raise ModelInputError(
                f"weighted_least_norm takes no objectives or limits (got {', '.join(given)}): "
                "its joint weights from the criterion H keep the joints away from their "
                "limits; use sns or a QP resolver for hard bounds or objectives"
            )
        if isinstance(damping, bool) or not isinstance(damping, int | float | np.floating) or not (
            np.isfinite(damping) and damping >= 0.0
        ):
            raise ModelInputError(
                f"weighted_least_norm: damping must be a finite number >= 0, got {damping!r}"
            )
        check_stack_items(self.name, tasks)
        refuse_regularisers(self.name, tasks)
        self.tasks = tuple(tasks)
        self.damping2 = float(damping) ** 2
        self.events: list[dict] = []
        self._stack = StackedTask(self.tasks)
        self._n = -1
        self._dt = np.nan
        self._previous: np.ndarray | None = None
        self.weights = np.ones(0)

    def _allocate(self, config: Configuration) -> None:
        check_stack(self.name, config, self.tasks)
        self._n = config.nv
        self.criterion = JointRangeCriterion(config.model.lower, config.model.upper)
        self._previous = None

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the weighted-least-norm qdot (nv,) rad/s; W updated from this step's q."""
        if config.nv != self._n:
            self._allocate(config)
        if dt != self._dt:
            self._dt = check_dt(dt)
        gradient = self.criterion.compute_gradient(config)
        self.weights = wln_weights(gradient, self._previous)
        self._previous = gradient
        rows = self._stack.compute(config)
        if rows is None:
            return np.zeros(self._n)
        jacobian, v = rows
        scaled = jacobian / self.weights  # J W^-1
        gram = scaled @ jacobian.T
        if self.damping2:
            gram.flat[:: gram.shape[0] + 1] += self.damping2
        _, _, y, info = dgesv(gram, v)
        if info != 0:
            raise NonFiniteError(
                "weighted_least_norm: singular task Jacobian: J W^-1 J^T has no inverse here; "
                "set a damping > 0"
            )
        return scaled.T @ y

    def reset(self) -> None:
        """Forget the previous step's criterion gradient (the next step uses W = I)."""
        self._previous = None
        self.events.clear()
