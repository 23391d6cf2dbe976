"""One call per control step: the joint velocity for a configuration and a task stack.

`solve_ik(configuration, tasks, dt, ...)` is the weighted QP of `clikqp.resolvers` without
a trajectory or a clock: tasks hold their targets. The resolver (and with it the solver
object and its warm start) is kept between calls made with the same tasks, limits,
objectives and settings, so a control loop that calls it every step runs as fast as one
that keeps a `WeightedQP` itself.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task

__all__ = ["solve_ik"]

#: How many distinct stacks keep their resolver (least recently used ones are dropped).
CACHE_SIZE = 16

_Key = tuple[object, ...]
_resolvers: OrderedDict[_Key, tuple[WeightedQP, tuple[object, ...]]] = OrderedDict()


def solve_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    dt: float,
    limits: Sequence[Limit] = (),
    objectives: Sequence[ObjectiveTerm] = (),
    solver: str = "daqp",
    regularization: float = 1e-6,
) -> np.ndarray:
    """Return the joint velocity qdot (nv,) rad/s that the weighted QP gives for one step.

    With no active task the step descends the objectives (zero motion without any).
    Integrate it with `configuration.integrate(qdot, dt)`.

    Args:
        configuration: the robot's current configuration (not changed).
        tasks: the tasks, with their targets set.
        dt: the step (s, > 0), used by the position limits and second-order objectives.
        limits: hard limits (joint boxes and rows); none by default.
        objectives: objective terms descended in the redundancy.
        solver: the QP solver's name (see :func:`~clikqp.qp.available_solvers`).
        regularization: lambda (> 0), the velocity damping and the objectives' weight.

    Returns:
        The joint velocity qdot, shape (nv,), rad/s (m/s for prismatic joints).
    """
    if not isinstance(configuration, Configuration):
        raise ModelInputError(f"configuration must be a Configuration, got {configuration!r}")
    resolver = stack_resolver(tasks, limits, objectives, solver, regularization)
    return resolver.velocity(configuration, float("nan"), dt)


def stack_resolver(
    tasks: Sequence[Task],
    limits: Sequence[Limit] = (),
    objectives: Sequence[ObjectiveTerm] = (),
    solver: str = "daqp",
    regularization: float = 1e-6,
) -> WeightedQP:
    """Return the (cached) weighted QP for this stack, building it on first use."""
    items = (*tasks, None, *limits, None, *objectives)
    key = (*(id(item) for item in items), solver, regularization)
    entry = _resolvers.get(key)
    if entry is not None:
        _resolvers.move_to_end(key)
        return entry[0]
    for task in tasks:
        if not isinstance(task, Task):
            raise ModelInputError(f"tasks must be Task objects, got {task!r}")
    resolver = WeightedQP(
        tasks, objectives, limits, solver=solver, regularization=regularization
    )
    # The stack's objects are kept alive with the resolver, so their ids cannot be reused.
    _resolvers[key] = (resolver, items)
    if len(_resolvers) > CACHE_SIZE:
        _resolvers.popitem(last=False)
    return resolver


def clear_cache() -> None:
    """Drop every cached resolver (and the solver objects they keep warm)."""
    _resolvers.clear()
