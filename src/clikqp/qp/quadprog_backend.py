"""Native quadprog backend: ``quadprog.solve_qp`` on constraint arrays kept per structure."""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np
import quadprog

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.problem import QP, Array

_INCONSISTENT = "constraints are inconsistent"  # quadprog's message for a proven infeasible QP


def _finite_key(bound: Array | None) -> bytes | None:
    """Return the mask of a bound's finite entries as bytes (None: no bound)."""
    return None if bound is None else np.isfinite(bound).tobytes()


class QuadprogBackend(QPBackend):
    """quadprog (Goldfarb-Idnani dual active set, exact): min 1/2 x'Px - a'x s.t. C'x >= c0,
    the first rows equalities. The columns of C are A (= b), -G (>= -h), then the identity
    columns of the finite lower bounds and minus those of the finite upper bounds.

    quadprog keeps no solver object, so nothing is warm started; what is kept per structure
    (dimensions and which bounds are finite) is C with its constant identity columns. Its
    answers are exact, so they are not polished unless `polish` is asked for.
    """

    name = "quadprog"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool | None = None) -> None:
        super().__init__(settings, polish)
        self._C = np.empty((0, 0))
        self._rhs = self._a = np.empty(0)
        self._lower_rows = self._upper_rows = np.empty(0, dtype=np.intp)
        self._m_in = self._m_eq = 0
        self._P: Array = np.empty((0, 0))

    keyed = True

    def _structure_key(self, qp: QP) -> Hashable:
        return _finite_key(qp.lb), _finite_key(qp.ub)

    def _allocate(self, qp: QP) -> None:
        n, self._m_in, self._m_eq = qp.n, qp.m_in, qp.m_eq
        none = np.empty(0, dtype=np.intp)
        self._lower_rows = none if qp.lb is None else np.flatnonzero(np.isfinite(qp.lb))
        self._upper_rows = none if qp.ub is None else np.flatnonzero(np.isfinite(qp.ub))
        start = self._m_eq + self._m_in
        n_lower, n_upper = self._lower_rows.size, self._upper_rows.size
        self._C = np.zeros((n, start + n_lower + n_upper))
        self._C[self._lower_rows, start + np.arange(n_lower)] = 1.0
        self._C[self._upper_rows, start + n_lower + np.arange(n_upper)] = -1.0
        self._rhs = np.empty(self._C.shape[1])
        self._a = np.empty(n)

    def _load(self, qp: QP) -> None:
        C, rhs, m_eq, m_in = self._C, self._rhs, self._m_eq, self._m_in
        if qp.A is not None and qp.b is not None:
            C[:, :m_eq] = qp.A.T
            rhs[:m_eq] = qp.b
        if qp.G is not None and qp.h is not None:
            np.negative(qp.G.T, out=C[:, m_eq:m_eq + m_in])
            np.negative(qp.h, out=rhs[m_eq:m_eq + m_in])
        start, n_lower = m_eq + m_in, self._lower_rows.size
        if qp.lb is not None and n_lower:
            np.take(qp.lb, self._lower_rows, out=rhs[start:start + n_lower])
        if qp.ub is not None and self._upper_rows.size:
            upper = rhs[start + n_lower:]
            np.take(qp.ub, self._upper_rows, out=upper)
            np.negative(upper, out=upper)
        self._P = qp.P

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        q = qp.q
        np.negative(q, out=self._a)
        try:
            if self._rhs.size:
                x = quadprog.solve_qp(self._P, self._a, self._C, self._rhs, self._m_eq)[0]
            else:  # quadprog indexes out of bounds on an empty C: no constraints, no C
                x = quadprog.solve_qp(self._P, self._a)[0]
        except ValueError as exc:
            if _INCONSISTENT in str(exc):
                return str(exc), None, False, True
            raise  # e.g. "matrix G is not positive definite": a solver failure
        return "solved", x, True, False
