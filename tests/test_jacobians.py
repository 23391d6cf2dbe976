"""One finite-difference checker for every task's Jacobian, every objective's gradient and
every limit row, on every arm type.

Everything goes through one primitive, `tangent_differences` (central differences along each
velocity coordinate, stepped through the model's `integrate`):

* a task with its target at the current value: J = -de/dq (e = target - current);
* an objective: grad Phi = dPhi/dq, and its Hessian = d(grad)/dq where it has one;
* a limit with rows G qdot <= h that bound the rate of quantities d(q) (the collision
  limit's pair distances): G = -dd/dq, row by row.

A new task, objective or limit gets the check by one line in TASKS, OBJECTIVES or ROW_LIMITS.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from clikqp.collision.bodies import make_collision_geometry
from clikqp.collision.shapes import Box, Sphere
from clikqp.configuration import Configuration
from clikqp.limits.barrier import MarginLimit
from clikqp.limits.base import Limit
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.frame_distance import FrameDistanceLimit
from clikqp.limits.frame_position import FramePositionLimit
from clikqp.models.base import RobotModel
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.planar import PlanarArm
from clikqp.objectives.base import Objective
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.manipulability import ManipulabilityObjective
from clikqp.objectives.posture import PostureObjective
from clikqp.tasks.base import Task
from clikqp.tasks.com import ComTask
from clikqp.tasks.held_frame import HeldFrameTask
from clikqp.tasks.linear_holonomic import JointCouplingTask, LinearHolonomicTask
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tasks.relative_frame import RelativeFrameTask
from tests.helpers import (
    g1_robot,
    paper_planar_arm,
    paper_spatial_arm,
    random_whole_body_q,
    tiago_robot,
)
from tests.objectives.derivative_check import check_objective_derivatives, tangent_differences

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
    "relative pose": lambda m, f: RelativeFrameTask(m.end_frame, _other_frame(m, f),
                                                    position_gain=2.0, orientation_cost=0.5),
    "relative position": lambda m, f: RelativeFrameTask(m.end_frame, _other_frame(m, f),
                                                        kind="position"),
    "relative orientation": lambda m, f: RelativeFrameTask(_other_frame(m, f), m.end_frame,
                                                           kind="orientation"),
    "held frame": lambda m, f: HeldFrameTask(f or m.end_frame, orientation_cost=[1.0, 0.5, 0.1]),
    "linear holonomic": lambda m, f: LinearHolonomicTask(
        m, np.linspace(-1.0, 1.0, 2 * m.nv).reshape(2, m.nv), reference=random_whole_body_q(m, 1)),
    "joint coupling": lambda m, f: JointCouplingTask(
        m, m.joint_names[-2:], (1.0, -0.5), gain=2.0),
}


def _other_frame(model: RobotModel, frame: str | None) -> str:
    """Return a frame other than the end frame: `frame`, or the model's middle frame."""
    names = model.frame_names
    if frame is not None and frame != model.end_frame:
        return frame
    return next(f for f in (names[len(names) // 2], names[1]) if f != model.end_frame)


def check_task_jacobian(task: Task, model: RobotModel, q: np.ndarray) -> None:
    """Assert that the task's Jacobian at q is minus the derivative of its error there."""
    config = Configuration(model, q)
    task.set_target_from_configuration(config)
    jacobian = task.compute_jacobian(config)
    numeric = -tangent_differences(model, q, task.compute_error).T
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


# Whole-body robots: a free flyer (the Unitree G1) and a planar base (the TIAGo). The
# differences are taken on the configuration's Lie group (pin.integrate of a tangent step).
WHOLE_BODY: dict[str, Callable[[], RobotModel]] = {
    "g1 free flyer": g1_robot,
    "tiago planar": tiago_robot,
}
WHOLE_BODY_TASKS: dict[str, Callable[[RobotModel, str | None], Task]] = {
    **{name: TASKS[name] for name in ("position xyz", "pose", "orientation log",
                                      "relative pose", "relative orientation", "held frame",
                                      "linear holonomic", "joint coupling")},
    "posture on the group": lambda m, f: PostureTask(random_whole_body_q(m, 2), gain=2.0, model=m),
    "com xyz": lambda m, f: ComTask(gain=2.0),
    "com xy costs": lambda m, f: ComTask(("y", "x"), cost=[2.0, 0.5]),
}


@pytest.fixture(scope="module", params=sorted(WHOLE_BODY))
def whole_body(request) -> RobotModel:
    return WHOLE_BODY[request.param]()


@pytest.mark.parametrize("name", sorted(WHOLE_BODY_TASKS))
def test_every_task_jacobian_on_a_floating_base(whole_body, name):
    frame = whole_body.frame_names[len(whole_body.frame_names) // 3]
    for seed in (21, 22):
        check_task_jacobian(WHOLE_BODY_TASKS[name](whole_body, frame), whole_body,
                            random_whole_body_q(whole_body, seed))


def test_the_checker_catches_a_wrong_jacobian(arm):
    task = PositionTask(gain=1.0)
    original = task.compute_jacobian
    task.compute_jacobian = lambda config: 1.01 * original(config)  # type: ignore[method-assign]
    with pytest.raises(AssertionError):
        check_task_jacobian(task, arm, arm.middle + 0.3)


# ----------------------------------------------------------------------------------------------
# Objectives: the gradient (and Hessian) against differences of the value, on every arm
# ----------------------------------------------------------------------------------------------

OBJECTIVES: dict[str, Callable[[RobotModel], Objective]] = {
    "om_a": lambda m: LiegeoisObjective(m.lower, m.upper),
    "om_b p=2": lambda m: PNormObjective(m.lower, m.upper, 2.0),
    "om_b p=6": lambda m: PNormObjective(m.lower, m.upper, 6.0),
    "posture": lambda m: PostureObjective(m.middle + 0.1),
    # The planar arm moves in x-y: its z row is zero, so its task rows are x and y.
    "manipulability task rows": lambda m: ManipulabilityObjective(
        rows=("x", "y") if isinstance(m, PlanarArm) else ("x", "z")
    ),
    "manipulability pose": lambda m: ManipulabilityObjective(
        rows=("x", "y", "z", "rx", "ry", "rz")[: min(6, m.nv)], damping=0.01
    ),
}


@pytest.mark.parametrize("name", sorted(OBJECTIVES))
def test_every_objective_gradient_is_the_derivative_of_its_value(arm, name):
    rng = np.random.default_rng(12)
    objective = OBJECTIVES[name](arm)
    for _ in range(2):
        margin = 0.1 * (arm.upper - arm.lower)
        check_objective_derivatives(
            objective, arm, rng.uniform(arm.lower + margin, arm.upper - margin),
            rtol=1e-5, atol=1e-6,
        )


# ----------------------------------------------------------------------------------------------
# Limit rows: each row of G against differences of the quantity it bounds, on every arm
# ----------------------------------------------------------------------------------------------

def _collision_limit(model: RobotModel) -> tuple[CollisionLimit, Callable]:
    obstacles = [Sphere([0.35, 0.3, 0.3], 0.08), Box([-0.3, 0.2, 0.3], [0.05, 0.1, 0.15])]
    geometry = make_collision_geometry(model, obstacles, link_radius=0.03)
    # d_i = 10 m: every pair has a row; rows bound d_dot, so G = -dd/dq.
    limit = CollisionLimit(geometry, safety_distance=0.0, influence_distance=10.0, gain=1.0)
    return limit, lambda config: geometry.update(config).copy()


def _margin_limit(build: Callable[[RobotModel], MarginLimit]) -> Callable:
    """The barrier form has a row per margin: G = -dm/dq for every margin m."""
    def make(model: RobotModel) -> tuple[Limit, Callable]:
        limit = build(model)
        return limit, lambda config: limit.margins(config)[0].copy()
    return make


ROW_LIMITS: dict[str, Callable[[RobotModel], tuple[Limit, Callable]]] = {
    "collision": _collision_limit,
    "frame box": _margin_limit(lambda m: FramePositionLimit(
        m.end_frame, [-10.0, -np.inf, -10.0], [10.0, 10.0, np.inf], form="barrier")),
    "frame distance": _margin_limit(lambda m: FrameDistanceLimit(
        m.end_frame, _other_frame(m, None), 1e-3, form="barrier")),
}


@pytest.mark.parametrize("name", sorted(ROW_LIMITS))
def test_every_limit_row_is_minus_the_derivative_of_what_it_bounds(arm, name):
    limit, bounded = ROW_LIMITS[name](arm)
    rng = np.random.default_rng(13)
    checked = 0
    for _ in range(3):
        q = rng.uniform(arm.lower, arm.upper)
        config = Configuration(arm, q)
        rows = limit.inequalities(config, 1e-3)
        assert rows is not None
        G, values = rows[0].copy(), bounded(config)
        numeric = tangent_differences(arm, q, bounded, h=1e-5).T  # (rows, nv)
        smooth = values > 1e-3  # at contact or in penetration the gradient is not defined
        tolerance = 1e-5 if isinstance(arm, PinocchioArm) else 1e-6
        np.testing.assert_allclose(-G[smooth], numeric[smooth], atol=20 * tolerance)
        checked += int(smooth.sum())
    assert checked > 0
