"""Whole-body Pinocchio models: free-flyer and planar roots, spherical joints, nq != nv.

Checked against Pinocchio itself (integrate, difference, frame placements, centre of mass)
and against finite differences taken on the configuration Lie group.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.models.pinocchio_arm import (
    PinocchioArm,
    PinocchioRobot,
    quaternion_of_rotation_vector,
    rotation_vector,
)
from clikqp.models.robot_data import example_robot_urdf
from tests.helpers import g1_robot, random_whole_body_q, tiago_robot
from tests.objectives.derivative_check import tangent_differences

g1, tiago = g1_robot, tiago_robot


def random_configuration(model: PinocchioRobot, rng: np.random.Generator) -> np.ndarray:
    """A configuration inside the joint limits, the unbounded coordinates within +-1."""
    return random_whole_body_q(model, int(rng.integers(1 << 30)))


def test_example_robot_data_ships_the_whole_body_robots() -> None:
    for name, file in (("g1", "g1_29dof_rev_1_0.urdf"), ("talos", "talos_reduced.urdf"),
                       ("tiago", "tiago_no_hand.urdf")):
        assert example_robot_urdf(name).name == file


def test_a_free_flyer_root_has_seven_coordinates_and_six_velocities() -> None:
    robot = g1()
    assert (robot.nq, robot.nv) == (36, 35) and robot.root_joint == "root_joint"
    assert robot.joint_names[:6] == tuple(f"root_joint:{s}" for s in
                                          ("x", "y", "z", "rx", "ry", "rz"))
    # Pinocchio's +-1.8e308 defaults are read as no bound: infinite, never a finite sum.
    assert np.all(np.isinf(robot.lower[:6])) and np.all(np.isinf(robot.upper[:6]))
    assert np.all(np.isinf(robot.velocity_limit[:6]))
    assert np.all(np.isfinite(robot.lower[6:])) and np.all(robot.velocity_limit[6:] < 1e3)
    talos = PinocchioRobot.from_example_robot("talos", root_joint="free_flyer")
    assert (talos.nq, talos.nv) == (39, 38)  # nothing locked off the chain


def test_a_planar_root_and_locked_wheels_for_the_mobile_base() -> None:
    robot = tiago()
    assert robot.root_joint == "root_joint"
    assert robot.joint_names[:3] == ("root_joint:x", "root_joint:y", "root_joint:theta")
    assert "wheel_left_joint" not in robot.joint_names
    assert (robot.nq, robot.nv) == (robot.nv + 1, 13)


def test_the_loader_refuses_an_unknown_root_joint() -> None:
    with pytest.raises(ModelInputError, match=r"root_joint must be.*'spherical'"):
        PinocchioArm.from_example_robot("panda", root_joint="spherical")


@pytest.mark.parametrize("robot", [g1, tiago])
def test_integrate_and_difference_are_pinocchios(robot) -> None:
    model = robot()
    rng = np.random.default_rng(3)
    q = random_configuration(model, rng)
    v = rng.normal(size=model.nv)
    moved = model.integrate(q, v, 0.01)
    np.testing.assert_allclose(moved, pin.integrate(model.model, q, 0.01 * v), atol=1e-15)
    np.testing.assert_allclose(model.difference(q, moved), 0.01 * v, atol=1e-12)
    config = Configuration(model, q)
    config.integrate(v, 0.01)
    np.testing.assert_allclose(config.q, moved, atol=1e-15)


def test_integrate_on_a_group_refuses_non_finite_qdot_and_takes_any_finite_one() -> None:
    # A NaN or an inf anywhere is refused (q kept); a finite qdot, however large, moves q as
    # Pinocchio does, with no warning.
    model = g1()
    q = random_configuration(model, np.random.default_rng(5))
    config = Configuration(model, q)
    for bad in (np.nan, np.inf, -np.inf):
        qdot = np.zeros(model.nv)
        qdot[10] = bad
        with pytest.raises(NonFiniteError, match="qdot is not finite"):
            config.integrate(qdot, 0.01)
        np.testing.assert_array_equal(config.q, q)
    large = np.zeros(model.nv)
    large[10] = 1e160  # a revolute joint's coordinate: q stays finite (1e158)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        config.integrate(large, 0.01)
    np.testing.assert_array_equal(config.q, pin.integrate(model.model, q, 0.01 * large))


@pytest.mark.parametrize("robot", [g1, tiago])
def test_joint_positions_are_a_chart_of_the_configuration(robot) -> None:
    model = robot()
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = random_configuration(model, rng)
        positions = model.joint_positions(q)
        assert positions.shape == (model.nv,)
        np.testing.assert_allclose(model.difference(model.from_joint_positions(positions), q),
                                   0.0, atol=1e-12)
    series = np.array([random_configuration(model, rng) for _ in range(4)])
    np.testing.assert_allclose(
        model.joint_position_series(series)[:, model.nv - 5:],
        np.array([model.joint_positions(q) for q in series])[:, model.nv - 5:], atol=1e-12,
    )


def test_rotation_vectors_and_quaternions_are_inverse() -> None:
    rng = np.random.default_rng(5)
    for vector in (*rng.normal(size=(4, 3)), np.zeros(3), np.array([1e-14, 0.0, 0.0])):
        quaternion = quaternion_of_rotation_vector(vector)
        rotation = pin.Quaternion(quaternion[3], *quaternion[:3]).toRotationMatrix()
        np.testing.assert_allclose(rotation, pin.exp3(vector), atol=1e-12)
        angle = np.linalg.norm(vector)
        if angle < math.pi:
            np.testing.assert_allclose(rotation_vector(quaternion), vector, atol=1e-12)
    # q and -q are the same rotation: one rotation vector.
    q = quaternion_of_rotation_vector(np.array([0.3, -0.2, 0.5]))
    np.testing.assert_allclose(rotation_vector(-q), rotation_vector(q), atol=1e-15)


def test_a_quaternion_must_have_unit_norm() -> None:
    model = g1()
    q = pin.neutral(model.model)
    q[3:7] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(ModelInputError, match=r"quaternion q\[3:7\].*norm 2"):
        Configuration(model, q)


@pytest.mark.parametrize("robot", [g1, tiago])
def test_frame_jacobians_are_lie_group_derivatives(robot) -> None:
    model = robot()
    rng = np.random.default_rng(6)
    frame = model.end_frame
    q = random_configuration(model, rng)
    jacobian = Configuration(model, q).frame_jacobian(frame).copy()
    numeric = tangent_differences(model, q, lambda c: c.frame_position(frame).copy()).T
    np.testing.assert_allclose(jacobian[:3], numeric, atol=1e-7)


def test_a_spherical_joint_is_a_quaternion_with_three_velocities() -> None:
    model = pin.Model()
    ball = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(ball, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5]))
    model.addFrame(pin.Frame("tip", ball, 0, placement, pin.FrameType.OP_FRAME))
    robot = PinocchioRobot(model, "tip")
    assert (robot.nq, robot.nv) == (4, 3) and robot.joint_names == ("ball:rx", "ball:ry",
                                                                     "ball:rz")
    assert np.all(np.isinf(robot.lower))
    q = robot.from_joint_positions([0.4, -0.3, 0.2])
    numeric = tangent_differences(robot, q, lambda c: c.frame_position().copy()).T
    np.testing.assert_allclose(Configuration(robot, q).jacobian[:3], numeric, atol=1e-8)


def test_center_of_mass_is_pinocchios_and_its_jacobian_its_derivative() -> None:
    model = g1()
    rng = np.random.default_rng(7)
    q = random_configuration(model, rng)
    position, jacobian = np.empty(3), np.empty((3, model.nv))
    model.center_of_mass(q, position, jacobian)
    np.testing.assert_allclose(position, pin.centerOfMass(model.model, model.model.createData(),
                                                          q), atol=1e-14)

    def com(config: Configuration) -> np.ndarray:
        out = np.empty(3)
        model.center_of_mass(config.q, out, np.empty((3, model.nv)))
        return out

    np.testing.assert_allclose(jacobian, tangent_differences(model, q, com).T, atol=1e-8)


URDF_NO_LIMIT = """<robot name="free_spin">
  <link name="base"/><link name="l1"><inertial><mass value="1"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0" velocity="2" effort="1"/></joint>
