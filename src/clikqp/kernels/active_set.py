"""The general active-set rounds that polish an approximate QP solution (numpy).

The one home of the polish's array code: `reference.polish_qp` (the numpy definition of the
compiled polish) and `clikqp.qp.kkt.polish` (rows G x <= h, or when the compiled kernel
cannot certify) both call `polish_rounds`.  It depends on numpy and LAPACK only, never on
clikqp.qp.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgesv

Array = NDArray[np.float64]

Constraints = tuple[Array | None, Array | None, Array | None, Array | None, Array | None,
                    Array | None]


def polish_rounds(
    x: Array, P: Array, q: Array, constraints: Constraints, guess_tol: float = 1e-4,
    feas_tol: float = 1e-9, dual_tol: float = 1e-9,
) -> Array | None:
    """Return `polish`'s answer by its general rounds, constraints = (G, h, A, b, lb, ub):
    every inequality a row of C x <= d, the working set's KKT system solved by LU each round."""
    G, h, A, b, lb, ub = constraints
    n = x.shape[0]
    # Every inequality as C x <= d: rows of G, then the finite upper and lower bounds.
    C_parts: list[Array] = []
    d_parts: list[Array] = []
    if G is not None and h is not None and h.size:
        C_parts.append(G)
        d_parts.append(h)
    if ub is not None or lb is not None:
        eye = np.eye(n)
        if ub is not None:
            finite = np.isfinite(ub)
            C_parts.append(eye[finite])
            d_parts.append(ub[finite])
        if lb is not None:
            finite = np.isfinite(lb)
            C_parts.append(-eye[finite])
            d_parts.append(-lb[finite])
    C = np.concatenate(C_parts) if C_parts else np.zeros((0, n))
    d = np.concatenate(d_parts) if d_parts else np.zeros(0)
    me = 0 if A is None or b is None else A.shape[0]
    m = C.shape[0]
    tol_d = 1.0 + np.abs(d)
    working = np.flatnonzero(d - C @ x <= guess_tol * tol_d).tolist()
    K_full = np.zeros((n + me + m, n + me + m))
    K_full[:n, :n] = P
    if me:
        K_full[:n, n:n + me] = A.T  # type: ignore[union-attr]
        K_full[n:n + me, :n] = A
    rhs_full = np.empty(n + me + m)
    rhs_full[:n] = -q
    if me:
        rhs_full[n:n + me] = b
    for _ in range(2 * (m + 1)):
        k = n + me + len(working)
        K, rhs = K_full[:k, :k], rhs_full[:k]
        if working:
            rows = C[working]
            K[:n, n + me:] = rows.T
            K[n + me:, :n] = rows
            K[n + me:, n + me:] = 0.0
            rhs[n + me:] = d[working]
        if k == 0:  # no variable and no row: the empty point is the optimum
            return np.empty(0)
        _, _, sol, info = dgesv(K, rhs)  # LU solve; ~4x less overhead than np.linalg.solve
        if info != 0 or np.abs(K @ sol - rhs).max() > 1e-9 * (1.0 + np.abs(rhs).max()):
            return None  # singular in all but name: dependent active rows
        x_w = sol[:n]
        if m:
            violation = C @ x_w - d - feas_tol * tol_d
            violation[working] = -np.inf
            worst = int(np.argmax(violation))
            if violation[worst] > 0.0:
                working.append(worst)
                continue
        if working:
            lam = sol[n + me:]
            weakest = int(np.argmin(lam))
            if lam[weakest] < -dual_tol * (1.0 + np.abs(lam).max()):
                working.pop(weakest)
                continue
        return x_w
    return None
