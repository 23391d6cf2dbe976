"""The paper's method: pseudoinverse CLIK plus a projected-gradient self-motion."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.resolvers.base import ObjectiveCost, ObjectiveTerm, Resolver, stack_tasks
from clikqp.tasks.base import Task


class ProjectedGradient(Resolver):
    """qdot = J# v + (I - J# J) qdot_0, qdot_0 = -sum k0 grad Phi.

    If any objective term has order 2, qdot_0 = -(I + dt sum k0 H)^-1 sum k0 grad Phi
    instead: the minimiser of the same second-order model the QP resolvers use, which keeps
    the per-step correction below the distance to the objective's minimum at any gain.

    With damping = 0, J# is the pseudoinverse J^T (J J^T)^-1 (full row rank needed); with
    damping > 0 it is the damped least-squares inverse J^T (J J^T + damping^2 I)^-1
    (Wampler 1986), whose step stays bounded at singularities. No objective is free motion.
    """

    name = "projected_gradient"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        damping: float = 0.0,
    ) -> None:
        if not tasks:
            raise ModelInputError("the projected-gradient method needs at least one task")
        if not (np.isfinite(damping) and damping >= 0.0):
            raise ModelInputError(f"damping must be finite and >= 0, got {damping}")
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.events: list[dict] = []
        self.damping2 = float(damping) ** 2
        self.dim = sum(task.dim for task in self.tasks)
        self._jacobian: np.ndarray | None = None
        self._v = np.empty(self.dim)
        self._rhs = np.empty((self.dim, 2), order="F")
        self._objective: ObjectiveCost | None = None

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (n,) rad/s from the stacked tasks and the projected objective gradient."""
        n = config.nq
        if len(self.tasks) == 1:
            jacobian, v = self.tasks[0].compute(config, t)
        else:
            if self._jacobian is None or self._jacobian.shape[1] != n:
                self._jacobian = np.empty((self.dim, n))
            jacobian, v = self._jacobian, self._v
            stack_tasks(self.tasks, config, t, jacobian, v)
        gram = jacobian @ jacobian.T
        if self.damping2:
            gram.flat[:: self.dim + 1] += self.damping2
        qdot0 = self.descent_velocity(config.q, dt)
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

    def descent_velocity(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Return qdot_0 (n,) rad/s, the objectives' (damped, for order 2) descent velocity.

        The array is the resolver's own buffer, overwritten by the next call.
        """
        if self._objective is None or self._objective.size != q.size:
            self._objective = ObjectiveCost(self.objectives, q.size, scale=1.0, diagonal=1.0)
            self._qdot0 = np.empty(q.size)
        self._objective.write_minimiser(q, dt, self._qdot0)
        return self._qdot0
