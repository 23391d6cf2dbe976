"""Native ProxQP backend: one dense ``proxqp.dense.QP`` kept alive, warm started between calls."""

from __future__ import annotations

from typing import Any

import numpy as np
from proxsuite import proxqp

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.problem import QP, Array

_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
_PRIMAL_INFEASIBLE = proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE


class ProxqpBackend(QPBackend):
    """ProxQP dense with native box constraints: ``init`` once per structure, then ``update``;
    each solved call warm starts the next from its result."""

    name = "proxqp"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool = True) -> None:
        super().__init__(settings, polish)
        self._row_lower = np.empty(0)
        self._lower = self._upper = np.empty(0)

    def _allocate(self, qp: QP) -> None:
        # Sides without data: G's lower side, a missing lb or ub (when the other is given).
        self._row_lower = np.full(qp.m_in, -np.inf)
        self._lower, self._upper = np.full(qp.n, -np.inf), np.full(qp.n, np.inf)

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        box = qp.lb is not None or qp.ub is not None
        l_row = self._row_lower if qp.G is not None else None
        l_box = (self._lower if qp.lb is None else qp.lb) if box else None
        u_box = (self._upper if qp.ub is None else qp.ub) if box else None
        data = (qp.P, qp.q, qp.A, qp.b, qp.G, l_row, qp.h)
        if warm:
            solver = self._solver
            if box:
                solver.update(*data, l_box, u_box)
            else:
                solver.update(*data)
        else:
            solver = self._new_qp(qp, box, settings)
            if box:
                solver.init(*data, l_box, u_box)
            else:
                solver.init(*data)
            self._solver = solver
        solver.solve()
        status = solver.results.info.status
        # results.x is a view on the solver's memory, overwritten by the next solve: copy it.
        x: Array = np.array(solver.results.x)
        if status == _SOLVED:
            solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return status, x, status == _SOLVED, status == _PRIMAL_INFEASIBLE

    def _new_qp(self, qp: QP, box: bool, settings: dict[str, Any]) -> Any:
        """Return a dense ProxQP solver of the problem's dimensions carrying `settings`."""
        solver = proxqp.dense.QP(qp.n, qp.m_eq, qp.m_in, box)
        for key, value in settings.items():
            setattr(solver.settings, key, value)
        solver.settings.verbose = False
        solver.settings.compute_timings = False
        solver.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        return solver
