"""The paper's method: pseudoinverse CLIK plus a projected-gradient self-motion."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.base import Limit
from clikqp.resolvers.base import (
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_stack,
    check_stack_items,
    refuse_regularisers,
)
from clikqp.resolvers.stacked import StackedTask
from clikqp.tasks.base import Task


class ProjectedGradient(Resolver):
    """qdot = J# v + (I - J# J) qdot_0, qdot_0 = -sum k0 grad Phi.

    If any objective term has order 2, qdot_0 = -(I + dt sum k0 H)^-1 sum k0 grad Phi
    instead: the minimiser of the same second-order model the QP resolvers use, which keeps
    the per-step correction below the distance to the objective's minimum at any gain.

    With damping = 0, J# is the pseudoinverse J^T (J J^T)^-1 (full row rank needed); with
    damping > 0 it is the damped least-squares inverse J^T (J J^T + damping^2 I)^-1
    (Wampler 1986), whose step stays bounded at singularities. No objective is free motion.

    The method has no constraints: it cannot honour hard limits (joint boxes, collision
    rows); passing any raises ModelInputError naming them (use a QP resolver). Tasks of
    weight 0 are left out; with no task left the step is qdot_0 itself.
    """

    name = "projected_gradient"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        damping: float = 0.0,
        limits: Sequence[Limit] = (),
    ) -> None:
        if limits:
            names = ", ".join(getattr(limit, "name", type(limit).__name__) for limit in limits)
            raise ModelInputError(
                f"the projected-gradient method cannot honour hard limits ({names}): it has no "
                "constraints; use weighted_qp or hierarchical_qp, or express the limit as an "
                "objective"
            )
        if not (np.isfinite(damping) and damping >= 0.0):
            raise ModelInputError(f"damping must be finite and >= 0, got {damping}")
        check_stack_items(self.name, tasks, objectives)
        refuse_regularisers(self.name, tasks)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.events: list[dict] = []
        self.damping2 = float(damping) ** 2
        self._stack = StackedTask(self.tasks)
        self._objective: ObjectiveCost | None = None
        self._rhs = np.empty((0, 2), order="F")
        self._n = -1
        self._dt = np.nan

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (nv,) rad/s from the stacked tasks and the projected objective gradient."""
        if config.nv != self._n:
            check_stack(self.name, config, self.tasks, self.objectives)
            self._n = config.nv
        if dt != self._dt:
            self._dt = check_dt(dt)
        qdot0 = self.descent_velocity(config, dt)
        stacked = self._stack.compute(config)
        if stacked is None:  # no active task: the objectives' descent alone
            return qdot0.copy()
        jacobian, v = stacked
        rows = v.shape[0]
        gram = jacobian @ jacobian.T
        if self.damping2:
            gram.flat[:: rows + 1] += self.damping2
        if self._rhs.shape[0] != rows:
            self._rhs = np.empty((rows, 2), order="F")
        # One factorisation serves both the particular and the homogeneous part.
        rhs = self._rhs
        rhs[:, 0] = v
        np.matmul(jacobian, qdot0, out=rhs[:, 1])
        _, _, y, info = dgesv(gram, rhs)
        if info != 0:
            raise NonFiniteError(
                "singular task Jacobian: the pseudoinverse does not exist here; "
                "set a damping > 0 (damped least squares)"
            )
        qdot = jacobian.T @ (y[:, 0] - y[:, 1])
        qdot += qdot0
        return qdot

    def descent_velocity(self, config: Configuration, dt: float) -> np.ndarray:
        """Return qdot_0 (nv,) rad/s, the objectives' (damped, for order 2) descent velocity.

        The array is the resolver's own buffer, overwritten by the next call.
        """
        if self._objective is None or self._objective.size != config.nv:
            self._objective = ObjectiveCost(self.objectives, config.nv, scale=1.0, diagonal=1.0)
            self._qdot0 = np.empty(config.nv)
        self._objective.write_minimiser(config, dt, self._qdot0)
        return self._qdot0
