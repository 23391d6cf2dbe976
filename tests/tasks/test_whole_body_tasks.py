"""Whole-body tasks on the G1 (free flyer) and the TIAGo (planar base): what every resolver
does with them, held feet that do not slip, and the velocity regularisers' rows."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, TargetNotSetError
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioRobot
from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_least_norm import WeightedLeastNorm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task
from clikqp.tasks.com import ComTask
from clikqp.tasks.damping import DampingTask, LowAccelerationTask
from clikqp.tasks.held_frame import HeldFrameTask
from clikqp.tasks.linear_holonomic import JointCouplingTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tasks.relative_frame import RelativeFrameTask
from tests.helpers import g1_robot, random_whole_body_q, tiago_robot
from tests.objectives.derivative_check import tangent_differences

DT = 1e-3
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
HAND = "right_rubber_hand"


g1, tiago = g1_robot, tiago_robot


def standing(model: PinocchioRobot) -> np.ndarray:
    """The G1 at its joints' mid range (clipped to +-0.3 rad), base upright at 0.8 m."""
    positions = np.clip(np.where(np.isfinite(model.middle), model.middle, 0.0), -0.3, 0.3)
    positions[:6] = 0.0
    positions[2] = 0.8
    return model.from_joint_positions(positions)


def limits_of(model: PinocchioRobot) -> list:
    return [PositionLimit(model.lower, model.upper), VelocityLimit(
        np.where(np.isfinite(model.velocity_limit), model.velocity_limit, 2.0))]


def whole_body_stack(model: PinocchioRobot, q0: np.ndarray) -> dict[str, Task]:
    config = Configuration(model, q0)
    hand = PositionTask(HAND, gain=20.0)
    hand.set_target(config.frame_position(HAND) + np.array([0.05, -0.03, 0.04]))
    com = ComTask(("x", "y"), gain=10.0)
    com.set_target_from_configuration(config)
    posture = PostureTask(q0, gain=1.0, model=model, cost=np.r_[np.zeros(6), np.ones(29)])
    feet = {foot: HeldFrameTask(foot) for foot in FEET}
    return {**feet, "hand": hand, "com": com, "posture": posture}


def run(model: PinocchioRobot, resolver, q0: np.ndarray, steps: int) -> dict[str, np.ndarray]:
    """Step the resolver; return each foot's largest displacement per step (m) and q."""
    config = Configuration(model, q0)
    slips = {foot: 0.0 for foot in FEET}
    for _ in range(steps):
        before = {foot: config.frame_position(foot).copy() for foot in FEET}
        config.integrate(resolver.velocity(config, 0.0, DT), DT)
        for foot in FEET:
            slips[foot] = max(slips[foot],
                              float(np.linalg.norm(config.frame_position(foot) - before[foot])))
    return {"slip": np.array(list(slips.values())), "q": config.q.copy()}


def test_held_feet_do_not_slip_in_the_hierarchical_qp():
    model = g1()
    q0 = standing(model)
    tasks = whole_body_stack(model, q0)
    resolver = HierarchicalQP(
        [[tasks[FEET[0]], tasks[FEET[1]]], [tasks["com"]], [tasks["hand"]], [tasks["posture"]]],
        limits_of(model),
    )
    result = run(model, resolver, q0, 50)
    assert result["slip"].max() < 1e-6
    config = Configuration(model, result["q"])
    # The hand moved towards its target and the centre of mass stayed over its start.
    assert np.linalg.norm(tasks["hand"].compute_error(config)) < 0.5 * np.linalg.norm(
        [0.05, -0.03, 0.04])
    assert np.linalg.norm(tasks["com"].compute_error(config)) < 1e-3


def test_held_feet_hold_in_the_weighted_qp_by_their_weight():
    model = g1()
    q0 = standing(model)
    tasks = whole_body_stack(model, q0)
    result = run(model, WeightedQP(list(tasks.values()), limits=limits_of(model)), q0, 50)
    assert result["slip"].max() < 1e-4  # a weight of 1e3, not an equality: small, not zero


BUILDERS: dict[str, Callable[[list[Task], list], object]] = {
    "weighted_qp": lambda tasks, limits: WeightedQP(tasks, limits=limits),
    "hierarchical_qp": lambda tasks, limits: HierarchicalQP([[t] for t in tasks], limits),
    "sns": lambda tasks, limits: SaturationInNullSpace(tasks, limits=limits),
    "projected_gradient": lambda tasks, limits: ProjectedGradient(tasks, damping=1e-3),
}


