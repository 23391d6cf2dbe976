"""Library inputs broken directly: trajectories, configurations, models, limits, objectives,
tasks and resolvers built with wrong shapes, types, signs or values, and runs fed bad targets."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import (
    ClikqpError,
    InfeasibleQPError,
    ModelInputError,
    NonFiniteError,
    SolverFailureError,
    SolverNotAvailableError,
    StartOutsideLimitsError,
    TargetNotSetError,
)
from clikqp.ik import solve_ik
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.planar import PlanarArm
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective
from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve, Sample, Trajectory
from tests.bad_inputs._common import ELLIPSE, START, ellipse_task, mentions, planar_arm
from tests.bad_inputs.cases import Case, register
from tests.helpers import at, following

AREA = "library API"
ARM = planar_arm()


def _call(build: Callable[[], object], _workdir: Path) -> str:
    result = build()
    return f"returns {_describe(result)}"


def _describe(result: object) -> str:
    if isinstance(result, np.ndarray):
        return f"an array {np.round(result, 6).tolist()}"
    return type(result).__name__


def api(label: str, build: Callable[[], object], error: type[ClikqpError] | None = ModelInputError,
        fragment: str = "", gap: str | None = None, area: str = AREA) -> Case:
    """A case calling build(): it must raise `error` (or return, for error None)."""
    return Case(label, area, partial(_call, build), error, fragment, gap)


def step(resolver_factory: Callable[[PositionTask], object], q: np.ndarray = START,
         dt: float = 1e-3, model: PlanarArm | ModifiedDHArm = ARM) -> Callable[[], object]:
    """Return a call of one resolver step at q (rad) on `model` tracking the ellipse."""
    def build() -> object:
        resolver = resolver_factory(at(ellipse_task(), 0.0))
        return resolver.velocity(Configuration(model, q), 0.0, dt)  # type: ignore[attr-defined]
    return build


def run(resolver_factory: Callable[[PositionTask], object], duration: float = 0.1,
        dt: float = 0.01, q0: np.ndarray = START, **options: object) -> Callable[[], object]:
    """Return a call of simulate() on case A's arm and ellipse."""
    def build() -> object:
        task = ellipse_task()
        resolver = resolver_factory(task)
        return simulate(ARM, resolver, q0, task.tracking, duration, dt, **options)  # type: ignore[arg-type]
    return build


def spatial_arm() -> ModifiedDHArm:
    links = [DHLink(0.0, 0.0), DHLink(-np.pi / 2, 0.1), DHLink(0.0, 0.25), DHLink(0.0, 0.2)]
    return ModifiedDHArm(links, np.deg2rad([-360, -120, -100, -160]),
                         np.deg2rad([360, 90, 90, 160]), tool=(0.2, 0.0, 0.0))


# ----------------------------------------------------------------------------------------------
# Trajectories
# ----------------------------------------------------------------------------------------------

register(
    api("ClosedCurve(center=[nan, 0.4, 0])", lambda: ClosedCurve(2.0, [np.nan, 0.4, 0.0])),
    api("ClosedCurve(cos=[[inf, 0, 0]])",
        lambda: ClosedCurve(2.0, [0, 0, 0], cos=[[np.inf, 0, 0]])),
    api("ClosedCurve(period=nan)", lambda: ClosedCurve(np.nan, [0.0, 0.4, 0.0])),
    api("ClosedCurve(rotation_amplitude=nan)",
        lambda: ClosedCurve(2.0, [0.0, 0.4, 0.0], rotation_amplitude=float("nan"))),
    api("ClosedCurve(period=0)", lambda: ClosedCurve(0.0, [0.0, 0.4, 0.0])),
    api("ClosedCurve(period=-2)", lambda: ClosedCurve(-2.0, [0.0, 0.4, 0.0])),
    api("ClosedCurve(center=[0, 0.4]) (2 numbers)", lambda: ClosedCurve(2.0, [0.0, 0.4])),
    api("ClosedCurve(cos=[[-0.2, 0]]) (a harmonic of 2 numbers)",
        lambda: ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0.0]])),
    api("ClosedCurve(cos=[[1, 0, 0]], sin=[[0, 1, 0], [0, 0, 1]]) (unequal harmonics)",
        lambda: ClosedCurve(2.0, [0, 0, 0], cos=[[1, 0, 0]], sin=[[0, 1, 0], [0, 0, 1]]),
        None, "returns ClosedCurve"),
    api('ClosedCurve(center="abc")', lambda: ClosedCurve(2.0, "abc")),  # type: ignore[arg-type]
)


