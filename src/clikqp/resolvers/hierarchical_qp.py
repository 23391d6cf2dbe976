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
from clikqp.resolvers.base import BoxBounds, ObjectiveCost, ObjectiveTerm, Resolver
from clikqp.tasks.base import Task

Level = Sequence[Task | ObjectiveTerm]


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
        for level in levels:
            for item in level:
                if not isinstance(item, Task | ObjectiveTerm):
                    raise ModelInputError(f"a level holds tasks and objective terms, got {item!r}")
        self.levels = tuple(tuple(level) for level in levels)
        self.limits = tuple(limits)
        self.solver = solver
        self.level_regularization = float(level_regularization)
        self.rank_tolerance = float(rank_tolerance)
        # One solver object per level: their problem sizes differ and each keeps its warm start.
        self.backends = [make_backend(solver, fast=fast) for _ in self.levels]
        self.relax_bounds = relax_bounds
        self.events: list[dict] = []
        self._n = -1

    def _allocate(self, n: int) -> None:
        self._n = n
        self._hessian = np.empty((n, n))
        self._linear = np.empty(n)
        self._bounds = BoxBounds(self.limits, n, self.relax_bounds, self.events)
        self._identity = np.eye(n)
        self._objective_costs = []
        for level in self.levels:
            terms = [item for item in level if isinstance(item, ObjectiveTerm)]
            # The objective terms of a level share one 1/2 ||qdot||^2, as in the
            # projected-gradient method: their minimiser is then qdot_0 in a free null space.
            diagonal = self.level_regularization + (1.0 if terms else 0.0)
            self._objective_costs.append(ObjectiveCost(terms, n, scale=1.0, diagonal=diagonal))

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (n,) rad/s, the solution of the last level that still had freedom."""
        n = config.nq
        if n != self._n:
            self._allocate(n)
        lower, upper = self._bounds.update(config, dt, t) if self._bounds else (None, None)
        preserved: list[np.ndarray] = []
        basis: np.ndarray | None = None
        qdot = np.zeros(n)
        last = len(self.levels) - 1
        for index, (level, backend) in enumerate(zip(self.levels, self.backends, strict=True)):
            rows = self._level_cost(index, level, config, t, dt)
            if basis is None:
                try:
                    qdot = backend.solve(self._hessian, self._linear, lb=lower, ub=upper)
                except InfeasibleQPError:
                    self._bounds.explain(config)
                    raise
            else:
                if lower is not None and upper is not None:
                    # Keep the previous optimum strictly feasible so the equalities are exact.
                    qdot = qdot.copy()
                    kernels.clip_finite(qdot, lower, upper)
                try:
                    qdot = backend.solve(
                        self._hessian, self._linear, A=basis, b=basis @ qdot, lb=lower, ub=upper
                    )
                except (InfeasibleQPError, SolverFailureError) as exc:
                    # The higher levels' step satisfies every constraint of this level, so its
                    # QP is feasible; a solver that says otherwise has met a nearly point-like
                    # feasible set (bounds saturated). Keeping that step keeps every priority.
                    self.events.append({
                        "time": t, "kind": "lower_level_skipped", "level": index,
                        "error": str(exc), "error_type": type(exc).__name__,
                    })
                    break
            if index == last:
                break
            preserved.append(rows)
            basis = self._row_basis(preserved[0] if len(preserved) == 1 else np.vstack(preserved))
            if basis.shape[0] == n:
                break
        return qdot

    def _level_cost(
        self,
        index: int,
        level: Sequence[Task | ObjectiveTerm],
        config: Configuration,
        t: float,
        dt: float,
    ) -> np.ndarray:
        """Fill the level's QP cost; return the rows whose image the next levels must keep."""
        hessian, linear = self._hessian, self._linear
        objective = self._objective_costs[index]
        objective.write(config.q, dt, hessian, linear)
        rows = [self._identity] if objective.terms else []
        for item in level:
            if isinstance(item, Task):
                jacobian, v = item.compute(config, t)
                kernels.normal_equations(hessian, linear, jacobian, v, item.weight, True)
                rows.append(jacobian)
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
        self.events.clear()
