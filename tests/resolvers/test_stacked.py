"""The stacked task of the resolvers: its rows are the active tasks' own, and a row bound
or a refusal leaves every task uncomputed."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.resolvers.stacked import StackedTask
from clikqp.tasks.com import ComTask
from clikqp.tasks.position import PositionTask
from tests.helpers import g1_robot, random_whole_body_q

HAND = "right_rubber_hand"


def _g1_stack():
    robot = g1_robot()
    config = Configuration(robot, random_whole_body_q(robot, 3))
    hand, com = PositionTask(HAND, gain=5.0), ComTask(("x", "y"), gain=2.0)
    hand.set_target(config.frame_position(HAND) + 0.01)
    com.set_target(com.center_of_mass(config).copy() + 0.02)
    return config, hand, com


def _counting(task):
    calls = []
    compute = task.compute

    def counted(config):
        calls.append(1)
        return compute(config)

    task.compute = counted
    return calls


def test_the_stacked_rows_are_the_tasks_rows_with_or_without_a_row_bound():
    config, hand, com = _g1_stack()
    expected = [task.compute(config) for task in (hand, com)]
    stack = StackedTask([hand, com])
    for max_rows in (None, 5, 100, 5):  # the second 5: the buffers' row count
        jacobian, v = stack.compute(config, max_rows=max_rows)
        np.testing.assert_array_equal(jacobian, np.vstack([j for j, _ in expected]))
        np.testing.assert_array_equal(v, np.concatenate([e for _, e in expected]))


def test_more_rows_than_the_bound_or_a_refusal_compute_no_task():
    config, hand, com = _g1_stack()
    stack = StackedTask([hand, com])
    hand_calls, com_calls = _counting(hand), _counting(com)
    assert stack.compute(config, max_rows=4) is None  # 5 rows
    stack.compute(config)  # the buffers of these tasks: the bound then reads their rows
    asked = []
    assert stack.compute(config, max_rows=4, proceed=lambda: asked.append(1) or True) is None
    assert asked == []  # not asked when the rows are too many
    assert stack.compute(config, max_rows=5, proceed=lambda: asked.append(1) or False) is None
    assert asked == [1]
    assert (len(hand_calls), len(com_calls)) == (1, 1)  # the one plain compute above
    com.weight = 0.0  # one active task: its own arrays, under the same bound
    assert stack.compute(config, max_rows=2) is None
    jacobian, _ = stack.compute(config, max_rows=3)
    assert jacobian.shape == (3, config.nv)
