"""Saturation in the Null Space (SNS) at the velocity level, with task scaling.

Flacco, De Luca and Khatib (ICRA 2012; IEEE T-RO 2015). Each step starts from the
projected-gradient step qdot = qdot_0 + J# (v - J qdot_0), qdot_0 the objectives' descent
velocity (the null-space velocity), and returns it when it lies in the box (the intersection
of the position and velocity limits' bounds, `Constraints.box`, as in the QPs). Otherwise
one of two variants, chosen by `variant` (scenario files: `sns_variant`):

**basic** (the default): the algorithm of sns_ik's `SnsVelIkBase::solve`, started from
qdot_0 rather than 0, with a per-joint scale interval of both ends where sns_ik's rule keeps
the bound ahead only. With W the free joints and qdot_N (qdot_0 on free joints,
the bound on saturated ones), while some joint leaves its box:

1. write qdot(s) = s a + b with a = (J W)# v, b = qdot_N - (J W)# J qdot_N; for each free
   joint, the interval [low_i, high_i] of s for which it is inside its box (both ends: a
   joint whose b lies outside its box can still enter it for s in an interval away from 0);
   the set's scale is the largest s in [0, 1] inside every interval, if there is one;
2. remember the saturation set with the largest such scale found so far (the best scale);
3. saturate the most critical joint (of those outside their box at s = 1, the one whose
   interval ends first): W_jj = 0 and qdot_N,j = the bound it crosses; re-solve;
4. when J W loses rank (no joints left to meet the whole task), go back to the best set and
   scale the task by its s: J qdot = s v, the task direction kept.

What it guarantees: qdot inside the box, J qdot = s v, and s no larger than the largest
feasible scale s* (the linear program max s s.t. J qdot = s v, lower <= qdot <= upper,
0 <= s <= 1). It is a greedy order, not an optimiser: on 1008 random problems (2x2 to 6x7,
boxes of +-0.2 to 1.5 rad/s, `tests/resolvers/test_sns_optimum.py`) it reaches s* on 464 of
476 with qdot_0 = 0 (97.5 %; 348 of the 360 that saturate, 96.7 %) and on 485 of 532 with a
random qdot_0 (91.2 %; 426 of 473, 90.1 %), at most 0.66 below it; on the paper's arms'
saturated states (`tests/resolvers/test_sns.py`) on 273 and 228 of 300, at most 0.0021 and
0.0077 below. Where the task is met (s = 1), qdot is never nearer qdot_0 than the exact
projection of qdot_0 onto {J qdot = v, box} and equals it when the greedy order finds its
active set (100 of 119 and 68 of 104 random states of the paper's arms; every bound-active
step of case A, to 1e-12). If qdot_0 itself cannot be kept in the box at any scale (no
saturation set has a scale), the step is solved again with qdot_0 = 0 and a
"null_space_dropped" event is recorded.

**optimal** (the linear program above, then the null-space velocity at its optimum):

1. s* = max s s.t. J qdot = s v, lower <= qdot <= upper, 0 <= s <= 1, solved exactly by a
   bounded-variable simplex (`clikqp.resolvers.task_scale`);
2. qdot = argmin ||qdot - qdot_0|| s.t. J qdot = s* v, lower <= qdot <= upper: of the joint
   velocities that reach the largest scale, the one nearest qdot_0 (the joints that every
   optimum holds at a bound, by the LP's reduced costs, are fixed; the rest is a
   least-distance problem solved by NNLS). Where the task can be met this is the exact
   projection of qdot_0 that basic SNS approximates; where it cannot, qdot_0 moves only
   what the optimal face leaves free (for a generic J nothing: at s* < 1 the optimum is a
   vertex with m - 1 joints off their bounds).

It equals s* (scipy's HiGHS) to 1e-9 on all 1008 random problems and the paper arms'
states, and its qdot equals the nearest point found by trying every active set (n <= 4).
qdot_0 is never dropped. It costs the same as basic where nothing saturates and 1.8 to 3.2
times basic on the bound-active steps of the paper's cases (the simplex refactorises its
basis at every pivot; measured on a shared machine). On the issue's example
(J = [[0.6, -0.7, 0.2], [0.9, 0.8, 2.0]], v = [1.1, -2.0], box -1..1) both variants give
s = 71/73 = 0.9726 at qdot = [0.9498, -1, -1].

Both variants: a task Jacobian that has lost rank (relative singular value below
`rank_tolerance`) raises NonFiniteError; if no s in [0, 1] fits the box at all (possible only
when 0 is outside it), the step is the box point nearest 0 with s = 0. The returned qdot is
clipped to the box, which only removes rounding (below 1e-9 rad/s).

Events: one {"time", "kind": "task_scaled", "scale", "steps"} per run of consecutive scaled
steps, "time" its first step, "scale" the run's smallest s, "steps" its length.
`min_task_scale` (metrics) is the smallest over a run. Limits must be boxes: rows (collision)
are refused by name. Tasks of weight 0 are left out; with no task the step is qdot_0 clipped
to the box.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.base import Limit
from clikqp.resolvers.base import (
    Constraints,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_stack,
    check_stack_items,
    refuse_regularisers,
)
from clikqp.resolvers.stacked import StackedTask, refuse_row_limits
from clikqp.resolvers.task_scale import largest_task_scale, nearest_at_scale
from clikqp.tasks.base import Task

# A box is met when every joint is within this of its bounds (rad/s); the final clip removes it.
BOUND_TOLERANCE = 1e-10
# Below this scale a step counts as unscaled (s = 1 up to rounding).
SCALED_BELOW = 1.0 - 1e-12
# A saturation set's scale interval counts as non-empty up to this rounding.
SCALE_TOLERANCE = 1e-12
# The optimal variant's projection must meet J qdot = s v to this (relative to |v|).
TASK_TOLERANCE = 1e-10
VARIANTS = ("basic", "optimal")


def _inside(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Return True if qdot is inside the box up to `BOUND_TOLERANCE`."""
    return bool(np.all((qdot >= lower - BOUND_TOLERANCE) & (qdot <= upper + BOUND_TOLERANCE)))