def new_tasks(model: PinocchioRobot, config: Configuration) -> dict[str, Task]:
    """The G1's feet held, its centre of mass, its hand in the torso, mirrored shoulders."""
    tasks: dict[str, Task] = {
        **{foot: HeldFrameTask(foot) for foot in FEET},
        "com": ComTask(("x", "y"), gain=5.0),
        "relative": RelativeFrameTask(HAND, "torso_link", kind="position", position_gain=10.0),
        "coupling": JointCouplingTask(
            model, ("left_shoulder_roll_joint", "right_shoulder_roll_joint"), (1.0, 1.0)),
        "low_acceleration": LowAccelerationTask(model.nv, DT, cost=1e-4),
        "damping": DampingTask(model.nv, cost=1e-4),
    }
    for task in tasks.values():
        task.set_target_from_configuration(config)
    relative = tasks["relative"]
    assert isinstance(relative, RelativeFrameTask)
    relative.set_target(relative.relative_placement(config)[0] + [0.03, 0.0, 0.03])
    return tasks


@pytest.mark.parametrize("resolver", sorted(BUILDERS))
def test_every_velocity_resolver_takes_the_new_tasks(resolver):
    """The hand approaches its place in the torso; feet, CoM and coupling rows are kept."""
    model = g1()
    config = Configuration(model, standing(model))
    tasks = new_tasks(model, config)
    order = [*FEET, "coupling", "com", "relative", "low_acceleration", "damping"]
    if resolver in ("sns", "projected_gradient"):  # pseudoinverse methods: no identity rows
        order = order[:5]
    solver = BUILDERS[resolver]([tasks[name] for name in order], limits_of(model))
    start = np.linalg.norm(tasks["relative"].compute_error(config))
    for _ in range(40):
        config.integrate(solver.velocity(config, 0.0, DT), DT)
    assert np.linalg.norm(tasks["relative"].compute_error(config)) < 0.8 * start
    for name in (*FEET, "coupling", "com"):
        assert np.abs(tasks[name].compute_error(config)).max() < 1e-3, name


@pytest.mark.parametrize("resolver", ["sns", "projected_gradient", "weighted_least_norm"])
def test_pseudoinverse_methods_refuse_the_velocity_regularisers(resolver):
    model = tiago()
    build = BUILDERS.get(resolver, lambda tasks, limits: WeightedLeastNorm(tasks))
    for task in (DampingTask(model.nv), LowAccelerationTask(model.nv, DT)):
        with pytest.raises(ModelInputError, match=f"{type(task).__name__} regularises a QP"):
            build([PositionTask(gain=1.0), task], [])


def test_the_acceleration_level_takes_com_coupling_and_held_frames_and_refuses_the_rest():
    model = g1()
    config = Configuration(model, standing(model))
    tasks = new_tasks(model, config)
    for name in ("relative", "damping", "low_acceleration"):
        with pytest.raises(ModelInputError, match="no acceleration-level rows"):
            AccelerationResolution(lambda t, o, lim: WeightedQP(t, o, lim),
                                   [tasks[FEET[0]], tasks[name]])
    resolver = AccelerationResolution(
        lambda t, o, lim: WeightedQP(t, o, lim),
        [tasks[FEET[0]], tasks[FEET[1]], tasks["coupling"], tasks["com"]],
    )
    qddot = resolver.acceleration(config, 0.0, DT)
    assert qddot.shape == (model.nv,) and np.all(np.isfinite(qddot))


def test_com_drift_is_the_derivative_of_the_com_velocity():
    """Jdot qdot of the centre of mass against differences of J(q) qdot along qdot."""
    model = g1()
    rng = np.random.default_rng(8)
    q, qdot = standing(model), rng.normal(size=model.nv)
    task = ComTask()

    def jacobian_at(t: float) -> np.ndarray:
        return task._kinematics(Configuration(model, model.integrate(q, qdot, t))).copy()

    h = 1e-6
    numeric = (jacobian_at(h) @ qdot - jacobian_at(-h) @ qdot) / (2 * h)
    np.testing.assert_allclose(model.center_of_mass_drift(q, qdot), numeric, atol=1e-6)


def test_posture_on_the_group_has_the_exact_jacobian_away_from_its_target():
    model = g1()
    rng = np.random.default_rng(9)
    q = standing(model)
    reference = model.integrate(q, rng.normal(size=model.nv), 0.5)
    task = PostureTask(reference, model=model)
    numeric = -tangent_differences(model, q, task.compute_error).T
    np.testing.assert_allclose(task.compute_jacobian(Configuration(model, q)), numeric,
                               atol=1e-6)
    assert not np.allclose(numeric[3:6, 3:6], np.eye(3), atol=1e-2)  # not the identity here


