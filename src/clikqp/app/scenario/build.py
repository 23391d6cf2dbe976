"""Building a job's library objects from a scenario's specifications, once per job.

The tasks and the hard limits of a method row are built here through their catalog entries
(the resolver around them in `clikqp.app.methods`); a library error met while building is a
ScenarioError naming the file and the field the built object came from, so that an error
found only when a job is built still points into the file.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from clikqp.app.catalog import LIMITS, TASKS
from clikqp.app.scenario.reader import naming
from clikqp.app.scenario.spec import MethodSpec, Scenario, TaskSpec
from clikqp.configuration import Configuration
from clikqp.limits.base import Limit
from clikqp.tasks.base import Task
from clikqp.tracking import Tracking

T = TypeVar("T")


def named(scenario: Scenario, key: str, build: Callable[[], T]) -> T:
    """Return `build()`; a library error becomes a ScenarioError naming the file and `key`."""
    return naming(scenario.path, key, build)


def build_task(scenario: Scenario, spec: TaskSpec) -> Task:
    """Return a fresh task of `spec`, built through its catalog entry (its target unset);
    the builder's parameters are the task's fields, "model" (the scenario's robot) and "dt"
    (its step, s)."""
    params = {**spec, "model": scenario.model, "dt": scenario.dt}
    task: Task = named(scenario, spec.field,
                       lambda: TASKS.entry(spec.type).build(spec.frame, params))
    return task


def build_tasks(scenario: Scenario) -> tuple[list[Task], list[Tracking]]:
    """Return fresh tasks of the scenario, their targets at the start, and the trackings of
    those that follow a trajectory (the first task's is `[trajectory]`)."""
    start = Configuration(scenario.model, scenario.q0)
    tasks, trackings = [], []
    for spec in scenario.task_specs:
        task = build_task(scenario, spec)
        task.set_target_from_configuration(start)
        tasks.append(task)
        if spec.trajectory is not None:
            trackings.append(Tracking(task, spec.trajectory))
    return tasks, trackings


def build_limits(scenario: Scenario, method: MethodSpec) -> list[Limit]:
    """Return the hard limits a method row asks for, each built once through its catalog
    entry; a limit the robot cannot give (no velocity limits, ...) names `.limits`."""
    params: dict[str, Any] = method.params
    return [
        named(scenario, f"{method.where}.limits",
              lambda name=name: LIMITS.entry(name).build(scenario, params))  # type: ignore[misc]
        for name in method.limits
    ]
