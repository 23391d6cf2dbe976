"""The solve loop shared by the persistent native backends of OSQP, Clarabel and PIQP.

Each keeps one solver object per problem structure and only updates its data between calls.
Like the ProxQP backend, an answer is polished to the exact optimum of its active set
(kkt.polish) and kept only when the KKT conditions certify it; a warm (updated) solve that
fails is retried once from a fresh solver, then once with the solver's fallback settings
(SOLVER_FALLBACK_SETTINGS) unless it claims primal infeasibility.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Hashable
from typing import Any, NamedTuple

from clikqp.errors import SolverFailureError
from clikqp.qp.backend import Array, QPBackend, check_inputs, enforce_box, raise_failure
from clikqp.qp.kkt import UNCONVERGED_DUAL_TOL
from clikqp.qp.kkt import polish as polish_solution
from clikqp.qp.settings import SOLVER_FALLBACK_SETTINGS, SOLVER_SETTINGS

# What one solver call reports: (status for messages, copy of x or None, solved, claims the QP
# primal infeasible).
RunResult = tuple[object, Array | None, bool, bool]


class QPData(NamedTuple):
    """The data of one call: min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = b, lb <= x <= ub."""

    P: Array
    q: Array
    G: Array | None
    h: Array | None
    A: Array | None
    b: Array | None
    lb: Array | None
    ub: Array | None

    @property
    def dims(self) -> tuple[int, int, int]:
        """Return (n, number of rows of G, number of rows of A)."""
        G, A = self.G, self.A
        return self.q.shape[0], 0 if G is None else G.shape[0], 0 if A is None else A.shape[0]


class PersistentBackend(QPBackend):
    """A solver object set up once per structure, then updated and solved at every call.

    Subclasses say what the structure is, size their buffers for it, copy each call's data into
    them and run the solver (``_run``, warm: update the live object; cold: a fresh one).
    """

    name: str

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool = True) -> None:
        self._settings = dict(SOLVER_SETTINGS[self.name] if settings is None else settings)
        fallback = SOLVER_FALLBACK_SETTINGS.get(self.name)
        self._fallback = None if fallback is None else {**self._settings, **fallback}
        self.polish = polish
        self._solver: Any = None
        self._structure: Hashable = None

    def reset(self) -> None:
        """Drop the solver object so the next solve sets up afresh (cold start)."""
        self._solver = None

    def _structure_of(self, qp: QPData) -> Hashable:
        """Return what the solver object depends on beyond the values: dimensions, bounds."""
        return (*qp.dims, qp.lb is not None, qp.ub is not None)

    @abstractmethod
    def _allocate(self, qp: QPData) -> None:
        """Size the data buffers for the structure of this problem."""

    @abstractmethod
    def _load(self, qp: QPData) -> None:
        """Copy this call's data into the buffers (in the solver's layout)."""

    @abstractmethod
    def _run(self, q: Array, warm: bool, settings: dict[str, Any]) -> RunResult:
        """Return the outcome of updating the live solver (warm) or setting up a fresh one."""

    def solve(self, P: Array, q: Array, G: Array | None = None, h: Array | None = None,
              A: Array | None = None, b: Array | None = None, lb: Array | None = None,
              ub: Array | None = None) -> Array:
        """Return the minimiser x (n,); raise InfeasibleQPError or SolverFailureError."""
        qp = QPData(P, q, G, h, A, b, lb, ub)
        check_inputs(self.name, *qp)
        structure = self._structure_of(qp)
        if structure != self._structure:
            self._allocate(qp)
            self._structure = structure
            self._solver = None
        self._load(qp)

        plan = [(True, self._settings)] if self._solver is not None else []
        plan.append((False, self._settings))
        if self._fallback is not None:
            plan.append((False, self._fallback))
        status: object = None
        infeasible = False
        for warm, settings in plan:
            if settings is self._fallback and infeasible:
                break  # a fresh solver claimed infeasibility: raise_failure's LP decides
            try:
                status, x, solved, infeasible = self._run(q, warm, settings)
            except Exception as exc:
                self._solver = None
                raise SolverFailureError(
                    f"QP solver {self.name} raised {type(exc).__name__}: {exc}"
                ) from exc
            answer = self._accept(x, solved, qp)
            if answer is not None:
                if settings is self._fallback:
                    self._solver = None  # the next call starts afresh with the usual settings
                return enforce_box(self.name, answer, lb, ub)
        self._solver = None
        raise_failure(self.name, status, q.shape[0], *qp[2:], infeasible=infeasible)

    def _accept(self, x: Array | None, solved: bool, qp: QPData) -> Array | None:
        """Return the answer to keep (n, finite): the certified polished point, else x if solved."""
        if x is None or not math.isfinite(x.dot(x)):
            return None
        if self.polish:
            # Unconverged: only a near-exact sign certificate is trusted (see kkt.py).
            dual_tol = 1e-9 if solved else UNCONVERGED_DUAL_TOL
            polished = polish_solution(x, *qp, dual_tol=dual_tol)
            if polished is not None:
                return polished
        return x if solved else None
