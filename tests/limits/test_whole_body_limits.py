"""Frame box, frame distance and floating-base velocity limits on the G1 and the TIAGo:
rows against finite differences on the Lie group, the two forms' bounds, and brute-force
runs where the limit must hold at every step."""

from __future__ import annotations

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.barrier import MarginLimit
from clikqp.limits.com_polygon import ComPolygonLimit
from clikqp.limits.floating_base import FloatingBaseVelocityLimit
from clikqp.limits.frame_distance import FrameDistanceLimit
from clikqp.limits.frame_position import FramePositionLimit
from clikqp.models.pinocchio_arm import PinocchioRobot
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.com import ComTask
from clikqp.tasks.held_frame import HeldFrameTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from tests.helpers import g1_robot, random_whole_body_q, tiago_robot
from tests.objectives.derivative_check import tangent_differences

DT = 1e-3
HAND = "right_rubber_hand"
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


g1, tiago, random_q = g1_robot, tiago_robot, random_whole_body_q


def standing(model: PinocchioRobot) -> np.ndarray:
    positions = np.zeros(model.nv)
    positions[2] = 0.8
    return model.from_joint_positions(np.clip(positions, model.lower, model.upper))


def margin_limits() -> dict[str, MarginLimit]:
    return {
        "box": FramePositionLimit(HAND, [-5.0, -5.0, -np.inf], [5.0, np.inf, 5.0]),
        "distance": FrameDistanceLimit(HAND, "torso_link", 0.05),
        "com polygon": ComPolygonLimit([[-0.5, -0.4], [0.6, -0.3], [0.4, 0.5], [-0.3, 0.2]]),
    }


@pytest.mark.parametrize("name", ["box", "distance", "com polygon"])
def test_margin_gradients_are_lie_group_derivatives(name):
    model = g1()
    limit = margin_limits()[name]
    for seed in (1, 2):
        q = random_q(model, seed)
        _, gradients = limit.margins(Configuration(model, q))
        numeric = tangent_differences(model, q, lambda c: limit.margins(c)[0].copy()).T
        np.testing.assert_allclose(gradients, numeric, atol=1e-7)


def test_damper_and_barrier_bounds_follow_their_formulas():
    model = g1()
    config = Configuration(model, standing(model))
    z = config.frame_position(HAND)[2]
    common = {"gain": 0.2, "influence_distance": 0.1}
    damper = FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, z + 0.04], **common)
    G, h = damper.inequalities(config, DT)
    np.testing.assert_allclose(h, [0.2 * 0.04 / 0.1])  # xi m / d_i
    np.testing.assert_allclose(G, config.frame_jacobian(HAND)[2:3])  # G = -dm/dq = +J_z
    assert FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, z + 0.5],
                              **common).inequalities(config, DT) is None  # beyond d_i
    barrier = FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, z + 0.5],
                                 form="barrier", **common)
    np.testing.assert_allclose(barrier.inequalities(config, DT)[1], [0.2 * 0.5])  # gamma m
    cubic = FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, z + 0.5], form="barrier",
                               class_k=lambda m: m**3, **common)
    np.testing.assert_allclose(cubic.inequalities(config, DT)[1], [0.2 * 0.125])
    fast = FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, z + 0.5], form="barrier",
                              gain=1e6)
    np.testing.assert_allclose(fast.inequalities(config, DT)[1], [0.5 / DT])  # capped


@pytest.mark.parametrize("form", ["damper", "barrier"])
def test_a_hand_pulled_out_of_its_box_stays_inside(form):
    """The hand's target is 0.2 m above the box's top; it stops at the top, never past it."""
    model = g1()
    config = Configuration(model, standing(model))
    top = config.frame_position(HAND)[2] + 0.03
    limit = FramePositionLimit(HAND, [-np.inf] * 3, [np.inf, np.inf, top], form=form,
                               gain=0.5 if form == "damper" else 20.0, influence_distance=0.05)
    hand = PositionTask(HAND, gain=20.0)
    hand.set_target(config.frame_position(HAND) + np.array([0.0, 0.0, 0.2]))
    feet = [HeldFrameTask(foot) for foot in FEET]
    resolver = HierarchicalQP([feet, [hand]], [limit])
    highest = -np.inf
    for _ in range(300):
        config.integrate(resolver.velocity(config, 0.0, DT), DT)
        highest = max(highest, float(config.frame_position(HAND)[2]))
    assert highest <= top + 1e-6
    assert highest > top - 5e-3  # it got there: the limit, not the task, stopped it


