"""One call per control step: the joint velocity for a configuration and a task stack.

`solve_ik(configuration, tasks, dt, ...)` is the weighted QP of `clikqp.resolvers` without
a trajectory or a clock: tasks hold their targets. The resolver (and with it the solver
object and its warm start) is kept between calls made with the same tasks, limits,
objectives and settings, so a control loop that calls it every step runs as fast as one
that keeps a `WeightedQP` itself: a call with the stack of the previous call costs one
tuple of ids and one comparison, and the arguments are checked in full only when a stack
is seen for the first time (what can change between calls, dt, is checked every call in
two comparisons).

Without `limits`, the model's own joint position and velocity limits apply (as pink's and
mink's `solve_ik` do): `limits=()` turns them off.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import ObjectiveTerm, check_stack_items
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task

__all__ = ["solve_ik"]

#: How many distinct stacks keep their resolver (least recently used ones are dropped).
CACHE_SIZE = 16

_Key = tuple[object, ...]
_resolvers: OrderedDict[_Key, tuple[WeightedQP, tuple[object, ...]]] = OrderedDict()
# The last call's tasks, limits and objectives (tuples), solver, regularization, resolver.
_last_call: list[object] = [None] * 6
_SEQUENCES = (list, tuple)
_model_limits: dict[int, tuple[RobotModel, tuple[Limit, ...]]] = {}
_INF = math.inf
_NAN = math.nan


def solve_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    dt: float,
    limits: Sequence[Limit] | None = None,
    objectives: Sequence[ObjectiveTerm] | None = (),
    solver: str = "daqp",
    regularization: float = 1e-6,
) -> np.ndarray:
    """Return the joint velocity qdot (nv,) rad/s that the weighted QP gives for one step.

    With no active task the step descends the objectives (zero motion without any).
    Integrate it with `configuration.integrate(qdot, dt)`.

    Args:
        configuration: the robot's `Configuration` (q and its kinematics).
        tasks: a list (or tuple) of `Task` objects, each with its target set; a single
            task is refused (pass `[task]`).
        dt: the control period, s (a positive, finite number).
        limits: a list of `Limit` objects, hard bounds of the step. None (the default): the
            model's joint position limits (`PositionLimit(model.lower, model.upper)`) and
            velocity limits (`VelocityLimit(model.velocity_limit)`), those sides that are
            finite; `()` turns every limit off.
        objectives: a list of `ObjectiveTerm` descended in the redundancy (None: none).
        solver: the QP solver's name (see `clikqp.qp.available_solvers`).
        regularization: lambda > 0, the weight of the velocity damping (and of the
            objectives).

    Returns:
        qdot (nv,) rad/s, owned by the solver: copy it to keep it past the next call.

    Raises:
        ModelInputError: naming the argument and the value that is wrong (a configuration,
            tasks, limits or objectives of the wrong type, a dt that is not a positive
            finite number, a solver that is not a name, a regularization that is not a
            positive finite number).
        TargetNotSetError: a task whose target was never set.
        InfeasibleQPError, SolverFailureError: the step's QP has no (usable) solution.
    """
    if configuration.__class__ is not Configuration and not isinstance(
            configuration, Configuration):
        raise ModelInputError(
            f"solve_ik: configuration must be a Configuration, got {configuration!r}")
    if dt.__class__ is not float or not 0.0 < dt < _INF:
        dt = _checked_dt(dt)
    if limits is None:
        limits = model_limits(configuration.model)
    if objectives is None:
        objectives = ()
    resolver = stack_resolver(tasks, limits, objectives, solver, regularization)
    return resolver.velocity(configuration, _NAN, dt)


def _checked_dt(dt: object) -> float:
    """Return dt as a float if it is a positive, finite number of seconds, else raise."""
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.integer | np.floating):
        raise ModelInputError(
            f"solve_ik: dt must be a number of seconds, got {dt!r} ({type(dt).__name__})")
    value = float(dt)
    if not 0.0 < value < _INF:
        raise ModelInputError(f"solve_ik: dt must be positive and finite (s), got {dt!r}")
    return value


def model_limits(model: RobotModel) -> tuple[Limit, ...]:
    """Return the model's own limits (built once per model): its joint position limits and
    its velocity limits, each left out where the model has none on any joint."""
    entry = _model_limits.get(id(model))
    if entry is not None and entry[0] is model:
        return entry[1]
    built: list[Limit] = []
    if np.isfinite(model.lower).any() or np.isfinite(model.upper).any():
        built.append(PositionLimit(model.lower, model.upper))
    if np.isfinite(model.velocity_limit).any():
        built.append(VelocityLimit(model.velocity_limit))
    _model_limits[id(model)] = (model, tuple(built))  # the model is kept: its id stays its own
    return _model_limits[id(model)][1]


def _sequence(value: object, what: str, kind: type, allow_none: bool = False
              ) -> tuple[object, ...]:
    """Return `value` as a tuple of `kind` objects, or raise ModelInputError naming it."""
    if value is None and allow_none:
        return ()
    if isinstance(value, kind):
        raise ModelInputError(
            f"solve_ik: {what} must be a list of {kind.__name__} objects, got one "
            f"{kind.__name__} ({value!r}): pass [{what[:-1]}]")
    if not isinstance(value, list | tuple):
        raise ModelInputError(
            f"solve_ik: {what} must be a list of {kind.__name__} objects, got {value!r}")
    return tuple(value)


def _check_settings(solver: object, regularization: object) -> float:
    """Raise ModelInputError unless solver is a name and regularization a positive number."""
    if not isinstance(solver, str) or not solver:
        raise ModelInputError(f"solve_ik: solver must be a solver's name, got {solver!r}")
    if isinstance(regularization, bool) or not isinstance(
            regularization, int | float | np.integer | np.floating):
        raise ModelInputError(
            f"solve_ik: regularization must be a positive number, got {regularization!r}")
    if not 0.0 < float(regularization) < _INF:
        raise ModelInputError(
            f"solve_ik: regularization must be positive and finite, got {regularization!r}")
    return float(regularization)


def stack_resolver(
    tasks: Sequence[Task],
    limits: Sequence[Limit] = (),
    objectives: Sequence[ObjectiveTerm] | None = (),
    solver: str = "daqp",
    regularization: float = 1e-6,
) -> WeightedQP:
    """Return the (cached) weighted QP for this stack, building it on first use.

    The stack is told apart by the identity of its items (and the settings): the same task
    objects in the same order give the same resolver, whatever their targets.
    """
    if (tasks.__class__ in _SEQUENCES and limits.__class__ in _SEQUENCES
            and objectives.__class__ in _SEQUENCES
            and solver.__class__ is str and regularization.__class__ is float):
        last = _last_call
        # The previous call's stack: tuple equality takes identical items as equal without
        # calling their __eq__ (tasks and limits compare by identity only, an ObjectiveTerm
        # by its objective's identity, gain and order); a comparison that fails (an array
        # given as a task) is a miss.
        try:
            hit = (last[0] == tuple(tasks) and last[1] == tuple(limits)
                   and last[2] == tuple(objectives))
        except (TypeError, ValueError):
            hit = False
        if hit and last[3] == solver and last[4] == regularization:
            return last[5]  # type: ignore[return-value]
        key = (len(tasks), len(limits), *map(id, tasks), *map(id, limits),
               *map(id, objectives), solver, regularization)
        entry = _resolvers.get(key)
        if entry is not None:
            _resolvers.move_to_end(key)
            _remember(entry[0])
            return entry[0]
    return _build(tasks, limits, objectives, solver, regularization)


def _build(tasks: object, limits: object, objectives: object, solver: object,
           regularization: object) -> WeightedQP:
    """Check the arguments in full, build the stack's resolver and cache it."""
    task_items = _sequence(tasks, "tasks", Task)
    limit_items = _sequence(limits, "limits", Limit)
    objective_items = _sequence(objectives, "objectives", ObjectiveTerm, allow_none=True)
    check_stack_items("solve_ik", task_items, objective_items, limit_items)
    lam = _check_settings(solver, regularization)
    assert isinstance(solver, str)
    key = (len(task_items), len(limit_items), *map(id, task_items), *map(id, limit_items),
           *map(id, objective_items), solver, lam)
    entry = _resolvers.get(key)
    if entry is None:
        resolver = WeightedQP(task_items, objective_items, limit_items,  # type: ignore[arg-type]
                              solver=solver, regularization=lam)
        # The stack's objects are kept alive with the resolver, so their ids cannot be reused.
        entry = _resolvers[key] = (resolver, (*task_items, *limit_items, *objective_items))
        if len(_resolvers) > CACHE_SIZE:
            _resolvers.popitem(last=False)
    _remember(entry[0])
    return entry[0]


def _remember(resolver: WeightedQP) -> None:
    """Make `resolver`'s stack the one the next call compares with first."""
    _last_call[:] = [resolver.tasks, resolver.limits, resolver.objectives, resolver.solver,
                     resolver.regularization, resolver]


def clear_cache() -> None:
    """Drop every cached resolver (and the solver objects they keep warm)."""
    _resolvers.clear()
    _last_call[:] = [None] * 6
