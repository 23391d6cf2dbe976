"""solve_ik, one call per step, held to the tests a pink or mink user brings along.

Each test is one of those users' own checks ported to clikqp: a target at the current pose
gives zero velocity; the error falls and converges in as many steps as pink needs on the same
arm and limits; limits hold after integration; a zero-weight task changes nothing; no task
gives zero motion; wrong shapes raise ModelInputError naming the argument; every solver gives
the same step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.ik import clear_cache, solve_ik, stack_resolver
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.qp import available_solvers
from clikqp.rotations import exp3
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.posture import PostureTask

DT = 1e-2
FRAME = "panda_hand_tcp"


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


def start(panda) -> Configuration:
    return Configuration(panda, panda.middle + np.array([0.0, 0.3, 0.0, -0.4, 0.0, 0.5, 0.0]))


def limits(panda):
    return [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]


def moved_target(config, task):
    task.set_target(
        config.frame_position(FRAME) + np.array([0.05, -0.03, 0.04]),
        exp3(np.array([0.2, -0.1, 0.15])) @ config.frame_rotation(FRAME),
    )


@pytest.mark.parametrize("solver", available_solvers())
def test_a_target_at_the_current_pose_gives_zero_velocity(panda, solver):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    task.set_target_from_configuration(config)
    qdot = solve_ik(config, [task], DT, limits=limits(panda), solver=solver)
    np.testing.assert_allclose(qdot, 0.0, atol=1e-7)


def test_the_error_converges_in_no_more_steps_than_pink_needs(panda):
    pink = pytest.importorskip("pink", reason="pink (pin-pink) is in the test extra")
    from pink.limits import ConfigurationLimit
    from pink.limits import VelocityLimit as PinkVelocityLimit
    from pink.tasks import FrameTask

    fraction = 0.5  # pink's gain: the share of the error a step corrects
    ours_config = start(panda)
    ours = PoseTask(FRAME, position_gain=fraction / DT, orientation_gain=fraction / DT)
    moved_target(ours_config, ours)
    target = pin.SE3(ours.target_rotation.copy(), ours.target_position.copy())
    theirs_config = pink.Configuration(panda.model, panda.model.createData(), ours_config.q.copy())
    theirs = FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0, gain=fraction)
    theirs.set_target(target)
    pink_limits = [ConfigurationLimit(panda.model), PinkVelocityLimit(panda.model)]

    def steps_to_converge(step, error, tolerance=1e-6, most=200):
        for k in range(most):
            if error() < tolerance:
                return k
            step()
        return most

    def our_step():
        qdot = solve_ik(ours_config, [ours], DT, limits=limits(panda), regularization=1e-9)
        ours_config.integrate(qdot, DT)

    def their_step():
        velocity = pink.solve_ik(theirs_config, [theirs], DT, solver="quadprog",
                                 limits=pink_limits, damping=1e-9)
        theirs_config.integrate_inplace(velocity, DT)

    ours_steps = steps_to_converge(
        our_step, lambda: np.linalg.norm(ours.compute_error(ours_config))
    )
    pink_steps = steps_to_converge(
        their_step, lambda: np.linalg.norm(theirs.compute_error(theirs_config))
    )
    assert pink_steps < 200, "pink must converge for the comparison to mean something"
    assert ours_steps <= pink_steps, (ours_steps, pink_steps)


def test_position_and_velocity_limits_hold_after_integration(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=50.0, orientation_gain=50.0)
    far = config.frame_position(FRAME) + np.array([2.0, 2.0, -2.0])
    task.set_target(far, config.frame_rotation(FRAME))
    speed = 0.5 * panda.velocity_limit
    bounds = [PositionLimit(panda.lower, panda.upper), VelocityLimit(speed)]
    for _ in range(300):
        before = config.q.copy()
        config.integrate(solve_ik(config, [task], DT, limits=bounds), DT)
        assert np.all(config.q >= panda.lower - 1e-9) and np.all(config.q <= panda.upper + 1e-9)
        assert np.all(np.abs(config.q - before) <= speed * DT + 1e-9)
    assert np.any(np.isclose(config.q, panda.lower, atol=1e-6) |
                  np.isclose(config.q, panda.upper, atol=1e-6)), "a limit must be reached"


def test_a_zero_weight_task_changes_nothing_and_no_task_gives_zero_motion(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    moved_target(config, task)
    posture = PostureTask(panda.middle, gain=5.0, weight=0.0)
    alone = solve_ik(config, [task], DT)
    np.testing.assert_allclose(solve_ik(config, [task, posture], DT), alone, atol=1e-10)
    np.testing.assert_allclose(solve_ik(config, [], DT), 0.0, atol=1e-12)
    task.set_weight(0.0)
    np.testing.assert_allclose(solve_ik(config, [task], DT, limits=limits(panda)), 0.0,
                               atol=1e-12)


def test_every_solver_gives_the_same_step(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=30.0, orientation_gain=30.0)
    moved_target(config, task)
    slow = [PositionLimit(panda.lower, panda.upper), VelocityLimit(0.2 * panda.velocity_limit)]
    steps = {s: solve_ik(config, [task], DT, limits=slow, solver=s) for s in available_solvers()}
    reference = steps["quadprog"]
    assert np.any(np.isclose(np.abs(reference), 0.2 * panda.velocity_limit, atol=1e-7))
    for solver, qdot in steps.items():
        np.testing.assert_allclose(qdot, reference, atol=1e-6, err_msg=solver)


def test_the_solver_object_is_kept_warm_between_calls(panda):
    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    moved_target(config, task)
    bounds = limits(panda)
    first = stack_resolver([task], bounds)
    solve_ik(config, [task], DT, limits=bounds)
    assert stack_resolver([task], bounds) is first
    assert stack_resolver([task], bounds, solver="quadprog") is not first


@pytest.mark.parametrize(("call", "names"), [
    (lambda c, t: solve_ik(c.q, [t], DT), "configuration"),
    (lambda c, t: solve_ik(c, [t], 0.0), "dt"),
    (lambda c, t: solve_ik(c, [t.target_position], DT), "tasks"),
    (lambda c, t: solve_ik(c, [t], DT, limits=[PositionLimit(np.zeros(3), np.ones(3))]),
     "limit"),
    (lambda c, t: solve_ik(c, [PostureTask(np.zeros(3))], DT), "posture|joints"),
    (lambda c, t: c.update(np.zeros(6)), "shape"),
], ids=["q for a configuration", "dt = 0", "not a task", "limit size", "posture size",
        "short q"])
def test_wrong_inputs_raise_model_input_error_naming_the_argument(panda, call, names):
    config = start(panda)
    task = PoseTask(FRAME)
    task.set_target_from_configuration(config)
    with pytest.raises(ModelInputError, match=names):
        call(config, task)