# ----------------------------------------------------------------------------------------------
# Targets that turn NaN or inf during a run
# ----------------------------------------------------------------------------------------------


class NaNAfter(Trajectory):
    """The ellipse, but NaN (or inf) from time `after` (s) on."""

    period = 2.0

    def __init__(self, after: float, value: float = float("nan")) -> None:
        self.after, self.value = after, value

    def evaluate(self, t: float) -> Sample:
        exact = ELLIPSE.sample(t)  # an independent copy: the curve's cached one stays intact
        if t >= self.after - 1e-12:
            exact.position = np.full(3, self.value)
        return exact

    sample = evaluate


def bad_target_run(make: Callable[[PositionTask], object], after: float, value: float,
                   _workdir: Path) -> str:
    task = following(NaNAfter(after, value), axes=("x", "y"), gain=100.0)
    resolver = make(task)
    result = simulate(ARM, resolver, START, task.tracking, duration=1.0, dt=0.01)  # type: ignore[arg-type]
    events = getattr(resolver, "events", [])
    return (f"runs to the end: position_error[-1] = {result.position_error[-1]}, "
            f"{len(events)} events")


def _bounded_qp(task: PositionTask) -> WeightedQP:
    return WeightedQP([task], limits=[VelocityLimit([3.0] * 3)], solver="daqp")


register(
    Case("a trajectory that returns NaN from t = 0.5 s (projected gradient)", AREA,
         partial(bad_target_run, lambda task: ProjectedGradient([task]), 0.5, float("nan")),
         NonFiniteError, "step 50, t=0.5 s: "),
    Case("a trajectory that returns inf from t = 0.5 s (weighted QP, daqp, bounds)", AREA,
         partial(bad_target_run, _bounded_qp, 0.5, float("inf")), SolverFailureError,
         "step 50, t=0.5 s: "),
    Case("a trajectory that returns inf from t = 0.5 s, weighted QP wrapped in "
         "FallbackResolver(mode='hold')", AREA,
         partial(bad_target_run, lambda task: FallbackResolver(_bounded_qp(task), mode="hold"),
                 0.5, float("inf")), NonFiniteError, "step 50, t=0.5 s: "),
    Case("a trajectory that returns NaN only at the last sample t = duration", AREA,
         partial(bad_target_run, lambda task: ProjectedGradient([task]), 1.0, float("nan")),
         NonFiniteError, "step 100, t=1 s: the desired trajectory is not finite"),
)


# ----------------------------------------------------------------------------------------------
# Configurations
# ----------------------------------------------------------------------------------------------


def _complex_configuration() -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
        return Configuration(ARM, np.array([1j, 0.0, 0.0]))


def _short_update() -> object:
    config = Configuration(ARM, START)
    config.update(np.zeros(2))
    return config.q


