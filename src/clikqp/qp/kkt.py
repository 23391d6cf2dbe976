"""KKT residuals of a candidate QP solution, with multipliers recovered independently if needed.

Sign conventions (those of qpsolvers): at the optimum

    P x + q + G' z + A' y + z_box = 0,   z >= 0,   z_box_i >= 0 at ub_i, z_box_i <= 0 at lb_i.

Complementarity is measured as |multiplier| * slack over the constraints that are not violated;
a violation is the primal residual's business (it is not counted twice).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from clikqp import kernels
from clikqp.kernels.active_set import polish_rounds
from clikqp.qp.problem import QP, Array


def _primal(
    x: Array,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    b: Array | None,
    lb: Array | None,
    ub: Array | None,
) -> float:
    worst = 0.0
    if G is not None and h is not None and h.size:
        worst = max(worst, float(np.max(G @ x - h, initial=0.0)))
    if A is not None and b is not None and b.size:
        worst = max(worst, float(np.max(np.abs(A @ x - b))))
    if lb is not None:
        worst = max(worst, float(np.max(lb - x, initial=0.0)))
    if ub is not None:
        worst = max(worst, float(np.max(x - ub, initial=0.0)))
    return worst


def _given_duals(
    x: Array,
    P: Array,
    q: Array,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    lb: Array | None,
    ub: Array | None,
    y: Array | None,
    z: Array | None,
    z_box: Array | None,
) -> tuple[float, float, float]:
    """Return (stationarity, dual, complementarity) for multipliers a solver reported."""
    grad = P @ x + q
    dual = comp = 0.0
    if G is not None and h is not None and z is not None and z.size:
        grad = grad + G.T @ z
        dual = max(dual, float(np.max(-z, initial=0.0)))
        comp = max(comp, float(np.max(np.abs(z * np.maximum(h - G @ x, 0.0)))))
    if A is not None and y is not None and y.size:
        grad = grad + A.T @ y
    if z_box is not None and z_box.size:
        grad = grad + z_box
        upper, lower = np.maximum(z_box, 0.0), np.maximum(-z_box, 0.0)
        hi = np.full_like(x, np.inf) if ub is None else ub
        lo = np.full_like(x, -np.inf) if lb is None else lb
        # A multiplier on a side without a finite bound is dual infeasible.
        dual = max(dual, float(np.max(np.where(np.isfinite(hi), 0.0, upper), initial=0.0)))
        dual = max(dual, float(np.max(np.where(np.isfinite(lo), 0.0, lower), initial=0.0)))
        with np.errstate(invalid="ignore"):
            comp_u = np.where(upper > 0.0, upper * np.maximum(hi - x, 0.0), 0.0)
            comp_l = np.where(lower > 0.0, lower * np.maximum(x - lo, 0.0), 0.0)
        comp = max(comp, float(np.max(np.abs(comp_u))), float(np.max(np.abs(comp_l))))
    return float(np.max(np.abs(grad))), dual, comp


def _recovered_duals(
    x: Array,
    P: Array,
    q: Array,
    G: Array | None,
    h: Array | None,
    A: Array | None,
    lb: Array | None,
    ub: Array | None,
    active_tol: float,
) -> tuple[float, float, float]:
    """Return (stationarity, dual, complementarity) with multipliers fitted by NNLS.

    Only constraints within ``active_tol`` of being tight may carry a multiplier; the inequality
    ones are constrained to be >= 0 and equality ones are free (split into two >= 0 columns).
    """
    n = x.shape[0]
    eye = np.eye(n)
    columns: list[Array] = []
    slacks: list[Array] = []
    if G is not None and h is not None and h.size:
        slack = h - G @ x
        act = slack <= active_tol * np.maximum(1.0, np.abs(h))
        columns.append(G[act].T)
        slacks.append(slack[act])
    if ub is not None:
        with np.errstate(invalid="ignore"):
            slack = ub - x
        act = np.isfinite(ub) & (slack <= active_tol * np.maximum(1.0, np.abs(ub)))
        columns.append(eye[:, act])
        slacks.append(slack[act])
    if lb is not None:
        with np.errstate(invalid="ignore"):
            slack = x - lb
        act = np.isfinite(lb) & (slack <= active_tol * np.maximum(1.0, np.abs(lb)))
        columns.append(-eye[:, act])
        slacks.append(slack[act])
    n_ineq = sum(c.shape[1] for c in columns)
    if A is not None and A.size:
        columns += [A.T, -A.T]
    target = -(P @ x + q)
    M = np.hstack(columns) if columns else np.zeros((n, 0))
    if M.shape[1] == 0:
        return float(np.max(np.abs(target))), 0.0, 0.0
    w, _ = nnls(M, target, maxiter=50 * M.shape[1])
    stationarity = float(np.max(np.abs(M @ w - target)))
    all_slacks = np.concatenate(slacks) if slacks else np.zeros(0)
    comp = float(np.max(w[:n_ineq] * np.maximum(all_slacks, 0.0), initial=0.0))
    return stationarity, 0.0, comp


def kkt_residuals(
    x: Array,
    P: Array,
    q: Array,
    G: Array | None = None,
    h: Array | None = None,
    A: Array | None = None,
    b: Array | None = None,
    lb: Array | None = None,
    ub: Array | None = None,
    y: Array | None = None,
    z: Array | None = None,
    z_box: Array | None = None,
    *,
    active_tol: float = 1e-6,
) -> dict[str, float]:
    """Return {"stationarity", "primal", "dual", "complementarity"}: infinity norms (floats >= 0).

    With no multipliers given (y, z, z_box all None), they are recovered by non-negative least
    squares over the constraints within ``active_tol`` (relative to ``max(1, |bound|)``) of being
    tight, so the check does not trust any solver's duals.

    Args:
        x: the candidate solution (n,).
        P: the cost's Hessian (n, n), symmetric positive semidefinite.
        q: the cost's linear term (n,).
        G: inequality rows G x <= h (m, n), or None.
        h: their right-hand side (m,), or None.
        A: equality rows A x = b (p, n), or None.
        b: their right-hand side (p,), or None.
        lb: lower bounds on x (n,) (-inf: none), or None.
        ub: upper bounds on x (n,) (inf: none), or None.
        y: the equality rows' multipliers (p,), or None.
        z: the inequality rows' multipliers (m,), >= 0, or None.
        z_box: the bounds' multipliers (n,): positive at an upper bound, negative at a lower.
        active_tol: the relative distance within which a constraint counts as tight.

    Returns:
        The four residuals by name, each an infinity norm (>= 0; NaN for a non-finite x).
    """
    if not np.isfinite(x).all():
        nan = float("nan")
        return {"stationarity": nan, "primal": nan, "dual": nan, "complementarity": nan}
    primal = _primal(x, G, h, A, b, lb, ub)
    if y is None and z is None and z_box is None:
        stationarity, dual, comp = _recovered_duals(x, P, q, G, h, A, lb, ub, active_tol)
    else:
        stationarity, dual, comp = _given_duals(x, P, q, G, h, A, lb, ub, y, z, z_box)
    return {
        "stationarity": stationarity,
        "primal": primal,
        "dual": dual,
        "complementarity": comp,
    }


# A multiplier of -mu on a wrongly kept constraint moves x by about mu / lambda_min(P): when the
# solver did not even converge, only a near-exact sign certificate is trusted.
UNCONVERGED_DUAL_TOL = 1e-12


def polish(
    x: Array,
    qp: QP,
    *,
    guess_tol: float = 1e-4,
    feas_tol: float = 1e-9,
    dual_tol: float = 1e-9,
) -> Array | None:
    """Return the exact minimiser (n,) of `qp` near x, certified by the KKT conditions, or None.

    The constraints within ``guess_tol`` (relative to ``1 + |bound|``) of being tight at x, an
    approximate solution, are taken as the active set; the equality-constrained QP on it is
    solved exactly; then a violated constraint is added, or one with a negative multiplier
    dropped, until the point is primal feasible with non-negative multipliers, which proves it
    optimal (P SPD); at most 2 (m + 1) rounds for m inequalities.  None when that does not
    happen (singular system, no convergence).

    Iterative solvers stop on small residuals, which leaves an error in x of about
    residual / lambda_min(P): with P = J'J + 1e-6 I that reached 1e-2.  This removes it.
    """
    n = qp.n
    out = np.empty(n)
    none = np.empty((0, n)), np.empty(0)
    G, h = none if qp.G is None or qp.h is None else (qp.G, qp.h)
    A, b = none if qp.A is None or qp.b is None else (qp.A, qp.b)
    if kernels.polish_qp(
        out, x, qp.P, qp.q, G, h, A, b, qp.lower(), qp.upper(), guess_tol, feas_tol, dual_tol
    ):
        return out
    # Not certified (P's free block not positive definite, or no round converged): the general
    # numpy rounds, with their LU solve of the whole KKT system, get their chance.
    return polish_rounds(
        x, qp.P, qp.q, (qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub), guess_tol, feas_tol, dual_tol
    )
