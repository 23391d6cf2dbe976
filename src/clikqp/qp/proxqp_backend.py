"""Native ProxQP backend: one dense ``proxqp.dense.QP`` kept alive, warm started between calls."""

from __future__ import annotations

from typing import Any

import numpy as np
from proxsuite import proxqp

from clikqp.errors import SolverFailureError
from clikqp.qp.backend import (
    Array,
    QPBackend,
    check_inputs,
    check_solution,
    enforce_box,
    raise_failure,
)
from clikqp.qp.kkt import UNCONVERGED_DUAL_TOL
from clikqp.qp.kkt import polish as polish_solution
from clikqp.qp.settings import PROXQP_NATIVE_SETTINGS

_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
_PRIMAL_INFEASIBLE = proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE


class ProxqpBackend(QPBackend):
    """ProxQP dense with native box constraints: ``init`` once per structure, then ``update``.

    Its answer is polished to the exact optimum of the active set it identifies (kkt.polish)
    unless ``polish`` is False.
    """

    name = "proxqp"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool = True) -> None:
        self._settings = dict(PROXQP_NATIVE_SETTINGS if settings is None else settings)
        self.polish = polish
        self._qp: Any = None
        self._structure: tuple[int, int, int, bool, bool] | None = None
        self._row_lower = np.empty(0)
        self._lower = self._upper = np.empty(0)

    def reset(self) -> None:
        """Drop the solver so the next solve starts cold (fresh init, no previous result)."""
        self._qp = None

    def _new_qp(self, n: int, m_eq: int, m_in: int, box: bool) -> Any:
        """Return a dense QP of these dimensions carrying this backend's settings."""
        qp = proxqp.dense.QP(n, m_eq, m_in, box)
        for key, value in self._settings.items():
            setattr(qp.settings, key, value)
        qp.settings.verbose = False
        qp.settings.compute_timings = False
        qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        return qp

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
        n = q.shape[0]
        m_in = 0 if G is None else G.shape[0]
        m_eq = 0 if A is None else A.shape[0]
        structure = (n, m_eq, m_in, lb is not None, ub is not None)
        if structure != self._structure:
            self._structure = structure
            self._row_lower = np.full(m_in, -np.inf)
            self._lower, self._upper = np.full(n, -np.inf), np.full(n, np.inf)
            self._qp = None
        box = lb is not None or ub is not None
        l_row = self._row_lower if m_in else None
        l_box = (lb if lb is not None else self._lower) if box else None
        u_box = (ub if ub is not None else self._upper) if box else None

        warm = self._qp is not None
        try:
            status, x = self._run(P, q, A, b, G, l_row, h, l_box, u_box, warm)
            if status != _SOLVED and warm:
                # A warm start must never decide the outcome: retry once from cold.
                status, x = self._run(P, q, A, b, G, l_row, h, l_box, u_box, warm=False)
        except Exception as exc:
            self._qp = None
            raise SolverFailureError(
                f"QP solver {self.name} raised {type(exc).__name__}: {exc}"
            ) from exc
        polished = None
        if self.polish and x is not None and np.isfinite(x).all():
            dual_tol = 1e-9 if status == _SOLVED else UNCONVERGED_DUAL_TOL
            polished = polish_solution(x, P, q, G, h, A, b, lb, ub, dual_tol=dual_tol)
        if status != _SOLVED and polished is None:  # a KKT-certified point wins over a status
            self._qp = None
            raise_failure(
                self.name, status, n, G, h, A, b, lb, ub, infeasible=status == _PRIMAL_INFEASIBLE
            )
        x = check_solution(self.name, x if polished is None else polished, status)
        return enforce_box(self.name, x, lb, ub)

    def _run(
        self,
        P: Array,
        q: Array,
        A: Array | None,
        b: Array | None,
        C: Array | None,
        l_row: Array | None,
        u_row: Array | None,
        l_box: Array | None,
        u_box: Array | None,
        warm: bool,
    ) -> tuple[Any, Array | None]:
        """Return (status, copy of x) after update + warm solve, or init + cold solve."""
        box = l_box is not None
        if warm:
            qp = self._qp
            if box:
                qp.update(P, q, A, b, C, l_row, u_row, l_box, u_box)
            else:
                qp.update(P, q, A, b, C, l_row, u_row)
        else:
            assert self._structure is not None
            n, m_eq, m_in = self._structure[:3]
            qp = self._new_qp(n, m_eq, m_in, box)
            if box:
                qp.init(P, q, A, b, C, l_row, u_row, l_box, u_box)
            else:
                qp.init(P, q, A, b, C, l_row, u_row)
            self._qp = qp
        qp.solve()
        status = qp.results.info.status
        # results.x is a view on the solver's memory, overwritten by the next solve: copy it.
        x = np.array(qp.results.x)
        if status == _SOLVED:
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return status, x