register(
    api("q of shape (2,) for a 3-joint arm", lambda: Configuration(ARM, np.zeros(2))),
    api("q of shape (3, 1)", lambda: Configuration(ARM, np.zeros((3, 1)))),
    api('q = "abc"', lambda: Configuration(ARM, "abc")),  # type: ignore[arg-type]
    api("q = [nan, 0, 0]", lambda: Configuration(ARM, [np.nan, 0.0, 0.0])),  # type: ignore[arg-type]
    api("q = [0, inf, 0] passed to simulate",
        run(lambda task: ProjectedGradient([task]), q0=np.array([0.0, np.inf, 0.0]))),
    api("q = np.array([1j, 0, 0]) (complex dtype)", _complex_configuration),
    api('q = ["1", "2", "3"] (strings)',
        lambda: Configuration(ARM, ["1", "2", "3"])),  # type: ignore[arg-type]
    api("Configuration.update with a vector of 2 for a 3-joint arm", _short_update),
    api("Configuration.update with [nan, 0, 0]",
        lambda: Configuration(ARM, START).update(np.array([np.nan, 0.0, 0.0]))),
    api("simulate from q of shape (4,) on a 3-joint arm",
        run(lambda task: ProjectedGradient([task]), q0=np.zeros(4))),
)


# ----------------------------------------------------------------------------------------------
# Models
# ----------------------------------------------------------------------------------------------

register(
    api("PlanarArm(velocity_limit=[0, 1, 1])", lambda: planar_arm([0.0, 1.0, 1.0])),
    api("PlanarArm(link_lengths=[])", lambda: PlanarArm([], [], [])),
    api("PlanarArm(link_lengths=[0.5, nan, 0.3])",
        lambda: PlanarArm([0.5, np.nan, 0.3], ARM.lower, ARM.upper)),
    api("PlanarArm with 2 lower limits for 3 links",
        lambda: PlanarArm([0.5, 0.4, 0.3], ARM.lower[:2], ARM.upper)),
    api("PlanarArm with lower > upper for one joint",
        lambda: PlanarArm([0.5, 0.4, 0.3], ARM.upper, ARM.lower)),
    api("PlanarArm(velocity_limit=[1, 1]) (2 numbers for 3 joints)",
        lambda: planar_arm([1.0, 1.0])),
    api("ModifiedDHArm([]) (no links)", lambda: ModifiedDHArm([], [], [])),
    api("ModifiedDHArm with 3 lower limits for 4 links",
        lambda: ModifiedDHArm(spatial_arm().links, np.zeros(3), np.ones(4))),
)


# ----------------------------------------------------------------------------------------------
# Limits and objectives: shapes, signs
# ----------------------------------------------------------------------------------------------

LIMIT_SHAPE_FIX = (
    "{where}: check that lower and upper (and the bound) are 1-D of one length n, and that "
    "n == config.nq at the first step, raising ModelInputError naming the argument and shape"
)


def limit_with_model(limit_factory: Callable[[], object]) -> Callable[[], object]:
    """A weighted QP step with the limit on the 3-joint arm."""
    return step(lambda task: WeightedQP([task], limits=[limit_factory()]))  # type: ignore[list-item]


