"""One small adapter per QP solver, each calling the solver's own Python API directly.

Every adapter solves min 1/2 x'Px + c'x s.t. lb <= x <= ub (and A x = b) and keeps its solver
object alive between steps; the base class handles what they share (one set-up per problem
structure, the count of accepted "almost solved" answers, failures).  ``NATIVE_SOLVERS`` is the
table the floor, the command line and the tests iterate over: a new solver is one adapter
class and one entry.
"""

from __future__ import annotations

from typing import Any, ClassVar

import clarabel
import daqp
import numpy as np
import osqp
import piqp
import quadprog
from proxsuite import proxqp

from benchmarks.step.floor.csc import StackedRows, UpperTriangle
from benchmarks.step.settings import NATIVE_SETTINGS

Array = np.ndarray


class FloorSolveError(RuntimeError):
    """A native solver did not report an optimal solution in the floor."""


class NativeSolver:
    """Base of the adapters: allocation per structure (n, m), then one `run` per solve."""

    name: ClassVar[str] = ""

    def __init__(self) -> None:
        self.inexact = 0  # solves accepted with an "almost solved" status (OSQP, Clarabel)
        self.settings: dict[str, Any] = dict(NATIVE_SETTINGS[self.name])
        self._shape = (-1, -1)
        self._solver: Any = None

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,); raise FloorSolveError if not solved.

        Each adapter starts with the structure test (inline: the floor's hot path makes no call
        it can avoid) and calls `restructure` when the problem's shape changes.
        """
        raise NotImplementedError

    def restructure(self, c: Array, A: Array | None) -> None:
        """Start anew for another structure (n, m): drop the solver object, allocate buffers."""
        self._shape = (c.shape[0], 0 if A is None else A.shape[0])
        self._solver = None
        self.allocate(*self._shape)

    def allocate(self, n: int, m: int) -> None:
        """Allocate the buffers of a problem with n variables and m equality rows."""

    def reject(self, status: object, almost: bool = False) -> None:
        """Count an "almost solved" answer (kept: the floor is for timing), else raise."""
        if not almost:
            raise FloorSolveError(f"{self.name} status {status}")
        self.inexact += 1


class Daqp(NativeSolver):
    """daqp.Model: setup once, then update(H, f, [A], bupper, blower) + solve."""

    name = "daqp"

    def allocate(self, n: int, m: int) -> None:
        """Two-sided bounds [box; equality rows] and the senses (5: active and immutable)."""
        self._upper, self._lower = np.empty(n + m), np.empty(n + m)
        self._sense = np.zeros(n + m, dtype=np.intc)
        self._sense[n:] = 5

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        n, upper, lower = c.shape[0], self._upper, self._lower
        upper[:n] = ub
        lower[:n] = lb
        if b is not None:
            upper[n:] = b
            lower[n:] = b
        if self._solver is None:
            model = daqp.Model()
            model.settings = self.settings
            flag, _ = model.setup(P, c, np.empty((0, n)) if A is None else A, upper, lower,
                                  self._sense)
            if flag < 0:
                self.reject(f"setup exitflag {flag}")
            self._solver = model
        else:
            self._solver.update(H=P, f=c, A=A, bupper=upper, blower=lower)
        x, _, exitflag, _ = self._solver.solve()
        if exitflag != 1:
            self.reject(f"exitflag {exitflag}")
        return x


class Proxqp(NativeSolver):
    """proxqp.dense.QP with box constraints: init once, then update + warm-started solve."""

    name = "proxqp"

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,) (a view on the solver's memory)."""
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        if self._solver is None:
            n, m = self._shape
            qp = proxqp.dense.QP(n, m, 0, True)
            for key, value in {**self.settings, "verbose": False, "compute_timings": False}.items():
                setattr(qp.settings, key, value)
            qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.init(H=P, g=c, A=A, b=b, l_box=lb, u_box=ub)
            qp.solve()
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._solver = qp
        else:
            self._solver.update(H=P, g=c, A=A, b=b, l_box=lb, u_box=ub)
            self._solver.solve()
        status = self._solver.results.info.status
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            self.reject(status)
        return self._solver.results.x


class Quadprog(NativeSolver):
    """quadprog.solve_qp (no persistent object): min 1/2 x'Gx - a'x s.t. C'x >= b, meq first."""

    name = "quadprog"

    def allocate(self, n: int, m: int) -> None:
        """C = [A' I -I] and its right-hand side."""
        self._C = np.zeros((n, m + 2 * n))
        self._C[:, m:m + n] = np.eye(n)
        self._C[:, m + n:] = -np.eye(n)
        self._b = np.empty(m + 2 * n)
        self._a = np.empty(n)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        n, m = self._shape
        C, bvec = self._C, self._b
        if A is not None:
            C[:, :m] = A.T
            bvec[:m] = b
        bvec[m:m + n] = lb
        np.negative(ub, out=bvec[m + n:])
        np.negative(c, out=self._a)
        try:
            return quadprog.solve_qp(P, self._a, C, bvec, m)[0]
        except ValueError as exc:
            raise FloorSolveError(f"quadprog: {exc}") from exc


