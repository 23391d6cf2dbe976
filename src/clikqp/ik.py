"""One call per control step: the joint velocity for a configuration and a task stack.

`solve_ik(configuration, tasks, dt, ...)` is the weighted QP of `clikqp.resolvers` without
a trajectory or a clock: tasks hold their targets. The resolver (and with it the solver
object and its warm start) is kept between calls made with the same tasks, limits,
objectives and settings, so a control loop that calls it every step runs as fast as one
that keeps a `WeightedQP` itself: a call with the stack of the previous call costs one
tuple of ids and one comparison, and the arguments are checked in full only when a stack
is seen for the first time (what can change between calls, dt, is checked every call in
two comparisons).

By default (`solver=None`) a stack the compiled `FrozenStack` accepts runs there (one C call
a step, the same QP and minimiser), any other on `WeightedQP` with daqp; a solver's name
always runs `WeightedQP` with that solver. See `solve_ik` and docs/compiled_step.md.

Without `limits`, the model's own joint position and velocity limits apply (as pink's and
mink's `solve_ik` do): `limits=()` turns them off.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from operator import attrgetter

import numpy as np

from clikqp import kernels
from clikqp.checks import check_seconds
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import ObjectiveTerm, check_stack_items
from clikqp.resolvers.frozen import FrozenStack
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task

__all__ = ["solve_ik"]

#: How many distinct stacks keep their resolver (least recently used ones are dropped).
CACHE_SIZE = 16

_Key = tuple[object, ...]
_WEIGHT = attrgetter("weight")


class _Entry:
    """One stack's resolvers: its WeightedQP, and its FrozenStack when the steps run there.

    `live` is what WeightedQP reads at every step and FrozenStack holds from construction:
    the tasks' weights and the position limit's gain. `unchanged()` compares them with the
    values now (a few attribute reads), so that a change reaches the frozen stack
    (`refresh`) or, while a task is switched off (weight 0: its target need not be set),
    the weighted QP. `frozen` is the stack the steps go to now (None: the weighted QP).
    """

    __slots__ = ("frozen", "keep", "limits", "live", "model", "objectives", "position", "qp",
                 "regularization", "solver", "stack", "tasks", "unchanged")

    def __init__(self, qp: WeightedQP, solver: str | None, keep: tuple[object, ...]) -> None:
        self.qp, self.solver, self.keep = qp, solver, keep
        self.tasks, self.limits, self.objectives = qp.tasks, qp.limits, qp.objectives
        self.regularization = qp.regularization
        positions = [limit for limit in qp.limits if type(limit) is PositionLimit]
        self.position = positions[0] if positions else None
        self.model: RobotModel | None = None  # the model `stack` was built for
        self.stack: FrozenStack | None = None
        self.frozen: FrozenStack | None = None
        self.live = self.current()
        self.unchanged = _unchanged_check(self.tasks, self.position, self.live)

    def attach(self, model: RobotModel) -> None:
        """Decide the path of the stack on `model`: the compiled stack when solver is None,
        the kernels are built and FrozenStack compiles the stack; else the weighted QP."""
        self.model = model
        self.stack = None
        if self.solver is None and kernels.COMPILED:
            try:
                self.stack = FrozenStack(model, self.tasks, self.objectives, self.limits,
                                         regularization=self.regularization)
            except ModelInputError:  # a stack it does not compile: the weighted QP runs it
                self.stack = None
        self._take_live()

    def current(self) -> list[float]:
        """Return the tasks' weights and the position limit's gain, as they are now."""
        weights = list(map(_WEIGHT, self.tasks))
        return weights if self.position is None else [*weights, self.position.gain]

    def _take_live(self) -> None:
        self.live[:] = self.current()
        all_on = 0.0 not in self.live[:len(self.tasks)]
        self.frozen = self.stack if all_on else None

    def update(self) -> None:
        """Take changed weights or a changed position gain into account."""
        assert self.stack is not None
        self._take_live()
        self.stack.refresh()


def _unchanged_check(tasks: tuple[Task, ...], position: PositionLimit | None,
                     live: list[float]) -> Callable[[], bool]:
    """Return a function telling whether the tasks' weights and the position limit's gain
    still equal `live` (the list it reads at each call)."""
    if len(tasks) == 1:
        task = tasks[0]
        if position is None:
            return lambda: task.weight == live[0]
        return lambda: task.weight == live[0] and position.gain == live[1]
    if position is None:
        return lambda: list(map(_WEIGHT, tasks)) == live
    return lambda: [*map(_WEIGHT, tasks), position.gain] == live


_resolvers: OrderedDict[_Key, _Entry] = OrderedDict()
# The last call's stack (tuples), solver, regularization, and its entry.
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
    solver: str | None = None,
    regularization: float = 1e-6,
) -> np.ndarray:
    """Return the joint velocity qdot (nv,) rad/s that the weighted QP gives for one step.

    With no active task the step descends the objectives (zero motion without any).
    Integrate it with `configuration.integrate(qdot, dt)`.

    The QP is that of `WeightedQP` whatever the path. With `solver=None` (the default) it
    is solved the fastest exact way: by the compiled `FrozenStack` (one C call: kinematics,
    rows, normal equations and an exact active set) when the compiled kernels are built and
    the stack is one it compiles (a `PinocchioArm` of 1-DoF joints, `PoseTask` with the
    log error and `PositionTask`, objectives OM A or posture, at most one `PositionLimit`
    and one `VelocityLimit`), else by `WeightedQP` with daqp. The choice is made once per
    stack, when it is first seen. A solver's name always solves through `WeightedQP` with
    that solver (`solver="daqp"`: the weighted QP path of earlier versions, bit for bit).

    What `WeightedQP` reads at every step reaches the compiled path too: the targets, a
    posture objective's reference, the tasks' weights (a task of weight 0 is left out: that
    step goes to `WeightedQP`) and the position limit's gain. The tasks' gains and costs,
    the objective terms' gains and the limits' arrays are read when the stack is first seen,
    by both paths alike: to change them, pass new objects (a new stack).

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
        solver: None (the fastest exact path, see above) or a QP solver's name (see
            `clikqp.qp.available_solvers`), always solved through `WeightedQP`.
        regularization: lambda > 0, the weight of the velocity damping (and of the
            objectives).

    Returns:
        qdot (nv,) rad/s, owned by the solver (read-only on the compiled path) and
        overwritten by the next call: copy it to keep it or to modify it.

    Raises:
        ModelInputError: naming the argument and the value that is wrong (a configuration,
            tasks, limits or objectives of the wrong type, a dt that is not a positive
            finite number, a solver that is not a name, a regularization that is not a
            positive finite number).
        TargetNotSetError: a task whose target was never set.
        NonFiniteError: a target or q that is not finite (compiled path).
        InfeasibleQPError, SolverFailureError: the step's QP has no (usable) solution.
    """
    if configuration.__class__ is not Configuration and not isinstance(
            configuration, Configuration):
        raise ModelInputError(
            f"solve_ik: configuration must be a Configuration, got {configuration!r}")
    if dt.__class__ is not float or not 0.0 < dt < _INF:
        dt = check_seconds(dt, "solve_ik: dt")
    if limits is None:
        limits = model_limits(configuration.model)
    if objectives is None:
        objectives = ()
    last = _last_call
    try:  # the previous call's stack (see stack_entry): the hot path of a control loop
        hit = (tasks.__class__ in _SEQUENCES and last[0] == tuple(tasks)
               and (limits is last[1] or (limits.__class__ in _SEQUENCES
                                          and last[1] == tuple(limits)))
               and (objectives is last[2] or (objectives.__class__ in _SEQUENCES
                                              and last[2] == tuple(objectives)))
               and solver == last[3] and regularization.__class__ is float
               and regularization == last[4])
    except (TypeError, ValueError):
        hit = False
    entry: _Entry = last[5] if hit else stack_entry(  # type: ignore[assignment]
        tasks, limits, objectives, solver, regularization)
    if entry.model is not configuration.model:
        entry.attach(configuration.model)
    if entry.stack is not None:
        if not entry.unchanged():
            entry.update()
        frozen = entry.frozen
        if frozen is not None:
            return frozen.step(configuration.joint_positions, dt)
    return entry.qp.velocity(configuration, _NAN, dt)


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
    """Raise ModelInputError unless solver is None or a name and regularization a positive
    number; return the regularization as a float."""
    if solver is not None and (not isinstance(solver, str) or not solver):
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
    solver: str | None = None,
    regularization: float = 1e-6,
) -> WeightedQP:
    """Return the (cached) weighted QP for this stack, building it on first use.

    The stack is told apart by the identity of its items (and the settings): the same task
    objects in the same order give the same resolver, whatever their targets. With
    `solver=None` it is the weighted QP (daqp) that `solve_ik` runs where the compiled
    path does not apply.
    """
    return stack_entry(tasks, limits, objectives, solver, regularization).qp


def stack_entry(tasks: Sequence[Task], limits: Sequence[Limit],
                objectives: Sequence[ObjectiveTerm] | None, solver: str | None,
                regularization: float) -> _Entry:
    """Return the (cached) resolvers of this stack, building them on first use."""
    if (tasks.__class__ in _SEQUENCES and limits.__class__ in _SEQUENCES
            and objectives.__class__ in _SEQUENCES and regularization.__class__ is float):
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
    entry = _lookup(tasks, limits, objectives, solver, regularization)
    if entry is not None:
        return entry
    return _build(tasks, limits, objectives, solver, regularization)


def _key(tasks: Sequence[object], limits: Sequence[object], objectives: Sequence[object],
         solver: object, regularization: object) -> _Key:
    return (len(tasks), len(limits), *map(id, tasks), *map(id, limits),
            *map(id, objectives), solver, regularization)


def _lookup(tasks: object, limits: object, objectives: object,
            solver: object, regularization: object) -> _Entry | None:
    """Return the cached entry of this stack (made the last call's), or None."""
    if not (tasks.__class__ in _SEQUENCES and limits.__class__ in _SEQUENCES
            and objectives.__class__ in _SEQUENCES and regularization.__class__ is float
            and (solver is None or solver.__class__ is str)):
        return None
    key = _key(tasks, limits, objectives, solver, regularization)
    entry = _resolvers.get(key)
    if entry is not None:
        _resolvers.move_to_end(key)
        _remember(entry)
    return entry


def _build(tasks: object, limits: object, objectives: object,
           solver: object, regularization: object) -> _Entry:
    """Check the arguments in full, build the stack's resolvers and cache them."""
    task_items = _sequence(tasks, "tasks", Task)
    limit_items = _sequence(limits, "limits", Limit)
    objective_items = _sequence(objectives, "objectives", ObjectiveTerm, allow_none=True)
    check_stack_items("solve_ik", task_items, objective_items, limit_items)
    lam = _check_settings(solver, regularization)
    key = _key(task_items, limit_items, objective_items, solver, lam)
    entry = _resolvers.get(key)
    if entry is None:
        qp = WeightedQP(task_items, objective_items, limit_items,  # type: ignore[arg-type]
                        solver="daqp" if solver is None else solver,  # type: ignore[arg-type]
                        regularization=lam)
        # The stack's objects are kept alive with the entry, so their ids cannot be reused.
        entry = _resolvers[key] = _Entry(
            qp, solver, (*task_items, *limit_items, *objective_items))  # type: ignore[arg-type]
        if len(_resolvers) > CACHE_SIZE:
            _resolvers.popitem(last=False)
    _remember(entry)
    return entry


def _remember(entry: _Entry) -> None:
    """Make `entry`'s stack the one the next call compares with first."""
    _last_call[:] = [entry.tasks, entry.limits, entry.objectives, entry.solver,
                     entry.regularization, entry]


def clear_cache() -> None:
    """Drop every cached resolver (and the solver objects they keep warm)."""
    _resolvers.clear()
    _last_call[:] = [None] * 6
