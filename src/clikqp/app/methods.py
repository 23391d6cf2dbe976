"""Turn a scenario's method rows into resolvers and run them on the scenario's work."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from clikqp.app.catalog import OBJECTIVES, RESOLVERS
from clikqp.app.scenario import MethodSpec, Scenario
from clikqp.app.scenario.build import build_limits
from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError, ModelInputError, ScenarioError
from clikqp.limits.base import Limit
from clikqp.metrics import compute_metrics, whole_body_metrics
from clikqp.objectives.posture import PostureObjective
from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.simulation import RunResult, simulate
from clikqp.tasks.base import Task
from clikqp.tracking import Tracking

NUMPY_SOLVER = "numpy"


def uses_qp_solver(spec: MethodSpec) -> bool:
    """Return True if the method's resolver runs on a QP solver (its catalog entry says)."""
    return RESOLVERS.entry(spec.resolver).can("qp_solver")


def method_solvers(scenario: Scenario, spec: MethodSpec) -> tuple[str, ...]:
    """Return the solvers a method runs with: its own, the scenario's, or numpy (no QP)."""
    if not uses_qp_solver(spec):
        return (NUMPY_SOLVER,)
    return (spec.solver,) if spec.solver else scenario.solvers


def objective_terms(
    scenario: Scenario, spec: MethodSpec, primary: Task | None = None
) -> list[ObjectiveTerm]:
    """Return the method's objective terms, each built through its catalog entry.

    `primary` (the first task) gives frame criteria such as manipulability their defaults.
    """
    return [
        ObjectiveTerm(
            OBJECTIVES.entry(objective.kind).build(scenario.model, objective.params, primary),
            objective.k0, objective.order,
        )
        for objective in spec.objectives
    ]


def posture_terms(
    scenario: Scenario, spec: MethodSpec, objectives: list[ObjectiveTerm]
) -> list[ObjectiveTerm]:
    """Return the attraction to the start posture (empty when its gain is 0).

    Its reference is shifted so that the start minimises posture plus the other objectives:
    q_ref = q0 + sum (k0 / k_p) grad Phi(q0).
    """
    if spec.posture_gain <= 0.0:
        return []
    start = Configuration(scenario.model, scenario.q0)
    # The objectives compare joint positions (nv,): q itself unless nq != nv (a floating base).
    reference = np.array(start.joint_positions, dtype=float)
    for term in objectives:
        reference += (term.gain / spec.posture_gain) * term.objective.compute_gradient(start)
    return [ObjectiveTerm(PostureObjective(reference), spec.posture_gain, spec.order)]


def hard_limits(scenario: Scenario, spec: MethodSpec) -> list[Limit]:
    """Return the hard limits a method asks for, each built through its catalog entry
    (a ScenarioError naming the row's `limits` field if the robot cannot give one)."""
    return build_limits(scenario, spec)


@dataclass
class Stack:
    """What a resolver is built from: the tasks, objectives and limits of one method row."""

    tasks: Sequence[Task]
    task_names: Sequence[str]
    objectives: list[ObjectiveTerm]
    posture: list[ObjectiveTerm]
    limits: list[Limit]
    solver: str
    fast: bool
    relax: bool
    level_names: tuple[tuple[str, ...], ...]
    method: str

    @property
    def all_objectives(self) -> list[ObjectiveTerm]:
        """Return the objective terms followed by the posture term."""
        return self.objectives + self.posture

    def levels(self) -> list[list[Task | ObjectiveTerm]]:
        """Return the hierarchical levels the level names describe (empty levels dropped)."""
        named: dict[str, Sequence[Task | ObjectiveTerm]] = {
            "task": list(self.tasks), "objective": self.objectives, "posture": self.posture,
            **{name: [task] for name, task in zip(self.task_names, self.tasks, strict=True)},
        }
        names = self.level_names or (("task",), ("objective", "posture"))
        built = [[item for name in level for item in named[name]] for level in names]
        built = [level for level in built if level]
        if not built:
            raise ModelInputError(f"method '{self.method}': every level is empty")
        return built


def build_resolver(
    scenario: Scenario, spec: MethodSpec, solver: str, tasks: Sequence[Task], fast: bool = True,
    limits: Sequence[Limit] | None = None,
) -> Resolver:
    """Return the resolver a method row describes, for the scenario's tasks, with a solver.

    With `on_failure` other than "raise" the resolver is wrapped in a FallbackResolver (at
    the acceleration level, the velocity-level resolver it wraps is). With `resolution =
    "acceleration"` it is an AccelerationResolution around the same catalog builder.
    `limits` are the row's hard limits if already built (`hard_limits`), else built here.
    """
    objectives = objective_terms(scenario, spec, tasks[0] if tasks else None)
    stack = Stack(
        tasks=tasks, task_names=scenario.task_names, objectives=objectives,
        posture=posture_terms(scenario, spec, objectives),
        limits=list(hard_limits(scenario, spec) if limits is None else limits),
        solver=solver, fast=fast, relax=scenario.start_outside_limits == "recover",
        level_names=spec.levels, method=spec.name,
    )
    if spec.resolution != "acceleration":
        return _with_fallback(spec, stack)

    def build(
        rows: Sequence[Task], terms: Sequence[ObjectiveTerm], limits: Sequence[Limit]
    ) -> Resolver:
        return _with_fallback(spec, replace(
            stack, tasks=rows, objectives=list(terms), posture=[], limits=list(limits),
            level_names=acceleration_levels(spec.levels),
        ))

    return AccelerationResolution(
        build, stack.tasks, stack.all_objectives, stack.limits,
        self_motion_gain=spec.params.get("self_motion_gain"), initial=_with_fallback(spec, stack),
    )


