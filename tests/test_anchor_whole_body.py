"""What pink's and mink's floating-base tests check, written against clikqp's API.

pink: tests/test_com_task.py, test_relative_frame_task.py, test_floating_base_velocity_limit.py
(on Upkie and Stretch there; on the G1 and the TIAGo here, example-robot-data being the robots
installed). The facts are theirs, the tests clikqp's.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, TargetNotSetError
from clikqp.limits.floating_base import FloatingBaseVelocityLimit
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.com import ComTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.relative_frame import RelativeFrameTask
from tests.helpers import g1_robot, random_whole_body_q, tiago_robot

DT = 0.05


def test_com_task_target_is_pinocchios_centre_of_mass_and_a_copy():
    model = g1_robot()
    config = Configuration(model, random_whole_body_q(model, 1))
    task = ComTask(cost=1.0)
    with pytest.raises(TargetNotSetError, match="its target was never set"):
        task.compute_error(config)
    task.set_target_from_configuration(config)
    expected = pin.centerOfMass(model.model, model.model.createData(), config.q)
    np.testing.assert_allclose(task.target, expected, atol=1e-14)
    assert np.linalg.norm(task.compute_error(config)) < 1e-12
    target = np.array([0.1, 0.2, 0.3])
    task.set_target(target)
    target[0] = 5.0
    assert task.target[0] == 0.1  # kept as a copy
    for text in ("gain=", "cost=", "target="):
        assert text in repr(task)


def test_com_task_of_zero_cost_changes_nothing():
    model = g1_robot()
    config = Configuration(model, random_whole_body_q(model, 2))
    base = PoseTask("root_joint", position_gain=1.0, orientation_gain=1.0)
    base.set_target(config.frame_position("root_joint") + np.array([0.1, 0.0, 0.0]),
                    config.frame_rotation("root_joint"))
    com = ComTask(cost=0.0)
    com.set_target(config.frame_position("root_joint") + np.array([0.0, 0.3, 0.0]))
    alone = WeightedQP([base]).velocity(config, 0.0, 1e-3)
    both = WeightedQP([base, com]).velocity(config, 0.0, 1e-3)
    np.testing.assert_allclose(both, alone, atol=1e-9)
    with pytest.raises(ModelInputError, match="cost"):
        ComTask(cost=[-1.0, 1.0, 1.0])


def test_relative_frame_in_the_world_is_the_pose_task():
    """Relative to the world frame ("universe"), the rows are the pose task's, anywhere."""
    model = tiago_robot()
    q = random_whole_body_q(model, 3)
    relative = RelativeFrameTask(model.end_frame, "universe", orientation_cost=0.1)
    pose = PoseTask(model.end_frame, orientation_cost=0.1)
    config = Configuration(model, q)
    relative.set_target_from_configuration(config)
    pose.set_target_from_configuration(config)
    config.update(random_whole_body_q(model, 4))  # away from the target
    np.testing.assert_allclose(relative.compute_error(config), pose.compute_error(config),
                               atol=1e-12)
    np.testing.assert_allclose(relative.compute_jacobian(config),
                               pose.compute_jacobian(config), atol=1e-12)
    for text in ("frame=", "root=", "gain=", "cost=", "target_position="):
        assert text in repr(relative)


def test_relative_target_from_configuration_is_the_placement_in_the_root():
    model = tiago_robot()
    config = Configuration(model, random_whole_body_q(model, 5))
    task = RelativeFrameTask(model.end_frame, "base_link")
    task.set_target_from_configuration(config)
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, config.q)
    root = data.oMf[model.model.getFrameId("base_link")]
    tool = data.oMf[model.model.getFrameId(model.end_frame)]
    placement = root.actInv(tool)
    np.testing.assert_allclose(task.target_position, placement.translation, atol=1e-12)
    np.testing.assert_allclose(task.target_rotation, placement.rotation, atol=1e-12)


def _base_velocity_bounds() -> tuple[np.ndarray, np.ndarray]:
    return np.array([0.4, 0.2, np.inf]), np.array([np.inf, np.inf, 1.0])


def test_planar_base_rows_bound_only_the_root_and_clip_its_twist():
    model = tiago_robot()
    config = Configuration(model, random_whole_body_q(model, 6))
    linear, angular = _base_velocity_bounds()
    G, h = FloatingBaseVelocityLimit(linear, angular).inequalities(config, DT)
    assert G.shape == (6, model.nv)  # x, y and yaw, both signs
    assert np.linalg.norm(G[:, :3]) > 0.0 and np.allclose(G[:, 3:], 0.0)
    # A base velocity (world x, y, yaw) just inside the bounds passes, just outside fails.
    rotation = config.frame_rotation("root_joint")
    for scale, inside in ((0.999, True), (1.01, False)):
        world = np.array([0.4, 0.2, 1.0]) * scale
        qdot = np.zeros(model.nv)
        qdot[:2] = rotation[:2, :2].T @ world[:2]  # the planar joint's own axes
        qdot[2] = world[2]
        assert bool(np.all(G @ qdot <= h + 1e-12)) is inside


def test_free_flyer_rows_are_two_per_finite_bound():
    model = g1_robot()
    config = Configuration(model, random_whole_body_q(model, 7))
    linear, angular = np.array([0.3, 0.3, 0.2]), np.array([1.0, 1.0, 1.5])
    G, h = FloatingBaseVelocityLimit(linear, angular).inequalities(config, DT)
    assert G.shape == (12, model.nv) and h.shape == (12,)
    G, h = FloatingBaseVelocityLimit(*_base_velocity_bounds()).inequalities(config, DT)
    assert G.shape == (6, model.nv)
    assert np.allclose(G[:, 6:], 0.0)  # only the root's columns
    with pytest.raises(ModelInputError, match="must be > 0"):
        FloatingBaseVelocityLimit([0.3, -1.0, 0.2])