register(
    api("VelocityLimit([1, -1, 1])", lambda: VelocityLimit([1, -1, 1])),  # type: ignore[arg-type]
    api("VelocityLimit([1, 1, 1], scale=nan)",
        lambda: VelocityLimit([1, 1, 1], scale=np.nan)),  # type: ignore[arg-type]
    api("PositionLimit(lower, upper, gain=0)",
        lambda: PositionLimit(ARM.lower, ARM.upper, gain=0.0)),
    api("PositionLimit(lower, upper, gain=nan)",
        lambda: PositionLimit(ARM.lower, ARM.upper, gain=np.nan)),
    api("PositionLimit(lower, upper, margin=nan)",
        lambda: PositionLimit(ARM.lower, ARM.upper, margin=np.nan)),
    api("PositionLimit with 2 lower and 3 upper limits",
        lambda: PositionLimit(ARM.lower[:2], ARM.upper)),
    api("PositionLimit of 2 joints used with a 3-joint arm",
        limit_with_model(lambda: PositionLimit(ARM.lower[:2], ARM.upper[:2]))),
    api("VelocityLimit of 4 joints used with a 3-joint arm",
        limit_with_model(lambda: VelocityLimit([1.0] * 4))),
    api("VelocityLimit([[1, 1, 1]]) (2-D)", lambda: VelocityLimit([[1.0, 1.0, 1.0]])),
    api("LiegeoisObjective with lower > upper", lambda: LiegeoisObjective(ARM.upper, ARM.lower)),
    api("LiegeoisObjective with inf limits: those joints are ignored (zero gradient)",
        lambda: np.abs(LiegeoisObjective(np.full(3, -np.inf), np.full(3, np.inf)).gradient(START)),
        None, "returns an array [0.0, 0.0, 0.0]"),
    api("LiegeoisObjective with 2 lower and 3 upper limits",
        lambda: LiegeoisObjective(ARM.lower[:2], ARM.upper), fragment="2 lower and 3 upper"),
    api("PNormObjective with 2-D limits",
        lambda: PNormObjective(ARM.lower[None], ARM.upper[None]), fragment="shape (1, 3)"),
    api('LiegeoisObjective(lower="abc")',
        lambda: LiegeoisObjective("abc", ARM.upper),  # type: ignore[arg-type]
        fragment="lower must be numbers"),
    api("PNormObjective(p=1)", lambda: PNormObjective(ARM.lower, ARM.upper, 1.0)),
    api("PNormObjective(p=inf)", lambda: PNormObjective(ARM.lower, ARM.upper, np.inf)),
    api("PNormObjective(p=nan)", lambda: PNormObjective(ARM.lower, ARM.upper, np.nan)),
    api("PostureObjective reference of 2 joints used with a 3-joint arm",
        step(lambda task: ProjectedGradient(
            [task], [ObjectiveTerm(PostureObjective(np.zeros(2)), 10.0)]))),
    api("PostureObjective(reference=[nan, 0, 0])",
        lambda: PostureObjective(np.array([np.nan, 0.0, 0.0]))),
    api("ObjectiveTerm(gain=-1)", lambda: ObjectiveTerm(LiegeoisObjective(ARM.lower, ARM.upper),
                                                        -1.0)),
    api("ObjectiveTerm(gain=nan)", lambda: ObjectiveTerm(LiegeoisObjective(ARM.lower, ARM.upper),
                                                         np.nan)),
    api("ObjectiveTerm(order=3)", lambda: ObjectiveTerm(LiegeoisObjective(ARM.lower, ARM.upper),
                                                        1.0, order=3)),
)


# ----------------------------------------------------------------------------------------------
# Tasks
# ----------------------------------------------------------------------------------------------

