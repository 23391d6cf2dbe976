"""Weighted QP: every task and objective as a cost term, limits as hard box bounds."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError
from clikqp.limits.base import Limit
from clikqp.qp import QP, make_backend
from clikqp.resolvers.base import (
    Constraints,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_solver_name,
    check_stack,
    check_stack_items,
)
from clikqp.tasks.base import Task


class WeightedQP(Resolver):
    """min_qdot  sum_t w_t/2 ||J_t qdot - v_t||^2 + lambda/2 ||qdot||^2
                 + lambda sum_o k0_o (grad Phi_o^T qdot + [order 2] dt/2 qdot^T H_o qdot)
       s.t.      lower <= qdot <= upper   (the intersection of the limits' boxes)
                 G qdot <= h              (the limits' rows, e.g. collision avoidance)

    lambda (`regularization`) is the weight of the velocity damping; the objective terms
    share it, so that in the task's null space the step is qdot_N = -k0 grad Phi exactly as
    in the projected-gradient method (divided by 1 + k0 dt h for the second-order model).
    Tasks of weight 0 are left out; with no task left the step descends the objectives
    (zero motion without objectives), within the limits.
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
        if not (np.isfinite(regularization) and regularization > 0.0):
            raise ModelInputError(
                f"regularization must be a positive, finite number, got {regularization}"
            )
        check_stack_items(self.name, tasks, objectives, limits)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.limits = tuple(limits)
        self.solver = check_solver_name(self.name, solver)
        self.regularization = float(regularization)
        # The QP's cost divided by lambda > 1 has the same minimiser, with data of order 1
        # (daqp fails from lambda ~ 1e50 on the unscaled data, sums of squares overflow).
        self._cost_scale = 1.0 / self.regularization if self.regularization > 1.0 else None
        self.backend = make_backend(solver, fast=fast)
        self.relax_bounds = relax_bounds
        self.events: list[dict] = []
        self._n = -1
        self._dt = np.nan

    def _allocate(self, config: Configuration) -> None:
        check_stack(self.name, config, self.tasks, self.objectives, self.limits)
        n = config.nv
        self._n = n
        self._hessian = np.empty((n, n))
        self._linear = np.empty(n)
        self._bounds = Constraints(self.limits, n, self.relax_bounds, self.events)
        self._constrained, self._rows = bool(self._bounds), self._bounds.has_rows
        self._objective = ObjectiveCost(
            self.objectives, n, scale=self.regularization, diagonal=self.regularization
        )

    def build_qp(self, config: Configuration, dt: float, t: float = float("nan")) -> QP:
        """Return a copy of the QP `velocity` would solve at this configuration and step.

        Its P and q are those the solver gets (divided by lambda when lambda > 1); G, h the
        limits' rows; lb, ub their box. For tests and for users who inspect a step.
        """
        self._assemble(config, dt)
        lower, upper = self._bounds.box(config, dt, t) if self._constrained else (None, None)
        G, h = self._bounds.rows(config, dt) if self._rows else (None, None)

        def copy(array: np.ndarray | None) -> np.ndarray | None:
            return None if array is None else np.array(array)

        return QP(
            np.array(self._hessian), np.array(self._linear), copy(G), copy(h),
            lb=copy(lower), ub=copy(upper),
        )

    def _assemble(self, config: Configuration, dt: float) -> None:
        """Fill the QP's Hessian and linear term for this step (the hot path)."""
        if config.nv != self._n:
            self._allocate(config)
        if dt != self._dt:
            self._dt = check_dt(dt)
        hessian, linear = self._hessian, self._linear
        self._objective.write_linear(config, linear)
        accumulate = False  # the first task overwrites the Hessian: no fill needed
        for task in self.tasks:
            if task.weight == 0.0:
                continue
            jacobian, v = task.compute(config)
            kernels.normal_equations(hessian, linear, jacobian, v, task.weight, accumulate)
            accumulate = True
        if not accumulate:
            hessian.fill(0.0)
        self._objective.add_hessian(config, dt, hessian)
        if self._cost_scale is not None:  # a large lambda: the same minimiser at unit scale
            hessian *= self._cost_scale
            linear *= self._cost_scale

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the QP's minimiser qdot (nv,) rad/s."""
        self._assemble(config, dt)
        hessian, linear = self._hessian, self._linear
        if not self._constrained:
            return self.backend.solve(hessian, linear)
        lower, upper = self._bounds.box(config, dt, t)
        if not self._rows:
            try:
                return self.backend.solve(hessian, linear, lb=lower, ub=upper)
            except InfeasibleQPError:
                self._bounds.explain(config)
                raise
        G, h = self._bounds.rows(config, dt)
        try:
            return self.backend.solve(hessian, linear, G=G, h=h, lb=lower, ub=upper)
        except InfeasibleQPError:
            self._bounds.explain(config)
            raise

    def reset(self) -> None:
        """Forget the solver's warm start and the events of the last run."""
        self.backend.reset()
        self.events.clear()
