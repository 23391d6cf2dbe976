"""Velocity regularisers: damping (penalise qdot) and low acceleration (penalise its change)."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.tasks.base import Task, target_vector


class DampingTask(Task):
    """nv rows J = I, v = 0: the cost cost/2 ||qdot||^2 (rad^2/s^2) in a weighted QP.

    It slows every joint (per-row `cost` (nv,) picks which); it has no error (e = 0) and no
    gain (a velocity, not a configuration, is driven to zero). A task at the bottom of a
    hierarchical QP, it picks the least-velocity solution of the freedom left. No
    acceleration-level rows: the acceleration level refuses it (its own regularisation
    already penalises qddot). Pseudoinverse methods (SNS, the projected gradient) refuse it
    (`regulariser`): they would solve its rows as a task.

    Args:
        nv: the model's number of velocity coordinates.
        cost: weight (>= 0) of each row, a scalar or (nv,) (1/2 cost qdot_i^2).
        weight: scale (>= 0) of the task's residual in weighted QPs; 0 disables it.
    """

    regulariser = True

    def __init__(self, nv: int, cost: float | np.ndarray = 1.0, weight: float = 1.0) -> None:
        if isinstance(nv, bool) or not isinstance(nv, int | np.integer) or nv < 1:
            raise ModelInputError(f"damping task: nv must be a positive integer, got {nv!r}")
        self.dim = int(nv)
        super().__init__(1.0, weight, cost)
        identity = np.eye(self.dim)
        self._identity = identity if self.row_scale is None else identity * self.row_scale[:, None]
        self._target = np.zeros(self.dim)  # the velocity the rows ask for (rad/s)

    def __repr__(self) -> str:
        """Return the task's size and costs."""
        return f"{type(self).__name__}(nv={self.dim}, cost={self.cost.tolist()})"

    def _check_size(self, config: Configuration) -> None:
        if config.nv != self.dim:
            raise ModelInputError(
                f"{type(self).__name__} was built for nv = {self.dim}, the model has {config.nv}"
            )

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Check the model's size (the task has no target)."""
        self._check_size(config)

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (nv, nv) and v (nv,) rad/s (0 here), rows scaled."""
        self._check_size(config)
        velocity = self._velocity
        velocity[:] = self._target
        if self.row_scale is not None:
            velocity *= self.row_scale
        return self._identity, velocity

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return zeros (nv,): the task penalises a velocity, not a configuration error."""
        return np.zeros(self.dim)


class LowAccelerationTask(DampingTask):
    """nv rows J = I, v = qdot_prev: the cost cost/2 ||qdot - qdot_prev||^2, smooth motion.

    qdot_prev (rad/s) is the velocity of the previous step: set it with
    :meth:`set_last_velocity`, or let the task find it: when the configuration's q has moved
    since the last call, qdot_prev = (q_prev (-) q) / dt, exact for the explicit Euler (and
    Lie-group) step q = integrate(q_prev, qdot_prev dt) that `simulate` takes. `dt` (s) is
    the run's step. Zero before the first step.

    Args:
        nv: the model's number of velocity coordinates.
        dt: the run's time step (s).
        cost: weight (>= 0) of each row, a scalar or (nv,).
        weight: scale (>= 0) of the task's residual in weighted QPs; 0 disables it.
    """

    def __init__(
        self, nv: int, dt: float, cost: float | np.ndarray = 1.0, weight: float = 1.0
    ) -> None:
        if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0.0):
            raise ModelInputError(f"low-acceleration task: dt must be > 0 (s), got {dt!r}")
        super().__init__(nv, cost, weight)
        self.dt = float(dt)
        self._last_q: np.ndarray | None = None

    def set_last_velocity(self, velocity: np.ndarray) -> None:
        """Set qdot_prev (nv,) rad/s (the velocity the previous step applied)."""
        self._target[:] = target_vector(velocity, self.dim, "last velocity")

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Start from rest at the configuration: qdot_prev = 0."""
        self._check_size(config)
        self._target.fill(0.0)
        self._last_q = config.q.copy()

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (nv, nv) and v = qdot_prev (nv,) rad/s, rows scaled."""
        q = config.q
        if self._last_q is None or self._last_q.shape != q.shape:
            self._last_q = q.copy()
        elif not np.array_equal(self._last_q, q):
            self._target[:] = config.model.difference(self._last_q, q) / self.dt
            self._last_q[:] = q
        return super().compute(config)
