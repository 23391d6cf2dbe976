"""Weighted QP: every task and objective as a cost term, limits as hard box bounds."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, SolverFailureError
from clikqp.limits.base import Limit
from clikqp.qp import QP, make_backend
from clikqp.qp.low_rank import LowRankBoxQP
from clikqp.resolvers.base import (
    Constraints,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_solver_name,
    check_stack,
    check_stack_items,
    non_finite_sources,
)
from clikqp.resolvers.stacked import StackedTask
from clikqp.tasks.base import Task

#: From this many joints on (and with a diagonal objective Hessian, at most n / 2 task rows)
#: a step first tries the exact low-rank solution (qp/low_rank.py) before the solver: on
#: planar chains it costs less than the dense QP from n = 8 on (12.3 against 13.6 us a step
#: with no bound active), and stays near flat in n (16 us at n = 64 against 90 us).
LOW_RANK_MIN_JOINTS = 8
#: From this many joints on, where bounds bind, the low-rank path also tries active sets
#: (the previous step's, then a few rounds): in Python they cost ~20 us more than the free
#: minimiser, which a dense solve beats below ~40 joints (saturated chains: 45 against 34 us
#: at n = 32, 45 against 48 us at n = 40, 41 against 91 us at n = 64).
LOW_RANK_ACTIVE_SET_MIN_JOINTS = 40


class WeightedQP(Resolver):
    """The weighted QP: one QP per step in the joint velocity qdot (rad/s)::

        min_qdot  sum_t w_t/2 ||J_t qdot - v_t||^2 + lambda/2 ||qdot||^2
                  + lambda sum_o k0_o (grad Phi_o^T qdot + [order 2] dt/2 qdot^T H_o qdot)
        s.t.      lower <= qdot <= upper   (the intersection of the limits' boxes)
                  G qdot <= h              (the limits' rows, e.g. collision avoidance)

    lambda (`regularization`) is the weight of the velocity damping; the objective terms
    share it, so that in the task's null space the step is qdot_N = -k0 grad Phi exactly as
    in the projected-gradient method (divided by 1 + k0 dt h for the second-order model).
    Tasks of weight 0 are left out; with no task left the step descends the objectives
    (zero motion without objectives), within the limits.

    Args:
        tasks: the tasks whose rows the QP weighs (by their weights and costs).
        objectives: the objective terms descended in the redundancy.
        limits: hard limits: joint boxes, rows G qdot <= h, or both.
        solver: the QP solver's name (see :func:`~clikqp.qp.available_solvers`).
        regularization: lambda (> 0), the velocity damping and the objectives' weight.
        fast: True for the solver's native backend, False for the general qpsolvers path.
        relax_bounds: where the position and velocity boxes conflict (a start outside the
            limits), move both bounds to the one nearer zero and record a "relaxed_bounds"
            event, instead of an infeasible QP.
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
        self._low_rank: LowRankBoxQP | None = None

    def _allocate(self, config: Configuration) -> None:
        check_stack(self.name, config, self.tasks, self.objectives, self.limits)
        n = config.nv
        self._n = n
        self._hessian = np.empty((n, n))
        self._hessian_diagonal = self._hessian.reshape(-1)[:: n + 1]  # a view of its diagonal
        self._linear = np.empty(n)
        self._bounds = Constraints(self.limits, n, self.relax_bounds, self.events)
        self._constrained, self._rows = bool(self._bounds), self._bounds.has_rows
        self._objective = ObjectiveCost(
            self.objectives, n, scale=self.regularization, diagonal=self.regularization
        )
        # Many joints, a diagonal objective Hessian: the low-rank path (qp/low_rank.py).
        self._low_rank = None
        if n >= LOW_RANK_MIN_JOINTS and self._objective.diagonal_hessian:
            self._low_rank = LowRankBoxQP(active_set=n >= LOW_RANK_ACTIVE_SET_MIN_JOINTS)
            # Tasks with a diagonal Jacobian (a posture) join the diagonal part of the
            # Hessian; the others are the rows of the low-rank solve.
            self._diagonal_tasks = tuple(t for t in self.tasks if t.jacobian_is_diagonal)
            self._stack = StackedTask([t for t in self.tasks if not t.jacobian_is_diagonal])
            self._diagonal = np.empty(n)
            self._product = np.empty(n)
            self._diagonal_cache: dict[int, tuple[np.ndarray, float, np.ndarray, np.ndarray]] = {}
            self._minimiser = np.empty(n)
            self._weights_key: tuple[float, ...] = ()
            self._weights = np.empty(0)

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
            diagonal = task.diagonal_jacobian()
            if diagonal is None:
                kernels.normal_equations(hessian, linear, jacobian, v, task.weight, accumulate)
            else:  # J = diag(d) (a posture): w d^2 on the diagonal, as the kernel sums it
                if not accumulate:
                    hessian.fill(0.0)
                self._hessian_diagonal += (diagonal * diagonal) * task.weight
                linear -= task.weight * (diagonal * v)
            accumulate = True
        if not accumulate:
            hessian.fill(0.0)
        self._objective.add_hessian(config, dt, hessian)
        if self._cost_scale is not None:  # a large lambda: the same minimiser at unit scale
            hessian *= self._cost_scale
            linear *= self._cost_scale

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the QP's minimiser qdot (nv,) rad/s."""
        if self._low_rank is not None and config.nv == self._n:
            return self._low_rank_velocity(config, t, dt)
        self._assemble(config, dt)
        lower, upper = self._bounds.box(config, dt, t) if self._constrained else (None, None)
        G, h = self._bounds.rows(config, dt) if self._rows else (None, None)
        return self._solve_dense(config, lower, upper, G, h)

    def _solve_dense(
        self, config: Configuration, lower: np.ndarray | None, upper: np.ndarray | None,
        G: np.ndarray | None, h: np.ndarray | None,
    ) -> np.ndarray:
        """Return the solver's minimiser of the assembled QP with these bounds and rows."""
        hessian, linear = self._hessian, self._linear
        try:
            if not self._constrained:
                return self.backend.solve(hessian, linear)
            if G is None:
                return self.backend.solve(hessian, linear, lb=lower, ub=upper)
            return self.backend.solve(hessian, linear, G=G, h=h, lb=lower, ub=upper)
        except InfeasibleQPError:
            self._bounds.explain(config)
            raise
        except SolverFailureError as exc:
            sources = non_finite_sources(config, self.tasks, self.objectives)
            if "not finite" not in str(exc) or not sources:
                raise
            raise SolverFailureError(
                f"{exc}; from {', '.join(sources)}", exc.step, exc.time) from exc

    def _low_rank_velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the QP's minimiser by the low-rank path (qp/low_rank.py) when it certifies
        one, else by the solver on the dense QP (the same problem, the same bounds)."""
        assert self._low_rank is not None
        if dt != self._dt:
            self._dt = check_dt(dt)
        lower, upper = self._bounds.box(config, dt, t) if self._constrained else (None, None)
        G, h = self._bounds.rows(config, dt) if self._rows else (None, None)
        # The rows are counted before any is computed: where they are too many for the
        # low-rank path (the G1: 52 rows, 35 joints), the tasks are computed once, below.
        stacked = self._stack.compute(config, max_rows=self._n // 2,
                                      proceed=self._low_rank.worth_trying)
        if stacked is not None:
            jacobian, v = stacked
            self._objective.write_minimiser(config, dt, self._minimiser)
            diagonal: np.ndarray | None = self._objective.hessian_diagonal(config, dt)
            if self._diagonal_tasks and diagonal is not None:
                diagonal = self._add_diagonal_tasks(config, diagonal)
            if diagonal is not None:
                x = self._low_rank.solve(diagonal, self._minimiser, jacobian,
                                         self._row_weights(), v, lower, upper, G, h)
                if x is not None:
                    return x
        else:
            self._low_rank.path = None
        self._assemble(config, dt)
        x = self._solve_dense(config, lower, upper, G, h)
        self._low_rank.remember(x, lower, upper)
        return x

    def _add_diagonal_tasks(self, config: Configuration, diagonal: np.ndarray
                            ) -> np.ndarray | None:
        """Return D' = D + sum w d^2 and turn the minimiser u into (D u + sum w d v) / D'
        for the active tasks of diagonal Jacobian diag(d) (their cost 1/2 w ||d x - v||^2
        joins the diagonal part); None if one of them gave no diagonal (the dense QP then)."""
        total, minimiser, product = self._diagonal, self._minimiser, self._product
        minimiser *= diagonal
        first = True
        for task in self._diagonal_tasks:
            if not task.active:
                continue
            _, v = task.compute(config)
            d = task.diagonal_jacobian()
            if d is None:
                return None
            squared, scaled = self._diagonal_terms(task, d)
            np.add(total if not first else diagonal, squared, out=total)
            first = False
            np.multiply(scaled, v, out=product)
            minimiser += product
        if first:
            total[...] = diagonal
        minimiser /= total
        return total

    def _diagonal_terms(self, task: Task, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (w d^2, w d) (n,) of a diagonal task, kept while its weight and its
        diagonal array stay (a task's diagonal is fixed with its row scales)."""
        cached = self._diagonal_cache.get(id(task))
        if cached is None or cached[0] is not d or cached[1] != task.weight:
            scaled = task.weight * d
            cached = self._diagonal_cache[id(task)] = (d, task.weight, scaled * d, scaled)
        return cached[2], cached[3]

    def _row_weights(self) -> np.ndarray:
        """Return the weight of each stacked task row (m,), kept while the weights stay."""
        tasks = self._stack.tasks
        key = tuple(task.weight for task in tasks)
        if key != self._weights_key:
            self._weights_key = key
            self._weights = np.concatenate([
                np.full(task.dim, task.weight) for task in tasks if task.weight > 0.0
            ])
        return self._weights

    def reset(self) -> None:
        """Forget the solver's warm start and the events of the last run."""
        self.backend.reset()
        if self._low_rank is not None:
            self._low_rank.reset()
        self.events.clear()
