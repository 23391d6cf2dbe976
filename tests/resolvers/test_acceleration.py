"""AccelerationResolution: what it takes, refuses, records, and how it starts a run."""

from __future__ import annotations

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.acceleration import AccelerationLimit
from clikqp.limits.base import Limit
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.resolvers.acceleration import AccelerationResolution, ViableBox
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_least_norm import WeightedLeastNorm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.position import PositionTask
from tests.helpers import paper_planar_arm

DT = 1e-3
START = np.deg2rad([180.0, -90.0, -90.0])


def _qp(tasks, objectives, limits):
    return WeightedQP(tasks, objectives, limits)


def _task(config):
    task = PositionTask(axes=("x", "y"), gain=100.0)
    task.set_target(config.position + np.array([0.01, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]))
    return task


def test_the_first_velocity_is_the_velocity_level_solution_of_the_original_stack():
    arm = paper_planar_arm()
    config = Configuration(arm, START)
    task = _task(config)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    resolver = AccelerationResolution(_qp, [task], [term], [PositionLimit(arm.lower, arm.upper)])
    expected = WeightedQP([task], [term], [PositionLimit(arm.lower, arm.upper)]).velocity(
        config, 0.0, DT
    )
    np.testing.assert_allclose(resolver.initial_velocity(config, 0.0, DT), expected)


def test_velocity_is_the_velocity_at_the_end_of_the_step():
    arm = paper_planar_arm()
    config = Configuration(arm, START, np.array([0.5, -0.2, 0.1]))
    resolver = AccelerationResolution(_qp, [_task(config)])
    qddot = resolver.acceleration(config, 0.0, DT).copy()
    np.testing.assert_allclose(resolver.velocity(config, 0.0, DT), config.velocity + DT * qddot)


def test_a_state_that_cannot_brake_in_time_is_braked_hardest_and_recorded():
    arm = paper_planar_arm()
    q = START.copy()
    q[1] = arm.upper[1] - 1e-3  # 1 mrad from its limit at 2 rad/s: braking at 10 rad/s^2
    config = Configuration(arm, q, np.array([0.0, 2.0, 0.0]))  # needs 0.2 rad
    limits = [PositionLimit(arm.lower, arm.upper), AccelerationLimit(np.full(3, 10.0))]
    resolver = AccelerationResolution(_qp, [_task(config)], [], limits)
    qddot = resolver.acceleration(config, 0.5, DT)
    assert qddot[1] == pytest.approx(-10.0)
    assert resolver.events == [
        {"time": 0.5, "kind": "nonviable_state", "joints": [arm.joint_names[1]]}
    ]
    resolver.reset()
    assert resolver.events == []


def test_events_of_the_wrapped_resolver_are_forwarded():
    arm = paper_planar_arm()
    config = Configuration(arm, START, np.zeros(3))
    task = _task(config)
    task.set_target(config.position + np.array([0.2, 0.0, 0.0]))  # far: the task is scaled
    limits = [VelocityLimit(np.full(3, 1.0)), AccelerationLimit(np.full(3, 1.0))]
    resolver = AccelerationResolution(
        lambda t, o, lim: SaturationInNullSpace(t, o, lim), [task], [], limits
    )
    resolver.acceleration(config, 0.25, DT)
    assert [event["kind"] for event in resolver.events] == ["task_scaled"]
    assert resolver.inner.events == []


def test_collision_rows_and_other_limits_are_refused_by_name():
    arm = paper_planar_arm()
    task = PositionTask(axes=("x", "y"))
    with pytest.raises(ModelInputError, match="collision"):
        AccelerationResolution(_qp, [task], [], [CollisionLimit.__new__(CollisionLimit)])

    class Odd(Limit):
        name = "odd"

    with pytest.raises(ModelInputError, match="odd is a velocity-level limit"):
        AccelerationResolution(_qp, [task], [], [PositionLimit(arm.lower, arm.upper), Odd()])


def test_weighted_least_norm_has_no_acceleration_level():
    with pytest.raises(ModelInputError, match="weighted_least_norm resolver has no acceleration"):
        AccelerationResolution(lambda t, o, lim: WeightedLeastNorm(t),
                               [PositionTask(axes=("x", "y"))])


def test_euler_orientation_tasks_are_refused():
    with pytest.raises(ModelInputError, match="euler"):
        AccelerationResolution(_qp, [OrientationTask(error="euler")])


@pytest.mark.parametrize("gain", [0.0, -1.0, np.inf, "fast", True])
def test_a_bad_self_motion_gain_is_refused(gain):
    with pytest.raises(ModelInputError, match="self_motion_gain"):
        AccelerationResolution(_qp, [PositionTask(axes=("x", "y"))], self_motion_gain=gain)


def test_no_task_needs_a_self_motion_gain_and_too_fast_a_self_motion_is_refused():
    with pytest.raises(ModelInputError, match="without tasks needs a self_motion_gain"):
        AccelerationResolution(_qp, [])
    config = Configuration(paper_planar_arm(), START, np.ones(3))
    resolver = AccelerationResolution(
        lambda t, o, lim: ProjectedGradient(t, o), [_task(config)], self_motion_gain=2000.0
    )
    with pytest.raises(ModelInputError, match="overshoot"):
        resolver.acceleration(config, 0.0, DT)


def test_without_limits_or_objectives_the_self_motion_is_damped_to_rest():
    """No task, no objective: qddot = -K_N qdot, the null-space velocity decays."""
    config = Configuration(paper_planar_arm(), START, np.array([1.0, -2.0, 3.0]))
    resolver = AccelerationResolution(_qp, [], self_motion_gain=50.0)
    np.testing.assert_allclose(resolver.acceleration(config, 0.0, DT), -50.0 * config.velocity,
                               rtol=1e-6)


def test_the_viable_box_refuses_limits_of_another_size():
    box = ViableBox(np.zeros(3), np.ones(3))
    with pytest.raises(ModelInputError, match="built for \\[3\\] joints"):
        box.check_model(4)


@pytest.mark.parametrize("build", ["weighted_qp", WeightedQP, None])
def test_a_builder_that_is_not_a_function_is_refused_saying_what_to_pass(build):
    with pytest.raises(ModelInputError, match=r"build must be a function \(tasks, objectives, "
                                              r"limits\) -> velocity-level resolver, e\.g\. "):
        AccelerationResolution(build, [PositionTask()])
