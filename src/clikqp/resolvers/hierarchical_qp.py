"""Strict priorities: one QP per level, each keeping the optima of the levels above."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dpotrf as _cholesky

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, SolverFailureError
from clikqp.kernels.reference import LOW_RANK_PIVOT_RATIO
from clikqp.limits.base import Limit
from clikqp.qp import make_backend
from clikqp.qp.backend import QPBackend
from clikqp.qp.low_rank import RETRY_AFTER, LowRankBoxQP
from clikqp.resolvers.base import (
    Constraints,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_solver_name,
    check_stack,
)
from clikqp.resolvers.weighted_qp import LOW_RANK_ACTIVE_SET_MIN_JOINTS
from clikqp.tasks.base import Task

Level = Sequence[Task | ObjectiveTerm | Limit]

#: From this many joints on, a level whose objective Hessian is a constant diagonal first
#: tries its exact minimiser with the rows of the levels above as equalities (one compiled
#: call, qp/low_rank.py's Woodbury form), certified when it lies in the box, before the
#: solver. It costs less than a solve with equality rows at any size: on the Panda (7 joints,
#: 6 task rows) a level costs a few us on that path against ~15 us through daqp.
LOW_RANK_MIN_JOINTS = 1


class _FreeLevel:
    """One level's exact minimiser path: what stays fixed between steps, and its buffers.

    The level's QP without its inequalities is min 1/2 ||x - u||_D^2 + 1/2 sum w_i (J_i x -
    v_i)^2 with the rows of the levels above as equalities (w = inf), D the objective's
    constant diagonal Hessian and u the objective's own minimiser (0 without objective).
    """

    __slots__ = (
        "above",
        "active",
        "active_sets",
        "cost",
        "diagonal",
        "dt",
        "e",
        "inverse_weights",
        "minimiser",
        "path",
        "row_weights",
        "scale",
        "skip",
        "stale",
        "tasks",
        "terms",
        "usable",
        "weights",
    )

    def __init__(self, tasks: tuple[Task, ...], cost: ObjectiveCost, n: int,
                 active_sets: LowRankBoxQP | None) -> None:
        self.tasks = tasks
        self.cost = cost
        self.terms = bool(cost.terms)
        # n >= LOW_RANK_ACTIVE_SET_MIN_JOINTS: where the free minimiser leaves the box of a
        # level without equality rows, the low-rank active sets are tried before the solver.
        self.active_sets = active_sets
        self.minimiser = np.zeros(n)  # u (n,): stays 0 without objective terms
        self.skip = 0  # steps left that go to the solver directly (after a decline)
        # How the last step's level was answered: "free", "active set" or None (the solver).
        self.path: str | None = None
        self.dt = np.nan
        self.diagonal = self.e = np.ones(n)
        self.scale = 1.0
        self.weights: list[float] | None = None  # every task's weight when last planned
        self.above = -1  # the rows of the levels above when last planned
        self.active: tuple[Task, ...] = ()
        self.usable = False
        self.row_weights = self.inverse_weights = np.empty(0)
        self.stale = True

    def plan(self, weights: list[float], above: int, n: int) -> None:
        """Choose the level's tasks (weight > 0) and row weights for `above` equality rows."""
        self.weights, self.above = weights, above
        self.active = tuple(task for task, w in zip(self.tasks, weights, strict=True) if w > 0)
        parts = [np.full(above, np.inf)] + [np.full(task.dim, task.weight)
                                            for task in self.active]
        self.row_weights = np.concatenate(parts)
        # Something to optimise (the original's None level otherwise), at most n rows.
        self.usable = (self.terms or bool(self.active)) and 0 < self.row_weights.shape[0] <= n
        self.stale = True

    def refresh(self, config: Configuration, dt: float) -> None:
        """Recompute the scaled diagonal for a new step length, the inverse weights if stale."""
        if dt != self.dt:
            self.diagonal = self.cost.hessian_diagonal(config, dt).copy()
            self.scale = float(self.diagonal.max())
            self.e = self.diagonal / self.scale
            self.dt = dt
            self.stale = True
        if self.stale:
            self.inverse_weights = self.scale / self.row_weights
            self.stale = False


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

    A level whose objective Hessian is a constant diagonal (tasks alone, objectives of order
    1, or of order 2 with a constant diagonal Hessian such as OM A) first takes the exact
    minimiser of its cost with the preserved rows as equalities (the Woodbury form of
    `clikqp.qp.low_rank`, one compiled call): inside the box and the rows G qdot <= h, it is
    the level QP's solution; otherwise (or where its m x m matrix is nearly singular) the
    solver answers the level, and, after a box that binds, the next few steps go to the
    solver directly. `level_paths` says which answered each level at the last step.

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
        # A constant diagonal objective Hessian: the level first tries its exact minimiser
        # (qp/low_rank.py's form), the preserved rows of the levels above as equalities.
        self._free = [
            _FreeLevel(
                tuple(item for item in level if isinstance(item, Task)), cost, n,
                LowRankBoxQP(True) if n >= LOW_RANK_ACTIVE_SET_MIN_JOINTS else None,
            )
            if n >= LOW_RANK_MIN_JOINTS and cost.constant_diagonal_hessian else None
            for level, cost in zip(self.levels, self._objective_costs, strict=True)
        ]
        self._unbounded = (np.full(n, -np.inf), np.full(n, np.inf))
        # The rank test's probe: the low-rank kernel's Cholesky of rows rows^T (e = 1, u = 0).
        self._probe = (np.empty(n), np.ones(n), np.zeros(n), np.zeros(n))
        # Certified by the kernel's pivot test alone when that test is the stricter one.
        self._probe_rows_norm = (self.rank_tolerance / LOW_RANK_PIVOT_RATIO
                                 if self.rank_tolerance < LOW_RANK_PIVOT_RATIO else np.inf)

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (nv,) rad/s, the solution of the last level that still had freedom."""
        n = config.nv
        if n != self._n:
            self._allocate(config)
        if dt != self._dt:
            self._dt = check_dt(dt)
        preserved: list[np.ndarray] = []  # the row blocks of the levels solved so far
        basis: np.ndarray | None = None
        qdot = np.zeros(n)
        last = len(self.levels) - 1
        current: Constraints | None = None
        bounds: tuple = (None, None, None, None)
        for index in range(last + 1):
            # Levels share their Constraints while no level adds a limit: computed once each.
            constraints = self._constraints[index]
            if constraints is not current:
                current = constraints
                bounds = self._step_constraints(constraints, config, dt, t)
            free = self._free[index]
            solved = None if free is None else self._free_level(
                free, config, dt, bounds, basis, qdot)
            if solved is not None:
                qdot, rows = solved
            else:
                level_rows = self._level_cost(index, self.levels[index], config, dt)
                if level_rows is None:  # every task of the level is disabled
                    continue
                rows = level_rows
                answer = self._solve_level(index, self.backends[index], constraints, config,
                                           t, bounds, basis, qdot)
                if answer is None:
                    break
                qdot = answer
                if free is not None and free.active_sets is not None and basis is None:
                    free.active_sets.remember(qdot, bounds[0], bounds[1])
            if index == last:
                break
            preserved.extend(rows)
            basis = self._row_basis(preserved[0] if len(preserved) == 1 else np.vstack(preserved))
            if basis.shape[0] == n:
                break
        return qdot

    @property
    def level_paths(self) -> list[str | None]:
        """Return how each level was answered at the last step: "free" (its exact minimiser
        with the levels above as equalities, inside the box), "active set" (the low-rank
        path's certified set of joints at bounds), or None (the QP solver, or not reached)."""
        return [None if free is None else free.path for free in getattr(self, "_free", ())]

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

    def _free_level(
        self, free: _FreeLevel, config: Configuration, dt: float, bounds: tuple,
        basis: np.ndarray | None, previous: np.ndarray,
    ) -> tuple[np.ndarray, list[np.ndarray]] | None:
        """Return (qdot, the level's row blocks) if the level's exact minimiser with the rows
        of the levels above as equalities is certified (inside the box, the rows G qdot <= h
        holding: then it solves the level's QP), else None (the solver answers the level)."""
        free.path = None
        if free.skip:
            free.skip -= 1
            return None
        weights = [task.weight for task in free.tasks]
        above = 0 if basis is None else basis.shape[0]
        n = self._n
        if above != free.above or weights != free.weights:
            free.plan(weights, above, n)
        if not free.usable:  # nothing to optimise, no rows (the objective alone), or > n rows
            return None
        free.refresh(config, dt)
        lower, upper, G, h = bounds
        computed = [task.compute(config) for task in free.active]
        if basis is not None:
            fixed = previous.copy()
            if lower is not None and upper is not None:
                kernels.clip_finite(fixed, lower, upper)  # as the dense path keeps it
            kept = basis.dot(fixed)
            if computed:
                jacobian = np.concatenate([basis, *(block for block, _ in computed)])
                target = np.concatenate([kept, *(v for _, v in computed)])
            else:
                jacobian, target = basis, kept
        elif len(computed) == 1:
            jacobian, target = computed[0]
        else:
            jacobian = np.concatenate([block for block, _ in computed])
            target = np.concatenate([v for _, v in computed])
        if free.terms:
            free.cost.write_minimiser(config, dt, free.minimiser)
        x = np.empty(n)
        status = kernels.low_rank_minimiser(
            x, free.e, free.minimiser, jacobian, free.inverse_weights, target,
            self._unbounded[0] if lower is None else lower,
            self._unbounded[1] if upper is None else upper,
        )
        if status == 1 and (G is None or bool(np.all(G @ x <= h))):
            free.path = "free"
            if free.active_sets is not None:
                free.active_sets.active = None
        elif status == 0 and free.active_sets is not None and basis is None:
            # Many joints: the low-rank active sets (the free minimiser tried again first).
            solved = free.active_sets.solve(free.diagonal, free.minimiser, jacobian,
                                            free.row_weights, target, lower, upper, G, h)
            if solved is None:
                return None
            x, free.path = solved, free.active_sets.path
        else:
            if status == 0 and free.active_sets is None:
                free.skip = RETRY_AFTER  # the bounds bind: the solver answers the next steps
            return None
        own = [self._identity] if free.terms else []
        own += [block for block, _ in computed]
        return (x, own) if own else None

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
    ) -> list[np.ndarray] | None:
        """Fill the level's QP cost; return the row blocks whose image the next levels keep.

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
        # The rows stay valid for this step: each task fills its buffer once per step.
        return rows or None

    def _row_basis(self, rows: np.ndarray) -> np.ndarray:
        """Return rows (r, n) spanning the row space of `rows`, linearly independent.

        Rows of full rank serve as they are; otherwise an SVD gives an orthonormal basis of
        their row space. Full rank means the Cholesky factor L of rows rows^T has every
        L_ii > sqrt(rank_tolerance) max(1, max L_ii). The low-rank kernel's Cholesky of the
        same matrix (e = 1, u = 0) accepts only L_ii >= sqrt(LOW_RANK_PIVOT_RATIO) max L_ii;
        with rank_tolerance below that ratio and |row 0|^2 = L_00^2 > rank_tolerance /
        LOW_RANK_PIVOT_RATIO (so max L_ii > sqrt(rank_tolerance / LOW_RANK_PIVOT_RATIO)) its
        acceptance proves full rank in one compiled call; else LAPACK's Cholesky decides.
        """
        count, n = rows.shape
        if count <= n:
            first = rows[0]
            if first.dot(first) > self._probe_rows_norm:
                x, e, u, zeros = self._probe
                if kernels.low_rank_minimiser(x, e, u, rows, zeros[:count], zeros[:count],
                                              *self._unbounded) >= 0:
                    return rows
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
        for free in getattr(self, "_free", ()):
            if free is not None:
                free.skip, free.path = 0, None
                if free.active_sets is not None:
                    free.active_sets.reset()
        self.events.clear()
