"""Native PIQP backend: one ``piqp.DenseSolver`` set up once per structure, then updated."""

from __future__ import annotations

from typing import Any

import numpy as np
import piqp

from clikqp.qp.backend import Outcome, QPBackend
from clikqp.qp.problem import QP, Array

_SOLVED = piqp.PIQP_SOLVED
_PRIMAL_INFEASIBLE = piqp.PIQP_PRIMAL_INFEASIBLE


class PiqpBackend(QPBackend):
    """PIQP dense: G x <= h, A x = b and its own box bounds (infinite entries allowed).

    ``setup`` once per structure (n, rows, which bounds are present), then ``update``; PIQP
    takes column-major matrices, so G and A are copied into Fortran-ordered buffers.
    """

    name = "piqp"

    def __init__(self, settings: dict[str, Any] | None = None, polish: bool | None = None) -> None:
        super().__init__(settings, polish)
        self._G: Array | None = None
        self._A: Array | None = None
        self._args: dict[str, Array | None] = {}

    def _allocate(self, qp: QP) -> None:
        self._G = None if qp.G is None else np.empty(qp.G.shape, order="F")
        self._A = None if qp.A is None else np.empty(qp.A.shape, order="F")

    def _load(self, qp: QP) -> None:
        if self._G is not None:
            self._G[...] = qp.G
        if self._A is not None:
            self._A[...] = qp.A
        # P is symmetric: P.T holds the same values, column-major when P is row-major.
        self._args = {
            "P": qp.P.T, "A": self._A, "b": qp.b, "G": self._G, "h_u": qp.h,
            "x_l": qp.lb, "x_u": qp.ub,
        }

    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        q = qp.q
        if warm:
            solver = self._solver
            solver.update(c=q, **self._args)
        else:
            solver = piqp.DenseSolver()
            for key, value in settings.items():
                setattr(solver.settings, key, value)
            solver.settings.verbose = False
            solver.setup(c=q, **self._args)
            self._solver = solver
        status = solver.solve()
        # result.x is a read-only view on the solver's memory, overwritten by the next solve.
        x = np.array(solver.result.x)
        return status, x, status == _SOLVED, status == _PRIMAL_INFEASIBLE