def test_two_frames_keep_their_minimum_distance():
    model = g1()
    config = Configuration(model, standing(model))
    torso = config.frame_position("torso_link")
    start = float(np.linalg.norm(config.frame_position(HAND) - torso))
    limit = FrameDistanceLimit(HAND, "torso_link", start - 0.03, gain=0.5,
                               influence_distance=0.05)
    hand = PositionTask(HAND, gain=20.0)
    hand.set_target(torso)  # pulled into the torso
    resolver = WeightedQP([*[HeldFrameTask(f) for f in FEET], hand], limits=[limit])
    closest = np.inf
    for _ in range(300):
        config.integrate(resolver.velocity(config, 0.0, DT), DT)
        closest = min(closest, limit.distance(config))
    assert closest >= start - 0.03 - 1e-6
    assert closest < start - 0.03 + 5e-3


@pytest.mark.parametrize("robot", [g1, tiago])
def test_the_floating_base_moves_no_faster_than_its_bounds(robot):
    """The base is asked to move 1 m away at 10/s; its world speed stays within 0.2 m/s
    on each axis (the differences of the base's position, taken independently)."""
    model = robot()
    config = Configuration(model, standing(model) if model is g1() else
                           model.from_joint_positions(np.zeros(model.nv)))
    base = PoseTask("root_joint", position_gain=10.0, orientation_gain=10.0)
    base.set_target(config.frame_position("root_joint") + np.array([1.0, -1.0, 0.0]),
                    config.frame_rotation("root_joint"))
    limit = FloatingBaseVelocityLimit(linear=0.2, angular=0.3)
    resolver = WeightedQP([base], limits=[limit])
    fastest = 0.0
    for _ in range(100):
        before = config.frame_position("root_joint").copy()
        config.integrate(resolver.velocity(config, 0.0, DT), DT)
        speed = np.abs(config.frame_position("root_joint") - before) / DT
        fastest = max(fastest, float(speed.max()))
    assert 0.19 < fastest <= 0.2 + 1e-6


def test_a_planar_base_has_rows_only_on_its_moving_axes():
    model = tiago()
    config = Configuration(model, model.from_joint_positions(np.zeros(model.nv)))
    G, h = FloatingBaseVelocityLimit(linear=0.5, angular=1.0).inequalities(config, DT)
    assert G.shape == (6, model.nv)  # x, y, yaw; both signs
    np.testing.assert_allclose(h, [0.5, 0.5, 1.0] * 2)


def test_the_support_margin_is_the_distance_to_the_polygons_boundary():
    """A unit square either way round, the centre of mass put at known points by the base."""
    model = g1()
    config = Configuration(model, standing(model))
    com = ComTask().center_of_mass(config)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) + com[:2] - [0.2, 0.5]
    for vertices in (square, square[::-1]):
        limit = ComPolygonLimit(vertices)
        assert limit.support_margin(config) == pytest.approx(0.2, abs=1e-12)
        assert ComPolygonLimit(vertices - [0.9, 0.0]).support_margin(config) == pytest.approx(
            -0.1, abs=1e-12)  # outside, 0.1 m beyond the right edge
    with pytest.raises(ModelInputError, match="convex polygon"):
        ComPolygonLimit([[0, 0], [1, 0], [0.2, 0.2], [0, 1]])


@pytest.mark.parametrize("form", ["damper", "barrier"])
def test_the_com_pulled_out_of_its_support_polygon_stays_inside(form):
    """The centre of mass is asked 0.2 m forward; the polygon's front edge is 2 cm ahead."""
    model = g1()
    config = Configuration(model, standing(model))
    com = ComTask(("x", "y"), gain=10.0)
    start = com.center_of_mass(config).copy()
    com.set_target(start + np.array([0.2, 0.0, 0.0]))
    front = start[0] + 0.02
    limit = ComPolygonLimit([[start[0] - 0.1, -0.2], [front, -0.2], [front, 0.2],
                             [start[0] - 0.1, 0.2]], form=form,
                            gain=0.5 if form == "damper" else 20.0)
    resolver = HierarchicalQP([[HeldFrameTask(f) for f in FEET], [com]], [limit])
    lowest = np.inf
    for _ in range(300):
        config.integrate(resolver.velocity(config, 0.0, DT), DT)
        lowest = min(lowest, limit.support_margin(config))
    assert lowest >= -1e-6
    assert lowest < 5e-3  # it reached the edge: the limit, not the task, stopped it


def test_bad_limit_inputs_are_typed_errors():
    with pytest.raises(ModelInputError, match="form must be one of"):
        FramePositionLimit(HAND, [0.0] * 3, [1.0] * 3, form="soft")
    with pytest.raises(ModelInputError, match="empty box"):
        FramePositionLimit(HAND, [0.0] * 3, [1.0, 0.0, 1.0])
    with pytest.raises(ModelInputError, match="min_distance must be"):
        FrameDistanceLimit(HAND, "torso_link", -1.0)
    with pytest.raises(ModelInputError, match="give linear and/or angular"):
        FloatingBaseVelocityLimit()
    from tests.helpers import paper_planar_arm
    arm = paper_planar_arm()
    with pytest.raises(ModelInputError, match="no floating root joint"):
        FloatingBaseVelocityLimit(linear=1.0).inequalities(Configuration(arm, arm.middle), DT)
