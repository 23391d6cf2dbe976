"""The posture task's diagonal Jacobian (PostureTask.diagonal_jacobian) and the weighted QP's
use of it: the same rows and the same QP as the dense J^T J."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.resolvers.stacked import StackedTask
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.com import ComTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from tests.helpers import g1_robot, paper_planar_arm, random_whole_body_q

HAND = "right_rubber_hand"


def _dense_rows(task: PostureTask, config: Configuration) -> np.ndarray:
    """-d difference(q, q_ref) / dq scaled by sqrt(cost), from Pinocchio directly."""
    model = config.model
    derivative = pin.dDifference(model.model, config.q, task.reference, pin.ARG0)
    return -np.sqrt(task.cost)[:, None] * np.asarray(derivative)


def test_a_free_base_posture_has_the_dense_rows_as_a_diagonal() -> None:
    robot = g1_robot()
    cost = np.r_[np.zeros(6), np.linspace(0.5, 2.0, robot.nv - 6)]
    reference = random_whole_body_q(robot, 1)
    free = PostureTask(reference, gain=2.0, model=robot, cost=cost)
    charged = PostureTask(reference, gain=2.0, model=robot, cost=np.ones(robot.nv))
    for seed in (2, 3):
        config = Configuration(robot, random_whole_body_q(robot, seed))
        jacobian, velocity = free.compute(config)
        diagonal = free.diagonal_jacobian()
        assert diagonal is not None
        np.testing.assert_array_equal(jacobian, np.diag(diagonal))
        np.testing.assert_allclose(jacobian, _dense_rows(free, config), atol=1e-15)
        expected = 2.0 * np.sqrt(cost) * np.asarray(pin.difference(robot.model, config.q,
                                                                   reference))
        np.testing.assert_allclose(velocity, expected, rtol=1e-15, atol=1e-15)
        # The base's rows charged: its block is not diagonal, no diagonal given.
        dense, _ = charged.compute(config)
        assert charged.diagonal_jacobian() is None
        np.testing.assert_allclose(dense, _dense_rows(charged, config), atol=1e-15)
        assert np.count_nonzero(dense[:6, :6] - np.diag(np.diag(dense[:6, :6]))) > 0


def test_a_vector_space_posture_is_its_row_scales() -> None:
    arm = paper_planar_arm()
    task = PostureTask(arm.middle, cost=np.array([1.0, 4.0, 9.0]))
    jacobian, _ = task.compute(Configuration(arm, arm.middle + 0.1))
    np.testing.assert_array_equal(task.diagonal_jacobian(), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(jacobian, np.diag([1.0, 2.0, 3.0]))
    assert PositionTask("tool").diagonal_jacobian() is None


def test_the_weighted_qp_of_a_diagonal_posture_is_the_dense_normal_equations() -> None:
    """P and q built with the posture's diagonal equal sum w J^T J + lambda I and
    -sum w J^T v from each task's rows (the posture first, so that it opens the Hessian)."""
    robot = g1_robot()
    q0 = random_whole_body_q(robot, 4)
    config = Configuration(robot, q0)
    posture = PostureTask(random_whole_body_q(robot, 5), gain=1.0, weight=0.3, model=robot,
                          cost=np.r_[np.zeros(6), np.full(robot.nv - 6, 2.0)])
    hand = PositionTask(HAND, gain=20.0, weight=2.0)
    hand.set_target(config.frame_position(HAND) + 0.01)
    com = ComTask(("x", "y"), gain=5.0, weight=7.0)
    com.set_target_from_configuration(config)
    tasks = [posture, hand, com]
    lam = 1e-4
    qp = WeightedQP(tasks, [], [PositionLimit(robot.lower, robot.upper)],
                    regularization=lam).build_qp(config, 1e-3)
    hessian, linear = lam * np.eye(robot.nv), np.zeros(robot.nv)
    for task in tasks:
        jacobian, velocity = (np.array(a) for a in task.compute(config))
        hessian += task.weight * jacobian.T @ jacobian
        linear -= task.weight * jacobian.T @ velocity
    np.testing.assert_allclose(qp.P, hessian, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(qp.q, linear, rtol=1e-13, atol=1e-13)


def test_the_stacked_rows_count_the_active_tasks_only() -> None:
    hand, com = PositionTask(HAND), ComTask(("x", "y"), weight=0.0)
    assert StackedTask([hand, com]).rows() == 3
    com.weight = 1.0
    assert StackedTask([hand, com]).rows() == 5