register(
    api('PositionTask(axes=("x", "w"))', lambda: PositionTask(axes=("x", "w"))),
    api("PositionTask(axes=())", lambda: PositionTask(axes=())),
    api("PositionTask(gain=-100)", lambda: PositionTask(gain=-100.0)),
    api("PositionTask(gain=nan)", lambda: PositionTask(gain=np.nan)),
    api("PositionTask(weight=-1)", lambda: PositionTask(weight=-1.0)),
    api("PositionTask(frame=3)", lambda: PositionTask(frame=3)),  # type: ignore[arg-type]
    api('PositionTask(frame="elbow") stepped on the planar arm',
        step(lambda task: WeightedQP([task, PositionTask("elbow", gain=1.0)])),
        fragment="unknown frame 'elbow'"),
    api("PositionTask.set_target([0, 1]) (2 numbers)",
        lambda: PositionTask().set_target([0.0, 1.0]), fragment="target position"),
    api("PositionTask.set_target([nan, 0, 0])",
        lambda: PositionTask().set_target([np.nan, 0.0, 0.0]), fragment="finite"),
    api("OrientationTask.set_target(a matrix that is not a rotation)",
        lambda: OrientationTask().set_target(2.0 * np.eye(3)), fragment="not a rotation"),
    api("PoseTask.set_target_transform(a 3 x 3 matrix)",
        lambda: PoseTask().set_target_transform(np.eye(3)), fragment="4 x 4"),
    api("PoseTask(orientation_cost=-1)", lambda: PoseTask(orientation_cost=-1.0)),
    api("PoseTask(position_cost=[1, 2]) (2 values)", lambda: PoseTask(position_cost=[1.0, 2.0])),
    api("PositionTask(cost=[1, 1]) on 3 axes", lambda: PositionTask(cost=[1.0, 1.0])),
    api("Task.set_weight(nan)", lambda: PositionTask().set_weight(np.nan)),
    api("PostureTask(reference=[]) (empty)", lambda: PostureTask(np.zeros(0))),
    api("PostureTask.set_target of 2 joints on a 3-joint posture",
        lambda: PostureTask(np.zeros(3)).set_target(np.zeros(2)), fragment="shape (3,)"),
    api("Tracking(task, a list) (not a trajectory)",
        lambda: Tracking(PositionTask(), [0.0, 0.4, 0.0])),  # type: ignore[arg-type]
    api("simulate(tracking=a task) (not a Tracking)",
        lambda: simulate(ARM, ProjectedGradient([PositionTask()]), START,
                         PositionTask(), 0.1, 0.01)),  # type: ignore[arg-type]
    api("solve_ik(q instead of a Configuration)",
        lambda: solve_ik(START, [PositionTask()], 1e-3)),  # type: ignore[arg-type]
    api("solve_ik(dt=0)",
        lambda: solve_ik(Configuration(ARM, START), [PositionTask()], 0.0), fragment="dt"),
    api("solve_ik(tasks=[an array])",
        lambda: solve_ik(Configuration(ARM, START), [np.zeros(3)], 1e-3)),  # type: ignore[list-item]
    api("Configuration.integrate(qdot of 4 for a 3-joint arm)",
        lambda: Configuration(ARM, START).integrate(np.zeros(4), 1e-3), fragment="shape (3,)"),
    api("Configuration.frame_jacobian(reference='body')",
        lambda: Configuration(ARM, START).frame_jacobian("tool", "body"),  # type: ignore[arg-type]
        fragment="'world' or 'local'"),
    api("ProjectedGradient(limits=[PositionLimit]) (it has no constraints)",
        lambda: ProjectedGradient([PositionTask()],
                                  limits=[PositionLimit(ARM.lower, ARM.upper)]),
        fragment="cannot honour hard limits (position)"),
    api("WeightedQP(tasks=[a string])", lambda: WeightedQP(["task"])),  # type: ignore[list-item]
    api("ObjectiveTerm(objective=an array)", lambda: ObjectiveTerm(np.zeros(3), 1.0)),  # type: ignore[arg-type]
    api("HierarchicalQP(solver=3)",
        lambda: HierarchicalQP([[PositionTask()]], solver=3)),  # type: ignore[arg-type]
    api('PoseTask(error="quaternion")', lambda: PoseTask(error="quaternion")),
    api("PostureTask(reference=[0, 0]) stepped on a 3-joint arm",
        step(lambda task: WeightedQP([task, PostureTask(np.zeros(2), gain=1.0)]))),
)


# ----------------------------------------------------------------------------------------------
# Resolvers: construction and their first step
# ----------------------------------------------------------------------------------------------

