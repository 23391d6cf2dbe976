"""Tasks turn a configuration and a time into J and v = xdot_d + K (x_d - x)."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.rotations import euler_zyx, exp3, log3
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.trajectories import ClosedCurve
from tests.helpers import paper_spatial_arm


def curve(amplitude=0.0):
    return ClosedCurve(4.0, [0.15, 0.0, 0.39], cos=[[-0.15, 0, 0]], sin=[[0, 0, -0.15]],
                       rotation=exp3(np.array([0.2, -0.1, 0.3])), rotation_amplitude=amplitude)


def test_position_task_selects_axes_and_adds_feedback():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    task = PositionTask(curve(), axes=("x", "z"), gain=7.0)
    jacobian, v = task.compute(config, 1.3)
    sample = task.trajectory.sample(1.3)
    np.testing.assert_array_equal(jacobian, config.jacobian[[0, 2]])
    np.testing.assert_allclose(
        v, sample.velocity[[0, 2]] + 7.0 * (sample.position[[0, 2]] - config.position[[0, 2]])
    )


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
    q = np.array([0.3, -0.8, -0.6, 0.4])
    qdot = np.array([0.2, -0.5, 0.3, 0.7])
    task = OrientationTask(curve(), gain=0.0, error=kind)
    jacobian, _ = task.compute(Configuration(arm, q), 0.0)
    h = 1e-6
    plus, minus = Configuration(arm, q + h * qdot), Configuration(arm, q - h * qdot)
    if kind == "euler":
        rate = (euler_zyx(plus.rotation) - euler_zyx(minus.rotation)) / (2 * h)
    else:
        rate = log3(plus.rotation @ minus.rotation.T) / (2 * h)
    np.testing.assert_allclose(jacobian @ qdot, rate, atol=1e-7)


def test_log_error_is_zero_on_target_and_geodesic():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    target = ClosedCurve(1.0, [0, 0, 0], rotation=config.rotation)
    task = OrientationTask(target, gain=1.0)
    np.testing.assert_allclose(task.error(config, 0.0), 0.0, atol=1e-12)
    w = np.array([0.1, 0.4, -0.2])
    rotated = ClosedCurve(1.0, [0, 0, 0], rotation=exp3(w) @ config.rotation)
    np.testing.assert_allclose(OrientationTask(rotated).error(config, 0.0), w, atol=1e-12)


def test_pose_task_stacks_position_then_orientation_rows():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    task = PoseTask(curve(0.2), position_gain=5.0, orientation_gain=3.0)
    jacobian, v = task.compute(config, 0.5)
    assert jacobian.shape == (6, 4) and v.shape == (6,)
    np.testing.assert_array_equal(jacobian, config.jacobian)


def test_posture_task_pulls_towards_the_reference():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    reference = np.array([0.0, -1.0, -1.0, 0.0])
    jacobian, v = PostureTask(reference, gain=2.0).compute(config, 0.0)
    np.testing.assert_array_equal(jacobian, np.eye(4))
    np.testing.assert_allclose(v, 2.0 * (reference - config.q))


@pytest.mark.parametrize("axes", [(), ("x", "x"), ("w",)])
def test_position_task_rejects_bad_axes(axes):
    with pytest.raises(ModelInputError):
        PositionTask(curve(), axes=axes)


def test_tasks_reject_negative_or_nan_gains():
    with pytest.raises(ModelInputError):
        PositionTask(curve(), gain=-1.0)
    with pytest.raises(ModelInputError):
        OrientationTask(curve(), gain=np.nan)
