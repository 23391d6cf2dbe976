"""What went wrong when no answer came back: conflicting rows, an LP's verdict, the typed error.

The solve loop (backend.py) calls `raise_failure` once every attempt has failed; the error it
raises carries the problem (`error.problem`, a QP) for whoever handles it.
"""

from __future__ import annotations

from typing import NoReturn

import numpy as np

from clikqp.errors import InfeasibleQPError, SolverFailureError
from clikqp.qp.problem import QP, Array


def diagnose_conflicts(qp: QP, tol: float = 1e-9) -> list[str]:
    """Return one description per row that no x inside the box bounds can satisfy."""
    if qp.G is None and qp.A is None:
        return []
    lo, hi = qp.lower(), qp.upper()
    found: list[str] = []

    def row_range(M: Array) -> tuple[Array, Array]:
        # min and max of M_j x over the box, with 0 * inf counted as 0.
        with np.errstate(invalid="ignore"):
            a, c = M * lo, M * hi
        a, c = np.where(M == 0.0, 0.0, a), np.where(M == 0.0, 0.0, c)
        return np.minimum(a, c).sum(axis=1), np.maximum(a, c).sum(axis=1)

    if qp.G is not None and qp.h is not None:
        h = qp.h
        low, _ = row_range(qp.G)
        for j in np.flatnonzero(low > h + tol * (1.0 + np.abs(h))):
            found.append(f"row G[{j}] x <= {h[j]:.6g} but G[{j}] x >= {low[j]:.6g} in the box")
    if qp.A is not None and qp.b is not None:
        b = qp.b
        low, high = row_range(qp.A)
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


def lp_feasible(qp: QP) -> bool | None:
    """Return True/False if an LP (scipy HiGHS) finds the constraints feasible/infeasible."""
    from scipy.optimize import linprog

    bounds = np.column_stack([qp.lower(), qp.upper()])
    try:
        result = linprog(
            np.zeros(qp.n), A_ub=qp.G, b_ub=qp.h, A_eq=qp.A, b_eq=qp.b, bounds=bounds,
            method="highs",
        )
    except ValueError:
        return None
    return {0: True, 2: False}.get(result.status)


def raise_failure(solver: str, status: object, qp: QP, claims_infeasible: bool) -> NoReturn:
    """Raise InfeasibleQPError if the QP is infeasible, else SolverFailureError (always raises).

    A row that cannot hold anywhere in the box is named.  Otherwise an LP decides: infeasible
    constraints give an InfeasibleQPError whatever the solver's status said; a solver that
    claims infeasibility while the LP finds a feasible point gets a SolverFailureError saying so.
    """
    conflicts = diagnose_conflicts(qp)
    error: InfeasibleQPError | SolverFailureError
    if conflicts:
        error = InfeasibleQPError(
            f"QP infeasible ({solver}, status {status}): {'; '.join(conflicts)}"
        )
    else:
        feasible = lp_feasible(qp)
        if feasible is False or (claims_infeasible and feasible is None):
            how = "confirmed by an LP" if feasible is False else "not confirmed by an LP"
            error = InfeasibleQPError(
                f"QP infeasible ({solver}, status {status}; {how}): the rows and bounds conflict"
                " jointly (no single row conflicts with the box bounds)"
            )
        elif claims_infeasible:
            error = SolverFailureError(
                f"QP solver {solver} failed (status {status}): it reports the QP infeasible, "
                "but an LP finds a point satisfying every constraint"
            )
        else:
            error = SolverFailureError(f"QP solver {solver} failed (status {status})")
    raise with_problem(error, qp)


def with_problem(error: InfeasibleQPError | SolverFailureError, qp: QP) -> (
    InfeasibleQPError | SolverFailureError
):
    """Return `error` carrying the problem it was raised for (``error.problem``)."""
    error.problem = qp  # type: ignore[union-attr]
    return error
