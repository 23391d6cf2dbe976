"""Native Clarabel backend: one ``clarabel.DefaultSolver`` kept per structure, data updated."""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import clarabel
import numpy as np
from numpy.typing import NDArray

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.csc import Mask, StackedCSC, UpperTriangleCSC
from clikqp.qp.problem import QP, Array

# Clarabel's presolve drops rows with |b| >= this (then data updates are refused): bounds that
# large are left out as if infinite.
CLARABEL_INF = float(clarabel.get_infinity())
_SOLVED = clarabel.SolverStatus.Solved
_PRIMAL_INFEASIBLE = frozenset({
    clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible,
})


def _kept_key(bound: Array | None, sign: float) -> object:
    """Return None (no bound), True (every entry kept) or the bytes of the kept-entry mask."""
    if bound is None:
        return None
    largest = bound.max() if sign > 0 else -bound.min()
    if largest < CLARABEL_INF:
        return True
    return (sign * bound < CLARABEL_INF).tobytes()


def _kept(bound: Array | None, sign: float) -> Mask | None:
    """Return the entries of a bound that become cone rows (finite and below CLARABEL_INF)."""
    return None if bound is None else sign * bound < CLARABEL_INF


class ClarabelBackend(QPBackend):
    """Clarabel on [G; A; E_u; -E_l] x + s = [h; b; ub; -lb], s in R+^mi x {0}^me x R+^(rest).

    E_u and E_l are the identity rows of the finite upper and lower bounds: a cone takes no
    infinite entry, so which bounds are finite is part of the structure (a change sets the
    solver up afresh).  Clarabel does not warm start: ``update`` only saves the setup.
    """

    name = "clarabel"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool | None = None) -> None:
        super().__init__(settings, polish)
        self._p = UpperTriangleCSC(0)
        self._a = StackedCSC(0, 0)
        self._rhs = np.empty(0)
        self._cones: list[Any] = []
        self._m_eq = self._m_in = 0
        self._upper_rows: NDArray[np.intp] | None = None  # indices of kept ub entries (None: all)
        self._lower_rows: NDArray[np.intp] | None = None
        self._n_upper = self._n_lower = 0
        self._updatable = False

    keyed = True

    def _structure_key(self, qp: QP) -> Hashable:
        return _kept_key(qp.ub, 1.0), _kept_key(qp.lb, -1.0)

    def _allocate(self, qp: QP) -> None:
        n, self._m_in, self._m_eq = qp.n, qp.m_in, qp.m_eq
        upper, lower = _kept(qp.ub, 1.0), _kept(qp.lb, -1.0)
        blocks: list[tuple[float, Mask | None]] = []
        for scale, mask in ((1.0, upper), (-1.0, lower)):
            if mask is not None:
                blocks.append((scale, None if mask.all() else mask))
        self._p = UpperTriangleCSC(n)
        self._a = StackedCSC(n, self._m_in + self._m_eq, blocks)
        self._upper_rows = None if upper is None or upper.all() else np.flatnonzero(upper)
        self._lower_rows = None if lower is None or lower.all() else np.flatnonzero(lower)
        self._n_upper = 0 if upper is None else int(upper.sum())
        self._n_lower = 0 if lower is None else int(lower.sum())
        self._rhs = np.empty(self._a.shape[0])
        sizes = ((clarabel.NonnegativeConeT, self._m_in), (clarabel.ZeroConeT, self._m_eq),
                 (clarabel.NonnegativeConeT, self._n_upper + self._n_lower))
        self._cones = [cone(size) for cone, size in sizes if size]

    def _load(self, qp: QP) -> None:
        self._p.values(qp.P)
        self._a.set_dense(qp.G, qp.A)
        rhs, start = self._rhs, self._m_in + self._m_eq
        if qp.h is not None:
            rhs[:self._m_in] = qp.h
        if qp.b is not None:
            rhs[self._m_in:start] = qp.b
        if qp.ub is not None:
            part = rhs[start:start + self._n_upper]
            if self._upper_rows is None:
                part[...] = qp.ub
            else:
                np.take(qp.ub, self._upper_rows, out=part)
            start += self._n_upper
        if qp.lb is not None:
            part = rhs[start:start + self._n_lower]
            if self._lower_rows is None:
                np.negative(qp.lb, out=part)
            else:
                np.take(qp.lb, self._lower_rows, out=part)
                np.negative(part, out=part)

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        q = qp.q
        if warm and self._updatable:
            solver = self._solver
            if self._m_in + self._m_eq:
                solver.update(P=self._p.data, q=q, A=self._a.data, b=self._rhs)
            else:
                solver.update(P=self._p.data, q=q, b=self._rhs)
        else:
            options = clarabel.DefaultSettings()
            for key, value in settings.items():
                setattr(options, key, value)
            options.verbose = False
            solver = clarabel.DefaultSolver(
                self._p.matrix(), q, self._a.matrix(), self._rhs, self._cones, options
            )
            self._updatable = bool(solver.is_data_update_allowed())
            self._solver = solver
        solution = solver.solve()
        status = solution.status
        x = np.array(solution.x)  # a list: a fresh array
        return status, x, status == _SOLVED, status in _PRIMAL_INFEASIBLE
