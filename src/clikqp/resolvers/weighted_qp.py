"""Weighted QP: every task and objective as a cost term, limits as hard box bounds."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.qp import make_backend
from clikqp.resolvers.base import BoxBounds, ObjectiveTerm, Resolver
from clikqp.tasks.base import Task


class WeightedQP(Resolver):
    """min_qdot  sum_t w_t/2 ||J_t qdot - v_t||^2 + lambda/2 ||qdot||^2
                 + lambda sum_o k0_o (grad Phi_o^T qdot + [order 2] dt/2 qdot^T H_o qdot)
       s.t.      lower <= qdot <= upper   (the intersection of the limits)

    lambda (`regularization`) is the weight of the velocity damping; the objective terms
    share it, so that in the task's null space the step is qdot_N = -k0 grad Phi exactly as
    in the projected-gradient method (divided by 1 + k0 dt h for the second-order model).
    """

    name = "weighted_qp"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        limits: Sequence[Limit] = (),
        solver: str = "daqp",
        regularization: float = 1e-6,
        fast: bool = True,
        relax_bounds: bool = False,
    ) -> None:
        if not tasks:
            raise ModelInputError("a weighted QP needs at least one task")
        if not (np.isfinite(regularization) and regularization > 0.0):
            raise ModelInputError(f"regularization must be positive, got {regularization}")
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.limits = tuple(limits)
        self.solver = solver
        self.regularization = float(regularization)
        self.backend = make_backend(solver, fast=fast)
        self.relax_bounds = relax_bounds
        self.events: list[dict] = []
        self._n = -1

    def _allocate(self, n: int) -> None:
        self._n = n
        self._hessian = np.empty((n, n))
        self._linear = np.empty(n)
        self._task_linear = np.empty(n)
        self._bounds = BoxBounds(self.limits, n, self.relax_bounds, self.events)
        # lambda (I + sum k0 dt H): computed once when every Hessian is constant.
        self._objective_hessian = np.empty((n, n))
        self._constant_objective_hessian = all(
            term.order == 1 or term.objective.constant_hessian for term in self.objectives
        )
        self._objective_dt = np.nan
        # lambda sum k0 grad Phi = slope * q - offset when every gradient is diagonal-affine.
        self._slope = np.zeros(n)
        self._offset = np.zeros(n)
        self._affine = True
        for term in self.objectives:
            form = term.objective.diagonal_affine_gradient()
            if form is None:
                self._affine = False
                break
            d, c = form
            self._slope += self.regularization * term.gain * d
            self._offset += self.regularization * term.gain * d * c

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the QP's minimiser qdot (n,) rad/s."""
        if config.nq != self._n:
            self._allocate(config.nq)
        hessian, linear, task_linear = self._hessian, self._linear, self._task_linear
        self._objective_cost(config, dt)
        for task in self.tasks:
            jacobian, v = task.compute(config, t)
            if task.weight == 1.0:
                hessian += np.matmul(jacobian.T, jacobian)
                linear -= np.matmul(jacobian.T, v, out=task_linear)
            else:
                hessian += task.weight * (jacobian.T @ jacobian)
                np.matmul(jacobian.T, v, out=task_linear)
                task_linear *= task.weight
                linear -= task_linear
        if self._bounds:
            lower, upper = self._bounds.update(config, dt, t)
            return self.backend.solve(hessian, linear, lb=lower, ub=upper)
        return self.backend.solve(hessian, linear)

    def _objective_cost(self, config: Configuration, dt: float) -> None:
        """Set the QP cost to its objective part: lambda (I + sum k0 dt H), lambda sum k0 grad."""
        objective_hessian = self._objective_hessian
        if not self._constant_objective_hessian or dt != self._objective_dt:
            objective_hessian.fill(0.0)
            objective_hessian.flat[:: self._n + 1] = 1.0
            for term in self.objectives:
                if term.order == 2:
                    objective_hessian += (term.gain * dt) * term.objective.hessian(config.q)
            objective_hessian *= self.regularization
            self._objective_dt = dt
        self._hessian[...] = objective_hessian
        if self._affine:
            np.multiply(self._slope, config.q, out=self._linear)
            self._linear -= self._offset
            return
        self._linear.fill(0.0)
        for term in self.objectives:
            self._linear += (self.regularization * term.gain) * term.objective.gradient(config.q)

    def reset(self) -> None:
        """Forget the solver's warm start and the events of the last run."""
        self.backend.reset()
        self.events.clear()
