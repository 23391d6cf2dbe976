"""Native DAQP backend: one ``daqp.Model`` kept alive and warm started from the last active set."""

from __future__ import annotations

import math
from typing import Any

import daqp
import numpy as np

from clikqp import kernels
from clikqp.errors import SolverFailureError
from clikqp.qp.backend import (
    Array,
    QPBackend,
    check_inputs,
    check_solution,
    enforce_box,
    raise_failure,
)
from clikqp.qp.settings import SOLVER_SETTINGS

DAQP_INF = 1e30  # DAQP treats |bound| >= 1e30 as "no bound"
_SENSE_EQUALITY = 5  # active + immutable
_EXITFLAGS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "non-convex",
    -6: "overdetermined initial active set",
    -7: "time limit",
}


def _describe(exitflag: int) -> str:
    return f"exitflag {exitflag} ({_EXITFLAGS.get(exitflag, 'unknown')})"


class DaqpBackend(QPBackend):
    """DAQP through ``daqp.Model``: setup once per problem structure, then update + solve."""

    name = "daqp"

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        self._settings = dict(SOLVER_SETTINGS["daqp"] if settings is None else settings)
        self._model: daqp.Model | None = None
        self._structure: tuple[int, int, int, bool] | None = None
        self._bupper = self._blower = np.empty(0)
        self._rows = np.empty((0, 0))
        self._sense = np.empty(0, dtype=np.intc)

    def reset(self) -> None:
        """Drop the model so the next solve sets up afresh (cold start)."""
        self._model = None

    def _allocate(self, n: int, m_in: int, m_eq: int, box: bool) -> None:
        """Size the constraint buffers: [simple bounds (n if box)] + [G rows] + [A rows]."""
        n_box = n if box else 0
        self._bupper = np.full(n_box + m_in + m_eq, DAQP_INF)
        self._blower = np.full(n_box + m_in + m_eq, -DAQP_INF)
        self._rows = np.empty((m_in + m_eq, n))
        self._sense = np.zeros(n_box + m_in + m_eq, dtype=np.intc)
        self._sense[n_box + m_in:] = _SENSE_EQUALITY
        self._structure = (n, m_in, m_eq, box)
        self._model = None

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
        if G is None and lb is not None and ub is not None and self._model is not None:
            try:
                x = self._solve_warm(P, q, A, b, lb, ub)
            except Exception:  # the general path below reports it as a typed error
                x = None
            if x is not None:
                return x
        check_inputs(self.name, P, q, G, h, A, b, lb, ub)
        n = q.shape[0]
        m_in = 0 if G is None else G.shape[0]
        m_eq = 0 if A is None else A.shape[0]
        box = lb is not None or ub is not None
        if self._structure != (n, m_in, m_eq, box):
            self._allocate(n, m_in, m_eq, box)
        self._load(G, h, A, b, lb, ub)

        warm = self._model is not None
        try:
            exitflag, x = self._run(P, q, warm)
            if exitflag != 1 and warm:  # never let a stale warm start decide the outcome
                exitflag, x = self._run(P, q, warm=False)
        except Exception as exc:
            self._model = None
            raise SolverFailureError(
                f"QP solver {self.name} raised {type(exc).__name__}: {exc}"
            ) from exc
        if exitflag != 1:
            self._model = None
            raise_failure(
                self.name, _describe(exitflag), n, G, h, A, b, lb, ub, infeasible=exitflag == -1
            )
        if x is None or not math.isfinite(x.dot(x)):
            x = check_solution(self.name, x, _describe(exitflag))  # raises
        return enforce_box(self.name, x, lb, ub)

    def _solve_warm(
        self, P: Array, q: Array, A: Array | None, b: Array | None, lb: Array, ub: Array
    ) -> Array | None:
        """Return x for a warm QP with box bounds (and equality rows A x = b) in a few array
        operations, or None to take the general path (which checks, diagnoses and raises).
        The hot path of a control loop.

        daqp copies the data on update. Without rows it handles infinite simple bounds itself,
        so they go in as they are; with rows they are clamped to +-1e30 as in the general path.
        The answer is clipped into the box (daqp meets it to 1e-9).
        """
        n, m = q.shape[0], 0 if A is None else A.shape[0]
        model = self._model
        if model is None or self._structure != (n, 0, m, True):
            return None
        if A is None:
            if model.update(H=P, f=q, bupper=ub, blower=lb) < 0:
                return None
            x, _, exitflag, _ = model.solve()
        else:
            self._load(None, None, A, b, lb, ub)
            exitflag, x = self._run(P, q, warm=True)
        # Non-finite data shows in x (NaN and inf propagate through the solve): the general
        # path then checks the inputs and raises.
        if exitflag != 1 or x is None or not kernels.clip_finite(x, lb, ub):
            return None
        return x

    def _load(
        self, G: Array | None, h: Array | None, A: Array | None, b: Array | None,
        lb: Array | None, ub: Array | None,
    ) -> None:
        """Write the bounds and rows into the buffers: [box (n)] + [G rows] + [A rows].

        Box bounds are clamped to +-1e30: daqp.Model returned NaN x with exitflag 1 for
        +-inf bounds when there are rows.
        """
        bupper, blower, rows = self._bupper, self._blower, self._rows
        n, m_in = rows.shape[1], 0 if G is None else G.shape[0]
        n_box = bupper.shape[0] - rows.shape[0]
        if n_box:
            if ub is None:
                bupper[:n] = DAQP_INF
            else:
                np.minimum(ub, DAQP_INF, out=bupper[:n])
            if lb is None:
                blower[:n] = -DAQP_INF
            else:
                np.maximum(lb, -DAQP_INF, out=blower[:n])
        if G is not None:
            bupper[n_box:n_box + m_in] = h
            rows[:m_in] = G
        if A is not None:
            bupper[n_box + m_in:] = b
            blower[n_box + m_in:] = b
            rows[m_in:] = A  # daqp reads a C-ordered matrix; A may be any view

    def _run(self, P: Array, q: Array, warm: bool) -> tuple[int, Array | None]:
        """Return (exitflag, x) after an update of the live model (warm) or a fresh setup."""
        if warm and self._model is not None:
            # daqp's update raises IndexError on empty arrays: pass None (= unchanged) instead.
            rows = self._rows if self._rows.shape[0] else None
            upper = self._bupper if self._bupper.shape[0] else None
            lower = self._blower if self._blower.shape[0] else None
            flag = self._model.update(H=P, f=q, A=rows, bupper=upper, blower=lower)
            if flag < 0:
                return flag, None
        else:
            model = daqp.Model()
            model.settings = self._settings
            flag, _ = model.setup(P, q, self._rows, self._bupper, self._blower, self._sense)
            if flag < 0:
                self._model = None
                return flag, None
            self._model = model
        x, _, exitflag, _ = self._model.solve()
        return exitflag, x