register(
    api("ProjectedGradient([]) (no task) stepped: zero motion",
        lambda: ProjectedGradient([]).velocity(Configuration(ARM, START), 0.0, 1e-3),
        None, "returns an array [0.0, 0.0, 0.0]"),
    api("ProjectedGradient(damping=-0.1)",
        lambda: ProjectedGradient([ellipse_task()], damping=-0.1)),
    api("ProjectedGradient(damping=nan)",
        lambda: ProjectedGradient([ellipse_task()], damping=np.nan)),
    api("WeightedQP([]) (no task) stepped: zero motion",
        lambda: WeightedQP([]).velocity(Configuration(ARM, START), 0.0, 1e-3),
        None, "returns an array [0.0, 0.0, 0.0]"),
    api("WeightedQP(regularization=0)",
        lambda: WeightedQP([ellipse_task()], regularization=0.0)),
    api("WeightedQP(regularization=-1e-6)",
        lambda: WeightedQP([ellipse_task()], regularization=-1e-6)),
    api("WeightedQP(regularization=nan)",
        lambda: WeightedQP([ellipse_task()], regularization=np.nan)),
    api('WeightedQP(solver="nope")', lambda: WeightedQP([ellipse_task()], solver="nope"),
        SolverNotAvailableError, "'nope'"),
    api("WeightedQP(solver=None)",
        lambda: WeightedQP([ellipse_task()], solver=None)),
    api("HierarchicalQP([]) (no level)", lambda: HierarchicalQP([])),
    api("HierarchicalQP([[]]) (an empty level)", lambda: HierarchicalQP([[]])),
    api("FallbackResolver(mode='retry')",
        lambda: FallbackResolver(ProjectedGradient([ellipse_task()]), mode="retry")),
    api("FallbackResolver(mode='fallback_solver') without a fallback",
        lambda: FallbackResolver(ProjectedGradient([ellipse_task()]), None,
                                 mode="fallback_solver")),
    api("a projected-gradient step with dt = 0",
        step(lambda task: ProjectedGradient(
            [task], [ObjectiveTerm(LiegeoisObjective(ARM.lower, ARM.upper), 250.0, 2)]),
            dt=0.0), fragment="dt must be positive"),
    api("a weighted-QP step with bounds and dt = 0",
        step(lambda task: WeightedQP([task], limits=[PositionLimit(ARM.lower, ARM.upper)]),
             dt=0.0)),
    api("a weighted-QP step with dt = nan",
        step(lambda task: WeightedQP([task], limits=[PositionLimit(ARM.lower, ARM.upper)]),
             dt=np.nan)),
    api("a projected gradient built for the ellipse stepped on the 4-joint spatial arm",
        step(lambda task: ProjectedGradient([task]), q=np.deg2rad([90, -90, -90, 45]),
             model=spatial_arm()), None, "returns an array"),
    api("a weighted QP with a 3-joint velocity limit stepped on the 4-joint arm",
        step(lambda task: WeightedQP([task], limits=[VelocityLimit([1.0] * 3)]),
             q=np.deg2rad([90, -90, -90, 45]), model=spatial_arm())),
)


# ----------------------------------------------------------------------------------------------
# simulate's own arguments
# ----------------------------------------------------------------------------------------------


def infeasible_start(_workdir: Path) -> str:
    """Bounds conflict only outside the limits: allowed there, without relaxation."""
    arm = planar_arm(np.deg2rad([180.0] * 3).tolist())
    task = ellipse_task()
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    q0 = np.deg2rad([180.0, -165.0, -90.0])
    try:
        simulate(arm, WeightedQP([task], limits=limits), q0, task.tracking, duration=0.1, dt=1e-3,
                 allow_start_outside_limits=True)
    except InfeasibleQPError as exc:
        assert exc.step == 0 and exc.exit_code == 6
        mentions(exc, "q2", "conflict")
        raise
    return "runs"


def start_outside(_workdir: Path) -> str:
    arm = planar_arm(np.deg2rad([180.0] * 3).tolist())
    task = ellipse_task()
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    simulate(arm, WeightedQP([task], limits=limits), np.deg2rad([180.0, -165.0, -90.0]),
             task.tracking, duration=0.1, dt=1e-3)
    return "runs"


def _pg(task: PositionTask) -> ProjectedGradient:
    return ProjectedGradient([task])


