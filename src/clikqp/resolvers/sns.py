"""Saturation in the Null Space (SNS) at the velocity level, with task scaling.

Flacco, De Luca and Khatib (ICRA 2012; IEEE T-RO 2015). Each step starts from the
projected-gradient step qdot = qdot_N + (J W)# (v - J qdot_N), W = I and qdot_N = qdot_0 (the
objectives' descent velocity, as in the paper's method). While some joint leaves its box (the
intersection of the position and velocity limits' bounds, `Constraints.box`, as in the QPs):

1. write qdot(s) = s a + b with a = (J W)# v, and find for every free joint the largest
   s in [0, 1] that keeps it in its box; of the joints outside their box at s = 1, the one
   with the smallest is the most critical;
2. remember the saturation set with the largest such s found so far (the best scale);
3. saturate the critical joint: W_jj = 0 and qdot_N,j = its bound, and re-solve the task
   with the remaining joints;
4. when J W loses rank (no joints left to meet the whole task), go back to the best set and
   scale the task by its s: J qdot = s v, the task direction kept.

The variant shipped is this basic SNS with best-scale memory (the algorithm of sns_ik's
`snsIk_vel_rr.m`). sns_ik's optimal variant (`snsIk_vel_opt.m`) adds one step: it releases a
saturated joint whose multiplier -(I - (J W)# J)^T qdot has the sign of moving back inside, and
iterates again; but it does so only while more than two joints are saturated (sum(diag W) <
n - 2), and a saturation set that still meets the task leaves at least m joints free, so on the
paper's arms (n = 3 and 4, m = 2) and a 6-row pose task on a 7-joint arm that step can never
fire: the two variants give the same steps there, and the basic one was kept. Against the
largest scale of a linear program (max s s.t. J qdot = s v, lower <= qdot <= upper; the tests
use scipy's HiGHS) basic SNS reaches the optimum on 204 of 300 (planar) and 105 of 300
(spatial) random saturated states and is below it on the others by less than 0.017. Where the
task is met, qdot is never nearer qdot_0 than the exact projection of qdot_0 onto {J qdot = v,
box} and equals it when the greedy saturation finds its active set: on every bound-active step
of case A (to 5e-15), but not on every one of case B (at t = 0.042 s, with qdot_0 4 to 5 times
the velocity limit, SNS saturates a second joint that the projection leaves free).

If the null-space velocity itself cannot be kept in the box at any scale (a saturated set
whose s = 0 still leaves a free joint outside), the step is solved again with qdot_0 = 0 (its
first iterate b = 0 is inside the box whenever 0 is, so the result is feasible) and a
"null_space_dropped" event is recorded. The returned qdot is clipped to the box, which only
removes rounding (below 1e-9 rad/s).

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
from clikqp.tasks.base import Task

# A box is met when every joint is within this of its bounds (rad/s); the final clip removes it.
BOUND_TOLERANCE = 1e-10
# Below this scale a step counts as unscaled (s = 1 up to rounding).
SCALED_BELOW = 1.0 - 1e-12


def largest_scales(
    a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Return per joint the largest s in [0, 1] with lower <= s a + b <= upper (0 if none).

    Shapes (k,); a joint whose b is already outside its box gets 0.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        to_upper = np.where(a > 0.0, (upper - b) / a, np.inf)
        to_lower = np.where(a < 0.0, (lower - b) / a, np.inf)
    scales = np.minimum(np.minimum(to_upper, to_lower), 1.0)
    inside = (b >= lower - BOUND_TOLERANCE) & (b <= upper + BOUND_TOLERANCE)
    return np.where(inside, np.maximum(scales, 0.0), 0.0)


class SaturationInNullSpace(Resolver):
    """SNS: saturate the most critical joint, re-solve with the others, scale the task if needed.

    `rank_tolerance` is the smallest singular value of J W, relative to J's largest, at which
    the remaining joints still count as able to meet the task.
    """

    name = "sns"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        limits: Sequence[Limit] = (),
        relax_bounds: bool = False,
        rank_tolerance: float = 1e-9,
    ) -> None:
        if isinstance(rank_tolerance, bool) or not isinstance(
            rank_tolerance, int | float | np.floating
        ) or not (0.0 < rank_tolerance < 1.0):
            raise ModelInputError(
                f"sns: rank_tolerance must be a number in (0, 1), got {rank_tolerance!r}"
            )
        check_stack_items(self.name, tasks, objectives, limits)
        refuse_regularisers(self.name, tasks)
        refuse_row_limits(self.name, limits)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.limits = tuple(limits)
        self.relax_bounds = bool(relax_bounds)
        self.rank_tolerance = float(rank_tolerance)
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
        """Return (qdot (n,) rad/s, task scale s in [0, 1], whether qdot_0 was dropped).

        J (m, n), v (m,), qdot0 (n,) and the box lower, upper (n,); J qdot = s v.
        """
        qdot = self._projected_step(jacobian, v, qdot0)
        if qdot is not None and np.all(
            (qdot >= lower - BOUND_TOLERANCE) & (qdot <= upper + BOUND_TOLERANCE)
        ):
            np.clip(qdot, lower, upper, out=qdot)
            return qdot, 1.0, False
        qdot, scale, feasible = self._saturate(jacobian, v, qdot0, lower, upper)
        dropped = not feasible
        if dropped:
            qdot, scale, _ = self._saturate(jacobian, v, np.zeros_like(qdot0), lower, upper)
        np.clip(qdot, lower, upper, out=qdot)
        return qdot, scale, dropped

    def _projected_step(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray
    ) -> np.ndarray | None:
        """Return qdot_0 + J# (v - J qdot_0) (n,), the unsaturated step, or None if J J^T is
        singular (the saturation loop then decides, by its rank test)."""
        rhs = v - jacobian @ qdot0
        _, _, y, info = dgesv(jacobian @ jacobian.T, rhs)
        if info != 0:
            return None
        qdot = jacobian.T @ y
        qdot += qdot0
        return qdot

    def _saturate(
        self, jacobian: np.ndarray, v: np.ndarray, qdot0: np.ndarray,
        lower: np.ndarray, upper: np.ndarray,
    ) -> tuple[np.ndarray, float, bool]:
        """Return (qdot, s, inside the box) of the SNS iteration from null-space velocity qdot0."""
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
                    raise NonFiniteError(
                        "sns: singular task Jacobian: the task cannot be met by any joint "
                        "velocity here (no scale applies); move away from the singularity"
                    )
            if not rank_ok:
                assert best is not None
                free, nominal, scale = best
                pinv, _ = self._pinv(jacobian[:, free], reference)
                qdot = nominal.copy()
                qdot[free] += pinv @ (scale * v - jacobian @ nominal)
                inside = bool(np.all((qdot >= lower - BOUND_TOLERANCE)
                                     & (qdot <= upper + BOUND_TOLERANCE)))
                return qdot, scale, inside
            a = pinv @ v
            qdot = nominal.copy()
            qdot[free] -= pinv @ (jacobian @ nominal)  # b = qdot(0)
            b_free = qdot[free]
            qdot[free] += a
            if np.all((qdot >= lower - BOUND_TOLERANCE) & (qdot <= upper + BOUND_TOLERANCE)):
                return qdot, 1.0, True
            scales = largest_scales(a, b_free, lower[free], upper[free])
            if scales.min() > largest:
                largest = float(scales.min())
                best = (free.copy(), nominal.copy(), largest)
            # Saturate only a joint outside its box at s = 1, so that it is fixed at a bound
            # (a large qdot_0 can make s_i = 0 for a joint that the full task keeps inside).
            outside = (qdot[free] < lower[free]) | (qdot[free] > upper[free])
            critical = int(np.argmin(np.where(outside, scales, np.inf)))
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
