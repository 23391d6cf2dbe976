"""The QP data type and the one check every backend runs before any solver call.

    min 1/2 x'Px + q'x   s.t.   G x <= h,   A x = b,   lb <= x <= ub      (dense, small)

`check_qp` is the only place that validates the data a caller hands a backend: shapes
(ModelInputError naming the argument, the expected and the actual shape), dtypes (real numbers
only; other real dtypes are converted to float64 once, here), finite values (NaN or inf in P,
q, G, h, A, b or NaN in a bound: SolverFailureError naming the arguments, as for any step whose
data went bad) and bounds that leave no room (InfeasibleQPError naming the entries).  The
solve loop calls it whenever the compiled `kernels.qp_check` cannot confirm, in one call, that
a problem has the cached structure and clean data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from clikqp.errors import InfeasibleQPError, ModelInputError, SolverFailureError

Array = NDArray[np.float64]
# (n, rows of G, rows of A, has lb, has ub): what kernels.qp_check compares a call against.
Layout = tuple[int, int, int, int, int]


@dataclass(slots=True)
class QP:
    """One dense QP; G/h and A/b are None without such rows, lb/ub None without that bound."""

    P: Array
    q: Array
    G: Array | None = None
    h: Array | None = None
    A: Array | None = None
    b: Array | None = None
    lb: Array | None = None
    ub: Array | None = None

    @property
    def n(self) -> int:
        """Return the number of variables."""
        return int(self.q.shape[0])

    @property
    def m_in(self) -> int:
        """Return the number of inequality rows G x <= h."""
        return 0 if self.G is None else int(self.G.shape[0])

    @property
    def m_eq(self) -> int:
        """Return the number of equality rows A x = b."""
        return 0 if self.A is None else int(self.A.shape[0])

    @property
    def layout(self) -> Layout:
        """Return (n, m_in, m_eq, has lb, has ub): the structure every backend sizes for."""
        return (self.n, self.m_in, self.m_eq, int(self.lb is not None), int(self.ub is not None))

    def args(self) -> dict[str, Array | None]:
        """Return the keyword arguments of ``QPBackend.solve`` for this problem."""
        return {"P": self.P, "q": self.q, "G": self.G, "h": self.h, "A": self.A, "b": self.b,
                "lb": self.lb, "ub": self.ub}

    def lower(self) -> Array:
        """Return lb, or -inf everywhere without one (n,)."""
        return np.full(self.n, -np.inf) if self.lb is None else self.lb

    def upper(self) -> Array:
        """Return ub, or +inf everywhere without one (n,)."""
        return np.full(self.n, np.inf) if self.ub is None else self.ub


def _real_array(value: object, name: str, solver: str) -> np.ndarray:
    """Return value as an ndarray of a real dtype; raise ModelInputError otherwise."""
    if value is None:
        raise ModelInputError(f"QP argument {name} is missing ({solver}, not solved)")
    try:
        array = np.asarray(value)
    except Exception as exc:  # ragged lists and other things numpy refuses
        raise ModelInputError(
            f"QP argument {name} is not an array of real numbers ({solver}, not solved): {exc}"
        ) from exc
    if array.dtype.kind not in "fiu":
        raise ModelInputError(
            f"QP argument {name} must hold real numbers (float or int), got dtype {array.dtype}"
            f" ({solver}, not solved)"
        )
    return array


def _shaped(
    value: object, name: str, shape: tuple[int, ...], meaning: str, solver: str,
    contiguous: bool = True,
) -> Array:
    """Return value as an aligned float64 array of exactly `shape` (C-contiguous if asked)."""
    array = _real_array(value, name, solver)
    if array.shape != shape:
        raise ModelInputError(
            f"QP argument {name} must have shape {meaning} = {shape}, got {array.shape}"
            f" ({solver}, not solved)"
        )
    if contiguous:
        return np.require(array, dtype=np.float64, requirements=("C", "A"))
    return np.require(array, dtype=np.float64, requirements=("A",))


def _pair(
    M: object, v: object, names: tuple[str, str], n: int, solver: str
) -> tuple[Array | None, Array | None]:
    """Return the rows (m, n) and right-hand side (m,) of G/h or A/b, or (None, None)."""
    if M is None and v is None:
        return None, None
    if M is None or v is None:
        given, missing = names if M is not None else names[::-1]
        raise ModelInputError(
            f"QP argument {given} is given without {missing} ({solver}, not solved)"
        )
    rhs = _real_array(v, names[1], solver)
    if rhs.ndim != 1:
        raise ModelInputError(
            f"QP argument {names[1]} must have shape (m,), got {rhs.shape} ({solver}, not solved)"
        )
    m = int(rhs.shape[0])
    rows = _shaped(M, names[0], (m, n), f"({names[1]}.size, n)", solver, contiguous=False)
    rhs = _shaped(rhs, names[1], (m,), "(m,)", solver)
    return (None, None) if m == 0 else (rows, rhs)


def check_qp(
    solver: str,
    P: object,
    q: object,
    G: object = None,
    h: object = None,
    A: object = None,
    b: object = None,
    lb: object = None,
    ub: object = None,
) -> QP:
    """Return the checked problem (float64 arrays; rows without entries dropped to None).

    Raise ModelInputError for a wrong shape or dtype (naming the argument, the expected and
    the actual shape), SolverFailureError for NaN or inf data (NaN in a bound), and
    InfeasibleQPError for bounds that no x satisfies (lb_i > ub_i, lb_i = +inf, ub_i = -inf).

    Args:
        solver: the solver's name, for the messages.
        P: (n, n) array-like, the Hessian.
        q: (n,) array-like, the linear cost.
        G: (m, n) inequality rows, or None.
        h: (m,) their bounds, or None.
        A: (p, n) equality rows, or None.
        b: (p,) their values, or None.
        lb: (n,) lower bounds (-inf: none), or None.
        ub: (n,) upper bounds (inf: none), or None.

    Returns:
        The checked :class:`QP`.
    """
    q_array = _real_array(q, "q", solver)
    if q_array.ndim != 1:
        raise ModelInputError(
            f"QP argument q must have shape (n,), got {q_array.shape} ({solver}, not solved)"
        )
    n = int(q_array.shape[0])
    qp = QP(
        _shaped(P, "P", (n, n), "(n, n) with n = q.size", solver),
        _shaped(q_array, "q", (n,), "(n,)", solver),
    )
    qp.G, qp.h = _pair(G, h, ("G", "h"), n, solver)
    qp.A, qp.b = _pair(A, b, ("A", "b"), n, solver)
    if lb is not None:
        qp.lb = _shaped(lb, "lb", (n,), "(n,) with n = q.size", solver)
    if ub is not None:
        qp.ub = _shaped(ub, "ub", (n,), "(n,) with n = q.size", solver)
    _check_values(qp, solver)
    return qp


def _check_values(qp: QP, solver: str) -> None:
    """Raise SolverFailureError for non-finite data, InfeasibleQPError for empty bounds."""
    data = {"P": qp.P, "q": qp.q, "G": qp.G, "h": qp.h, "A": qp.A, "b": qp.b}
    bad = [_where_not_finite(k, M, np.isfinite) for k, M in data.items()
           if M is not None and not np.isfinite(M).all()]
    if bad:
        raise SolverFailureError(
            f"QP data not finite ({'; '.join(bad)}); not passed to {solver}"
        )
    nan = [_where_not_finite(k, v, lambda a: ~np.isnan(a))
           for k, v in (("lb", qp.lb), ("ub", qp.ub)) if v is not None and np.isnan(v).any()]
    if nan:
        raise SolverFailureError(
            f"QP bounds contain NaN ({'; '.join(nan)}); not passed to {solver}"
        )
    lower, upper = qp.lower(), qp.upper()
    empty = (lower > upper) | (lower == np.inf) | (upper == -np.inf)
    if empty.any():
        conflicts = ", ".join(
            f"lb[{i}]={lower[i]:.6g} > ub[{i}]={upper[i]:.6g}" if lower[i] > upper[i]
            else f"lb[{i}]={lower[i]:.6g}, ub[{i}]={upper[i]:.6g} leave no room"
            for i in np.flatnonzero(empty)
        )
        raise InfeasibleQPError(f"QP infeasible ({solver}, not solved): {conflicts}")


_ROLES = {"P": "the cost's Hessian", "q": "the cost's linear term", "G": "the inequality rows",
          "h": "the inequality bounds", "A": "the equality rows", "b": "the equality values",
          "lb": "the lower bound", "ub": "the upper bound"}


def _where_not_finite(name: str, array: np.ndarray, good: Callable[[np.ndarray], np.ndarray]
                      ) -> str:
    """Return e.g. "q (the cost's linear term) has NaN or inf at [0, 3]" (first 6 indices)."""
    where = np.argwhere(~good(np.asarray(array)))
    shown = [tuple(int(i) for i in w) if len(w) > 1 else int(w[0]) for w in where[:6]]
    more = f" and {len(where) - 6} more" if len(where) > 6 else ""
    return f"{name} ({_ROLES.get(name, name)}) has NaN or inf at {shown}{more}"