register(
    Case("simulate(allow_start_outside_limits=True) from q2 5 deg below its limit, 180 deg/s "
         "bounds, relax_bounds off", AREA, infeasible_start, InfeasibleQPError, "step 0, t=0 s"),
    Case("simulate from q2 5 deg below its limit", AREA, start_outside, StartOutsideLimitsError,
         "q2=-2.87979 not in [-2.79253, 2.79253]"),
    api("simulate(dt=0)", run(_pg, dt=0.0), fragment="dt must be positive"),
    api("simulate(dt=-0.01)", run(_pg, dt=-0.01), fragment="dt must be positive"),
    api("simulate(dt=nan)", run(_pg, dt=np.nan), fragment="dt must be positive"),
    api("simulate(duration=0)", run(_pg, duration=0.0), fragment="duration must be positive"),
    api("simulate(duration=inf)", run(_pg, duration=np.inf),
        fragment="duration must be positive"),
    api("simulate(duration=nan)", run(_pg, duration=np.nan),
        fragment="duration must be positive"),
    api("simulate(max_memory_bytes=0)", run(_pg, max_memory_bytes=0),
        fragment="max_memory_bytes must be > 0"),
    api("simulate(max_joint_step=0)", run(_pg, max_joint_step=0.0),
        fragment="max_joint_step must be > 0"),
    api("simulate(max_joint_step=nan)", run(_pg, max_joint_step=np.nan),
        fragment="max_joint_step must be > 0"),
)


# ----------------------------------------------------------------------------------------------
# solve_ik, Configuration and set_target misused the way a careless user would (issue 21)
# ----------------------------------------------------------------------------------------------


def _held() -> PositionTask:
    """Return a position task whose target is the planar arm's tool at START."""
    task = PositionTask(axes=("x", "y"), gain=10.0)
    task.set_target_from_configuration(Configuration(ARM, START))
    return task


def _ik(*args: object, **options: object) -> Callable[[], object]:
    """Return a call of solve_ik on the planar arm at START: (tasks, dt) default to a held
    task and 1 ms, `args` replace them."""
    def build() -> object:
        tasks, dt = (args + ([_held()], 1e-3)[len(args):])[:2]
        return solve_ik(Configuration(ARM, START), tasks, dt, **options)  # type: ignore[arg-type]
    return build


def _assign_q() -> object:
    config = Configuration(ARM, START)
    config.q = np.zeros(3)  # type: ignore[misc]
    return config


def _integrate(qdot: np.ndarray, dt: object) -> Callable[[], object]:
    def build() -> object:
        config = Configuration(ARM, START)
        try:
            config.integrate(qdot, dt)  # type: ignore[arg-type]
        finally:
            if not np.array_equal(config.q, START):
                raise AssertionError(f"integrate changed q to {config.q.tolist()} and raised")
        return config
    return build


def _unlimited_step() -> object:
    """A step on an arm whose joint 1 has Pinocchio's +-1.8e308 limits, numpy errors raised."""
    arm = PlanarArm([0.5, 0.4, 0.3], [-1.8e308, -2.8, -2.8], [1.8e308, 2.8, 2.8],
                    velocity_limit=[1.8e308, 3.0, 3.0])
    config = Configuration(arm, START - np.array([np.pi, 0.0, 0.0]))
    task = PositionTask(axes=("x", "y"), gain=10.0)
    task.set_target(config.frame_position() + np.array([0.05, 0.02, 0.0]))
    om_a = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 10.0, 2)
    with np.errstate(all="raise"):
        return solve_ik(config, [task], 1e-3, objectives=[om_a])