def test_relative_position_needs_the_root_rotation_term():
    """The checker would catch R_B^T (Jv_A - Jv_B) alone: the [p_A - p_B]x Jw_B term counts."""
    model = g1()
    config = Configuration(model, standing(model))
    task = RelativeFrameTask(HAND, "torso_link", kind="position")
    task.set_target_from_configuration(config)
    rotation = config.frame_rotation("torso_link")
    naive = rotation.T @ (config.frame_jacobian(HAND)[:3] - config.frame_jacobian("torso_link")[:3])
    assert np.abs(task.compute_jacobian(config) - naive).max() > 1e-2


def test_damping_rows_are_the_identity_and_the_qp_their_ridge_solution():
    model = tiago()
    config = Configuration(model, model.from_joint_positions(np.zeros(model.nv)))
    damping = DampingTask(model.nv, cost=0.04)
    jacobian, velocity = damping.compute(config)
    np.testing.assert_array_equal(jacobian, 0.2 * np.eye(model.nv))
    np.testing.assert_array_equal(velocity, 0.0)
    hand = PositionTask(model.end_frame, gain=1.0)
    hand.set_target(config.frame_position(model.end_frame) + np.array([0.1, 0.0, 0.0]))
    qdot = WeightedQP([hand, damping], regularization=1e-12).velocity(config, 0.0, DT)
    J, v = hand.compute(config)
    ridge = np.linalg.solve(J.T @ J + 0.04 * np.eye(model.nv), J.T @ v)
    np.testing.assert_allclose(qdot, ridge, atol=1e-7)


def test_low_acceleration_asks_for_the_previous_steps_velocity_on_the_group():
    model = g1()
    rng = np.random.default_rng(10)
    config = Configuration(model, standing(model))
    task = LowAccelerationTask(model.nv, DT)
    task.set_target_from_configuration(config)
    np.testing.assert_array_equal(task.compute(config)[1], 0.0)
    for _ in range(3):
        qdot = rng.normal(size=model.nv)
        config.integrate(qdot, DT)
        np.testing.assert_allclose(task.compute(config)[1], qdot, atol=1e-9)
        np.testing.assert_allclose(task.compute(config)[1], qdot, atol=1e-9)  # same step
    task.set_last_velocity(np.ones(model.nv))
    np.testing.assert_array_equal(task.compute(config)[1], 1.0)


def test_bad_inputs_are_typed_errors_naming_the_field():
    model = tiago()
    with pytest.raises(ModelInputError, match="kind must be one of"):
        RelativeFrameTask("a", "b", kind="twist")
    with pytest.raises(ModelInputError, match="unknown joints"):
        JointCouplingTask(model, ("arm_1_joint", "nope"), (1.0, 1.0))
    with pytest.raises(ModelInputError, match="dt must be > 0"):
        LowAccelerationTask(model.nv, 0.0)
    with pytest.raises(ModelInputError, match="built for nv = 3"):
        DampingTask(3).compute(Configuration(model, model.from_joint_positions(
            np.zeros(model.nv))))
    with pytest.raises(ModelInputError, match="follows no trajectory"):
        HeldFrameTask("base_link").feed(None)  # type: ignore[arg-type]
    from tests.helpers import paper_planar_arm
    arm = paper_planar_arm()
    com = ComTask()
    with pytest.raises(TargetNotSetError, match="its target was never set"):
        com.compute(Configuration(arm, arm.middle))
    com.set_target(np.zeros(3))
    with pytest.raises(ModelInputError, match="no masses"):
        com.compute(Configuration(arm, arm.middle))


@pytest.mark.parametrize("axes", [("x", "y"), ("x", "z"), ("y", "x"), ("z",)])
def test_com_rows_are_pinocchios_on_any_axes(axes):
    """J = the rows of pin.jacobianCenterOfMass, v = K (target - com) on those axes, for
    contiguous axes (views) and the others (index arrays) alike."""
    import pinocchio as pin

    model = g1()
    config = Configuration(model, random_whole_body_q(model, 9))
    task = ComTask(axes, gain=3.0)
    target = np.array([0.1, -0.2, 0.5])
    task.set_target(target)
    rows = ["xyz".index(a) for a in axes]
    data = model.model.createData()
    jacobian = pin.jacobianCenterOfMass(model.model, data, config.q, False)
    J, v = task.compute(config)
    np.testing.assert_allclose(J, jacobian[rows], atol=1e-14)
    np.testing.assert_allclose(v, 3.0 * (target - data.com[0])[rows], atol=1e-14)
