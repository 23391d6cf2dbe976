"""Viable joint-acceleration bounds for one step of a zero-order hold (discrete time).

The acceleration level holds qddot = a constant over each step of dt s (a zero-order
hold), which the state follows exactly:

    q1 = q + dt v + dt^2 a / 2,        v1 = v + dt a.

Per joint, the box [a_min, a_max] holds every a that satisfies

    (a) |a| <= A                               the acceleration limit,
    (b) lower <= q1 <= upper                   the position after the step,
    (c) |v1| <= vmax                           the velocity after the step,
    (d) from (q1, v1) the joint can stop inside its position limits with |a| <= A.

Stopping, in discrete time, is the hardest deceleration that does not reverse the joint:
a_j = max(-A, -v_j / dt) for v_j > 0, i.e. J = ceil(n) - 1 whole steps at -A (n = v1 / (A
dt), the stop time in steps) and one last partial step that lands at v = 0. The positions
rise monotonically to the rest position

    S = q1 + dt v1 (J + 1/2) - A dt^2 J (J + 1) / 2,

which lies beyond the continuous-time stop q1 + v1^2 / (2A) by A dt^2 s (1 - s) / 2 <= A dt^2
/ 8 (s = n - J, the last step's share). S - q1 is convex and piecewise linear in v1, the
largest of its pieces (one per J), so S <= upper is a family of linear bounds on a; with q1
and v1 substituted and m = J + 1 = 1, 2, ...:

    a <= h(m) = (d - v dt / 2) / (m dt^2) - v / dt + A (m - 1) / 2,      d = upper - q.

h is convex in m with its real minimum at m* = sqrt(2 (d - v dt / 2) / A) / dt, so the
integers around m* (at least 1) give the exact bound in closed form, no search. (b) adds
a <= 2 (d - v dt) / dt^2, tighter than h only when d < v dt / 2. The lower limit is the
mirror image (q -> -q). With A = inf a stop takes one step (a = -v1 / dt, moving v1 dt / 2),
so only m = 1 remains; an infinite position limit gives no bound on its side and vmax = inf
drops (c); no NaN arises.

Why this stop. The set V of states with q within the limits, |v| <= vmax and S within the
limits is invariant: from a state in V the stop's own next step lies in the box (its
successor is the next state of the same stop: same S, smaller |v|), and every a in the box
leads to a state in V by construction. A run that starts in V and takes any acceleration of
its boxes thus never leaves the limits and never meets an empty box, without corner cases.
(Braking at -A through the last step would reverse the joint: that would need vmax >= A dt
and room behind the stop.) The price is at most A dt^2 / 8 of range at a limit (1.25e-6 rad
at A = 10 rad/s^2, dt = 1 ms). The path between samples stays inside too: it turns within a
step only when |a| dt > v, and then n < 1 and S = q + v dt / 2 lies beyond the turn.

From a state outside V the box may be empty (a_min > a_max). Such a joint gets one value,
both bounds equal: if (a) and (c) alone conflict (|v| > vmax + A dt), the hardest braking of
its speed, -A sign(v); otherwise, of the two position sides, the one whose bound leaves less
room in the box [lo, hi] of (a) and (c), and that side's bound clipped into [lo, hi]: braking
as hard as the limits allow, or as hard as the violated side needs. `ViableBounds.write`
returns the mask of these joints; a gap within the rounding of the bounds (GAP_TOLERANCE
relative to A + |v| / dt + 1 rad/s^2) is resolved the same way but not reported.

The arithmetic of a step is one compiled kernel, `kernels.viable_bounds`, whose numpy
definition is `kernels.reference.viable_bounds`; `ViableBounds` holds its table of the
constants of the limits and dt, recomputed only when dt changes.

Sources (facts, not code): A. Del Prete, "Joint position and velocity bounds in discrete-time
acceleration/torque control of robot manipulators", IEEE RA-L 3(1), 2018, and its
implementation in stack-of-tasks/tsid, src/tasks/task-joint-posVelAcc-bounds.cpp: the same
zero-order-hold model (its eq. 1), the position bound 2 (upper - q - dt v) / dt^2, the velocity
bound (vmax - v) / dt, and viability as the continuous-time braking condition on the next
state, v1 <= sqrt(2 A (upper - q1)), solved as a quadratic in a; tsid takes the tightest of
its four boxes and evaluates them with twice the control step. Here (d) is the discrete stop
above instead: linear pieces in place of the quadratic, at most A dt^2 / 8 more conservative
in position, and invariant under the zero-order hold with no margin on the step.
"""

