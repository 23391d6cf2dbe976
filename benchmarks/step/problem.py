"""The work: each robot's scenario, the method row of each resolver, its targets sampled once.

``CASES`` maps a robot name to its scenario file and the scenario rows timed for it; a new
configuration (say the Panda with a collision limit) is one more entry here or in its own
module (see benchmarks/README.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.step.floor.kinematics import (
    ClosedFormKinematics,
    PinocchioDrift,
    PinocchioKinematics,
    RevoluteChainDrift,
)
from benchmarks.step.floor.spec import (
    AccelerationSpec,
    DriftFunction,
    FloorProblem,
    JointSpec,
    KinematicsFunction,
    ResolverSpec,
    Targets,
    TaskSpec,
)
from clikqp.app.methods import build_resolver
from clikqp.app.scenario import MethodSpec, Scenario, load_scenario
from clikqp.configuration import Configuration
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHTableArm
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.base import Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tracking import Tracking
from clikqp.trajectories import Trajectory

REPO = Path(__file__).resolve().parents[2]
WQP_METHOD = "WQP OM A + bounds"
HQP_METHOD = "HQP OM A + bounds"
NUMPY = "numpy"  # the "solver" of the resolvers that run on no QP solver
# The acceleration-level rows of every scenario: the resolver name (as --resolvers takes it)
# -> the scenario row. Their resolver names end in ACCELERATION_SUFFIX.
ACCELERATION_SUFFIX = "_acceleration"
ACCELERATION_ROWS = {
    "projected_gradient_acceleration": "acc PG OM A",
    "weighted_qp_acceleration": "acc WQP OM A + bounds",
    "hierarchical_qp_acceleration": "acc HQP OM A + bounds",
}


def _without_box_or_objective(spec: MethodSpec) -> MethodSpec:
    """Return the weighted least norm's row: the same task, no objective and no hard limits
    (its weights from Chan and Dubey's criterion keep the joints from their limits)."""
    return dataclasses.replace(spec, name="WLN", resolver="weighted_least_norm", solver=None,
                               objective="none", objectives=(), limits=(), k0=0.0, order=1)


# The rows made from each case's weighted-QP row: the resolver's name (as --resolvers takes
# it) -> the row. The projected gradient and SNS keep its objective (OM A, order 2, same k0);
# SNS keeps its position and velocity box too. A row of the scenario file itself (as the
# acceleration rows) is an entry of CaseSpec.rows instead. clikqp's runner builds either
# through build_resolver, and floor_problem's ValueError for a kind the floor does not
# implement times it without a floor (floor_skipped).
DERIVED: dict[str, Callable[[MethodSpec], MethodSpec]] = {
    "projected_gradient": lambda spec: dataclasses.replace(
        spec, name="PG OM A order 2", resolver="projected_gradient", limits=(), solver=None),
    "sns": lambda spec: dataclasses.replace(
        spec, name="SNS OM A + bounds", resolver="sns", solver=None),
    "weighted_least_norm": _without_box_or_objective,
}


def resolver_names() -> tuple[str, ...]:
    """Return the rows --resolvers can name: the scenario's QP rows and every DERIVED one
    (read when called, so that an extension's entries count)."""
    return tuple(dict.fromkeys(("projected_gradient", "weighted_qp", "hierarchical_qp",
                                *DERIVED, *ACCELERATION_ROWS)))


def is_acceleration_row(resolver: str) -> bool:
    """Return whether the row named `resolver` runs at the acceleration level."""
    return resolver.endswith(ACCELERATION_SUFFIX)


@dataclass(frozen=True)
class CaseSpec:
    """A robot of the benchmark: its scenario file and the scenario row of each QP resolver."""

    scenario: Path
    rows: dict[str, str] = field(
        default_factory=lambda: {"weighted_qp": WQP_METHOD, "hierarchical_qp": HQP_METHOD,
                                 **ACCELERATION_ROWS}
    )
    derived: tuple[str, ...] | None = None  # rows made from the WQP row (None: all of DERIVED)


CASES: dict[str, CaseSpec] = {
    "panda": CaseSpec(REPO / "tasks" / "panda_pose.toml"),
    "planar3": CaseSpec(REPO / "tasks" / "paper_planar3.toml"),
    "spatial4": CaseSpec(REPO / "tasks" / "paper_spatial4.toml"),
}


def sample_targets(trajectory: Trajectory, dt: float, count: int) -> Targets:
    """Return the samples of `trajectory` at k dt for k = 0 .. count - 1."""
    samples = [trajectory.sample(k * dt) for k in range(count)]
    return Targets(
        position=np.array([s.position for s in samples]),
        velocity=np.array([s.velocity for s in samples]),
        rotation=np.array([s.rotation for s in samples]),
        angular_velocity=np.array([s.angular_velocity for s in samples]),
        acceleration=np.array([s.acceleration for s in samples]),
        angular_acceleration=np.array([s.angular_acceleration for s in samples]),
    )


@dataclass
class Case:
    """One robot: its scenario, the method row of each resolver, the sampled targets."""

    robot: str
    scenario: Scenario
    specs: dict[str, MethodSpec]
    targets: Targets

    @property
    def dt(self) -> float:
        """Return the control period (s)."""
        return self.scenario.dt

    @property
    def model(self) -> RobotModel:
        """Return the robot model."""
        return self.scenario.model

    @property
    def q0(self) -> np.ndarray:
        """Return the start configuration (a copy)."""
        return np.array(self.scenario.q0, dtype=float)

    def describe(self) -> str:
        """Return a one-line description of the robot, task, objective and bounds."""
        spec, task = self.specs["weighted_qp"], self.scenario.task_spec
        rows = "pose (6 rows)" if task["type"] == "pose" else (
            f"position {''.join(task.get('axes', ('x', 'y', 'z')))} "
            f"({len(task.get('axes', 'xyz'))} rows)"
        )
        return (
            f"{self.robot}: {self.model.nq} joints, {rows} task K={task['gain']:g}/s, "
            f"{spec.objective.replace('om_a', 'OM A')} order {spec.order} k0={spec.k0:g}, "
            f"hard bounds {'+'.join(spec.limits)}, dt={self.dt * 1e3:g} ms "
            f"(scenario {self.scenario.path.relative_to(REPO)})"
        )


def load_case(robot: str, count: int) -> Case:
    """Return the case of `robot` with targets for `count` steps."""
    case_spec = CASES[robot]
    scenario = load_scenario(case_spec.scenario)
    by_name = {spec.name: spec for spec in scenario.methods}
    specs = {resolver: by_name[row] for resolver, row in case_spec.rows.items()}
    for name in DERIVED if case_spec.derived is None else case_spec.derived:
        specs[name] = DERIVED[name](specs["weighted_qp"])
    return Case(robot, scenario, specs, sample_targets(scenario.trajectory, scenario.dt, count))


def make_clikqp(case: Case, resolver: str, solver: str) -> tuple[Resolver, Tracking]:
    """Return a fresh clikqp resolver and the tracking that feeds its primary task."""
    tasks, trackings = case.scenario.make_tasks()
    spec = case.specs[resolver]
    built = build_resolver(case.scenario, spec, solver if solver != NUMPY else "daqp", tasks)
    return built, trackings[0]


# ----------------------------------------------------------------------------------------------
# The floor's problem: the numbers read once from the scenario and the resolver
# ----------------------------------------------------------------------------------------------


# The resolvers the floor implements, and those among them that take the position + velocity box.
FLOOR_KINDS = ("projected_gradient", "weighted_qp", "hierarchical_qp", "sns",
               "weighted_least_norm")
BOUNDED = ("weighted_qp", "hierarchical_qp", "sns")
ACCELERATION_FLOOR_KINDS = ("projected_gradient", "weighted_qp", "hierarchical_qp")
ACCELERATION_LIMITS = {"position", "velocity", "acceleration"}


def start_velocity(case: Case, resolver: str, solver: str) -> np.ndarray:
    """Return the start velocity (nv,) rad/s that simulate gives the acceleration-level row
    at q0: a fresh resolver's initial_velocity at t = 0 (the velocity-level solution)."""
    built, tracking = make_clikqp(case, resolver, solver)
    if not isinstance(built, AccelerationResolution):
        raise TypeError(f"{resolver} is not an acceleration-level row")
    tracking.update(0.0)
    return np.array(built.initial_velocity(Configuration(case.model, case.q0), 0.0, case.dt))


def _floor_kinematics(model: RobotModel) -> KinematicsFunction:
    """Return the floor's kinematics: Pinocchio for a Pinocchio arm, else the closed form."""
    if isinstance(model, PinocchioArm):
        probe = model.middle + 0.3 * (model.upper - model.lower)
        return PinocchioKinematics(model.model, model.frame_id, probe)
    return ClosedFormKinematics(model.kinematics, model.nq)


def _floor_drift(model: RobotModel) -> DriftFunction:
    """Return the floor's drift: Pinocchio's classical acceleration for a Pinocchio arm, the
    revolute chain's formula for a DH arm; ValueError for any other."""
    if isinstance(model, PinocchioArm):
        return PinocchioDrift(model.model, model.frame_id)
    if isinstance(model, DHTableArm) and not np.any(model.table[:, 4]):
        return RevoluteChainDrift(model.nv)
    raise ValueError(f"the floor has no drift for a {type(model).__name__} (revolute DH arms "
                     "and Pinocchio arms only)")


def _floor_task(task: Mapping[str, Any]) -> TaskSpec:
    """Return the floor's task numbers; raise ValueError for what the floor does not implement."""
    if task["type"] == "pose":
        if task["orientation_error"] != "log" or (
            task["position_cost"], task["orientation_cost"]) != (1.0, 1.0):
            raise ValueError("the floor implements the log error with unit costs")
        return TaskSpec("pose", task["gain"], orientation_gain=task["orientation_gain"])
    if task["type"] == "position":
        return TaskSpec("position", task["gain"], axes=tuple(task["axes"]))
    raise ValueError(f"the floor has no task of type {task['type']!r}")


def _floor_joints(model: RobotModel, spec: MethodSpec, resolver: str) -> JointSpec:
    """Return the joint range and bound parameters of the method row."""
    expected = ACCELERATION_LIMITS if is_acceleration_row(resolver) else {"position", "velocity"}
    kind = spec.resolver if is_acceleration_row(resolver) else resolver
    if spec.limits and set(spec.limits) != expected:
        raise ValueError(f"the floor expects the limits {sorted(expected)}, got {spec.limits}")
    if not spec.limits and kind in BOUNDED:
        raise ValueError(f"the floor's {resolver} expects {sorted(expected)} limits")
    if resolver == "weighted_least_norm" and not np.isfinite(model.upper - model.lower).all():
        raise ValueError("the floor's weighted least norm expects finite joint limits")
    return JointSpec(
        lower=model.lower, upper=model.upper,
        velocity_limit=spec.velocity_limit_scale * model.velocity_limit,
        margin=spec.position_limit_margin, position_gain=spec.position_limit_gain,
    )


def _resolver_numbers(reference: Resolver, numbers: ResolverSpec) -> ResolverSpec:
    """Return `numbers` with the QP parameters of clikqp's (velocity-level) resolver."""
    if isinstance(reference, SaturationInNullSpace):
        return dataclasses.replace(numbers, rank_tolerance=reference.rank_tolerance)
    if isinstance(reference, WeightedQP):
        return dataclasses.replace(numbers, regularization=reference.regularization)
    if isinstance(reference, HierarchicalQP):
        return dataclasses.replace(numbers, level_regularization=reference.level_regularization,
                                   rank_tolerance=reference.rank_tolerance)
    return numbers


def _floor_resolver(case: Case, resolver: str, solver: str) -> ResolverSpec:
    """Return the resolver numbers, the QP parameters read from clikqp's resolver."""
    spec = case.specs[resolver]
    accelerating = is_acceleration_row(resolver)
    kind = spec.resolver if accelerating else resolver
    if kind not in (ACCELERATION_FLOOR_KINDS if accelerating else FLOOR_KINDS):
        raise ValueError(f"the floor has no resolver {resolver!r}")
    wanted = "none" if kind == "weighted_least_norm" else "om_a"
    if spec.objective != wanted or spec.posture_gain:
        raise ValueError(f"the floor's {resolver} implements objective {wanted!r} without "
                         "posture term")
    reference, tracking = make_clikqp(case, resolver, solver)
    if tracking.task.weight != 1.0:
        raise ValueError("the floor implements a task weight of 1")
    numbers = ResolverSpec(kind, k0=spec.k0, order=spec.order, damping=spec.damping)
    if isinstance(reference, AccelerationResolution):
        inner = reference.inner
        return _resolver_numbers(getattr(inner, "primary", inner), numbers)
    return _resolver_numbers(reference, numbers)


def _acceleration_spec(case: Case, resolver: str, solver: str) -> tuple[AccelerationSpec,
                                                                        TaskSpec]:
    """Return the acceleration level's numbers and the task's gains K_P, K_D (per row)."""
    model, spec = case.model, case.specs[resolver]
    limit = getattr(model, "acceleration_limit", None)
    if limit is None or not np.isfinite(limit).all():
        raise ValueError("the floor's viable box expects finite acceleration limits")
    if not np.isfinite(model.upper - model.lower).all():
        raise ValueError("the floor's viable box expects finite joint limits")
    reference, tracking = make_clikqp(case, resolver, solver)
    assert isinstance(reference, AccelerationResolution)
    task = tracking.task
    numbers = AccelerationSpec(
        acceleration_limit=np.array(limit, dtype=float),
        self_motion_gain=reference.self_motion_gain,
        velocity0=start_velocity(case, resolver, solver),
        bounded=bool(spec.limits),
    )
    gains = dataclasses.replace(_floor_task(case.scenario.task_spec),
                                kp=np.array(task.kp, dtype=float),
                                kd=np.array(task.kd, dtype=float))
    return numbers, gains


def floor_problem(case: Case, resolver: str, solver: str) -> FloorProblem:
    """Return the floor's problem for one configuration; ValueError if it has none."""
    spec = case.specs[resolver]
    task = _floor_task(case.scenario.task_spec)
    numbers = _floor_resolver(case, resolver, solver)
    model = case.model
    problem = FloorProblem(
        dt=case.dt, joints=_floor_joints(model, spec, resolver), task=task, resolver=numbers,
        targets=case.targets, kinematics=lambda: _floor_kinematics(model),
    )
    if not is_acceleration_row(resolver):
        return problem
    _floor_drift(model)  # refuses a model the floor has no drift for, now
    acceleration, gains = _acceleration_spec(case, resolver, solver)
    return dataclasses.replace(problem, task=gains, acceleration=acceleration,
                               drift=lambda: _floor_drift(model))
