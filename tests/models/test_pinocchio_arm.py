"""PinocchioArm: URDF arms with locked joints, limits from the URDF, correct world Jacobians."""

from __future__ import annotations

import copy
import math
import pickle
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.robot_data import example_robot_urdf

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


@pytest.fixture(scope="module")
def xarm7() -> PinocchioArm:
    return PinocchioArm.from_example_robot("xarm7")


@pytest.fixture(scope="module")
def baxter() -> PinocchioArm:
    return PinocchioArm.from_example_robot("baxter")


def evaluate(arm: PinocchioArm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    position, rotation, jacobian = np.empty(3), np.empty((3, 3)), np.empty((6, arm.nq))
    arm.kinematics(np.asarray(q, dtype=float), position, rotation, jacobian)
    return position, rotation, jacobian


def random_configurations(arm: PinocchioArm, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    margin = 1e-3 * (arm.upper - arm.lower)
    return rng.uniform(arm.lower + margin, arm.upper - margin, size=(count, arm.nq))


def finite_difference_jacobian(arm: PinocchioArm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Linear rows from d(position)/dq, angular rows from the skew part of R(q+h) R(q-h)^T."""
    jacobian = np.empty((6, arm.nq))
    for i in range(arm.nq):
        step = np.zeros(arm.nq)
        step[i] = h
        p_plus, r_plus, _ = evaluate(arm, q + step)
        p_minus, r_minus, _ = evaluate(arm, q - step)
        jacobian[:3, i] = (p_plus - p_minus) / (2 * h)
        delta = r_plus @ r_minus.T  # ~ exp(2h [w]x) with w the world angular velocity
        skew = 0.5 * (delta - delta.T)
        jacobian[3:, i] = np.array([skew[2, 1], skew[0, 2], skew[1, 0]]) / (2 * h)
    return jacobian


def urdf_limits(path: Path, joint: str) -> tuple[float, float, float]:
    """Read (lower, upper, velocity) of a joint straight from the URDF XML."""
    for element in ET.parse(path).getroot().iter("joint"):
        if element.get("name") == joint:
            limit = element.find("limit")
            assert limit is not None
            return (float(limit.get("lower", "nan")), float(limit.get("upper", "nan")),
                    float(limit.get("velocity", "nan")))
    raise AssertionError(f"joint {joint} not in {path}")


# --- model construction -------------------------------------------------------------------


def test_panda_defaults_lock_the_fingers_and_use_the_tcp_frame(panda: PinocchioArm) -> None:
    assert panda.nq == 7
    assert panda.joint_names == PANDA_JOINTS
    assert panda.end_frame == "panda_hand_tcp"
    assert panda.name == "panda"
    assert panda.model.nq == panda.model.nv == 7


def test_panda_limits_are_the_urdf_limits(panda: PinocchioArm) -> None:
    urdf = example_robot_urdf("panda")
    expected = np.array([urdf_limits(urdf, joint) for joint in PANDA_JOINTS])
    np.testing.assert_array_equal(panda.lower, expected[:, 0])
    np.testing.assert_array_equal(panda.upper, expected[:, 1])
    np.testing.assert_array_equal(panda.velocity_limit, expected[:, 2])


def test_xarm7_is_a_seven_joint_arm_ending_at_link_eef(xarm7: PinocchioArm) -> None:
    assert xarm7.nq == 7
    assert xarm7.end_frame == "link_eef"
    assert xarm7.joint_names == tuple(f"joint{i}" for i in range(1, 8))


def test_baxter_default_keeps_only_the_left_arm_chain(baxter: PinocchioArm) -> None:
    assert baxter.joint_names == (
        "left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"
    )
    assert baxter.end_frame == "left_gripper"


# --- kinematics -----------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ["panda", "xarm7", "baxter"])
def test_jacobian_matches_central_finite_differences(robot: str, request) -> None:
    arm: PinocchioArm = request.getfixturevalue(robot)
    for q in random_configurations(arm, count=5, seed=1):
        _, _, jacobian = evaluate(arm, q)
        np.testing.assert_allclose(jacobian, finite_difference_jacobian(arm, q), atol=1e-6)


def test_pose_agrees_with_the_full_unlocked_model(panda: PinocchioArm) -> None:
    full = pin.buildModelFromUrdf(str(example_robot_urdf("panda")))
    data = full.createData()
    frame = full.getFrameId("panda_hand_tcp")
    for q in random_configurations(panda, count=5, seed=2):
        position, rotation, _ = evaluate(panda, q)
        pin.framesForwardKinematics(full, data, np.concatenate([q, [0.0, 0.0]]))
        np.testing.assert_allclose(position, data.oMf[frame].translation, atol=1e-12)
        np.testing.assert_allclose(rotation, data.oMf[frame].rotation, atol=1e-12)


def test_outputs_are_copies_not_views_of_pinocchio_data(panda: PinocchioArm) -> None:
    q1, q2 = random_configurations(panda, count=2, seed=3)
    first = evaluate(panda, q1)
    kept = [a.copy() for a in first]
    second = evaluate(panda, q2)
    for before, after in zip(first, kept, strict=True):
        np.testing.assert_array_equal(before, after)
    again = evaluate(panda, q1)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(first[0], second[0])


def test_rotation_is_orthonormal(xarm7: PinocchioArm) -> None:
    for q in random_configurations(xarm7, count=3, seed=4):
        _, rotation, _ = evaluate(xarm7, q)
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)


def test_configuration_caches_the_arm_kinematics(panda: PinocchioArm) -> None:
    q = random_configurations(panda, count=1, seed=5)[0]
    configuration = Configuration(panda, q)
    position, rotation, jacobian = evaluate(panda, q)
    np.testing.assert_array_equal(configuration.position, position)
    np.testing.assert_array_equal(configuration.rotation, rotation)
    np.testing.assert_array_equal(configuration.jacobian, jacobian)


def test_joints_off_the_end_frame_chain_get_zero_columns(baxter: PinocchioArm) -> None:
    tree = PinocchioArm.from_urdf(example_robot_urdf("baxter"), "left_gripper")
    assert tree.nq == 19
    arm_columns = [tree.joint_names.index(joint) for joint in baxter.joint_names]
    q_arm = random_configurations(baxter, count=1, seed=6)[0]
    q_tree = tree.middle.copy()
    q_tree[arm_columns] = q_arm
    _, _, j_tree = evaluate(tree, q_tree)
    _, _, j_arm = evaluate(baxter, q_arm)
    np.testing.assert_allclose(j_tree[:, arm_columns], j_arm, atol=1e-12)
    others = [i for i in range(tree.nq) if i not in arm_columns]
    np.testing.assert_array_equal(j_tree[:, others], 0.0)


# --- joint locking ----------------------------------------------------------------------------


def test_locked_values_fix_a_joint_where_asked(panda: PinocchioArm) -> None:
    six = PinocchioArm.from_urdf(
        example_robot_urdf("panda"), "panda_hand_tcp",
        locked_joints=[*PANDA_FINGERS, "panda_joint7"], locked_values={"panda_joint7": 0.5},
    )
    assert six.joint_names == PANDA_JOINTS[:6]
    q6 = random_configurations(six, count=1, seed=7)[0]
    position6, rotation6, _ = evaluate(six, q6)
    position7, rotation7, _ = evaluate(panda, np.append(q6, 0.5))
    np.testing.assert_allclose(position6, position7, atol=1e-12)
    np.testing.assert_allclose(rotation6, rotation7, atol=1e-12)


def test_locked_value_outside_the_limits_is_rejected() -> None:
    with pytest.raises(ModelInputError, match="outside its limits"):
        PinocchioArm.from_urdf(
            example_robot_urdf("panda"), "panda_hand", PANDA_FINGERS, {"panda_finger_joint1": 1.0}
        )


def test_unknown_locked_joint_is_rejected_with_the_joint_names() -> None:
    with pytest.raises(ModelInputError, match=r"unknown joints \['panda_joint8'\]") as info:
        PinocchioArm.from_urdf(example_robot_urdf("panda"), "panda_hand", ["panda_joint8"])
    assert "panda_joint1" in str(info.value)


def test_locked_values_for_a_joint_that_is_not_locked_are_rejected() -> None:
    with pytest.raises(ModelInputError, match="not locked"):
        PinocchioArm.from_urdf(
            example_robot_urdf("panda"), "panda_hand", PANDA_FINGERS, {"panda_joint1": 0.0}
        )


# --- errors ---------------------------------------------------------------------------------


def test_unknown_end_frame_lists_some_frame_names() -> None:
    with pytest.raises(ModelInputError, match="unknown frame 'gripper_tip'") as info:
        PinocchioArm.from_example_robot("panda", end_frame="gripper_tip")
    assert "panda_hand" in str(info.value)


def test_unknown_example_robot_lists_the_known_robots() -> None:
    with pytest.raises(ModelInputError, match="unknown example robot 'r2d2'") as info:
        PinocchioArm.from_example_robot("r2d2")
    assert "panda" in str(info.value)


def test_a_planar_joint_inside_the_tree_is_read(tmp_path: Path) -> None:
    # A URDF "planar" joint is Pinocchio's JointModelPlanar (nq=4, nv=3), its angle unbounded.
    path = tmp_path / "two_link.urdf"
    path.write_text(TWO_LINK_URDF.format(velocity=1, j2_type="planar"))
    arm = PinocchioArm.from_urdf(path, "tip")
    assert (arm.nq, arm.nv) == (5, 4)
    assert arm.joint_names == ("j1", "j2:x", "j2:y", "j2:theta")
    assert arm.lower[3] == -math.inf and arm.upper[3] == math.inf


def test_unsupported_joints_are_rejected_by_name() -> None:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ModelInputError, match=r"supported joints.*ball \(JointModelSphericalZYX"):
        PinocchioArm(model, "tip")


def test_missing_or_malformed_urdf_is_a_model_input_error(tmp_path: Path) -> None:
    with pytest.raises(ModelInputError, match="URDF file not found"):
        PinocchioArm.from_urdf(tmp_path / "absent.urdf", "tip")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot><link name='a'/>")
    with pytest.raises(ModelInputError, match="cannot build a model"):
        PinocchioArm.from_urdf(broken, "a")


TWO_LINK_URDF = """<robot name="two_link">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="{velocity}" effort="1"/></joint>
  <joint name="j2" type="{j2_type}"><parent link="l1"/><child link="l2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="3" effort="1"/>
  </joint>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>
"""


def test_urdf_velocity_limit_of_zero_means_unlimited(tmp_path: Path) -> None:
    path = tmp_path / "two_link.urdf"
    path.write_text(TWO_LINK_URDF.format(velocity=0, j2_type="revolute"))
    arm = PinocchioArm.from_urdf(path, "tip", name="planar")
    assert arm.name == "planar" and arm.joint_names == ("j1", "j2")
    np.testing.assert_array_equal(arm.velocity_limit, [math.inf, 3.0])
    position, _, jacobian = evaluate(arm, np.array([0.0, math.pi / 2]))
    np.testing.assert_allclose(position, [1.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(jacobian[:, 1], [-0.5, 0, 0, 0, 0, 1], atol=1e-12)


def test_continuous_joint_can_be_locked_at_an_angle(tmp_path: Path) -> None:
    path = tmp_path / "two_link.urdf"
    path.write_text(TWO_LINK_URDF.format(velocity=1, j2_type="continuous"))
    arm = PinocchioArm.from_urdf(path, "tip", ["j2"], {"j2": math.pi / 2})
    position, _, _ = evaluate(arm, np.array([0.0]))
    np.testing.assert_allclose(position, [1.0, 0.5, 0.0], atol=1e-12)


def test_fallback_without_live_placement_views_gives_the_same_pose() -> None:
    # Used if some Pinocchio binding returned copies instead of views of data.oMf.
    fast = PinocchioArm.from_example_robot("panda")
    slow = PinocchioArm.from_example_robot("panda")
    slow._translation = slow._rotation = None
    for q in random_configurations(fast, count=3, seed=8):
        for a, b in zip(evaluate(fast, q), evaluate(slow, q), strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda arm: pickle.loads(pickle.dumps(arm))])
def test_copied_arms_compute_independently(panda: PinocchioArm, duplicate) -> None:
    q1, q2 = random_configurations(panda, count=2, seed=9)
    evaluate(panda, q1)
    twin: PinocchioArm = duplicate(panda)
    assert twin.data is not panda.data
    for q in (q2, q1):
        for a, b in zip(evaluate(twin, q), evaluate(panda, q), strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_urdf_with_joints_off_the_chain_names_them_and_how_to_lock_them():
    from clikqp.errors import ModelInputError
    from clikqp.models.robot_data import example_robot_urdf

    urdf = example_robot_urdf("panda")
    arm = PinocchioArm.from_urdf(urdf, "panda_hand_tcp")  # fingers left on: 9 joints
    assert arm.nq == 9
    fingers = r"\['panda_finger_joint1', 'panda_finger_joint2'\]"
    with pytest.raises(ModelInputError, match=rf"shape \(9,\).*got shape \(7,\); joints "
                                              rf"{fingers} do not move the end frame "
                                              rf"'panda_hand_tcp'.*locked_joints={fingers}.*"
                                              r"lock_off_chain=True"):
        Configuration(arm, np.zeros(7))
    locked = PinocchioArm.from_urdf(urdf, "panda_hand_tcp", lock_off_chain=True)
    assert locked.nq == 7
    Configuration(locked, np.zeros(7))  # the hint's way out works