from __future__ import annotations

import math

import numpy as np

from clikqp import kernels
from clikqp.errors import ModelInputError
from clikqp.kernels import reference
from clikqp.models.base import unbounded_as_inf

# A box emptier than this, relative to A + |v| / dt + 1 rad/s^2, is rounding, not a state
# outside V (the bounds are differences of terms of that size).
GAP_TOLERANCE = reference.VIABLE_GAP_TOLERANCE


def _limit_vector(value: object, what: str, n: int | None) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be numbers (one per joint), got {value!r}") from exc
    if array.ndim != 1 or array.size == 0 or (n is not None and array.size != n):
        shape = f"({n},)" if n is not None else "(n,)"
        raise ModelInputError(f"{what} must have shape {shape}, got shape {array.shape}")
    if np.isnan(array).any():
        raise ModelInputError(f"{what} contain NaN: {array.tolist()}")
    return unbounded_as_inf(array)  # +-1.8e308 (Pinocchio's unlimited joints): no limit


class ViableBounds:
    """The viable acceleration box of each joint (module docstring), with its step constants.

    An infinite entry means no limit (lower -inf, upper +inf, the others +inf).

    Args:
        lower: joint lower limits (nv,) rad.
        upper: joint upper limits (nv,) rad.
        velocity_limit: joint velocity limits (nv,) rad/s.
        acceleration_limit: joint acceleration limits (nv,) rad/s^2.
    """

    def __init__(
        self,
        lower: object,
        upper: object,
        velocity_limit: object,
        acceleration_limit: object,
    ) -> None:
        lower = _limit_vector(lower, "lower limits", None)
        n = lower.size
        upper = _limit_vector(upper, "upper limits", n)
        velocity = _limit_vector(velocity_limit, "velocity limits", n)
        acceleration = _limit_vector(acceleration_limit, "acceleration limits", n)
        if np.any(lower >= upper) or np.any(lower == np.inf) or np.any(upper == -np.inf):
            bad = np.flatnonzero(~(lower < upper)).tolist()
            raise ModelInputError(f"lower limits must be below upper limits (joints {bad})")
        if np.any(velocity <= 0.0) or np.any(acceleration <= 0.0):
            raise ModelInputError(
                "velocity and acceleration limits must be > 0 (inf: none), got "
                f"{velocity.tolist()} and {acceleration.tolist()}"
            )
        self.lower, self.upper = lower, upper
        self.velocity_limit, self.acceleration_limit = velocity, acceleration
        self.size = n
        # Row 0 is the upper side, row 1 the lower side seen as an upper one (q -> -q).
        limits = np.vstack((upper, -lower))
        finite = np.isfinite(limits)
        self._limits = np.where(finite, limits, 0.0)  # finite stand-ins; the open rows win
        # The kernel's constants (kernels.reference.viable_bounds); the rows that do not
        # depend on dt are set here, the others by _set_step.
        table = np.empty((reference.VIABLE_TABLE_ROWS, n))
        finite_a = np.isfinite(acceleration)
        table[reference.VIABLE_OPEN_UPPER : reference.VIABLE_OPEN_LOWER + 1] = np.where(
            finite, -np.inf, np.inf
        )  # max() with it sets inf where the side has no limit
        table[reference.VIABLE_TWO_OVER_A] = 2.0 / acceleration  # 0 where A = inf
        table[reference.VIABLE_HALF_A] = 0.5 * np.where(finite_a, acceleration, 0.0)
        table[reference.VIABLE_NEXT_COUNT] = np.where(finite_a, 1.0, 0.0)  # m* + 1 only if A < inf
        table[reference.VIABLE_A] = acceleration
        self._table = table
        self._dt = math.nan  # the step the table was computed for
        self._empty = np.zeros(n)  # the kernel's flags, 1.0 for a reported joint
        self._flags = np.zeros(n, dtype=bool)
        self._mask = self._flags.view()  # what write returns: read-only, updated in place
        self._mask.flags.writeable = False
        self._reported = False  # whether _flags holds a True

    @property
    def reported(self) -> bool:
        """Return True if the last `write` found a joint whose box was empty."""
        return self._reported

    def _set_step(self, dt: float) -> None:
        """Compute the table rows of a step of dt s (once per step length)."""
        if not 0.0 < dt < math.inf:
            raise ModelInputError(f"dt must be a positive finite number of seconds, got {dt}")
        table = self._table
        np.multiply(self._limits, 1.0 / (dt * dt), out=table[: reference.VIABLE_OPEN_UPPER])
        np.multiply(self.velocity_limit, 1.0 / dt, out=table[reference.VIABLE_VMAX_DT])
        self._dt = dt

    def write(self, q: np.ndarray, qdot: np.ndarray, dt: float, out: np.ndarray) -> np.ndarray:
        """Write out (2, nv) = [a_min; a_max] rad/s^2 at joint positions q (nv,) rad and
        velocities qdot (nv,) rad/s for a step of dt s; return the mask (nv,) of joints whose
        box was empty (state not viable), both bounds then equal (module docstring).

        The mask is a read-only view of this object's buffer, valid until the next call; q,
        qdot and out are float64 arrays (kernels.viable_bounds checks them).
        """
        if dt != self._dt:
            self._set_step(dt)
        reported = kernels.viable_bounds(out, self._empty, q, qdot, self._table, dt)
        if reported or self._reported:  # else the flags are all False already
            np.not_equal(self._empty, 0.0, out=self._flags)
            self._reported = reported > 0
        return self._mask

    def stop_positions(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Return the rest positions S (nv,) rad of the discrete stop from (q, qdot) (new array)."""
        speed = np.abs(np.asarray(qdot, dtype=float))
        a = self.acceleration_limit
        steps = speed / (a * dt)  # the stop time in steps; 0 where A = inf
        whole = np.maximum(np.ceil(steps) - 1.0, 0.0)  # J whole steps at -A, then one partial
        braking = np.where(np.isfinite(a), a, 0.0) * dt * dt * whole * (whole + 1.0) / 2.0
        travel = dt * speed * (whole + 0.5) - braking
        return np.asarray(q, dtype=float) + np.sign(qdot) * travel

    def viable(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Return the mask (nv,) of joints whose state (q rad, qdot rad/s) lies in V: within
        the position and velocity limits and able to stop inside the position limits."""
        stop = self.stop_positions(q, qdot, dt)
        q = np.asarray(q, dtype=float)
        inside = (self.lower <= q) & (q <= self.upper)
        return inside & (np.abs(qdot) <= self.velocity_limit) & (self.lower <= stop) & (
            stop <= self.upper
        )


def viable_acceleration_bounds(
    q: np.ndarray,
    qdot: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    velocity_limit: np.ndarray,
    acceleration_limit: np.ndarray,
    dt: float,
    out: np.ndarray,
) -> np.ndarray:
    """Write out (2, nv) = [a_min; a_max] rad/s^2, the viable acceleration box of each joint
    at q (nv,) rad, qdot (nv,) rad/s over dt s; return the mask (nv,) of joints whose box
    was empty (module docstring: then both bounds are that joint's braking value).

    One-off form of `ViableBounds(lower, upper, velocity_limit, acceleration_limit).write`,
    which a control loop should build once (it holds the scratch arrays).

    Args:
        q: joint positions (nv,) rad.
        qdot: joint velocities (nv,) rad/s.
        lower: joint lower limits (nv,) rad.
        upper: joint upper limits (nv,) rad.
        velocity_limit: joint velocity limits (nv,) rad/s.
        acceleration_limit: joint acceleration limits (nv,) rad/s^2.
        dt: the step (s, > 0).
        out: the (2, nv) array written.

    Returns:
        The mask (nv,) of the joints whose box was empty.
    """
    bounds = ViableBounds(lower, upper, velocity_limit, acceleration_limit)
    q = _limit_vector(q, "q", bounds.size)
    qdot = _limit_vector(qdot, "qdot", bounds.size)
    if not (np.isfinite(q).all() and np.isfinite(qdot).all()):
        raise ModelInputError(f"q and qdot must be finite, got {q.tolist()}, {qdot.tolist()}")
    if not (isinstance(out, np.ndarray) and out.shape == (2, bounds.size)):
        raise ModelInputError(f"out must be an array of shape (2, {bounds.size})")
    return bounds.write(q, qdot, dt, out).copy()
