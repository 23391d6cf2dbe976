"""The QP backend interface, the factory that picks a backend, and shared input/output checks."""

from __future__ import annotations

import importlib
import math
from abc import ABC, abstractmethod
from functools import lru_cache
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv

from clikqp.errors import InfeasibleQPError, SolverFailureError, SolverNotAvailableError

Array = NDArray[np.float64]

# qpsolvers name -> module that must import for the solver to be usable.
SOLVER_MODULES: dict[str, str] = {
    "osqp": "osqp",
    "proxqp": "proxsuite",
    "daqp": "daqp",
    "quadprog": "quadprog",
    "clarabel": "clarabel",
    "piqp": "piqp",
}

# Solvers with a native backend that keeps the solver object between calls: module, class.
NATIVE_BACKENDS: dict[str, tuple[str, str]] = {
    "daqp": ("clikqp.qp.daqp_backend", "DaqpBackend"),
    "proxqp": ("clikqp.qp.proxqp_backend", "ProxqpBackend"),
    "osqp": ("clikqp.qp.osqp_backend", "OsqpBackend"),
    "clarabel": ("clikqp.qp.clarabel_backend", "ClarabelBackend"),
    "piqp": ("clikqp.qp.piqp_backend", "PiqpBackend"),
    "quadprog": ("clikqp.qp.quadprog_backend", "QuadprogBackend"),
}


