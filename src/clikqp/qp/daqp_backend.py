"""Native DAQP backend: one ``daqp.Model`` kept alive and warm started from the last active set."""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np

from clikqp import kernels
from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.problem import QP, Array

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


class DaqpBackend(QPBackend):
    """DAQP through ``daqp.Model`` on [simple bounds (n, with lb or ub)] + [G rows] + [A rows]:
    set up once per structure, then updated in place and warm started."""

    name = "daqp"

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        self._bupper = self._blower = np.empty(0)
        self._rows = np.empty((0, 0))
        self._sense = np.empty(0, dtype=np.intc)
        # The bound vectors handed to daqp this call: the caller's own lb and ub for a box QP
        # without rows (daqp copies them on update and takes +-inf there), else the buffers.
        self._upper: Array | None = None
        self._lower: Array | None = None
        self._direct = False
        self._setup_settings: dict[str, Any] = self._settings

    def _allocate(self, qp: QP) -> None:
        n, m_in, m_eq = qp.n, qp.m_in, qp.m_eq
        n_box = n if qp.lb is not None or qp.ub is not None else 0
        self._bupper = np.full(n_box + m_in + m_eq, DAQP_INF)
        self._blower = np.full(n_box + m_in + m_eq, -DAQP_INF)
        self._rows = np.empty((m_in + m_eq, n))
        self._sense = np.zeros(n_box + m_in + m_eq, dtype=np.intc)
        self._sense[n_box + m_in:] = _SENSE_EQUALITY
        self._direct = m_in + m_eq == 0 and qp.lb is not None and qp.ub is not None

    def _load(self, qp: QP) -> None:
        """Write the bounds and rows into the buffers: [box (n)] + [G rows] + [A rows].

        Box bounds are clamped to +-1e30: daqp.Model returned NaN x with exitflag 1 for
        +-inf bounds when there are rows.
        """
        if self._direct:
            self._upper, self._lower = qp.ub, qp.lb
            return
        bupper, blower, rows = self._bupper, self._blower, self._rows
        n, m_in = qp.n, qp.m_in
        n_box = bupper.shape[0] - rows.shape[0]
        if n_box:
            if qp.ub is None:
                bupper[:n] = DAQP_INF
            else:
                np.minimum(qp.ub, DAQP_INF, out=bupper[:n])
            if qp.lb is None:
                blower[:n] = -DAQP_INF
            else:
                np.maximum(qp.lb, -DAQP_INF, out=blower[:n])
        if qp.G is not None:
            bupper[n_box:n_box + m_in] = qp.h
            rows[:m_in] = qp.G
        if qp.A is not None:
            bupper[n_box + m_in:] = qp.b
            blower[n_box + m_in:] = qp.b
            rows[m_in:] = qp.A  # daqp reads a C-ordered matrix; A may be any view
        # daqp's update raises IndexError on empty arrays: None (= unchanged) instead.
        self._upper = bupper if bupper.shape[0] else None
        self._lower = blower if blower.shape[0] else None

    def solve(self, P: Array, q: Array, G: Array | None = None, h: Array | None = None,
              A: Array | None = None, b: Array | None = None, lb: Array | None = None,
              ub: Array | None = None) -> Array:
        """Return the minimiser x (n,); the loop's typed errors as QPBackend.solve.

        A warm box QP of the cached structure with clean data (one compiled check) goes
        straight to daqp: no QP object, no loop. Anything else, or any failure or exception
        there, takes the general loop, which checks everything, solves again and reports.
        """
        layout = self._layout
        if (self._direct and self._solver is not None and G is None and A is None
                and layout is not None and kernels.qp_check(layout, P, q, G, h, A, b, lb, ub)):
            try:
                exitflag, x = self._warm_box(P, q, lb, ub)
                if exitflag == 1 and x is not None and kernels.clip_finite(x, lb, ub):
                    return x
            except Exception:  # the general loop below solves again and reports it, typed
                pass
        return super().solve(P, q, G, h, A, b, lb, ub)

    def _warm_box(
        self, P: Array, q: Array, lb: Array | None, ub: Array | None
    ) -> tuple[object, Array | None]:
        """Return (exitflag, x) of the live model updated in place (box QP, no rows)."""
        # Positional (H, f, A, bupper, blower): daqp's keyword parsing costs ~0.2 us.
        if self._solver.update(P, q, None, ub, lb) < 0:
            return "update refused", None
        x, _, exitflag, _ = self._solver.solve()
        return exitflag, x

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        if warm and self._direct:  # the hot path of a box QP: daqp copies P, q and the bounds
            exitflag, x = self._warm_box(qp.P, qp.q, qp.lb, qp.ub)
            if x is None:
                return exitflag, None, False, False
            return exitflag, x, exitflag == 1, exitflag == -1
        if not warm:
            self._setup_settings = settings
        exitflag, x = self._run(qp.P, qp.q, warm)
        return exitflag, x, exitflag == 1, exitflag == -1

    def _run(self, P: Array, q: Array, warm: bool) -> tuple[int, Array | None]:
        """Return (exitflag, x) after an update of the live model (warm) or a fresh setup."""
        if warm and self._solver is not None:
            rows = self._rows if self._rows.shape[0] else None
            flag = self._solver.update(H=P, f=q, A=rows, bupper=self._upper, blower=self._lower)
            if flag < 0:
                return flag, None
        else:
            if self._direct and self._upper is not None and self._lower is not None:
                # set up on the clamped buffers, as with rows
                np.minimum(self._upper, DAQP_INF, out=self._bupper)
                np.maximum(self._lower, -DAQP_INF, out=self._blower)
            model = daqp.Model()
            model.settings = dict(self._setup_settings)
            flag, _ = model.setup(P, q, self._rows, self._bupper, self._blower, self._sense)
            if flag < 0:
                self._solver = None
                return flag, None
            self._solver = model
        x, _, exitflag, _ = self._solver.solve()
        return exitflag, x

    def _describe(self, status: object) -> object:
        meaning = _EXITFLAGS.get(status, "unknown") if isinstance(status, int) else "unknown"
        return f"exitflag {status} ({meaning})"
