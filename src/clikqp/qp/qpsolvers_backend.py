"""General backend: any registered solver through ``qpsolvers.solve_problem``, tuned settings.

It runs the same solve loop as the native backends (backend.QPBackend); what is "warm" here is
the previous solution, passed as ``initvals`` to the solvers that use it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as spa
from scipy.linalg.lapack import dposv

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.diagnosis import is_primal_infeasible_status
from clikqp.qp.problem import QP, Array
from clikqp.qp.registry import SOLVERS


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
    """Backend calling ``qpsolvers.solve_problem`` with the registry's settings for `name`.

    The answer of an iterative solver (``polish``, on by default for those the registry does
    not call exact) is replaced by the exact optimum of the active set it identifies when the
    KKT conditions certify that point (kkt.polish); otherwise it is returned as the solver
    gave it.
    """

    def __init__(
        self, name: str, settings: dict[str, Any] | None = None, polish: bool | None = None
    ) -> None:
        if name not in SOLVERS or name not in qpsolvers.available_solvers:
            raise ValueError(f"qpsolvers does not provide registered solver {name!r}")
        super().__init__(settings, polish, name=name)
        self._P_csc, self._G_csc, self._A_csc = _DenseCSC(), _DenseCSC(), _DenseCSC()
        self._problem: qpsolvers.Problem | None = None

    def _default_settings(self) -> Mapping[str, Any]:
        return SOLVERS[self.name].settings

    def _default_fallback(self) -> Mapping[str, Any]:
        return SOLVERS[self.name].fallback

    def _allocate(self, qp: QP) -> None:
        """Nothing to size: qpsolvers sets the solver up anew at every call."""

    def _load(self, qp: QP) -> None:
        if self.info.sparse:  # qpsolvers would convert dense matrices, with a warning, per call
            self._problem = qpsolvers.Problem(
                self._P_csc(qp.P), qp.q,
                None if qp.G is None else self._G_csc(qp.G), qp.h,
                None if qp.A is None else self._A_csc(qp.A), qp.b,
                qp.lb, qp.ub,
            )
        else:
            self._problem = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        if self.name == "clarabel" and qp.layout[1:] == (0, 0, 0, 0):
            # qpsolvers hands unconstrained QPs to SciPy's LSQR instead, which calls an SPD
            # problem with condition number 1e6 "unbounded below": Cholesky instead.
            _, x, info = dposv(qp.P, -qp.q, lower=1)
            return ("solved by Cholesky" if info == 0 else "P is not positive definite"), (
                x if info == 0 else None), info == 0, False
        problem = self._problem
        assert problem is not None, "_load sets the problem before every solve"
        initvals = self._solver if warm and self.info.warm_start else None
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                solution = qpsolvers.solve_problem(
                    problem, solver=self.name, initvals=initvals, **settings
                )
        finally:
            self._solver = None
        status = _status_of(solution, caught)
        # quadprog (dual active set, exact) only fails without a warning when it has proven the
        # constraints inconsistent; qpsolvers swallows its "no solution" message.
        proven = not solution.found and self.name == "quadprog" and not caught
        if proven:
            status = "constraints are inconsistent"
        x = solution.x
        if solution.found and x is not None and self.info.warm_start:
            self._solver = x  # the next call's initvals (a copy: the caller owns x)
            x = x.copy()
        return status, x, bool(solution.found), proven or is_primal_infeasible_status(status)
