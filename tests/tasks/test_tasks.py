"""Tasks turn a configuration and the target they hold into J and v = v_ff + K (target - x)."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.rotations import euler_zyx, exp3, log3
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve
from tests.helpers import paper_spatial_arm

Q = np.array([0.3, -0.8, -0.6, 0.4])


def curve(amplitude=0.0):
    return ClosedCurve(4.0, [0.15, 0.0, 0.39], cos=[[-0.15, 0, 0]], sin=[[0, 0, -0.15]],
                       rotation=exp3(np.array([0.2, -0.1, 0.3])), rotation_amplitude=amplitude)


def test_position_task_selects_axes_and_adds_feedback_to_the_fed_target():
    config = Configuration(paper_spatial_arm(), Q)
    task = PositionTask(axes=("x", "z"), gain=7.0)
    trajectory = curve()
    Tracking(task, trajectory).update(1.3)
    jacobian, v = task.compute(config)
    sample = trajectory.sample(1.3)
    np.testing.assert_array_equal(jacobian, config.jacobian[[0, 2]])
    np.testing.assert_allclose(
        v, sample.velocity[[0, 2]] + 7.0 * (sample.position[[0, 2]] - config.position[[0, 2]])
    )


def test_a_target_set_directly_or_from_a_configuration_gives_the_same_rows():
    config = Configuration(paper_spatial_arm(), Q)
    direct, copied = PositionTask(gain=3.0), PositionTask(gain=3.0)
    direct.set_target(config.position + np.array([0.01, 0.0, -0.02]), velocity=[0.1, 0.0, 0.0])
    copied.set_target_from_configuration(config)
    np.testing.assert_allclose(copied.compute(config)[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(direct.compute(config)[1], [0.13, 0.0, -0.06], atol=1e-12)


def test_closed_curve_velocity_is_the_derivative_of_its_position_and_it_closes():
    c = curve(amplitude=0.4)
    for t in (0.0, 0.7, 2.2):
        h = 1e-6
        np.testing.assert_allclose(
            c.sample(t).velocity, (c.sample(t + h).position - c.sample(t - h).position) / (2 * h),
            atol=1e-8,
        )
        omega = log3(c.sample(t + h).rotation @ c.sample(t - h).rotation.T) / (2 * h)
        np.testing.assert_allclose(c.sample(t).angular_velocity, omega, atol=1e-7)
    np.testing.assert_allclose(c.sample(0.0).position, c.sample(4.0).position, atol=1e-12)
    np.testing.assert_allclose(c.sample(0.0).rotation, c.sample(4.0).rotation, atol=1e-12)


@pytest.mark.parametrize("kind", ["log", "euler"])
def test_orientation_jacobian_maps_joint_velocity_to_the_error_rate(kind):
    """d/dt of the orientation coordinates equals J qdot, by finite differences along qdot."""
    arm = paper_spatial_arm()
    qdot = np.array([0.2, -0.5, 0.3, 0.7])
    task = OrientationTask(gain=0.0, error=kind)
    task.set_target(np.eye(3))
    jacobian, _ = task.compute(Configuration(arm, Q))
    h = 1e-6
    plus, minus = Configuration(arm, Q + h * qdot), Configuration(arm, Q - h * qdot)
    if kind == "euler":
        rate = (euler_zyx(plus.rotation) - euler_zyx(minus.rotation)) / (2 * h)
    else:
        rate = log3(plus.rotation @ minus.rotation.T) / (2 * h)
    np.testing.assert_allclose(jacobian @ qdot, rate, atol=1e-7)


def test_log_error_is_zero_on_target_and_geodesic():
    config = Configuration(paper_spatial_arm(), Q)
    task = OrientationTask(gain=1.0)
    task.set_target_from_configuration(config)
    np.testing.assert_allclose(task.compute_error(config), 0.0, atol=1e-12)
    w = np.array([0.1, 0.4, -0.2])
    task.set_target(exp3(w) @ config.rotation)
    np.testing.assert_allclose(task.compute_error(config), w, atol=1e-12)


def test_pose_task_stacks_position_then_orientation_rows():
    config = Configuration(paper_spatial_arm(), Q)
    task = PoseTask(position_gain=5.0, orientation_gain=3.0)
    Tracking(task, curve(0.2)).update(0.5)
    jacobian, v = task.compute(config)
    assert jacobian.shape == (6, 4) and v.shape == (6,)
    np.testing.assert_array_equal(jacobian, config.jacobian)


def test_pose_costs_scale_position_and_orientation_rows_apart():
    config = Configuration(paper_spatial_arm(), Q)
    plain = PoseTask(position_gain=5.0, orientation_gain=3.0)
    costly = PoseTask(position_gain=5.0, orientation_gain=3.0, position_cost=4.0,
                      orientation_cost=[0.25, 1.0, 9.0])
    for task in (plain, costly):
        task.set_target(config.position + 0.01, exp3(np.array([0.1, 0.0, 0.2])) @ config.rotation)
    (j1, v1), (j2, v2) = ([a.copy() for a in t.compute(config)] for t in (plain, costly))
    scale = np.sqrt([4.0, 4.0, 4.0, 0.25, 1.0, 9.0])
    np.testing.assert_allclose(j2, scale[:, None] * j1, atol=1e-14)
    np.testing.assert_allclose(v2, scale * v1, atol=1e-14)
    np.testing.assert_allclose(costly.compute_jacobian(config), j1, atol=1e-14)


def test_posture_task_pulls_towards_the_reference():
    config = Configuration(paper_spatial_arm(), Q)
    reference = np.array([0.0, -1.0, -1.0, 0.0])
    jacobian, v = PostureTask(reference, gain=2.0).compute(config)
    np.testing.assert_array_equal(jacobian, np.eye(4))
    np.testing.assert_allclose(v, 2.0 * (reference - config.q))


def test_a_task_on_another_frame_reads_that_frame():
    config = Configuration(paper_spatial_arm(), Q)
    task = PositionTask(frame="link3", gain=1.0)
    task.set_target_from_configuration(config)
    np.testing.assert_array_equal(task.target, config.frame_position("link3"))
    jacobian, _ = task.compute(config)
    np.testing.assert_array_equal(jacobian, config.frame_jacobian("link3")[:3])
    assert np.all(jacobian[:, 3] == 0.0)  # joint 4 does not move link 3


@pytest.mark.parametrize("axes", [(), ("x", "x"), ("w",)])
def test_position_task_rejects_bad_axes(axes):
    with pytest.raises(ModelInputError):
        PositionTask(axes=axes)


@pytest.mark.parametrize("make", [
    lambda: PositionTask(gain=-1.0),
    lambda: OrientationTask(gain=np.nan),
    lambda: PositionTask(gain=[1.0, 2.0]),
    lambda: PositionTask(weight=-1.0),
    lambda: PoseTask(weight=np.inf),
    lambda: PoseTask(orientation_cost=-1.0),
    lambda: PoseTask(position_cost=[1.0, 2.0]),
    lambda: PositionTask(frame=3),
    lambda: OrientationTask(error="quaternion"),
], ids=["negative gain", "nan gain", "gain length", "negative weight", "infinite weight",
        "negative cost", "cost length", "frame type", "error kind"])
def test_tasks_reject_bad_parameters_with_a_typed_error(make):
    with pytest.raises(ModelInputError):
        make()


@pytest.mark.parametrize("call", [
    lambda: PositionTask().set_target([0.0, 1.0]),
    lambda: PositionTask().set_target([0.0, np.nan, 1.0]),
    lambda: OrientationTask().set_target(np.ones((3, 3))),
    lambda: PoseTask().set_target_transform(np.eye(3)),
    lambda: PostureTask(np.zeros(4)).set_target(np.zeros(3)),
], ids=["short position", "nan position", "not a rotation", "3x3 transform", "short posture"])
def test_targets_of_the_wrong_shape_or_value_are_rejected_naming_them(call):
    with pytest.raises(ModelInputError, match=r"target|posture"):
        call()


def test_weight_zero_marks_a_task_inactive_and_the_weight_can_change():
    task = PositionTask(weight=0.0)
    assert not task.active
    task.set_weight(2.0)
    assert task.active and task.weight == 2.0
    with pytest.raises(ModelInputError):
        task.set_weight(-0.5)


# ----------------------------------------------------------------------------------------------
# set_target on the fast path (issue 20) and misuse (issue 21)
# ----------------------------------------------------------------------------------------------


def random_rotations(count, seed):
    from scipy.spatial.transform import Rotation

    return Rotation.random(count, random_state=seed).as_matrix()


def test_the_rotation_residual_accepts_rotations_and_refuses_what_scipy_and_det_refuse():
    from clikqp.tasks.base import ROTATION_TOLERANCE, is_plain_rotation, rotation_residual

    rng = np.random.default_rng(3)
    for rotation in random_rotations(200, 3):
        assert rotation_residual(rotation) < 1e-14
        assert is_plain_rotation(rotation)
        noise = rng.normal(size=(3, 3))
        noise *= 10 * ROTATION_TOLERANCE / np.abs(noise).max()
        bent = rotation + noise
        # independent measure: the largest entry of R^T R - I, and the sign of det R
        gram_error = np.abs(bent.T @ bent - np.eye(3)).max()
        assert gram_error > ROTATION_TOLERANCE  # noise of 10x the tolerance is seen there
        assert not is_plain_rotation(bent)
        assert not is_plain_rotation(rotation @ np.diag([1.0, 1.0, -1.0]))  # det -1
        assert not is_plain_rotation(rotation.astype(np.float32))  # the full check's case


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_rotation_with_a_non_finite_entry_is_refused_wherever_it_is(bad):
    for index in np.ndindex(3, 3):
        rotation = np.eye(3)
        rotation[index] = bad
        with pytest.raises(ModelInputError, match="target rotation must be finite"):
            OrientationTask().set_target(rotation)


def test_set_target_takes_lists_and_arrays_alike_and_keeps_the_target_when_refused():
    rotation, (position, twist) = random_rotations(1, 4)[0], (np.array([0.1, 0.2, 0.3]),
                                                              np.arange(6.0))
    fast, listed = PoseTask("tool"), PoseTask("tool")
    fast.set_target(position, rotation, twist)
    listed.set_target(position.tolist(), rotation.tolist(), twist.tolist())
    for name in ("target_position", "target_rotation", "target_twist", "target_acceleration"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(listed, name))
    for bad in ({"position": [np.nan, 0, 0]}, {"rotation": 2.0 * np.eye(3)},
                {"twist": np.r_[np.nan, np.zeros(5)]}, {"acceleration": np.zeros(5)}):
        arguments = {"position": position, "rotation": rotation, "twist": None, **bad}
        with pytest.raises(ModelInputError):
            fast.set_target(**arguments)
        np.testing.assert_array_equal(fast.target_position, position)
        np.testing.assert_array_equal(fast.target_rotation, rotation)
        np.testing.assert_array_equal(fast.target_twist, twist)


def test_set_target_transform_equals_set_target_and_takes_a_pinocchio_placement():
    import pinocchio as pin

    rotation, position = random_rotations(1, 5)[0], np.array([0.3, -0.2, 0.5])
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rotation, position
    for value in (transform, pin.SE3(rotation, position), transform.tolist()):
        task = PoseTask()
        task.set_target_transform(value, twist=np.ones(6))
        np.testing.assert_array_equal(task.target_position, position)
        np.testing.assert_allclose(task.target_rotation, rotation, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(task.target_twist, np.ones(6))
    transform[3, 2] = 1.0
    with pytest.raises(ModelInputError, match=r"last row must be \[0, 0, 0, 1\]"):
        PoseTask().set_target_transform(transform)


def test_reprs_show_frame_gain_cost_weight_and_whether_the_target_is_set():
    config = Configuration(paper_spatial_arm(), Q)
    task = PoseTask("tool", position_gain=10.0, orientation_gain=5.0, weight=0.5,
                    orientation_cost=0.1)
    assert repr(task) == ("PoseTask(frame='tool', gain=[10, 10, 10, 5, 5, 5], "
                          "cost=[1, 1, 1, 0.1, 0.1, 0.1], weight=0.5, target not set)")
    task.set_target_from_configuration(config)
    assert repr(task).endswith("weight=0.5, target set)")
    assert repr(PositionTask(axes=("x", "z"), gain=3.0)) == (
        "PositionTask(axes='xz', frame=None, gain=3, cost=1, weight=1, target not set)")
    assert repr(PostureTask(np.zeros(4), gain=2.0, weight=1e-3)) == (
        "PostureTask(gain=2, cost=1, weight=0.001, target set)")


def test_a_target_written_directly_counts_as_set():
    from clikqp.resolvers.weighted_qp import WeightedQP

    config = Configuration(paper_spatial_arm(), Q)
    task = PositionTask(gain=3.0)
    task.target[:] = config.position  # not through set_target
    WeightedQP([task]).velocity(config, 0.0, 1e-3)
    assert task.target_set
