"""Exact box QPs whose Hessian is a positive diagonal plus a few weighted rows, in O(n m^2).

    min  1/2 ||x - u||_D^2 + 1/2 sum_i w_i (J_i x - v_i)^2   s.t.  lb <= x <= ub,  G x <= h

with D = diag(d) > 0, J (m, n), w > 0 (m,) and m << n.  Up to a constant this is the QP
1/2 x'(D + J'WJ)x + c'x with c = -D u - J'Wv.  With the joints of a set A fixed at bounds
(x_A = z_A), the others F satisfy the normal equations (D_F + J_F'WJ_F) x_F = D_F u_F +
J_F'W(v - J_A z_A), whose solution by the Woodbury identity is

    x_F = u_F + E_F^-1 J_F' (s W^-1 + J_F E_F^-1 J_F')^-1 (v - J_A z_A - J_F u_F)

(d = s e, s = max d: the m x m matrix stays of order |J|^2 whatever the scale of d).  That
point is the QP's solution exactly when the KKT conditions hold: the free joints inside the
box, the rows G x <= h satisfied (they are then inactive: the point solves the QP without
them and is feasible for it), and every fixed joint's gradient g = D (x - u) + J'W(Jx - v)
pushing into its bound (g_i <= 0 at an upper bound, >= 0 at a lower one).  `LowRankBoxQP`
tries A = {} first (the unconstrained minimiser, one m x m solve), then the active set of the
previous step, and a few rounds of fixing the joints that leave the box and freeing those
whose gradient pulls them off their bound; it returns None when none of these is certified, and
the caller solves the QP as a dense one.  Each round costs O(n m + m^3); the dense QP costs
O(n^3).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dposv

from clikqp import kernels
from clikqp.qp.problem import Array

# Fixing and freeing rounds after the unconstrained minimiser and the previous active set.
MAX_ROUNDS = 4
# Without active sets, the steps that skip the low-rank path after it declined (bounds bind:
# the solver answers them; then the free minimiser is tried again).
RETRY_AFTER = 8
# A fixed joint's gradient may point off its bound by this, relative to the gradient's scale,
# and still count as pushing into it (rounding of an exactly degenerate multiplier).
MULTIPLIER_TOLERANCE = 1e-12

_maximum = np.maximum.reduce  # d.max() without its Python wrapper


class LowRankBoxQP:
    """Solves the QP of the module docstring exactly when it can certify it; keeps the last
    certified active set (a boolean mask of joints at a bound) as the next call's first guess."""

    def __init__(self, active_set: bool = True) -> None:
        # Without `active_set`, only the free minimiser is tried (its rounds cost more than a
        # dense solve on small problems).
        self.active_set = active_set
        self.active: np.ndarray | None = None  # joints fixed at a bound by the last solution
        self.upper: np.ndarray | None = None  # which of them at their upper bound
        self.rounds = 0  # the active sets tried by the last call (1: the free minimiser)
        # How the last call ended: "free" (the unconstrained minimiser), "active set" (a
        # certified set of joints at bounds) or None (nothing certified: the caller solves).
        self.path: str | None = None
        self._unbounded = (np.empty(0), np.empty(0))
        self._skip = 0

    def reset(self) -> None:
        """Forget the previous active set."""
        self.active = self.upper = None
        self._skip = 0

    def worth_trying(self) -> bool:
        """Return False on the RETRY_AFTER steps after a decline without active sets (where
        the bounds bind, a dense solve alone costs less), True otherwise."""
        if self._skip:
            self._skip -= 1
            self.path = None
            return False
        return True

    def remember(self, x: Array, lb: Array | None, ub: Array | None) -> None:
        """Take the joints of x (n,) at one of its bounds as the next call's first guess."""
        if lb is None or ub is None or not self.active_set:
            self.active = None
            return
        # The solvers keep an active bound to their primal tolerance (daqp: 1e-9).
        tolerance = 1e-9 * (1.0 + np.abs(x))
        at_upper = np.abs(x - ub) <= tolerance
        at_bound = at_upper | (np.abs(x - lb) <= tolerance)
        self.active, self.upper = (at_bound, at_upper) if at_bound.any() else (None, None)

    def solve(
        self, d: Array, u: Array, J: Array, w: Array, v: Array,
        lb: Array | None = None, ub: Array | None = None,
        G: Array | None = None, h: Array | None = None,
    ) -> Array | None:
        """Return the QP's minimiser x (n,), or None if no tried active set is certified.

        d (n,) > 0, u (n,), J (m, n), w (m,) > 0, v (m,); lb, ub (n,) both or neither;
        G (r, n), h (r,) optional rows. A row of weight inf is an equality J_i x = v_i (the
        m x m matrix then needs those rows independent); with one, only the free minimiser is
        tried.
        """
        self.rounds, self.path = 1, None
        n = d.shape[0]
        if self._unbounded[0].shape[0] != n:
            self._unbounded = (np.full(n, -np.inf), np.full(n, np.inf))
        scale = float(_maximum(d))
        e = d / scale
        inverse_weights = scale / w
        x = np.empty(n)
        if lb is None or ub is None:
            status = kernels.low_rank_minimiser(x, e, u, J, inverse_weights, v,
                                                *self._unbounded)
        else:
            status = kernels.low_rank_minimiser(x, e, u, J, inverse_weights, v, lb, ub)
        if status < 0:
            return None
        if status == 1:
            self.active = None
            if not _rows_hold(x, G, h):
                return None
            self.path = "free"
            return x
        if not self.active_set:
            self._skip = RETRY_AFTER
            return None
        if not np.isfinite(w).all():  # equality rows (w = inf): the free minimiser only
            return None
        assert lb is not None and ub is not None
        previous, upper = self.active, self.upper
        if previous is not None and upper is not None and previous.shape == x.shape:
            fixed = previous
        else:
            fixed, upper = (x < lb) | (x > ub), x > ub
        for _ in range(MAX_ROUNDS + 1):
            self.rounds += 1
            y = _fixed_minimiser(fixed, upper, e, u, J, inverse_weights, v, lb, ub)
            if y is None:
                return None
            outside, pulled = _kkt_violations(y, fixed, d, u, J, w, v, lb, ub)
            if not (outside.any() or pulled.any()):
                if not _rows_hold(y, G, h):
                    return None
                self.active, self.upper, self.path = fixed, upper, "active set"
                return y
            # Fix the joints that left the box at the bound they crossed, free the pulled ones.
            upper = np.where(outside, y > ub, upper)
            fixed = (fixed & ~pulled) | outside
            if not fixed.any():  # every joint free: the free minimiser, already outside
                return None
        return None


