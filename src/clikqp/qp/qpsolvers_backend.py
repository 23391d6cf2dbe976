"""General backend: any installed solver through ``qpsolvers.solve_problem`` with tuned settings."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as spa

from clikqp.errors import SolverFailureError
from clikqp.qp.backend import (
    Array,
    QPBackend,
    check_inputs,
    check_solution,
    enforce_box,
    is_primal_infeasible_status,
    raise_failure,
    solve_unconstrained,
)
from clikqp.qp.kkt import UNCONVERGED_DUAL_TOL
from clikqp.qp.kkt import polish as polish_solution
from clikqp.qp.settings import SOLVER_FALLBACK_SETTINGS, SOLVER_SETTINGS

# Solvers whose qpsolvers interface converts dense matrices to CSC itself (with a warning and a
# fresh conversion each call): we hand them CSC matrices whose values are refreshed in place.
_NEEDS_CSC = frozenset({"osqp", "clarabel"})
# Iterative solvers: their answer is polished to the exact optimum of its active set (kkt.polish).
_ITERATIVE = frozenset({"osqp", "proxqp", "clarabel", "piqp"})
# Solvers whose claims of primal infeasibility are worth a retry (see settings.py).
_UNRELIABLE_INFEASIBILITY = frozenset({"proxqp"})
# Solvers whose qpsolvers interface uses ``initvals`` (the others ignore it).
_WARM_STARTS = frozenset({"osqp", "proxqp", "daqp"})


class _DenseCSC:
    """A CSC matrix with a full pattern, reused across calls: only its values are rewritten."""

    def __init__(self) -> None:
        self._matrix: spa.csc_matrix | None = None

    def __call__(self, M: Array) -> spa.csc_matrix:
        """Return a CSC matrix (rows, cols) holding the values of the dense M (rows, cols)."""
        rows, cols = M.shape
        matrix = self._matrix
        if matrix is None or matrix.shape != (rows, cols):
            indices = np.tile(np.arange(rows, dtype=np.int32), cols)
            indptr = np.arange(0, rows * cols + 1, rows, dtype=np.int32)
            matrix = spa.csc_matrix((np.empty(rows * cols), indices, indptr), shape=(rows, cols))
            self._matrix = matrix
        np.copyto(matrix.data.reshape(cols, rows), M.T)
        return matrix


def _status_of(solution: qpsolvers.Solution, caught: list[warnings.WarningMessage]) -> object:
    """Return the solver's own status if qpsolvers kept it, else its warnings, else found/not."""
    extras: dict[str, Any] = solution.extras or {}
    if "status" in extras:
        return extras["status"]
    status = getattr(extras.get("info"), "status", None)
    if status is not None:
        return status
    messages = [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
    if messages:
        return "; ".join(messages)
    return "solution found" if solution.found else "no solution found"


class QpsolversBackend(QPBackend):
    """Backend calling ``qpsolvers.solve_problem`` with ``SOLVER_SETTINGS[name]``.

    The answer of an iterative solver (``polish``, on by default for osqp, proxqp, clarabel and
    piqp) is replaced by the exact optimum of the active set it identifies when the KKT
    conditions certify that point (kkt.polish); otherwise it is returned as the solver gave it.
    """

    def __init__(
        self, name: str, settings: dict[str, Any] | None = None, polish: bool | None = None
    ) -> None:
        if name not in qpsolvers.available_solvers:
            raise ValueError(f"qpsolvers does not provide solver {name!r}")
        self.name = name
        self.polish = name in _ITERATIVE if polish is None else polish
        self._settings = dict(SOLVER_SETTINGS.get(name, {}) if settings is None else settings)
        fallback = SOLVER_FALLBACK_SETTINGS.get(name)
        self._fallback = None if fallback is None else {**self._settings, **fallback}
        self._sparse = name in _NEEDS_CSC
        self._warm_starts = name in _WARM_STARTS
        self._P_csc, self._G_csc, self._A_csc = _DenseCSC(), _DenseCSC(), _DenseCSC()
        self._x_prev: Array | None = None

    def reset(self) -> None:
        """Forget the previous solution used as the warm start."""
        self._x_prev = None

    def solve(
        self,
        P: Array,
        q: Array,
        G: Array | None = None,
        h: Array | None = None,
        A: Array | None = None,
        b: Array | None = None,
        lb: Array | None = None,
        ub: Array | None = None,
    ) -> Array:
        """Return the minimiser x (n,); raise InfeasibleQPError or SolverFailureError."""
        check_inputs(self.name, P, q, G, h, A, b, lb, ub)
        if self.name == "clarabel" and G is None and A is None and lb is None and ub is None:
            return solve_unconstrained(self.name, P, q)  # qpsolvers would use LSQR instead
        if self._sparse:
            problem = qpsolvers.Problem(
                self._P_csc(P), q,
                None if G is None else self._G_csc(G), h,
                None if A is None else self._A_csc(A), b,
                lb, ub,
            )
        else:
            problem = qpsolvers.Problem(P, q, G, h, A, b, lb, ub)
        x_prev, self._x_prev = self._x_prev, None
        warm = self._warm_starts and x_prev is not None and x_prev.shape == q.shape
        initvals = x_prev if warm else None

        attempts = [(initvals, self._settings)]
        if self._fallback is not None:
            attempts.append((None, self._fallback))
        for initial, settings in attempts:
            found, x, status, proven = self._call(problem, initial, settings)
            if found:
                x = check_solution(self.name, x, status)
                if self.polish:
                    polished = polish_solution(x, P, q, G, h, A, b, lb, ub)
                    if polished is not None:
                        x = polished
                break
            # A point the KKT conditions certify is the optimum, whatever the status says
            # (e.g. clarabel's AlmostSolved, OSQP's max_iter a hair short of its tolerance).
            certified = self._certify(x, P, q, G, h, A, b, lb, ub)
            if certified is not None:
                x, found = certified, True
                break
            claims_infeasible = proven or is_primal_infeasible_status(status)
            if claims_infeasible and self.name not in _UNRELIABLE_INFEASIBILITY:
                break
        if not found:
            raise_failure(
                self.name, status, q.shape[0], G, h, A, b, lb, ub,
                infeasible=True if proven else None,
            )
        x = check_solution(self.name, x, status)
        if not x.flags.writeable:  # piqp hands out a read-only view on its own memory
            x = x.copy()
        x = enforce_box(self.name, x, lb, ub)
        self._x_prev = x
        return x

    def _certify(
        self,
        x: Array | None,
        P: Array,
        q: Array,
        G: Array | None,
        h: Array | None,
        A: Array | None,
        b: Array | None,
        lb: Array | None,
        ub: Array | None,
    ) -> Array | None:
        """Return the KKT-certified optimum (n,) near an unconverged x, or None."""
        if not self.polish or x is None or x.shape != q.shape or not np.isfinite(x).all():
            return None
        return polish_solution(x, P, q, G, h, A, b, lb, ub, dual_tol=UNCONVERGED_DUAL_TOL)

    def _call(
        self, problem: qpsolvers.Problem, initvals: Array | None, settings: dict[str, Any]
    ) -> tuple[bool, Array | None, object, bool]:
        """Return (found, x, status, proven_infeasible) of one qpsolvers call."""
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                solution = qpsolvers.solve_problem(
                    problem, solver=self.name, initvals=initvals, **settings
                )
        except Exception as exc:
            raise SolverFailureError(
                f"QP solver {self.name} raised {type(exc).__name__}: {exc}"
            ) from exc
        status = _status_of(solution, caught)
        # quadprog (dual active set, exact) only fails without a warning when it has proven the
        # constraints inconsistent; qpsolvers swallows its "no solution" message.
        proven = not solution.found and self.name == "quadprog" and not caught
        if proven:
            status = "constraints are inconsistent"
        return bool(solution.found), solution.x, status, proven