def scale_intervals(
    a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return per joint the interval [low, high] of the s with lower <= s a + b <= upper.

    Both ends count: a joint whose b lies outside its box enters it for s in an interval away
    from 0 (low > 0).

    Args:
        a: the joints' velocity per unit task scale (k,) rad/s.
        b: their velocity at s = 0 (k,) rad/s.
        lower, upper: their box (k,) rad/s (entries may be infinite).

    Returns:
        (low, high), each (k,): the interval's ends (low > high: never inside). A joint with
        a = 0 gets (-inf, inf) if b is in its box (to `BOUND_TOLERANCE`), else (inf, -inf).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        to_lower = (lower - b) / a
        to_upper = (upper - b) / a
    low = np.where(a > 0.0, to_lower, to_upper)
    high = np.where(a > 0.0, to_upper, to_lower)
    still = a == 0.0
    if still.any():
        inside = (b >= lower - BOUND_TOLERANCE) & (b <= upper + BOUND_TOLERANCE)
        low = np.where(still, np.where(inside, -np.inf, np.inf), low)
        high = np.where(still, np.where(inside, np.inf, -np.inf), high)
    return low, high


class SaturationInNullSpace(Resolver):
    """SNS: saturate the most critical joint, re-solve with the others, scale the task if needed.

    Args:
        tasks: the tasks, stacked into one set of rows J qdot = v (weights scale rows).
        objectives: the objective terms whose descent velocity is qdot_0.
        limits: joint boxes only (position, velocity, acceleration); rows are refused.
        relax_bounds: widen an empty box rather than raise (see `Constraints`).
        rank_tolerance: the smallest singular value of J W, relative to J's largest, at
            which the remaining joints still count as able to meet the task.
        variant: "basic" (the greedy SNS with best-scale memory) or "optimal" (the largest
            feasible scale, by a linear program, and the nearest qdot to qdot_0 at it); see
            the module docstring for what each guarantees.
    """

    name = "sns"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        limits: Sequence[Limit] = (),
        relax_bounds: bool = False,
        rank_tolerance: float = 1e-9,
        variant: str = "basic",
    ) -> None:
        if isinstance(rank_tolerance, bool) or not isinstance(
            rank_tolerance, int | float | np.floating
        ) or not (0.0 < rank_tolerance < 1.0):
            raise ModelInputError(
                f"sns: rank_tolerance must be a number in (0, 1), got {rank_tolerance!r}"
            )
        if not isinstance(variant, str) or variant not in VARIANTS:
            raise ModelInputError(
                f"sns: variant must be one of {list(VARIANTS)}, got {variant!r}"
            )
        check_stack_items(self.name, tasks, objectives, limits)
        refuse_regularisers(self.name, tasks)
        refuse_row_limits(self.name, limits)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.limits = tuple(limits)
        self.relax_bounds = bool(relax_bounds)
        self.rank_tolerance = float(rank_tolerance)
        self.variant = variant
        self.events: list[dict] = []
        self.last_scale = 1.0
        self._open: dict | None = None  # the event of the current run of scaled steps
        self._largest_singular = 0.0
        self._stack = StackedTask(self.tasks)
        self._n = -1
        self._dt = np.nan

    def _allocate(self, config: Configuration) -> None:
        check_stack(self.name, config, self.tasks, self.objectives, self.limits)
        n = self._n = config.nv
        self._bounds = Constraints(self.limits, n, self.relax_bounds, self.events)
        self._objective = ObjectiveCost(self.objectives, n, scale=1.0, diagonal=1.0)
        self._qdot0 = np.empty(n)
        self._no_box = (np.full(n, -np.inf), np.full(n, np.inf))

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the SNS joint velocity qdot (nv,) rad/s within the limits' box."""
        if config.nv != self._n:
            self._allocate(config)
        if dt != self._dt:
            self._dt = check_dt(dt)
        self._objective.write_minimiser(config, dt, self._qdot0)
        lower, upper = self._bounds.box(config, dt, t)
        if lower is None or upper is None:
            lower, upper = self._no_box
        elif not self.relax_bounds:
            self._bounds.explain(config)  # lower > upper: q outside its limits
        rows = self._stack.compute(config)
        if rows is None:
            self._record(1.0, t)
            return np.clip(self._qdot0, lower, upper)
        qdot, scale, dropped = self.solve(rows[0], rows[1], self._qdot0, lower, upper)
        if dropped:
            self.events.append({"time": t, "kind": "null_space_dropped"})
        self._record(scale, t)
        return qdot

    def solve(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray,
        lower: np.ndarray, upper: np.ndarray,
    ) -> tuple[np.ndarray, float, bool]:
        """Return one step of the chosen variant.

        Args:
            jacobian: J (m, n), the stacked task rows.
            v: the task velocity (m,).
            qdot0: the null-space velocity qdot_0 (n,) rad/s.
            lower, upper: the joint box (n,) rad/s.

        Returns:
            (qdot (n,) rad/s inside the box, the task scale s in [0, 1] with J qdot = s v,
            whether qdot_0 was dropped). If no s in [0, 1] is feasible at all (0 outside
            the box), qdot is the box point nearest 0 and s = 0 (then J qdot != 0).
        """
        qdot = self._projected_step(jacobian, v, qdot0)
        if qdot is not None and _inside(qdot, lower, upper):
            np.clip(qdot, lower, upper, out=qdot)
            return qdot, 1.0, False
        if self.variant == "optimal":
            return self._optimal(jacobian, v, qdot0, lower, upper)
        qdot, scale, feasible = self._saturate(jacobian, v, qdot0, lower, upper)
        dropped = not feasible
        if dropped:
            qdot, scale, feasible = self._saturate(jacobian, v, np.zeros_like(qdot0), lower,
                                                   upper)
            if not feasible:
                qdot, scale = np.zeros_like(qdot0), 0.0
        np.clip(qdot, lower, upper, out=qdot)
        return qdot, scale, dropped

    def _optimal(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray,
        lower: np.ndarray, upper: np.ndarray,
    ) -> tuple[np.ndarray, float, bool]:
        """Return (qdot, s, False): the LP's largest scale s and the qdot nearest qdot_0 at it."""
        self._require_rank(jacobian)
        solution = largest_task_scale(jacobian, v, lower, upper)
        if solution is None:
            return np.clip(np.zeros_like(qdot0), lower, upper), 0.0, False
        target = solution.scale * v
        qdot = nearest_at_scale(jacobian, target, qdot0, lower, upper, solution)
        if qdot is None or not _inside(qdot, lower, upper) or np.abs(
            jacobian @ qdot - target
        ).max() > TASK_TOLERANCE * (1.0 + np.abs(v).max()):
            qdot = solution.qdot.copy()  # rounding defeated the projection: the LP's vertex
        np.clip(qdot, lower, upper, out=qdot)
        return qdot, solution.scale, False

    def _require_rank(self, jacobian: np.ndarray) -> None:
        """Raise NonFiniteError if J (all joints free) has lost rank."""
        _, rank_ok = self._pinv(jacobian, 0.0)
        if not rank_ok:
            raise NonFiniteError(
                "sns: singular task Jacobian: the task cannot be met by any joint "
                "velocity here (no scale applies); move away from the singularity"
            )

    def _projected_step(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray
    ) -> np.ndarray | None:
        """Return qdot_0 + J# (v - J qdot_0) (n,), the unsaturated step, or None if J J^T is
        singular (the saturation loop then decides, by its rank test). Singular in all but
        name counts: LU may factor a rank-deficient J J^T without a zero pivot, so the step
        must also meet the task."""
        rhs = v - jacobian @ qdot0
        _, _, y, info = dgesv(jacobian @ jacobian.T, rhs)
        if info != 0:
            return None
        qdot = jacobian.T @ y
        qdot += qdot0
        if np.abs(jacobian @ qdot - v).max(initial=0.0) > TASK_TOLERANCE * (
            1.0 + np.abs(v).max(initial=0.0)
        ):
            return None
        return qdot

    def _saturate(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray,
        lower: np.ndarray, upper: np.ndarray,
    ) -> tuple[np.ndarray, float, bool]:
        """Return (qdot, s, whether a feasible set was found) of basic SNS from qdot0."""
        n = jacobian.shape[1]
        free = np.ones(n, dtype=bool)
        nominal = qdot0.copy()  # qdot_N: qdot_0 on free joints, the bound on saturated ones
        best: tuple[np.ndarray, np.ndarray, float] | None = None
        largest = -1.0
        reference = 0.0
        while True:
            pinv, rank_ok = self._pinv(jacobian[:, free], reference)
            if reference == 0.0:
                reference = self._largest_singular
                if not rank_ok:
                    self._require_rank(jacobian)
            if not rank_ok:
                if best is None:  # no saturation set had a feasible scale
                    return nominal, 0.0, False
                free, nominal, scale = best
                pinv, _ = self._pinv(jacobian[:, free], reference)
                qdot = nominal.copy()
                qdot[free] += pinv @ (scale * v - jacobian @ nominal)
                return qdot, scale, True
            a = pinv @ v
            qdot = nominal.copy()
            qdot[free] -= pinv @ (jacobian @ nominal)  # b = qdot(0)
            b_free = qdot[free]
            qdot[free] += a
            if _inside(qdot, lower, upper):
                return qdot, 1.0, True
            low, high = scale_intervals(a, b_free, lower[free], upper[free])
            # The set's scale: the largest s in [0, 1] inside every free joint's interval.
            top = min(float(high.min()), 1.0)
            if max(float(low.max()), 0.0) <= top + SCALE_TOLERANCE and top > largest:
                largest = top
                best = (free.copy(), nominal.copy(), top if top > 0.0 else 0.0)  # not -0.0
            # The most critical joint: of those outside their box at s = 1 (so that it is
            # fixed at the bound it crosses), the one whose interval ends first.
            outside = (qdot[free] < lower[free]) | (qdot[free] > upper[free])
            critical = int(np.argmin(np.where(outside, high, np.inf)))
            joint = int(np.flatnonzero(free)[critical])
            free[joint] = False
            nominal[joint] = min(max(qdot[joint], lower[joint]), upper[joint])

    def _pinv(self, jw: np.ndarray, reference: float) -> tuple[np.ndarray, bool]:
        """Return ((J W)# restricted to the free joints (k, m), whether J W has full row rank)."""
        m = jw.shape[0]
        if jw.shape[1] < m:
            return np.empty((jw.shape[1], m)), False
        u, s, vt = np.linalg.svd(jw, full_matrices=False)
        self._largest_singular = float(s[0]) if s.size else 0.0
        scale = reference if reference > 0.0 else self._largest_singular
        if scale == 0.0 or s[-1] <= self.rank_tolerance * scale:
            return np.empty((jw.shape[1], m)), False
        return (vt.T / s) @ u.T, True

    def _record(self, scale: float, t: float) -> None:
        """Keep the step's scale; open, extend or close the run of scaled steps' event."""
        self.last_scale = scale
        if scale >= SCALED_BELOW:
            self._open = None
            return
        if self._open is None:
            self._open = {"time": t, "kind": "task_scaled", "scale": scale, "steps": 0}
            self.events.append(self._open)
        self._open["scale"] = min(self._open["scale"], scale)
        self._open["steps"] += 1

    def reset(self) -> None:
        """Forget the events and the open run of scaled steps of the last run."""
        self.events.clear()
        self._open = None
        self.last_scale = 1.0
