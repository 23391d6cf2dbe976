"""The largest task scale inside a joint box, exactly: the linear program of optimal SNS.

`largest_task_scale` solves

    max s  over (qdot, s)  subject to  J qdot = s v,  lower <= qdot <= upper,  0 <= s <= 1

by a two-phase bounded-variable primal simplex (Bland's rule, so it cannot cycle on the
degenerate vertices this problem is full of: every bound of a saturated joint is active
at once). The sizes are those of a control step (m <= 6 task rows, n joints), so the basis
is refactorised every iteration (one m x m LU): no update can drift. `nearest_at_scale`
then returns, of the joint velocities that reach that scale inside the box, the one
nearest a given qdot_0 (a least-distance problem, solved exactly by Lawson and Hanson's
NNLS construction).

Both depend on numpy and scipy's LAPACK and NNLS only; the tests check them against
scipy's HiGHS and against an enumeration of every active set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgetrf, dgetrs
from scipy.optimize import nnls

Array = NDArray[np.float64]

# Reduced costs and pivots below these count as zero (relative to the data's size).
DUAL_TOLERANCE = 1e-11
PIVOT_TOLERANCE = 1e-11
# Phase 1 ends feasible when the artificial variables sum to less than this (relative).
FEASIBILITY_TOLERANCE = 1e-10


@dataclass(frozen=True)
class ScaleSolution:
    """The linear program's answer: qdot (n,) rad/s, s in [0, 1], and the joints (n,) bool
    that every optimal qdot holds at its current bound (nonzero reduced cost)."""

    qdot: Array
    scale: float
    held: NDArray[np.bool_]


class _BoundedSimplex:
    """min c^T y s.t. A y = 0, lo <= y <= hi, from the artificial basis (two phases)."""

    def __init__(self, a: Array, lo: Array, hi: Array) -> None:
        m, k = a.shape
        # A nonbasic variable sits at its finite bound nearest 0, or at 0 if it has none.
        use_lower = np.isfinite(lo) & (~np.isfinite(hi) | (np.abs(lo) <= np.abs(hi)))
        y = np.where(use_lower, lo, np.where(np.isfinite(hi), hi, 0.0))
        residual = -a @ y
        signs = np.where(residual >= 0.0, 1.0, -1.0)
        self.a = np.hstack((a, np.diag(signs)))  # artificial columns last
        self.lo = np.concatenate((lo, np.zeros(m)))
        self.hi = np.concatenate((hi, np.full(m, np.inf)))
        self.y = np.concatenate((y, np.abs(residual)))
        self.basis = list(range(k, k + m))
        self.scale = 1.0 + float(np.abs(a).max(initial=0.0))

    def run(self, cost: Array) -> Array:
        """Pivot to an optimum of `cost` (k + m,) and return the reduced costs (k + m,)."""
        a, lo, hi, y = self.a, self.lo, self.hi, self.y
        basis = np.array(self.basis)
        dual_tol = DUAL_TOLERANCE * (1.0 + np.abs(cost).max()) * self.scale
        pivot_tol = PIVOT_TOLERANCE * self.scale
        limit = 50 * (a.shape[1] + 1) ** 2  # Bland terminates far below this
        for _ in range(limit):
            lu, piv, info = dgetrf(a[:, basis])
            if info != 0:
                raise ArithmeticError("task scale LP: singular basis")
            y[basis] = 0.0
            y[basis] = dgetrs(lu, piv, -(a @ y))[0]
            reduced = cost - a.T @ dgetrs(lu, piv, cost[basis], trans=1)[0]
            reduced[basis] = 0.0
            up = (reduced < -dual_tol) & (y < hi)
            down = (reduced > dual_tol) & (y > lo)
            up[basis] = down[basis] = False
            candidates = np.flatnonzero(up | down)
            if candidates.size == 0:
                self.basis = basis.tolist()
                return reduced
            j = int(candidates[0])  # Bland: the smallest index
            direction = 1.0 if up[j] else -1.0
            rate = dgetrs(lu, piv, a[:, j])[0]  # d y_B / d t = -direction * rate
            rate *= -direction
            lo_b, hi_b, y_b = lo[basis], hi[basis], y[basis]
            falling = (rate < -pivot_tol) & (lo_b > -np.inf)
            rising = (rate > pivot_tol) & (hi_b < np.inf)
            reach = np.full(rate.size, np.inf)
            reach[falling] = (y_b[falling] - lo_b[falling]) / -rate[falling]
            reach[rising] = (hi_b[rising] - y_b[rising]) / rate[rising]
            np.maximum(reach, 0.0, out=reach)
            step = hi[j] - lo[j]  # the entering variable's own bound flip
            nearest = float(reach.min())
            if not min(step, nearest) < np.inf:
                raise ArithmeticError("task scale LP: unbounded ray (numerically singular)")
            if step <= nearest:  # the entering variable reaches its other bound: no pivot
                y[j] = hi[j] if direction > 0 else lo[j]
                continue
            tied = np.flatnonzero(reach == nearest)
            leaving = int(tied[np.argmin(basis[tied])])  # Bland: the smallest index
            var = int(basis[leaving])
            y[j] += direction * nearest
            y[var] = lo[var] if falling[leaving] else hi[var]
            basis[leaving] = j
        raise ArithmeticError("task scale LP: no optimum within the iteration limit")


def largest_task_scale(
    jacobian: Array, v: Array, lower: Array, upper: Array
) -> ScaleSolution | None:
    """Return the LP max s s.t. J qdot = s v, lower <= qdot <= upper, 0 <= s <= 1.

    Args:
        jacobian: J (m, n), the task rows.
        v: the task velocity (m,).
        lower, upper: the joint box (n,) rad/s, lower <= upper (entries may be infinite).

    Returns:
        The optimum (a vertex: `qdot`, `scale`, and `held`, the joints fixed at their bound
        on every optimal qdot), or None if no s in [0, 1] is feasible (only possible when 0
        is outside the box).
    """
    m, n = jacobian.shape
    a = np.hstack((jacobian, -v[:, None]))
    lo = np.concatenate((lower, [0.0]))
    hi = np.concatenate((upper, [1.0]))
    simplex = _BoundedSimplex(a, lo, hi)
    phase1 = np.concatenate((np.zeros(n + 1), np.ones(m)))
    simplex.run(phase1)
    size = 1.0 + np.abs(a).max() * (1.0 + np.abs(np.where(np.isfinite(lo), lo, 0.0)).max()
                                    + np.abs(np.where(np.isfinite(hi), hi, 0.0)).max())
    if simplex.y[n + 1:].sum() > FEASIBILITY_TOLERANCE * size:
        return None
    simplex.hi[n + 1:] = 0.0  # artificials fixed at 0 from here on
    simplex.y[n + 1:] = 0.0
    phase2 = np.zeros(n + 1 + m)
    phase2[n] = -1.0  # maximise s
    reduced = simplex.run(phase2)
    qdot = np.clip(simplex.y[:n], lower, upper)
    scale = float(min(max(simplex.y[n], 0.0), 1.0)) + 0.0  # + 0.0: never -0.0
    nonbasic = np.ones(n, dtype=bool)
    nonbasic[[b for b in simplex.basis if b < n]] = False
    held = nonbasic & (np.abs(reduced[:n]) > DUAL_TOLERANCE * simplex.scale)
    return ScaleSolution(qdot, scale, held)


def nearest_at_scale(
    jacobian: Array, target: Array, qdot0: Array, lower: Array, upper: Array,
    start: ScaleSolution,
) -> Array | None:
    """Return argmin ||qdot - qdot_0|| s.t. J qdot = target, lower <= qdot <= upper.

    `start` is the LP's optimum for target = start.scale v: a feasible point, and its `held`
    joints are at their bound on every feasible qdot (complementary slackness), so they are
    fixed and the rest is a least-distance problem in the null space N of the free columns:
    qdot_free = p + N w, with p the point of {J_free x = r} nearest qdot_0, and w the
    shortest vector with lower - p <= N w <= upper - p (Lawson and Hanson's LDP, by NNLS).

    Args:
        jacobian: J (m, n).
        target: J qdot's value (m,), start.scale times the task velocity.
        qdot0: the velocity to be near (n,) rad/s.
        lower, upper: the box (n,) rad/s.
        start: the LP's solution at that scale.

    Returns:
        qdot (n,) rad/s, or None if the least-distance problem reads as infeasible (only by
        rounding, since `start` is feasible; the caller then keeps `start.qdot`).
    """
    free = ~start.held
    qdot = start.qdot.copy()
    if not free.any():
        return qdot
    rest = target - jacobian[:, start.held] @ qdot[start.held]
    block = jacobian[:, free]
    u, singular, vt = np.linalg.svd(block, full_matrices=True)
    rank = int(np.sum(singular > 1e-12 * max(block.shape) * (singular[0] if singular.size
                                                               else 0.0)))
    pinv = (vt[:rank].T / singular[:rank]) @ u[:, :rank].T
    near = qdot0[free] + pinv @ (rest - block @ qdot0[free])
    null = vt[rank:].T  # orthonormal, (k, k - rank)
    lo, hi = lower[free], upper[free]
    rows, bounds = [], []
    finite = np.isfinite(lo)
    if finite.any():
        rows.append(null[finite])
        bounds.append(lo[finite] - near[finite])
    finite = np.isfinite(hi)
    if finite.any():
        rows.append(-null[finite])
        bounds.append(near[finite] - hi[finite])
    if null.shape[1] == 0 or not rows:
        qdot[free] = near
        return qdot
    g, h = np.vstack(rows), np.concatenate(bounds)
    if np.all(h <= 0.0):  # p itself is inside the box
        qdot[free] = near
        return qdot
    # LDP min ||w|| s.t. G w >= h: NNLS on [G^T; h^T] u ~ e_last, then w = -r[:-1] / r[-1].
    e = np.vstack((g.T, h[None, :]))
    f = np.zeros(e.shape[0])
    f[-1] = 1.0
    multipliers, _ = nnls(e, f, maxiter=50 * e.shape[1])
    residual = e @ multipliers - f
    if residual[-1] >= -1e-12:
        return None
    qdot[free] = near + null @ (-residual[:-1] / residual[-1])
    return qdot
