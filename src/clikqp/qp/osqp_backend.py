"""Native OSQP backend: one ``osqp.OSQP`` kept alive, its data updated and warm started."""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.csc import StackedCSC, UpperTriangleCSC
from clikqp.qp.problem import QP

OSQP_INF = 1e30  # OSQP_INFTY: OSQP treats |bound| >= 1e30 as no bound
_SOLVED = osqp.SolverStatus.OSQP_SOLVED
_PRIMAL_INFEASIBLE = frozenset({
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE, osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
})


class OsqpBackend(QPBackend):
    """OSQP on l <= [G; A; I] x <= u (the identity rows only with box bounds).

    ``setup`` once per structure (n, rows, which bounds are present), then new values for the
    same CSC patterns at each call; OSQP warm starts from its previous solution.
    """

    name = "osqp"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool | None = None) -> None:
        super().__init__(settings, polish)
        self._p = UpperTriangleCSC(0)
        self._a = StackedCSC(0, 0)
        self._lower = self._upper = np.empty(0)
        self._m_in = self._m_eq = 0

    def _allocate(self, qp: QP) -> None:
        n, self._m_in, self._m_eq = qp.n, qp.m_in, qp.m_eq
        box = qp.lb is not None or qp.ub is not None
        self._p = UpperTriangleCSC(n)
        self._a = StackedCSC(n, self._m_in + self._m_eq, [(1.0, None)] if box else [])
        rows = self._a.shape[0]
        # Sides without data stay at +-OSQP_INF: G's lower side, a missing lb or ub.
        self._lower, self._upper = np.full(rows, -OSQP_INF), np.full(rows, OSQP_INF)

    def _load(self, qp: QP) -> None:
        self._p.values(qp.P)
        self._a.set_dense(qp.G, qp.A)
        m_in, box = self._m_in, self._m_in + self._m_eq
        lower, upper = self._lower, self._upper
        if qp.h is not None:
            upper[:m_in] = qp.h
        if qp.b is not None:  # equality rows: l = u = b
            lower[m_in:box] = upper[m_in:box] = qp.b
        # Clamped as osqp.OSQP.update would do (with a new array each time).
        if qp.lb is not None:
            np.maximum(qp.lb, -OSQP_INF, out=lower[box:])
        if qp.ub is not None:
            np.minimum(qp.ub, OSQP_INF, out=upper[box:])

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        q = qp.q
        rows = self._lower.shape[0]
        dense_rows = self._m_in + self._m_eq
        if not warm:
            options = {k: v for k, v in settings.items() if k != "raise_error"}
            solver = osqp.OSQP()
            solver.setup(
                P=self._p.matrix(), q=q.copy(),
                A=self._a.matrix() if rows else None,
                l=self._lower.copy() if rows else None,
                u=self._upper.copy() if rows else None,
                **options, verbose=False,
            )
            self._solver = solver
        core = _extension_solver(self._solver)
        if core is None:  # the public API: same data, with the wrapper's copies
            if warm:
                self._solver.update(
                    q=q, l=self._lower if rows else None, u=self._upper if rows else None,
                    Px=self._p.data, Ax=self._a.data if dense_rows else None,
                )
            result = self._solver.solve(raise_error=False)
            status = result.info.status_val
            return result.info.status, np.array(result.x), status == _SOLVED, (
                status in _PRIMAL_INFEASIBLE
            )
        if warm:
            # The extension object behind osqp.OSQP: its update and solve do what the Python
            # wrapper's do without the wrapper's per-call copies and result namespace (~15 us).
            if rows:
                core.update_data_vec(q=q, l=self._lower, u=self._upper)
            else:
                core.update_data_vec(q=q, l=None, u=None)
            core.update_data_mat(
                P_x=self._p.data, P_i=None, A_x=self._a.data if dense_rows else None, A_i=None
            )
        core.solve()
        info = core.info
        status = info.status_val
        x = np.array(core.solution.x)
        return info.status, x, status == _SOLVED, status in _PRIMAL_INFEASIBLE


def _extension_solver(solver: Any) -> Any:
    """Return the compiled solver behind an ``osqp.OSQP`` (osqp 1.x), or None if this osqp
    version does not expose one the way 1.1 does (then the public API serves)."""
    core = getattr(solver, "_solver", None)
    needed = ("update_data_vec", "update_data_mat", "solve", "info", "solution")
    return core if core is not None and all(hasattr(core, a) for a in needed) else None
