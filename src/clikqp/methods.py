"""Turn a scenario's method rows into resolvers and run them on the scenario's work."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.metrics import compute_metrics
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective, equilibrium_reference
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.scenario import MethodSpec, Scenario
from clikqp.simulation import RunResult, simulate
from clikqp.tasks.base import Task

NUMPY_SOLVER = "numpy"


def method_solvers(scenario: Scenario, spec: MethodSpec) -> tuple[str, ...]:
    """Return the solvers a method runs with: its own, the scenario's, or numpy for PG."""
    if spec.resolver == "projected_gradient":
        return (NUMPY_SOLVER,)
    return (spec.solver,) if spec.solver else scenario.solvers


def objective_terms(scenario: Scenario, spec: MethodSpec) -> list[ObjectiveTerm]:
    """Return the joint-limit objective term of a method (empty for free motion)."""
    model = scenario.model
    if spec.objective == "om_a":
        return [ObjectiveTerm(LiegeoisObjective(model.lower, model.upper), spec.k0, spec.order)]
    if spec.objective == "om_b":
        objective = PNormObjective(model.lower, model.upper, spec.p)
        return [ObjectiveTerm(objective, spec.k0, spec.order)]
    return []


def posture_terms(
    scenario: Scenario, spec: MethodSpec, objectives: list[ObjectiveTerm]
) -> list[ObjectiveTerm]:
    """Return the attraction to the start posture (empty when its gain is 0).

    Its reference is shifted so that the start minimises posture plus joint-limit objective.
    """
    if spec.posture_gain <= 0.0:
        return []
    reference = equilibrium_reference(
        scenario.q0, spec.posture_gain, [(term.objective, term.gain) for term in objectives]
    )
    return [ObjectiveTerm(PostureObjective(reference), spec.posture_gain, spec.order)]


def hard_limits(scenario: Scenario, spec: MethodSpec) -> list[Limit]:
    """Return the hard velocity bounds a method asks for."""
    model = scenario.model
    limits: list[Limit] = []
    if "position" in spec.limits:
        limits.append(PositionLimit(
            model.lower, model.upper, spec.position_limit_gain, spec.position_limit_margin
        ))
    if "velocity" in spec.limits:
        limits.append(VelocityLimit(model.velocity_limit, spec.velocity_limit_scale))
    return limits


def build_resolver(
    scenario: Scenario, spec: MethodSpec, solver: str, tasks: Sequence[Task], fast: bool = True
) -> Resolver:
    """Return the resolver a method row describes, for the scenario's tasks, with a solver.

    With `on_failure` other than "raise" the resolver is wrapped in a FallbackResolver.
    """
    resolver = _build_core(scenario, spec, solver, tasks, fast)
    if spec.on_failure == "raise":
        return resolver
    fallback = None
    if spec.fallback_solver is not None:
        fallback = _build_core(scenario, spec, spec.fallback_solver, tasks, fast)
    return FallbackResolver(resolver, fallback, mode=spec.on_failure)


def _build_core(
    scenario: Scenario, spec: MethodSpec, solver: str, tasks: Sequence[Task], fast: bool
) -> Resolver:
    objectives = objective_terms(scenario, spec)
    posture = posture_terms(scenario, spec, objectives)
    if spec.resolver == "projected_gradient":
        return ProjectedGradient(tasks, objectives + posture, damping=spec.damping)
    limits = hard_limits(scenario, spec)
    relax = scenario.start_outside_limits == "recover"
    if spec.resolver == "weighted_qp":
        return WeightedQP(
            tasks, objectives + posture, limits, solver=solver,
            regularization=spec.regularization, fast=fast, relax_bounds=relax,
        )
    named: dict[str, Sequence[Task | ObjectiveTerm]] = {
        "task": list(tasks), "objective": objectives, "posture": posture,
        **{name: [task] for name, task in zip(scenario.task_names, tasks, strict=True)},
    }
    levels = spec.levels or (("task",), ("objective", "posture"))
    built = []
    for level in levels:
        items = [item for name in level for item in named[name]]
        if items:
            built.append(items)
    if not built:
        raise ModelInputError(f"method '{spec.name}': every level is empty")
    return HierarchicalQP(built, limits, solver=solver, fast=fast, relax_bounds=relax)


def run_method(
    scenario: Scenario, spec: MethodSpec, solver: str, fast: bool = True
) -> tuple[RunResult, dict]:
    """Return the run and its metrics for one method row and solver on the scenario."""
    tasks, trackings = scenario.make_tasks()
    resolver = build_resolver(scenario, spec, solver, tasks, fast=fast)
    run = simulate(
        scenario.model, resolver, scenario.q0, trackings, scenario.duration, scenario.dt,
        allow_start_outside_limits=scenario.start_outside_limits == "recover",
    )
    metrics: dict[str, Any] = {"method": spec.name, "resolver": spec.resolver, "solver": solver}
    metrics.update(compute_metrics(run))
    metrics["events"] = run.events
    return run, metrics