register(
    api("solve_ik(tasks=one task, not a list)", _ik(_held()), fragment="pass [task]"),
    api("solve_ik(tasks=None)", _ik(None), fragment="tasks must be a list"),
    api("solve_ik(dt=an array [1e-3, 1e-3])", _ik([_held()], np.array([1e-3, 1e-3])),
        fragment="dt must be a number"),
    api("solve_ik(dt=nan)", _ik([_held()], np.nan), fragment="dt must be positive and finite"),
    api("solve_ik(dt=inf)", _ik([_held()], np.inf), fragment="dt must be positive and finite"),
    api("solve_ik(dt=-1e-3)", _ik([_held()], -1e-3), fragment="dt must be positive and finite"),
    api('solve_ik(solver=["daqp"]) (a list)', _ik(solver=["daqp"]),
        fragment="solver must be a solver's name"),
    api("solve_ik(limits=one PositionLimit, not a list)",
        _ik(limits=PositionLimit(ARM.lower, ARM.upper)), fragment="pass [limit]"),
    api("solve_ik(objectives=one ObjectiveTerm, not a list)",
        _ik(objectives=ObjectiveTerm(LiegeoisObjective(ARM.lower, ARM.upper), 1.0)),
        fragment="pass [objective]"),
    api('solve_ik(regularization="1e-6") (a string)', _ik(regularization="1e-6"),
        fragment="regularization must be a positive number"),
    api("solve_ik(regularization=-1)", _ik(regularization=-1.0),
        fragment="regularization must be positive and finite"),
    api("solve_ik with a task whose target was never set",
        _ik([PositionTask(axes=("x", "y"))]), error=TargetNotSetError,
        fragment="PositionTask(axes='xy', frame=None, gain=1, cost=1, weight=1, target not set)"),
    api("solve_ik on a task of an unknown frame (target never set)",
        _ik([PositionTask("elbow")]), fragment="unknown frame 'elbow'"),
    api("solve_ik on an arm whose joint 1 is unlimited (+-1.8e308), numpy errors raised",
        _unlimited_step, error=None),
    api("config.q = zeros (assigned, not updated)", _assign_q,
        fragment="use config.update(q) or config.integrate(qdot, dt)"),
    api("Configuration.integrate(dt=nan)", _integrate(np.ones(3), np.nan),
        fragment="dt must be positive and finite"),
    api("Configuration.integrate(dt=inf)", _integrate(np.ones(3), np.inf),
        fragment="dt must be positive and finite"),
    api("Configuration.integrate(dt=-1e-3)", _integrate(np.ones(3), -1e-3),
        fragment="dt must be positive and finite"),
    api('Configuration.integrate(dt="1e-3")', _integrate(np.ones(3), "1e-3"),
        fragment="dt must be a number of seconds"),
    api("Configuration.integrate(qdot with a NaN)",
        _integrate(np.array([np.nan, 0.0, 0.0]), 1e-3), error=NonFiniteError,
        fragment="qdot is not finite"),
    api('AccelerationResolution("weighted_qp", ...) (a name, not a builder)',
        lambda: AccelerationResolution("weighted_qp", [PositionTask()]),  # type: ignore[arg-type]
        fragment="build must be a function (tasks, objectives, limits)"),
    api("PoseTask.set_target(rotation = a reflection, det -1)",
        lambda: PoseTask().set_target(np.zeros(3), np.diag([1.0, 1.0, -1.0])),
        fragment="a reflection (det R < 0)"),
    api("PoseTask.set_target(rotation with a NaN)",
        lambda: PoseTask().set_target(np.zeros(3), np.full((3, 3), np.nan)),
        fragment="target rotation must be finite"),
    api("PoseTask.set_target(rotation of shape (4, 4))",
        lambda: PoseTask().set_target(np.zeros(3), np.eye(4)), fragment="3 x 3"),
    api("PoseTask.set_target(position = a string)",
        lambda: PoseTask().set_target("origin", np.eye(3)),  # type: ignore[arg-type]
        fragment="target position"),
    api("PoseTask.set_target(twist of 3 numbers)",
        lambda: PoseTask().set_target(np.zeros(3), np.eye(3), np.zeros(3)),
        fragment="target twist must have shape (6,)"),
    api("PoseTask.set_target(twist with an inf)",
        lambda: PoseTask().set_target(np.zeros(3), np.eye(3), np.r_[np.inf, np.zeros(5)]),
        fragment="target twist must be finite"),
    api("PoseTask.set_target_transform(last row [0, 0, 1, 1])",
        lambda: PoseTask().set_target_transform(np.vstack((np.eye(4)[:3], [0, 0, 1, 1]))),
        fragment="last row must be [0, 0, 0, 1]"),
    api("OrientationTask.set_target(a rotation scaled by 1.001)",
        lambda: OrientationTask().set_target(1.001 * np.eye(3)), fragment="not orthonormal"),
    api("PositionTask.set_target_from_configuration on an unknown frame",
        lambda: PositionTask("elbow").set_target_from_configuration(Configuration(ARM, START)),
        fragment="unknown frame 'elbow'"),
)
