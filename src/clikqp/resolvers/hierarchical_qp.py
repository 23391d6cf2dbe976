"""Strict priorities: one QP per level, each keeping the optima of the levels above."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dpotrf as _cholesky

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, SolverFailureError
from clikqp.limits.base import Limit
from clikqp.qp import make_backend
from clikqp.qp.backend import QPBackend
from clikqp.qp.low_rank import LowRankBoxQP
from clikqp.resolvers.base import (
    Constraints,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_solver_name,
    check_stack,
)
from clikqp.resolvers.weighted_qp import LOW_RANK_ACTIVE_SET_MIN_JOINTS, LOW_RANK_MIN_JOINTS
from clikqp.tasks.base import Task

Level = Sequence[Task | ObjectiveTerm | Limit]


class HierarchicalQP(Resolver):
    """Level k solves  min cost_k(qdot)  s.t.  bounds,  A_{<k} qdot = A_{<k} qdot*_{<k}.

    A task's cost is w/2 ||J qdot - v||^2; an objective term's is
    1/2 ||qdot||^2 + k0 (grad^T qdot + [order 2] dt/2 qdot^T H qdot), whose minimiser in a
    free null space is the projected-gradient step. The set of optima of a least-squares level
    is exactly {qdot : J qdot = J qdot*}, so the equality rows (compressed to an orthonormal
    basis of their row space) make lower levels unable to disturb higher ones. Once the
    preserved rows span R^n the solution is fixed and the remaining levels are skipped.
    If a solver fails on a lower level (its feasible set can shrink to a point when the bounds
    saturate), the higher levels' step is kept and a "lower_level_skipped" event recorded.

    `limits` constrain every level. A limit placed inside a level (as OpenSoT's iHQP places
    inequalities) constrains that level and every level below it, not the ones above: a
    higher-priority task is solved without it. Tasks of weight 0 are left out.

    Args:
        levels: the priority levels, highest first; each a sequence of tasks, objective terms
            and limits (a limit inside a level binds that level and the ones below).
        limits: hard limits binding every level.
        solver: the QP solver's name (see :func:`~clikqp.qp.available_solvers`).
        level_regularization: damping (> 0) added to each level's Hessian diagonal.
        rank_tolerance: relative singular value below which a preserved row counts as dependent.
        fast: True for the solver's native backend, False for the general qpsolvers path.
        relax_bounds: as for :class:`WeightedQP`.
    """

    name = "hierarchical_qp"

    def __init__(
        self,
        levels: Sequence[Level],
        limits: Sequence[Limit] = (),
        solver: str = "daqp",
        level_regularization: float = 1e-9,
        rank_tolerance: float = 1e-9,
        fast: bool = True,
        relax_bounds: bool = False,
    ) -> None:
        if not levels or any(len(level) == 0 for level in levels):
            raise ModelInputError("a hierarchical QP needs at least one level, none of them empty")
        check_solver_name(self.name, solver)
        for level in levels:
            for item in level:
                if not isinstance(item, Task | ObjectiveTerm | Limit):
                    raise ModelInputError(
                        f"a level holds tasks, objective terms and limits, got {item!r}"
                    )
        self.levels = tuple(tuple(level) for level in levels)
        self.limits = tuple(limits)
        # The limits in force at each level: the global ones, then those of the levels above.
        self._level_limits: list[tuple[Limit, ...]] = []
        inherited = self.limits
        for level in self.levels:
            inherited = inherited + tuple(item for item in level if isinstance(item, Limit))
            self._level_limits.append(inherited)
        self.solver = solver
        self.level_regularization = float(level_regularization)
        self.rank_tolerance = float(rank_tolerance)
        # One solver object per level: their problem sizes differ and each keeps its warm start.
        self.backends = [make_backend(solver, fast=fast) for _ in self.levels]
        self.relax_bounds = relax_bounds
        self.events: list[dict] = []
        self._n = -1
        self._dt = np.nan

    def _allocate(self, config: Configuration) -> None:
        tasks = [item for level in self.levels for item in level if isinstance(item, Task)]
        terms = [item for level in self.levels for item in level if isinstance(item, ObjectiveTerm)]
        check_stack(self.name, config, tasks, terms, self._level_limits[-1])
        n = config.nv
        self._n = n
        self._hessian = np.empty((n, n))
        self._linear = np.empty(n)
        # One Constraints per distinct set of limits; levels with the same set share it.
        shared: dict[tuple[int, ...], Constraints] = {}
        self._constraints = []
        for limits in self._level_limits:
            key = tuple(id(limit) for limit in limits)
            if key not in shared:
                shared[key] = Constraints(limits, n, self.relax_bounds, self.events)
            self._constraints.append(shared[key])
        self._identity = np.eye(n)
        self._objective_costs = []
        for level in self.levels:
            terms = [item for item in level if isinstance(item, ObjectiveTerm)]
            # The objective terms of a level share one 1/2 ||qdot||^2, as in the
            # projected-gradient method: their minimiser is then qdot_0 in a free null space.
            diagonal = self.level_regularization + (1.0 if terms else 0.0)
            self._objective_costs.append(ObjectiveCost(terms, n, scale=1.0, diagonal=diagonal))
        # Many joints, a diagonal objective Hessian: the level first tries the exact low-rank
        # solution (qp/low_rank.py), the preserved rows of the levels above as equalities.
        active_set = n >= LOW_RANK_ACTIVE_SET_MIN_JOINTS
        self._low_rank = [
            LowRankBoxQP(active_set) if n >= LOW_RANK_MIN_JOINTS and cost.diagonal_hessian
            else None
            for cost in self._objective_costs
        ]
        self._minimiser = np.empty(n)
        self._level_tasks = [
            tuple(item for item in level if isinstance(item, Task)) for level in self.levels
        ]
        self._weights: dict[tuple, np.ndarray] = {}

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (nv,) rad/s, the solution of the last level that still had freedom."""
        n = config.nv
        if n != self._n:
            self._allocate(config)
        if dt != self._dt:
            self._dt = check_dt(dt)
        preserved: list[np.ndarray] = []
        basis: np.ndarray | None = None
        qdot = np.zeros(n)
        last = len(self.levels) - 1
        computed: dict[int, tuple] = {}  # constraints computed this step, by object
        for index, (level, backend) in enumerate(zip(self.levels, self.backends, strict=True)):
            constraints = self._constraints[index]
            key = id(constraints)
            if key not in computed:
                computed[key] = self._step_constraints(constraints, config, dt, t)
            lower, upper, G, h = computed[key]
            low_rank = self._low_rank[index]
            solved = None if low_rank is None else self._low_rank_level(
                index, level, config, dt, (lower, upper, G, h), basis, qdot)
            if solved is not None:
                qdot, rows = solved
            else:
                level_rows = self._level_cost(index, level, config, dt)
                if level_rows is None:  # every task of the level is disabled
                    continue
                rows = level_rows
                answer = self._solve_level(index, backend, constraints, config, t,
                                           (lower, upper, G, h), basis, qdot)
                if answer is None:
                    break
                qdot = answer
                if low_rank is not None and basis is None:
                    low_rank.remember(qdot, lower, upper)
            if index == last:
                break
            preserved.append(rows)
            basis = self._row_basis(preserved[0] if len(preserved) == 1 else np.vstack(preserved))
            if basis.shape[0] == n:
                break
        return qdot

    def _solve_level(
        self, index: int, backend: QPBackend, constraints: Constraints, config: Configuration,
        t: float, bounds: tuple, basis: np.ndarray | None, previous: np.ndarray,
    ) -> np.ndarray | None:
        """Return the solver's minimiser of the assembled level QP, or None when a lower level
        failed (its event recorded: the higher levels' step is kept)."""
        lower, upper, G, h = bounds
        if basis is None:
            try:
                return backend.solve(self._hessian, self._linear, G=G, h=h, lb=lower, ub=upper)
            except InfeasibleQPError:
                constraints.explain(config)
                raise
        qdot = previous
        if lower is not None and upper is not None:
            # Keep the previous optimum strictly feasible so the equalities are exact.
            qdot = qdot.copy()
            kernels.clip_finite(qdot, lower, upper)
        try:
            return backend.solve(
                self._hessian, self._linear, G=G, h=h, A=basis, b=basis @ qdot,
                lb=lower, ub=upper,
            )
        except (InfeasibleQPError, SolverFailureError) as exc:
            # The higher levels' step satisfies every constraint of this level when the
            # level adds no limit, so its QP is feasible; a solver that says otherwise
            # has met a nearly point-like feasible set (bounds saturated). Keeping that
            # step keeps every priority.
            self.events.append({
                "time": t, "kind": "lower_level_skipped", "level": index,
                "error": str(exc), "error_type": type(exc).__name__,
            })
            return None

    def _low_rank_level(
        self, index: int, level: Level, config: Configuration, dt: float,
        constraints: tuple, basis: np.ndarray | None, previous: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (qdot, the level's rows) if the low-rank path certifies the level's
        minimiser (the rows of the levels above kept as equalities), else None."""
        low_rank = self._low_rank[index]
        assert low_rank is not None
        lower, upper, G, h = constraints
        objective = self._objective_costs[index]
        tasks = [task for task in self._level_tasks[index] if task.weight > 0.0]
        rows = sum(task.dim for task in tasks) + (0 if basis is None else basis.shape[0])
        if rows == 0 or 2 * rows > self._n or not low_rank.worth_trying():
            low_rank.path = None
            return None
        computed = [task.compute(config) for task in tasks]
        blocks = [jacobian for jacobian, _ in computed]
        targets = [v for _, v in computed]
        if basis is not None:
            fixed = previous.copy()
            if lower is not None and upper is not None:
                kernels.clip_finite(fixed, lower, upper)  # as the dense path keeps it
            blocks.insert(0, basis)
            targets.insert(0, basis @ fixed)
        objective.write_minimiser(config, dt, self._minimiser)
        x = low_rank.solve(
            objective.hessian_diagonal(config, dt), self._minimiser,
            blocks[0] if len(blocks) == 1 else np.vstack(blocks),
            self._row_weights(index, tasks, basis),
            targets[0] if len(targets) == 1 else np.concatenate(targets),
            lower, upper, G, h,
        )
        if x is None:
            return None
        own = [self._identity] if objective.terms else []
        own += [jacobian for jacobian, _ in computed]
        if not own:
            return None
        return x, own[0] if len(own) == 1 else np.vstack(own)

    def _row_weights(
        self, index: int, tasks: Sequence[Task], basis: np.ndarray | None
    ) -> np.ndarray:
        """Return the weight of each row of a level's low-rank problem: inf for the preserved
        rows of the levels above (equalities), then each task's weight; kept while they stay."""
        key = (index, 0 if basis is None else basis.shape[0],
               *((id(task), task.weight) for task in tasks))
        weights = self._weights.get(key)
        if weights is None:
            parts = [np.full(task.dim, task.weight) for task in tasks]
            if basis is not None:
                parts.insert(0, np.full(basis.shape[0], np.inf))
            weights = self._weights[key] = np.concatenate(parts)
        return weights

    @staticmethod
    def _step_constraints(
        constraints: Constraints, config: Configuration, dt: float, t: float
    ) -> tuple:
        """Return (lower, upper, G, h) of a level's constraints at this step (None if absent)."""
        lower, upper = constraints.box(config, dt, t)
        G, h = constraints.rows(config, dt) if constraints.has_rows else (None, None)
        return lower, upper, G, h

    def _level_cost(
        self,
        index: int,
        level: Sequence[Task | ObjectiveTerm | Limit],
        config: Configuration,
        dt: float,
    ) -> np.ndarray | None:
        """Fill the level's QP cost; return the rows whose image the next levels must keep.

        None when the level has nothing to optimise (no objective, every task disabled).
        """
        hessian, linear = self._hessian, self._linear
        objective = self._objective_costs[index]
        objective.write(config, dt, hessian, linear)
        rows = [self._identity] if objective.terms else []
        for item in level:
            if isinstance(item, Task) and item.weight > 0.0:
                jacobian, v = item.compute(config)
                kernels.normal_equations(hessian, linear, jacobian, v, item.weight, True)
                rows.append(jacobian)
        if not rows:
            return None
        # The rows stay valid for this step: each task fills its buffer once per step.
        return rows[0] if len(rows) == 1 else np.vstack(rows)

    def _row_basis(self, rows: np.ndarray) -> np.ndarray:
        """Return rows (r, n) spanning the row space of `rows`, linearly independent.

        Rows of full rank serve as they are (a Cholesky of rows rows^T proves it cheaply);
        otherwise an SVD gives an orthonormal basis of their row space.
        """
        if rows.shape[0] <= rows.shape[1]:
            # LAPACK directly: numpy's cholesky costs 8 times more on a 6 x 6 matrix.
            factor, info = _cholesky(rows @ rows.T, lower=1, overwrite_a=1, clean=0)
            if info == 0:
                diagonal = factor.diagonal()  # positive when the factorisation succeeds
                if diagonal.min() > np.sqrt(self.rank_tolerance) * max(1.0, diagonal.max()):
                    return rows
        _, singular, vt = np.linalg.svd(rows, full_matrices=False)
        rank = int(np.sum(singular > self.rank_tolerance * max(1.0, singular[0])))
        return vt[:rank]

    def reset(self) -> None:
        """Forget every level's warm start and the events of the last run."""
        for backend in self.backends:
            backend.reset()
        for low_rank in getattr(self, "_low_rank", ()):
            if low_rank is not None:
                low_rank.reset()
        self.events.clear()