</robot>
"""


def test_a_revolute_joint_with_zero_limits_is_unbounded(tmp_path: Path) -> None:
    path = tmp_path / "free_spin.urdf"
    path.write_text(URDF_NO_LIMIT)
    robot = PinocchioRobot.from_urdf(path, "l1", root_joint="free_flyer")
    assert robot.joint_names[-1] == "spin"
    assert robot.lower[-1] == -math.inf and robot.upper[-1] == math.inf
    assert robot.velocity_limit[-1] == 2.0


def test_joint_limits_leave_the_unbounded_coordinates_free():
    """Position and velocity boxes: infinite (no NaN, no overflow) on the free flyer's six
    coordinates, finite on the joints; the joint-range objective ignores the root."""
    from clikqp.limits.position import PositionLimit
    from clikqp.limits.velocity import VelocityLimit
    from clikqp.objectives.joint_range import LiegeoisObjective

    model = g1()
    config = Configuration(model, random_configuration(model, np.random.default_rng(11)))
    for limit in (PositionLimit(model.lower, model.upper), VelocityLimit(model.velocity_limit)):
        bounds = np.empty((2, model.nv))
        limit.write(config, 1e-3, bounds)
        assert np.all(bounds[0, :6] == -np.inf) and np.all(bounds[1, :6] == np.inf)
        assert np.all(np.isfinite(bounds[:, 6:]))
    gradient = LiegeoisObjective(model.lower, model.upper).compute_gradient(config)
    assert np.all(gradient[:6] == 0.0) and np.any(gradient[6:] != 0.0)


def test_a_floating_base_robot_pickles_with_its_own_data():
    import pickle

    model = g1()
    copy = pickle.loads(pickle.dumps(model))
    q = random_configuration(model, np.random.default_rng(12))
    for frame in (model.end_frame, "root_joint"):
        np.testing.assert_array_equal(Configuration(copy, q).frame_position(frame),
                                      Configuration(model, q).frame_position(frame))
    ours, theirs = np.empty(3), np.empty(3)
    model.center_of_mass(q, ours, np.empty((3, model.nv)))
    copy.center_of_mass(q, theirs, np.empty((3, model.nv)))
    np.testing.assert_array_equal(ours, theirs)
    assert copy.root_joint == "root_joint" and copy.joint_names == model.joint_names


def test_joint_positions_give_each_quaternion_its_rotation_vector() -> None:
    """The scalar rotation vector of joint_positions equals the array formula, either sign of
    w, near the identity and at it."""
    model = g1_robot()
    rng = np.random.default_rng(11)
    quaternions = [*rng.normal(size=(6, 3 + 1)), np.array([0.0, 0.0, 0.0, 1.0]),
                   np.array([1e-13, 0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0, 0.0])]
    for quaternion in quaternions:
        quaternion = quaternion / np.linalg.norm(quaternion)
        q = random_whole_body_q(model, 3)
        q[3:7] = quaternion
        positions = model.joint_positions(q)
        np.testing.assert_allclose(positions[3:6], rotation_vector(quaternion), atol=1e-15)
        np.testing.assert_array_equal(positions[6:], q[7:])
        np.testing.assert_array_equal(positions[:3], q[:3])


def test_any_frames_placement_is_pinocchios_before_and_after_a_copy() -> None:
    """frame_kinematics copies a frame's placement out of live views of the Data: at each q
    it is Pinocchio's, and a pickled copy reads its own Data."""
    import pickle

    model = g1_robot()
    foot = "left_ankle_roll_link"
    frame_id = model.model.getFrameId(foot)
    position, rotation, jacobian = np.empty(3), np.empty((3, 3)), np.empty((6, model.nv))
    copy = None
    for seed in (1, 2, 3):
        q = random_whole_body_q(model, seed)
        for robot in (model, copy) if copy is not None else (model,):
            robot.frame_kinematics(q, foot, position, rotation, jacobian)
            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, q)
            np.testing.assert_allclose(position, data.oMf[frame_id].translation, atol=1e-12)
            np.testing.assert_allclose(rotation, data.oMf[frame_id].rotation, atol=1e-12)
        copy = pickle.loads(pickle.dumps(model))
    other = random_whole_body_q(model, 9)
    assert copy is not None
    copy.frame_kinematics(other, foot, position, rotation, jacobian)
    model.frame_kinematics(random_whole_body_q(model, 1), foot, np.empty(3), np.empty((3, 3)),
                           np.empty((6, model.nv)))
    copy.frame_kinematics(other, foot, np.empty(3), rotation, jacobian)  # unchanged by model
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, other)
    np.testing.assert_allclose(rotation, data.oMf[frame_id].rotation, atol=1e-12)
