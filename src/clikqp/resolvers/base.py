"""The resolver interface: turn the task stack at one configuration into a joint velocity."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from clikqp import kernels
from clikqp.checks import check_seconds
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, NonFiniteError
from clikqp.limits.base import Limit
from clikqp.objectives.base import Objective
from clikqp.tasks.base import Task


@dataclass
class ObjectiveTerm:
    """An objective descended in the redundancy at rate `gain` (the paper's k0, 1/s).

    order 1 uses the gradient only (the paper); order 2 adds the Hessian, so that the step
    minimises the second-order model of Phi(q + qdot dt) and cannot overshoot the minimum.

    Args:
        objective: the function Phi(q) to descend.
        gain: k0 (1/s, >= 0).
        order: 1 (gradient) or 2 (gradient and Hessian).
    """

    objective: Objective
    gain: float
    order: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.objective, Objective):
            raise ModelInputError(f"an objective term needs an Objective, got {self.objective!r}")
        if isinstance(self.gain, bool) or not isinstance(self.gain, int | float | np.floating):
            raise ModelInputError(f"objective gain k0 must be a number (1/s), got {self.gain!r}")
        if not (np.isfinite(self.gain) and self.gain >= 0.0):
            raise ModelInputError(f"objective gain k0 must be finite and >= 0, got {self.gain}")
        if self.order not in (1, 2):
            raise ModelInputError(f"objective model order must be 1 or 2, got {self.order}")
        if self.order == 2 and not self.objective.has_hessian:
            raise ModelInputError(
                f"objective {self.objective.name!r} has no Hessian: use order = 1"
            )

    def __repr__(self) -> str:
        """Return e.g. ObjectiveTerm(LiegeoisObjective('om_a', joints=7), gain k0=50, order=2)."""
        return f"ObjectiveTerm({self.objective!r}, gain k0={self.gain:g}, order={self.order})"

    def descent_velocity(self, config: Configuration) -> np.ndarray:
        """Return qdot_0 = -k0 grad Phi at the configuration, shape (nv,), rad/s."""
        return -self.gain * self.objective.compute_gradient(config)


class ObjectiveCost:
    """The objective part of a QP cost, with what does not depend on q computed once:

    hessian = diagonal I + scale sum_o k0_o dt H_o (order-2 terms),
    linear  = scale sum_o k0_o grad Phi_o(q).
    """

    def __init__(
        self, terms: Sequence[ObjectiveTerm], n: int, scale: float, diagonal: float
    ) -> None:
        self.terms = tuple(terms)
        self.size = n
        self.scale, self.diagonal = float(scale), float(diagonal)
        self._hessian = np.empty((n, n))
        self._constant_hessian = all(
            term.order == 1 or term.objective.constant_hessian for term in self.terms
        )
        self._first_order = all(term.order == 1 for term in self.terms)
        self._dt = np.nan
        self._minimiser_dt = np.nan
        self._minimiser_slope = self._minimiser_offset = np.zeros(n)
        self._gradient_factor = np.nan  # the factor of _minimiser_slope for one term of order 1
        # scale sum k0 grad Phi = slope * q - offset when every gradient is diagonal-affine.
        self._affine = all(
            term.objective.diagonal_affine_gradient() is not None for term in self.terms
        )
        self._versions: tuple[int, ...] = ()
        self._update_affine_form()

    def _objective_versions(self) -> tuple[int, ...]:
        # Only objectives with a movable reference carry a version (the posture's).
        return tuple(
            term.objective.version for term in self.terms if hasattr(term.objective, "version")
        )

    def _update_affine_form(self) -> None:
        """Recompute slope and offset (objectives whose reference moved change them)."""
        n = self.size
        self._slope, self._offset = np.zeros(n), np.zeros(n)
        self._versions = self._objective_versions()
        self._minimiser_dt = np.nan
        if not self._affine:
            return
        for term in self.terms:
            form = term.objective.diagonal_affine_gradient()
            assert form is not None
            self._slope += self.scale * term.gain * form[0]
            self._offset += self.scale * term.gain * form[0] * form[1]

    @property
    def versioned(self) -> bool:
        """Return True if some objective has a movable reference (its version may change)."""
        return bool(self._versions)

    def refresh(self) -> bool:
        """Recompute the affine form if a movable reference changed; return True if it did."""
        if self._versions and self._objective_versions() != self._versions:
            self._update_affine_form()
            return True
        return False

    def affine_form(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (slope, offset) (nv,) with linear = slope * q - offset (copies).

        Only meaningful when every gradient is diagonal-affine (`diagonal_hessian` then
        says whether the Hessian is a constant diagonal too).
        """
        return self._slope.copy(), self._offset.copy()

    @property
    def diagonal_hessian(self) -> bool:
        """Return True if the objective Hessian is a constant diagonal matrix."""
        return self._affine and self._constant_hessian

    @property
    def constant_diagonal_hessian(self) -> bool:
        """Return True if the objective Hessian is a constant diagonal matrix, whatever the
        gradient: first-order terms only (the Hessian is diagonal I) or `diagonal_hessian`."""
        return self._first_order or self.diagonal_hessian

    def minimiser(self, config: Configuration, dt: float) -> np.ndarray:
        """Return -hessian^-1 linear (nv,): the step that minimises this cost alone."""
        out = np.empty(self.size)
        self.write_minimiser(config, dt, out)
        return out

    def write_minimiser(self, config: Configuration, dt: float, out: np.ndarray) -> None:
        """Overwrite out (n,) with -hessian^-1 linear, the step that minimises this cost alone.

        With a constant diagonal Hessian and an affine gradient the step is affine in q too,
        slope' q - offset' with slope' = -slope / diag and offset' = -offset / diag, computed
        once per dt: one kernel call per step.
        """
        q = config.joint_positions
        if self._first_order and not self._affine:  # hessian = diagonal I
            if len(self.terms) == 1:  # one compiled call: -(scale k0 / diagonal) grad Phi
                term = self.terms[0]
                factor = -self.scale * term.gain / self.diagonal
                if factor != self._gradient_factor:
                    self._minimiser_slope = np.full(self.size, factor)
                    self._minimiser_offset = np.zeros(self.size)
                    self._gradient_factor = factor
                kernels.affine(out, self._minimiser_slope, term.objective.compute_gradient(config),
                               self._minimiser_offset)
                return
            self.write_linear(config, out)
            out *= -1.0 / self.diagonal
            return
        if self.diagonal_hessian:
            if self._versions and self._objective_versions() != self._versions:
                self._update_affine_form()
            if dt != self._minimiser_dt:
                self._update_hessian(config, dt)
                diagonal = np.diagonal(self._hessian)
                self._minimiser_slope = -self._slope / diagonal
                self._minimiser_offset = -self._offset / diagonal
                self._minimiser_dt = dt
            kernels.affine(out, self._minimiser_slope, q, self._minimiser_offset)
            return
        hessian, linear = np.empty((self.size, self.size)), np.empty(self.size)
        self.write(config, dt, hessian, linear)
        out[...] = -np.linalg.solve(hessian, linear)

    def write(
        self, config: Configuration, dt: float, hessian: np.ndarray, linear: np.ndarray
    ) -> None:
        """Overwrite hessian (nv, nv) and linear (nv,) with the objective part of the cost."""
        self._update_hessian(config, dt)
        hessian[...] = self._hessian
        self.write_linear(config, linear)

    def hessian_diagonal(self, config: Configuration, dt: float) -> np.ndarray:
        """Return the diagonal (nv,) of the objective part of the Hessian (a read-only view)."""
        self._update_hessian(config, dt)
        return self._hessian.diagonal()

    def add_hessian(self, config: Configuration, dt: float, hessian: np.ndarray) -> None:
        """Add the objective part of the Hessian to hessian (nv, nv) in place."""
        self._update_hessian(config, dt)
        hessian += self._hessian

    def _update_hessian(self, config: Configuration, dt: float) -> None:
        if not self._constant_hessian or dt != self._dt:
            own = self._hessian
            own.fill(0.0)
            for term in self.terms:
                if term.order == 2:
                    own += (term.gain * dt) * term.objective.compute_hessian(config)
            own *= self.scale
            own.flat[:: own.shape[0] + 1] += self.diagonal
            self._dt = dt

    def write_linear(self, config: Configuration, linear: np.ndarray) -> None:
        """Overwrite linear (nv,) with scale sum k0 grad Phi at the configuration."""
        if self._affine:
            if self._versions and self._objective_versions() != self._versions:
                self._update_affine_form()
            kernels.affine(linear, self._slope, config.joint_positions, self._offset)
            return
        linear.fill(0.0)
        for term in self.terms:
            linear += (self.scale * term.gain) * term.objective.compute_gradient(config)


class Resolver(ABC):
    """Solves one CLIK step: returns qdot for the tasks, objectives and limits it was built with.

    `events` lists what the resolver did out of the ordinary (relaxed bounds, solver
    fallbacks), one dict per event with at least "time" (s) and "kind".
    """

    name: str = "resolver"
    events: list[dict]
    # "velocity": `velocity` gives qdot; "acceleration": `acceleration` gives qddot and the
    # simulation integrates (q, qdot) (resolvers.acceleration.AccelerationResolution).
    level: str = "velocity"
    # Whether AccelerationResolution may run this resolver on its transformed stack.
    supports_acceleration: bool = True

    @abstractmethod
    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the joint velocity qdot (nv,) rad/s for the step of length dt (s).

        Tasks hold their targets (set them, or let a trajectory feed them, before the call);
        t (s) only stamps the events the step records.
        """

    def reset(self) -> None:  # noqa: B027 - resolvers without state need not override it
        """Forget any state kept between steps (warm starts)."""


#: Joint-motion guard (rad, or m for a prismatic joint, per step): half a turn, beyond which a
#: revolute joint's step cannot be told from the shorter turn the other way. Tracking steps
#: stay far below it (case A: at most 0.03 rad at dt = 1 ms), the undamped pseudoinverse's
#: leaps towards an unreachable target far above (23 rad in one 1 ms step).
MAX_JOINT_STEP = math.pi


def joint_motion_error(
    joint_names: Sequence[str], resolver: str, qdot: np.ndarray, dt: float, limit: float
) -> NonFiniteError | None:
    """Return the guard's error if some joint would move more than `limit` (rad or m) in one
    step of dt (s) at qdot (nv,) rad/s, else None."""
    i = int(np.argmax(np.abs(qdot)))
    step = abs(float(qdot[i])) * dt
    if not step > limit:  # a NaN step is the caller's to refuse (integrate does)
        return None
    return NonFiniteError(
        f"joint-motion guard: resolver '{resolver}' would move joint "
        f"{joint_names[i]} by {step:.6g} rad ({np.rad2deg(step):.4g} deg) in one step"
        f" of dt = {dt:g} s, above max_joint_step = {limit:g}; the task Jacobian is "
        "near-singular or the target out of reach: set damping > 0 (projected gradient) or "
        "velocity limits (QP), or raise simulate's max_joint_step"
    )


def non_finite_sources(config: Configuration, tasks: Sequence[Task],
                       objectives: Sequence[ObjectiveTerm]) -> list[str]:
    """Return the tasks and objectives whose rows or gradient at `config` are not finite
    (called after the QP refused its data, off the hot path)."""
    found = []
    for task in tasks:
        if task.weight == 0.0:
            continue
        try:
            jacobian, v = task.compute(config)
        except Exception as exc:  # the cause is then the task's own error
            found.append(f"{task!r} ({type(exc).__name__}: {exc})")
            continue
        if not (np.isfinite(jacobian).all() and np.isfinite(v).all()):
            found.append(repr(task))
    for term in objectives:
        if not np.isfinite(term.objective.compute_gradient(config)).all():
            found.append(repr(term))
    return found


def nested_resolvers(resolver: object) -> list[object]:
    """Return the resolver and the resolvers it wraps (fallback, acceleration level)."""
    found: list[object] = []
    pending: list[object] = [resolver]
    while pending:
        item = pending.pop()
        if item is None or any(item is seen for seen in found):
            continue
        found.append(item)
        pending += [getattr(item, name, None) for name in ("primary", "fallback", "inner",
                                                           "initial")]
    return found


def check_dt(dt: float) -> float:
    """Return dt as a float if it is a positive, finite step (s), else raise ModelInputError."""
    return check_seconds(dt)


def active_tasks(tasks: Sequence[Task]) -> tuple[Task, ...]:
    """Return the tasks whose weight is not 0 (a zero weight disables a task)."""
    return tuple(task for task in tasks if task.active)


def stack_tasks(
    tasks: Sequence[Task], config: Configuration, jacobian: np.ndarray, v: np.ndarray
) -> None:
    """Fill the stacked Jacobian (sum m, nv) and task velocity (sum m,) of the tasks in place."""
    row = 0
    for task in tasks:
        j, vt = task.compute(config)
        jacobian[row : row + task.dim] = j
        v[row : row + task.dim] = vt
        row += task.dim


def check_stack_items(
    resolver: str,
    tasks: Sequence[object],
    objectives: Sequence[object] = (),
    limits: Sequence[object] = (),
) -> None:
    """Raise ModelInputError naming the first item that is not a Task, ObjectiveTerm or Limit."""
    for what, items, kind in (("tasks", tasks, Task), ("objectives", objectives, ObjectiveTerm),
                              ("limits", limits, Limit)):
        for item in items:
            if not isinstance(item, kind):
                raise ModelInputError(
                    f"{resolver}: {what} must be {kind.__name__} objects, got {item!r}"
                )


def refuse_regularisers(resolver: str, tasks: Sequence[object]) -> None:
    """Raise ModelInputError naming the first task that only regularises a QP (`regulariser`:
    the damping and low-acceleration tasks' identity rows), which a pseudoinverse method
    would solve as a task of its own."""
    for task in tasks:
        if getattr(task, "regulariser", False):
            raise ModelInputError(
                f"{resolver}: {type(task).__name__} regularises a QP (rows J = I); use "
                "weighted_qp or hierarchical_qp, or leave it out"
            )


def check_solver_name(resolver: str, solver: object) -> str:
    """Return the solver's name, or raise ModelInputError if it is not a string."""
    if not isinstance(solver, str) or not solver:
        raise ModelInputError(f"{resolver}: solver must be a solver's name, got {solver!r}")
    return solver


def check_stack(
    resolver: str,
    config: Configuration,
    tasks: Sequence[Task],
    objectives: Sequence[ObjectiveTerm] = (),
    limits: Sequence[Limit] = (),
) -> None:
    """Raise ModelInputError if a task, objective or limit does not fit the model's size,
    TargetNotSetError for a task whose target was never set."""
    nv = config.nv
    for task in tasks:
        inner = getattr(task, "task", task)  # an acceleration level's rows wrap the task
        if isinstance(inner, Task) and not getattr(inner, "target_set", True):
            inner.require_target(config)  # TargetNotSetError before NaN rows reach a QP
        jacobian, v = task.compute(config)
        if jacobian.shape != (task.dim, nv) or v.shape != (task.dim,):
            raise ModelInputError(
                f"{resolver}: task {type(task).__name__} gives rows of shape {jacobian.shape} "
                f"for a model of {nv} joints (expected ({task.dim}, {nv}))"
            )
    for term in objectives:
        try:
            gradient = np.asarray(term.objective.compute_gradient(config))
        except (ValueError, IndexError) as exc:  # arrays of another size do not broadcast
            raise ModelInputError(
                f"{resolver}: objective {term.objective.name!r} does not fit a model of {nv} "
                f"joints ({exc})"
            ) from exc
        if gradient.shape != (nv,):
            raise ModelInputError(
                f"{resolver}: objective {term.objective.name!r} was built for "
                f"{gradient.size} joints, the model has {nv}"
            )
    for limit in limits:
        limit.check_model(nv)


class Constraints:
    """The hard constraints of a step: the intersection of every limit's box, and their rows.

    Boxes conflict only when q is outside its position limits and the velocity limit is too
    small to come back in one step. With `relax`, each conflicting joint then gets the bound
    nearer zero on both sides (it returns at its velocity limit) and an event is recorded.
    Without it the bounds go to the solver unchecked (q inside its limits cannot conflict, and
    the hot path stays short); a solver that reports them infeasible is answered by
    `explain`, which names the joints. Rows (G qdot <= h) of all limits are stacked.
    """

    def __init__(
        self, limits: Sequence[Limit], n: int, relax: bool = False, events: list | None = None
    ) -> None:
        self.limits = tuple(limits)
        boxes = [limit for limit in self.limits if limit.has_box]
        self._first: Limit | None = boxes[0] if boxes else None
        self._others: tuple[Limit, ...] = tuple(boxes[1:])
        self.row_limits = tuple(
            limit for limit in self.limits
            if limit.gives_rows
        )
        self.bounds = np.vstack((np.full(n, -np.inf), np.full(n, np.inf)))
        self.lower, self.upper = self.bounds[0], self.bounds[1]
        self._conflict = np.empty(n, dtype=bool)
        self.relax = relax
        self.events = [] if events is None else events

    @property
    def has_box(self) -> bool:
        """Return True if some limit gives a joint box."""
        return self._first is not None

    @property
    def has_rows(self) -> bool:
        """Return True if some limit may give inequality rows."""
        return bool(self.row_limits)

    def __bool__(self) -> bool:
        return bool(self.limits)

    def box(
        self, config: Configuration, dt: float, t: float = float("nan")
    ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        """Return (lower, upper) velocity bounds (nv,) rad/s, relaxed where they conflict."""
        if self._first is None:
            return None, None
        self._first.write(config, dt, self.bounds)
        for limit in self._others:
            limit.intersect(config, dt, self.bounds)
        if self.relax and np.greater(self.lower, self.upper, out=self._conflict).any():
            bad = np.flatnonzero(self._conflict)
            nearer_zero = np.where(
                np.abs(self.lower[bad]) < np.abs(self.upper[bad]), self.lower[bad], self.upper[bad]
            )
            self.lower[bad] = self.upper[bad] = nearer_zero
            self.events.append({
                "time": t, "kind": "relaxed_bounds",
                "joints": [config.model.joint_names[i] for i in bad],
            })
        return self.lower, self.upper

    def rows(
        self, config: Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        """Return the stacked rows (G (r, nv), h (r,)) of G qdot <= h, or (None, None)."""
        found = [
            rows for limit in self.row_limits
            if (rows := limit.inequalities(config, dt)) is not None and rows[0].shape[0] > 0
        ]
        if not found:
            return None, None
        if len(found) == 1:
            return found[0]
        return np.vstack([g for g, _ in found]), np.concatenate([h for _, h in found])

    def explain(self, config: Configuration) -> None:
        """Raise InfeasibleQPError naming the joints whose bounds conflict, if any do."""
        if np.greater(self.lower, self.upper, out=self._conflict).any():
            bad = np.flatnonzero(self._conflict)
            names = [config.model.joint_names[i] for i in bad]
            raise InfeasibleQPError(
                "joint velocity bounds conflict (lower > upper) for "
                + ", ".join(
                    f"{nm}: [{self.lower[i]:.6g}, {self.upper[i]:.6g}] rad/s"
                    for nm, i in zip(names, bad, strict=True)
                )
                + f" at joint positions {np.round(config.joint_positions, 6).tolist()} rad"
            )
