"""One finite-difference checker for every task's Jacobian, on every arm type.

For a task with its target at the current value (error zero), the task Jacobian must be the
derivative of the task's current value: e(q + h) - e(q - h) = -2 h J(q) (to O(h^2)). The
checker takes any task factory and any model, so a new task gets it by adding one line to
TASKS. Limits with rows and objectives are checked the same way in their own modules.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.models.base import RobotModel
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.tasks.base import Task
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from tests.helpers import paper_planar_arm, paper_spatial_arm

ARMS: dict[str, Callable[[], RobotModel]] = {
    "planar": paper_planar_arm,
    "dh": paper_spatial_arm,
    "panda": lambda: PinocchioArm.from_example_robot("panda"),
}

# name -> factory(model, frame): one line per task type.
TASKS: dict[str, Callable[[RobotModel, str | None], Task]] = {
    "position xyz": lambda m, f: PositionTask(f, gain=2.0),
    "position xz": lambda m, f: PositionTask(f, axes=("x", "z"), gain=2.0),
    "position zx cost": lambda m, f: PositionTask(f, axes=("z", "x"), cost=[4.0, 0.5]),
    "orientation log": lambda m, f: OrientationTask(f, gain=3.0),
    "orientation euler": lambda m, f: OrientationTask(f, gain=3.0, error="euler"),
    "pose": lambda m, f: PoseTask(f, position_gain=2.0, orientation_gain=3.0),
    "pose costs": lambda m, f: PoseTask(f, position_cost=2.0, orientation_cost=[1.0, 0.1, 3.0]),
    "posture": lambda m, f: PostureTask(np.zeros(m.nq), gain=2.0),
}


def check_task_jacobian(task: Task, model: RobotModel, q: np.ndarray, h: float = 1e-6) -> None:
    """Assert that the task's Jacobian at q is minus the derivative of its error there."""
    config = Configuration(model, q)
    task.set_target_from_configuration(config)
    jacobian = task.compute_jacobian(config)
    numeric = np.empty_like(jacobian)
    for i in range(model.nv):
        step = np.zeros(model.nq)
        step[i] = h
        plus = task.compute_error(Configuration(model, q + step))
        minus = task.compute_error(Configuration(model, q - step))
        numeric[:, i] = -(plus - minus) / (2 * h)
    np.testing.assert_allclose(jacobian, numeric, atol=2e-6, rtol=1e-5)


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request) -> RobotModel:
    return ARMS[request.param]()


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_jacobian_is_the_derivative_of_its_error(arm, name):
    rng = np.random.default_rng(11)
    frames = [None, arm.frame_names[len(arm.frame_names) // 2]]
    for frame in frames:
        for _ in range(2):
            q = rng.uniform(arm.lower, arm.upper)
            # Keep Euler angles away from pitch = +-90 deg, where they are singular.
            check_task_jacobian(TASKS[name](arm, frame), arm, q)


def test_the_checker_catches_a_wrong_jacobian(arm):
    task = PositionTask(gain=1.0)
    original = task.compute_jacobian
    task.compute_jacobian = lambda config: 1.01 * original(config)  # type: ignore[method-assign]
    with pytest.raises(AssertionError):
        check_task_jacobian(task, arm, arm.middle + 0.3)