class QPBackend(ABC):
    """Solves  min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = b, lb <= x <= ub  (dense, small)."""

    name: str

    @abstractmethod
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

    def reset(self) -> None:  # noqa: B027 - stateless backends need not override it
        """Forget warm-start state (the next solve starts cold)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


@lru_cache(maxsize=1)
def _importable() -> tuple[str, ...]:
    try:
        import qpsolvers
    except ImportError:
        return ()
    found = []
    for name, module in SOLVER_MODULES.items():
        try:
            importlib.import_module(module)
        except ImportError:
            continue
        if name in qpsolvers.available_solvers:
            found.append(name)
    return tuple(found)


def available_solvers() -> list[str]:
    """Return the names of the supported solvers that are installed (subset of SOLVER_MODULES)."""
    return list(_importable())


def make_backend(solver: str, fast: bool = True) -> QPBackend:
    """Return a backend for ``solver``: its native one when ``fast``, else the general
    qpsolvers one."""
    name = solver.strip().lower()
    available = available_solvers()
    if name not in available:
        raise SolverNotAvailableError(solver, available)
    if fast and name in NATIVE_BACKENDS:
        module, cls = NATIVE_BACKENDS[name]
        backend: QPBackend = getattr(importlib.import_module(module), cls)()
        return backend
    from clikqp.qp.qpsolvers_backend import QpsolversBackend

    return QpsolversBackend(name)


# ----------------------------------------------------------------------------------------------
# Checks shared by the backends
# ----------------------------------------------------------------------------------------------


def check_inputs(
    solver: str,
    P: Array,
    q: Array,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    b: Array | None,
    lb: Array | None,
    ub: Array | None,
) -> None:
    """Return None if the data is usable; raise SolverFailureError / InfeasibleQPError if not.

    NaN or inf in P, q, G, h, A, b (NaN in lb, ub) is refused before any solver sees it: some
    solvers would spin to their iteration limit, others silently ignore a NaN row.  Bounds with
    lb_i > ub_i are reported by index.  Cost: a few dot products (NaN and inf propagate through
    them) and one comparison, ~3 us.
    """
    flat = P.ravel()
    total = flat.dot(flat) + q.dot(q)
    if G is not None and h is not None:
        flat = G.ravel()
        total += flat.dot(flat) + h.dot(h)
    if A is not None and b is not None:
        flat = A.ravel()
        total += flat.dot(flat) + b.dot(b)
    if not math.isfinite(total):
        data = {"P": P, "q": q, "G": G, "h": h, "A": A, "b": b}
        bad = [k for k, M in data.items() if M is not None and not np.isfinite(M).all()]
        raise SolverFailureError(
            f"QP data not finite ({', '.join(bad)} contain NaN or inf); not passed to {solver}"
        )
    if lb is not None and ub is not None:
        if (lb <= ub).all():
            return
        if np.isnan(lb).any() or np.isnan(ub).any():
            raise SolverFailureError(f"QP bounds contain NaN; not passed to {solver}")
        conflicts = ", ".join(
            f"lb[{i}]={lb[i]:.6g} > ub[{i}]={ub[i]:.6g}" for i in np.flatnonzero(lb > ub)
        )
        raise InfeasibleQPError(f"QP infeasible ({solver}, not solved): {conflicts}")
    for bound in (lb, ub):
        if bound is not None and np.isnan(bound).any():
            raise SolverFailureError(f"QP bounds contain NaN; not passed to {solver}")


def diagnose_conflicts(
    G: Array | None,
    h: Array | None,
    A: Array | None,
    b: Array | None,
    lb: Array | None,
    ub: Array | None,
    tol: float = 1e-9,
) -> list[str]:
    """Return one description per row that no x inside the box bounds can satisfy."""
    rows = [M for M in (G, A) if M is not None]
    if not rows:
        return []
    n = rows[0].shape[1]
    lo = np.full(n, -np.inf) if lb is None else lb
    hi = np.full(n, np.inf) if ub is None else ub
    found: list[str] = []

    def row_range(M: Array) -> tuple[Array, Array]:
        # min and max of M_j x over the box, with 0 * inf counted as 0.
        with np.errstate(invalid="ignore"):
            a, c = M * lo, M * hi
        a, c = np.where(M == 0.0, 0.0, a), np.where(M == 0.0, 0.0, c)
        return np.minimum(a, c).sum(axis=1), np.maximum(a, c).sum(axis=1)

    if G is not None and h is not None:
        low, _ = row_range(G)
        for j in np.flatnonzero(low > h + tol * (1.0 + np.abs(h))):
            found.append(f"row G[{j}] x <= {h[j]:.6g} but G[{j}] x >= {low[j]:.6g} in the box")
    if A is not None and b is not None:
        low, high = row_range(A)
        slack = tol * (1.0 + np.abs(b))
        for j in np.flatnonzero((low > b + slack) | (high < b - slack)):
            found.append(
                f"row A[{j}] x = {b[j]:.6g} but A[{j}] x is in [{low[j]:.6g}, {high[j]:.6g}]"
                " in the box"
            )
    return found


def is_primal_infeasible_status(status: object) -> bool:
    """Return True if a solver status (enum, int or text) says the problem is primal infeasible."""
    text = str(status).lower().replace("_", "").replace(" ", "").replace("-", "")
    return "primalinfeasible" in text and "closest" not in text


def lp_feasible(
    n: int,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    b: Array | None,
    lb: Array | None,
    ub: Array | None,
) -> bool | None:
    """Return True/False if an LP (scipy HiGHS) finds the constraints feasible/infeasible."""
    from scipy.optimize import linprog

    bounds = np.column_stack([
        np.full(n, -np.inf) if lb is None else lb,
        np.full(n, np.inf) if ub is None else ub,
    ])
    try:
        result = linprog(
            np.zeros(n), A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=bounds, method="highs"
        )
    except ValueError:
        return None
    return {0: True, 2: False}.get(result.status)


def raise_failure(
    solver: str,
    status: object,
    n: int,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    b: Array | None,
    lb: Array | None,
    ub: Array | None,
    infeasible: bool | None = None,
) -> NoReturn:
    """Raise InfeasibleQPError if the QP is infeasible, else SolverFailureError (always raises).

    A row that cannot hold anywhere in the box is named.  Otherwise (failure path only) an LP
    decides: infeasible constraints give an InfeasibleQPError whatever the solver's status said;
    a solver that claims infeasibility while the LP finds a feasible point gets a
    SolverFailureError saying so.
    """
    conflicts = diagnose_conflicts(G, h, A, b, lb, ub)
    if conflicts:
        detail = "; ".join(conflicts)
        raise InfeasibleQPError(f"QP infeasible ({solver}, status {status}): {detail}")
    if infeasible is None:
        infeasible = is_primal_infeasible_status(status)
    feasible = lp_feasible(n, G, h, A, b, lb, ub)
    if feasible is False or (infeasible and feasible is None):
        how = "confirmed by an LP" if feasible is False else "not confirmed by an LP"
        raise InfeasibleQPError(
            f"QP infeasible ({solver}, status {status}; {how}): the rows and bounds conflict"
            " jointly (no single row conflicts with the box bounds)"
        )
    if infeasible:
        raise SolverFailureError(
            f"QP solver {solver} failed (status {status}): it reports the QP infeasible, "
            "but an LP finds a point satisfying every constraint"
        )
    raise SolverFailureError(f"QP solver {solver} failed (status {status})")


def check_solution(solver: str, x: Array | None, status: object) -> Array:
    """Return x (n,) unchanged if present and finite; raise SolverFailureError otherwise."""
    if x is None:
        raise SolverFailureError(f"QP solver {solver} returned no solution (status {status})")
    if not math.isfinite(x.dot(x)):
        raise SolverFailureError(
            f"QP solver {solver} returned a non-finite solution (status {status}): {x}"
        )
    return x


def enforce_box(solver: str, x: Array, lb: Array | None, ub: Array | None) -> Array:
    """Return x (n,) clipped in place into [lb, ub]; raise SolverFailureError if it was far out.

    Solvers satisfy bounds only to their tolerance (DAQP, OSQP: ~1e-11 here): a returned step
    that crossed a joint limit by that much would still cross it.  Violations up to
    1e-6 * max(1, |x|) are clipped away (the optimum moves by as much), larger ones mean the
    solver's answer is not a solution.
    """
    worst = 0.0
    if ub is not None:
        worst = (x - ub).max()
    if lb is not None:
        worst = max(worst, (lb - x).max())
    if worst > 0.0:
        if worst > 1e-6 * max(1.0, abs(x).max()):
            raise SolverFailureError(
                f"QP solver {solver} returned a point {worst:.3g} outside its box bounds"
            )
        if ub is not None:
            np.minimum(x, ub, out=x)
        if lb is not None:
            np.maximum(x, lb, out=x)
    return x


def solve_unconstrained(solver: str, P: Array, q: Array) -> Array:
    """Return x (n,) solving P x = -q by Cholesky; raise SolverFailureError unless P is SPD.

    Used for clarabel QPs without any constraint: qpsolvers hands those to SciPy's LSQR
    instead, which calls an SPD problem with condition number 1e6 "unbounded below".
    """
    _, x, info = dposv(P, -q, lower=1)
    if info != 0:
        raise SolverFailureError(
            f"QP has no constraints and P is not positive definite (Cholesky failed); {solver}"
        )
    return x