def _fixed_minimiser(
    fixed: np.ndarray, upper: np.ndarray, e: Array, u: Array, J: Array,
    inverse_weights: Array, v: Array, lb: Array, ub: Array,
) -> Array | None:
    """Return the minimiser (n,) with the fixed joints at their upper bound where `upper`,
    else at their lower one (None: the free joints' normal equations are not positive
    definite)."""
    free = ~fixed
    count = int(np.count_nonzero(free))
    y = np.where(upper, ub, lb)
    if count == 0:  # every joint at a bound: a corner of the box, for the KKT test to judge
        return y
    e_free, u_free, J_free = e[free], u[free], J[:, free]
    rhs = v - J[:, fixed] @ y[fixed]
    free_x = np.empty(count)
    # Few free joints: their own k x k normal equations, which stay as well conditioned as the
    # dense QP's where the m x m matrix of the Woodbury form is nearly singular (k < m rows
    # met through a tiny diagonal); it also serves when the kernel refuses that matrix.
    if count <= 2 * J.shape[0] or kernels.low_rank_minimiser(
        free_x, e_free, u_free, J_free, inverse_weights, rhs, lb[free], ub[free]
    ) < 0:
        solved = _normal_equations(e_free, u_free, J_free, inverse_weights, rhs)
        if solved is None:
            return None
        free_x = solved
    y[free] = free_x
    return y


def _normal_equations(
    e: Array, u: Array, J: Array, inverse_weights: Array, v: Array
) -> Array | None:
    """Return the minimiser (k,) of 1/2 ||x - u||_E^2 + 1/2 ||J x - v||_W^2 (W^-1 =
    diag(inverse_weights) > 0) from its k x k normal equations, None if they fail."""
    weighted = J.T / inverse_weights  # J' W (k, m)
    matrix = weighted @ J
    matrix.flat[:: matrix.shape[0] + 1] += e
    _, x, info = dposv(matrix, e * u + weighted @ v, lower=1)
    return x if info == 0 and np.isfinite(x).all() else None


def _kkt_violations(
    x: Array, fixed: np.ndarray, d: Array, u: Array, J: Array, w: Array, v: Array,
    lb: Array, ub: Array,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the masks (n,) of the joints outside the box and of the fixed joints whose
    gradient pulls them off their bound; both empty: x (fixed joints at a bound, the others
    stationary) is the box QP's minimiser.

    A joint with lb = ub takes a multiplier of either sign; lb > ub leaves it outside.
    """
    outside = (x < lb) | (x > ub)
    gradient = d * (x - u) + J.T @ (w * (J @ x - v))
    tolerance = MULTIPLIER_TOLERANCE * max(1.0, float(np.abs(gradient).max()))
    movable = fixed & (lb < ub)
    at_upper = movable & (x == ub)
    pulled = (at_upper & (gradient > tolerance)) | (movable & ~at_upper & (gradient < -tolerance))
    return outside, pulled


def _rows_hold(x: Array, G: Array | None, h: Array | None) -> bool:
    """Return True if x satisfies G x <= h (or there are no rows)."""
    return G is None or h is None or bool(np.all(G @ x <= h))