def acceleration_levels(levels: tuple[tuple[str, ...], ...]) -> tuple[tuple[str, ...], ...]:
    """Return hierarchical level names for the acceleration level's stack.

    The objectives and the posture merge into one damped self-motion term, "objective":
    it takes the first level that named either, or a last level of its own, so that the
    self-motion is damped whatever the levels.
    """
    if not levels:
        return ()
    merged: list[tuple[str, ...]] = []
    placed = False
    for level in levels:
        names = []
        for name in level:
            if name in ("objective", "posture"):
                if placed:
                    continue
                name, placed = "objective", True
            if name not in names:
                names.append(name)
        if names:
            merged.append(tuple(names))
    return tuple(merged) if placed else (*merged, ("objective",))


def _with_fallback(spec: MethodSpec, stack: Stack) -> Resolver:
    """Return the catalog's resolver of the stack, wrapped as `on_failure` asks."""
    resolver = _build_core(spec, stack)
    if spec.on_failure == "raise":
        return resolver
    fallback = None
    if spec.fallback_solver is not None:
        fallback = _build_core(spec, replace(stack, solver=spec.fallback_solver))
    return FallbackResolver(resolver, fallback, mode=spec.on_failure)


def _build_core(spec: MethodSpec, stack: Stack) -> Resolver:
    resolver: Resolver = RESOLVERS.entry(spec.resolver).build(stack, spec.params)
    return resolver


@dataclass(frozen=True)
class BuiltJob:
    """What one job runs: its fresh tasks, the trackings that feed them, its resolver."""

    tasks: list[Task]
    trackings: list[Tracking]
    resolver: Resolver
    limits: list[Limit]  # the hard limits the resolver holds


def build_job(
    scenario: Scenario, spec: MethodSpec, solver: str, fast: bool = True
) -> BuiltJob:
    """Return the tasks, trackings and resolver of one method row and solver, built once.

    Raises:
        ScenarioError: naming the file and the field (the task, the row's `limits`, or the
            row itself) of a library error met while building.
    """
    tasks, trackings = scenario.make_tasks()
    if spec.resolution == "acceleration":
        for task_spec, task in zip(scenario.task_specs, tasks, strict=True):
            problem = task.acceleration_problem()
            if problem:
                raise ScenarioError(
                    str(scenario.path), task_spec.field,
                    f"{problem} ({spec.where} has resolution = 'acceleration')",
                )
    limits = hard_limits(scenario, spec)
    try:
        resolver = build_resolver(scenario, spec, solver, tasks, fast=fast, limits=limits)
    except ScenarioError:
        raise
    except ClikqpError as exc:
        raise ScenarioError(
            str(scenario.path), spec.where,
            f"method '{spec.name}' cannot be built with solver '{solver}': {exc}",
        ) from exc
    return BuiltJob(tasks, trackings, resolver, limits)


def run_method(
    scenario: Scenario, spec: MethodSpec, solver: str, fast: bool = True,
    job: BuiltJob | None = None,
) -> tuple[RunResult, dict]:
    """Return the run and its metrics for one method row and solver on the scenario.

    Args:
        scenario: the scenario.
        spec: the method row.
        solver: the QP solver's name ("numpy" for the resolvers without one).
        fast: use the compiled step kernels where they apply.
        job: the job's objects if already built (`build_job`), else built here.

    Returns:
        The run and its metrics (a dict, as `clikqp run` writes them).
    """
    built = build_job(scenario, spec, solver, fast=fast) if job is None else job
    trackings, resolver = built.trackings, built.resolver
    run = simulate(
        scenario.model, resolver, scenario.q0, trackings, scenario.duration, scenario.dt,
        allow_start_outside_limits=scenario.start_outside_limits == "recover",
    )
    metrics: dict[str, Any] = {
        "method": spec.name, "resolver": spec.resolver, "solver": solver,
        "resolution": spec.resolution, "limits": list(spec.limits),
    }
    geometry = None if scenario.collision is None else scenario.collision.geometry(scenario.model)
    metrics.update(compute_metrics(run, geometry))
    metrics.update(whole_body_metrics(run, built.tasks, built.limits))
    metrics["events"] = run.events
    return run, metrics