class Osqp(NativeSolver):
    """osqp.OSQP: setup once, then update(Px, q, l, u, [Ax]) + warm-started solve."""

    name = "osqp"

    def allocate(self, n: int, m: int) -> None:
        """P's upper triangle, [A; I] and l, u."""
        self._p, self._a = UpperTriangle(n), StackedRows(n, m, (1.0,))
        self._l, self._u = np.empty(m + n), np.empty(m + n)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        m, lower, upper = self._shape[1], self._l, self._u
        if A is not None:
            self._a.set_rows(A)
            lower[:m] = upper[:m] = b
        lower[m:] = lb
        upper[m:] = ub
        px = self._p.values(P)
        raise_error = self.settings.get("raise_error", False)
        if self._solver is None:
            setup = {key: v for key, v in self.settings.items() if key != "raise_error"}
            self._solver = osqp.OSQP()
            self._solver.setup(P=self._p.matrix(), q=c, A=self._a.matrix(), l=lower, u=upper,
                               verbose=False, **setup)
        elif m:
            self._solver.update(Px=px, q=c, l=lower, u=upper, Ax=self._a.data)
        else:
            self._solver.update(Px=px, q=c, l=lower, u=upper)
        result = self._solver.solve(raise_error=raise_error)
        status = result.info.status_val
        if status != osqp.SolverStatus.OSQP_SOLVED:
            self.reject(result.info.status, status == osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        return result.x


class Clarabel(NativeSolver):
    """clarabel.DefaultSolver built once, then update(P, q, [A], b) + solve.

    Rows: A x + s = [b; ub; -lb] with s in {0}^m x R+^2n.
    """

    name = "clarabel"

    def allocate(self, n: int, m: int) -> None:
        """P's upper triangle, [A; I; -I], the right-hand side and the cones."""
        self._p, self._a = UpperTriangle(n), StackedRows(n, m, (1.0, -1.0))
        self._rhs = np.empty(m + 2 * n)
        self._cones = [clarabel.ZeroConeT(m)] * bool(m) + [clarabel.NonnegativeConeT(2 * n)]
        self._options = clarabel.DefaultSettings()
        for key, value in {**self.settings, "verbose": False}.items():
            setattr(self._options, key, value)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        n, m = self._shape
        rhs = self._rhs
        if A is not None:
            self._a.set_rows(A)
            rhs[:m] = b
        rhs[m:m + n] = ub
        np.negative(lb, out=rhs[m + n:])
        px = self._p.values(P)
        if self._solver is None or not self._solver.is_data_update_allowed():
            self._solver = clarabel.DefaultSolver(self._p.matrix(), c, self._a.matrix(), rhs,
                                                  self._cones, self._options)
        elif m:
            self._solver.update(P=px, q=c, A=self._a.data, b=rhs)
        else:
            self._solver.update(P=px, q=c, b=rhs)
        solution = self._solver.solve()
        if solution.status != clarabel.SolverStatus.Solved:
            self.reject(solution.status, solution.status == clarabel.SolverStatus.AlmostSolved)
        return np.array(solution.x)


class Piqp(NativeSolver):
    """piqp.DenseSolver: setup once, then update(P, c, [A, b], x_l, x_u) + solve."""

    name = "piqp"

    def allocate(self, n: int, m: int) -> None:
        """A column-major copy of A (PIQP takes Fortran-ordered matrices)."""
        self._a = np.empty((m, n), order="F")

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,) (a view on the solver's memory).

        P is symmetric, so P.T is the same values in column-major order.
        """
        if self._shape != (c.shape[0], 0 if A is None else A.shape[0]):
            self.restructure(c, A)
        a_matrix = None
        if A is not None:
            self._a[...] = A
            a_matrix = self._a
        if self._solver is None:
            self._solver = piqp.DenseSolver()
            for key, value in {**self.settings, "verbose": False}.items():
                setattr(self._solver.settings, key, value)
            self._solver.setup(P.T, c, A=a_matrix, b=b, x_l=lb, x_u=ub)
        else:
            self._solver.update(P=P.T, c=c, A=a_matrix, b=b, x_l=lb, x_u=ub)
        status = self._solver.solve()
        if status != piqp.PIQP_SOLVED:
            self.reject(status)
        return self._solver.result.x


NATIVE_SOLVERS: dict[str, type[NativeSolver]] = {
    adapter.name: adapter for adapter in (Daqp, Proxqp, Quadprog, Osqp, Clarabel, Piqp)
}
