"""Configuration: every frame's placement and Jacobian, computed once per update, q read-only."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.rotations import log3
from tests.helpers import paper_planar_arm, paper_spatial_arm

ARMS = {
    "planar": paper_planar_arm,
    "dh": paper_spatial_arm,
    "panda": lambda: PinocchioArm.from_example_robot("panda"),
}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return ARMS[request.param]()


def some_frames(arm) -> list[str]:
    names = list(arm.frame_names)
    return names if len(names) <= 8 else [*names[:: max(1, len(names) // 6)], arm.end_frame]


def finite_difference_frame_jacobian(arm, q, frame, h=1e-6):
    jacobian = np.empty((6, arm.nv))
    for i in range(arm.nv):
        step = np.zeros(arm.nq)
        step[i] = h
        plus, minus = Configuration(arm, q + step), Configuration(arm, q - step)
        jacobian[:3, i] = (plus.frame_position(frame) - minus.frame_position(frame)) / (2 * h)
        jacobian[3:, i] = log3(plus.frame_rotation(frame) @ minus.frame_rotation(frame).T) / (2 * h)
    return jacobian


def test_every_frame_jacobian_matches_finite_differences(arm):
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(arm.lower, arm.upper)
        config = Configuration(arm, q)
        for frame in some_frames(arm):
            np.testing.assert_allclose(
                config.frame_jacobian(frame), finite_difference_frame_jacobian(arm, q, frame),
                atol=1e-6, err_msg=frame,
            )


def test_the_end_frame_read_by_name_is_the_eager_one(arm):
    config = Configuration(arm, arm.middle)
    assert config.frame_position(arm.end_frame) is config.position
    assert config.frame_jacobian(None) is config.jacobian


def test_a_frame_is_computed_once_per_update(arm, monkeypatch):
    config = Configuration(arm, arm.middle)
    frame = next(f for f in arm.frame_names if f != arm.end_frame)
    calls = []
    original = arm.frame_kinematics
    monkeypatch.setattr(arm, "frame_kinematics", lambda *a: (calls.append(1), original(*a)))
    config.frame_position(frame)
    config.frame_rotation(frame)
    config.frame_jacobian(frame)
    assert len(calls) == 1
    config.update(arm.middle + 0.01)
    config.frame_jacobian(frame)
    assert len(calls) == 2


def test_local_jacobian_is_the_world_one_in_the_frame_axes(arm):
    config = Configuration(arm, arm.middle + 0.1)
    frame = some_frames(arm)[-2]
    rotation, world = config.frame_rotation(frame), config.frame_jacobian(frame)
    local = config.frame_jacobian(frame, reference="local")
    np.testing.assert_allclose(local[:3], rotation.T @ world[:3], atol=1e-14)
    np.testing.assert_allclose(local[3:], rotation.T @ world[3:], atol=1e-14)
    transform = config.get_transform_frame_to_world(frame)
    np.testing.assert_array_equal(transform[:3, :3], rotation)
    with pytest.raises(ModelInputError):
        config.frame_jacobian(frame, reference="body")


def test_q_is_a_read_only_copy_and_integrate_moves_it():
    arm = paper_planar_arm()
    given = np.array([0.1, 0.2, 0.3])
    config = Configuration(arm, given)
    with pytest.raises(ValueError):
        config.q[0] = 1.0
    given[0] = 5.0
    assert config.q[0] == 0.1
    config.integrate(np.array([1.0, 0.0, -1.0]), 0.01)
    np.testing.assert_allclose(config.q, [0.11, 0.2, 0.29])
    np.testing.assert_allclose(config.position, Configuration(arm, config.q.copy()).position)


@pytest.mark.parametrize("call", [
    lambda c: c.update(np.zeros(2)),
    lambda c: c.update([0.0, np.nan, 0.0]),
    lambda c: c.integrate(np.zeros(4), 0.01),
    lambda c: c.frame_position("elbow"),
], ids=["short q", "nan q", "long qdot", "unknown frame"])
def test_bad_input_raises_model_input_error_naming_it(call):
    config = Configuration(paper_planar_arm(), np.zeros(3))
    with pytest.raises(ModelInputError):
        call(config)


def test_a_non_finite_velocity_leaves_q_unchanged():
    config = Configuration(paper_planar_arm(), np.zeros(3))
    with pytest.raises(NonFiniteError):
        config.integrate(np.array([0.0, np.inf, 0.0]), 0.01)
    np.testing.assert_array_equal(config.q, 0.0)


def test_the_velocity_is_read_only_zero_by_default_and_set_by_update_or_set_velocity():
    arm = paper_planar_arm()
    config = Configuration(arm, np.zeros(3))
    np.testing.assert_array_equal(config.velocity, 0.0)
    with pytest.raises(ValueError):
        config.velocity[0] = 1.0
    given = np.array([1.0, 2.0, 3.0])
    config.set_velocity(given)
    given[0] = 9.0
    np.testing.assert_array_equal(config.velocity, [1.0, 2.0, 3.0])
    config.update(np.ones(3))  # no velocity given: kept
    np.testing.assert_array_equal(config.velocity, [1.0, 2.0, 3.0])
    config.update(np.ones(3), velocity=np.zeros(3))
    np.testing.assert_array_equal(config.velocity, 0.0)
    copied = Configuration(arm, np.zeros(3), np.full(3, 0.5)).copy()
    np.testing.assert_array_equal(copied.velocity, 0.5)


@pytest.mark.parametrize("velocity, error", [
    (np.zeros(4), ModelInputError), ([0.0, np.nan, 0.0], NonFiniteError),
    ("fast", ModelInputError),
], ids=["long", "nan", "text"])
def test_a_bad_velocity_raises_naming_it(velocity, error):
    config = Configuration(paper_planar_arm(), np.zeros(3))
    with pytest.raises(error, match="joint velocity"):
        config.set_velocity(velocity)


def test_frame_drift_is_jdot_qdot_cached_until_q_or_the_velocity_changes(arm):
    rng = np.random.default_rng(5)
    q = arm.from_joint_positions(rng.uniform(-1.0, 1.0, arm.nv))
    qdot = rng.normal(size=arm.nv)
    config = Configuration(arm, q, qdot)
    for frame in some_frames(arm):
        h = 1e-6
        plus = Configuration(arm, arm.integrate(q, qdot, h)).frame_jacobian(frame)
        minus = Configuration(arm, arm.integrate(q, qdot, -h)).frame_jacobian(frame)
        expected = (plus - minus) @ qdot / (2 * h)
        np.testing.assert_allclose(config.frame_drift(frame), expected, atol=1e-6)
    drift = config.frame_drift()
    assert config.frame_drift(arm.end_frame) is drift  # one cache for the end frame's names
    before = drift.copy()
    assert config.frame_drift() is drift and np.array_equal(drift, before)
    config.set_velocity(2.0 * qdot)
    np.testing.assert_allclose(config.frame_drift(), 4.0 * before, rtol=1e-5, atol=1e-8)
    config.set_velocity(np.zeros(arm.nv))
    np.testing.assert_array_equal(config.frame_drift(), 0.0)


def test_integrate_acceleration_is_the_zero_order_hold():
    arm = paper_planar_arm()
    q, qdot, qddot = np.array([0.1, 0.2, 0.3]), np.array([1.0, -2.0, 0.5]), np.array([3.0, 4, -5])
    config = Configuration(arm, q, qdot)
    dt = 0.01
    config.integrate_acceleration(qddot, dt)
    np.testing.assert_allclose(config.q, q + dt * qdot + 0.5 * dt**2 * qddot)
    np.testing.assert_allclose(config.velocity, qdot + dt * qddot)
    np.testing.assert_allclose(config.position, Configuration(arm, config.q.copy()).position)
    with pytest.raises(NonFiniteError):
        config.integrate_acceleration(np.array([0.0, np.inf, 0.0]), dt)
    with pytest.raises(ModelInputError):
        config.integrate_acceleration(np.zeros(2), dt)


def test_integrate_acceleration_moves_continuous_joints_by_the_same_angles():
    arm = PinocchioArm.from_example_robot("kinova")  # nq = 9, nv = 6 (three continuous joints)
    assert arm.nq != arm.nv
    positions = np.array([0.3, 2.0, 2.5, -0.4, 1.0, 0.2])
    qdot, qddot = np.array([1.0, -0.5, 0.2, 2.0, 0.3, -1.0]), np.linspace(-3.0, 3.0, 6)
    config = Configuration(arm, arm.from_joint_positions(positions), qdot)
    dt = 0.01
    config.integrate_acceleration(qddot, dt)
    np.testing.assert_allclose(config.joint_positions, positions + dt * qdot + 0.5 * dt**2 * qddot,
                               atol=1e-12)
    np.testing.assert_allclose(config.velocity, qdot + dt * qddot)


@pytest.mark.parametrize("name", ["planar", "kinova"])
def test_integrate_acceleration_is_the_mean_velocity_step_bit_for_bit(name):
    """q moves at the step's mean velocity qdot + dt/2 qddot (through the model's integrate
    for continuous joints), qdot gains dt qddot: the same floats as that numpy formula."""
    arm = paper_planar_arm() if name == "planar" else PinocchioArm.from_example_robot("kinova")
    rng = np.random.default_rng(12)
    q = arm.from_joint_positions(rng.uniform(-1.0, 1.0, arm.nv))
    qdot, qddot, dt = rng.normal(size=arm.nv), rng.normal(scale=30.0, size=arm.nv), 0.004
    config = Configuration(arm, q, qdot)
    config.integrate_acceleration(qddot, dt)
    np.testing.assert_array_equal(config.q, arm.integrate(q, qdot + (0.5 * dt) * qddot, dt))
    np.testing.assert_array_equal(config.velocity, qdot + dt * qddot)
    np.testing.assert_array_equal(config.position, Configuration(arm, config.q.copy()).position)


@pytest.mark.parametrize("name", ["planar", "kinova"])
@pytest.mark.parametrize("qddot_entry, dt, message", [
    (np.nan, 0.01, "qddot is not finite"),
    (-np.inf, 0.01, "qddot is not finite"),
    (1e308, 10.0, "does not give a finite q and qdot"),  # finite, but the step overflows
])
def test_a_refused_acceleration_step_leaves_q_and_qdot_as_they_were(name, qddot_entry, dt,
                                                                     message):
    arm = paper_planar_arm() if name == "planar" else PinocchioArm.from_example_robot("kinova")
    qdot = np.full(arm.nv, 1e300)
    config = Configuration(arm, arm.from_joint_positions(np.full(arm.nv, 0.2)), qdot)
    q, position = config.q.copy(), config.position.copy()
    drift = config.frame_drift().copy()
    qddot = np.zeros(arm.nv)
    qddot[1] = qddot_entry
    with pytest.raises(NonFiniteError, match=message):
        config.integrate_acceleration(qddot, dt)
    np.testing.assert_array_equal(config.q, q)
    np.testing.assert_array_equal(config.velocity, qdot)
    np.testing.assert_array_equal(config.position, position)
    np.testing.assert_array_equal(config.frame_drift(), drift)


def test_an_integer_acceleration_steps_like_its_float_values():
    arm = paper_planar_arm()
    qdot = np.array([1.0, -2.0, 0.5])
    integer, real = Configuration(arm, np.zeros(3), qdot), Configuration(arm, np.zeros(3), qdot)
    integer.integrate_acceleration(np.array([3, -4, 5]), 0.01)
    real.integrate_acceleration(np.array([3.0, -4.0, 5.0]), 0.01)
    np.testing.assert_array_equal(integer.q, real.q)
    np.testing.assert_array_equal(integer.velocity, real.velocity)


def test_the_drift_on_the_configurations_path_is_the_models_checked_one(arm):
    rng = np.random.default_rng(13)
    q = arm.from_joint_positions(rng.uniform(-1.0, 1.0, arm.nv))
    qdot = rng.normal(size=arm.nv)
    config = Configuration(arm, q, qdot)
    for frame in [None, *some_frames(arm)]:
        expected = np.empty(6)
        arm.frame_drift(q, qdot, frame, expected)
        # The DH arms' drift comes from the configuration's cached Jacobian, the model's from
        # its own kinematics: the same kernel on Jacobians equal to rounding.
        np.testing.assert_allclose(config.frame_drift(frame), expected, rtol=1e-14, atol=1e-13)
        if isinstance(arm, PinocchioArm):
            np.testing.assert_array_equal(config.frame_drift(frame), expected)


def test_assigning_q_is_refused_and_the_kinematics_stay_with_q():
    config = Configuration(paper_planar_arm(), np.array([0.1, 0.2, 0.3]))
    position = config.position.copy()
    with pytest.raises(ModelInputError, match=r"use config\.update\(q\) or config\.integrate"):
        config.q = np.zeros(3)
    np.testing.assert_array_equal(config.q, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(config.position, position)
    with pytest.raises(ValueError, match="read-only"):
        config.q[0] = 1.0


@pytest.mark.parametrize("dt", [np.nan, np.inf, -1e-3, 0.0, "1e-3", np.array([1e-3])])
def test_integrate_refuses_a_dt_that_is_not_a_positive_finite_number_and_keeps_q(dt):
    q = np.array([0.1, 0.2, 0.3])
    config = Configuration(paper_planar_arm(), q)
    with pytest.raises(ModelInputError, match="integration step dt must be"):
        config.integrate(np.ones(3), dt)
    with pytest.raises(ModelInputError, match="integration step dt must be"):
        config.integrate_acceleration(np.ones(3), dt)
    np.testing.assert_array_equal(config.q, q)
    np.testing.assert_array_equal(config.velocity, 0.0)


def test_integrate_refuses_a_non_finite_qdot_and_keeps_q():
    q = np.array([0.1, 0.2, 0.3])
    config = Configuration(paper_planar_arm(), q)
    for bad in (np.nan, np.inf):
        with pytest.raises(NonFiniteError, match="qdot is not finite"):
            config.integrate(np.array([0.0, bad, 0.0]), 1e-3)
        np.testing.assert_array_equal(config.q, q)
    config.integrate(np.array([1.0, 2.0, 3.0]), np.float64(0.5))  # numpy scalars are numbers
    np.testing.assert_allclose(config.q, q + 0.5 * np.array([1.0, 2.0, 3.0]), rtol=0, atol=0)


def test_update_takes_arrays_lists_and_ints_alike_and_refuses_non_finite_q():
    arm = paper_planar_arm()
    config = Configuration(arm, np.zeros(3))
    for value in (np.array([1.0, 2.0, -1.0]), [1.0, 2.0, -1.0], np.array([1, 2, -1])):
        config.update(value)
        np.testing.assert_array_equal(config.q, [1.0, 2.0, -1.0])
        angles = np.cumsum([1.0, 2.0, -1.0])  # the planar chain's closed form
        lengths = arm.link_lengths
        np.testing.assert_allclose(config.position[:2], [lengths @ np.cos(angles),
                                                         lengths @ np.sin(angles)], atol=1e-12)
    for bad in (np.nan, np.inf):
        with pytest.raises(ModelInputError, match="non-finite"):
            config.update(np.array([0.0, bad, 0.0]))
        np.testing.assert_array_equal(config.q, [1.0, 2.0, -1.0])


def test_integrate_computes_no_kinematics_until_a_frame_is_read(monkeypatch):
    """The end frame's kinematics are computed lazily: integrate only moves q, and the first
    read afterwards gives Pinocchio's forward kinematics at the new q (once for the three)."""
    import pinocchio as pin

    arm = PinocchioArm.from_example_robot("panda")
    config = Configuration(arm, arm.middle)
    calls = []
    original = config._kinematics
    monkeypatch.setattr(config, "_kinematics", lambda *a: (calls.append(1), original(*a)))
    qdot = np.linspace(-0.5, 0.5, arm.nv)
    for _ in range(3):
        config.integrate(qdot, 0.01)
    assert calls == []
    np.testing.assert_allclose(config.q, arm.middle + 0.03 * qdot, rtol=0, atol=1e-15)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, config.q)
    placement = data.oMf[arm.frame_id]
    np.testing.assert_allclose(config.position, placement.translation, atol=1e-12)
    np.testing.assert_allclose(config.rotation, placement.rotation, atol=1e-12)
    expected = pin.computeFrameJacobian(arm.model, data, config.q, arm.frame_id,
                                        pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(config.jacobian, expected, atol=1e-12)
    assert calls == [1]


@pytest.mark.parametrize("qdot", [np.ones(3, dtype=np.float32), np.ones(3, dtype=int),
                                  [1.0, 1.0, 1.0], np.ones(4)],
                         ids=["float32", "int", "list", "shape"])
def test_integrate_refuses_a_qdot_the_step_cannot_read_naming_it(qdot):
    config = Configuration(paper_planar_arm(), np.zeros(3))
    with pytest.raises(ModelInputError, match="joint velocity qdot must be"):
        config.integrate(qdot, 0.01)
    np.testing.assert_array_equal(config.q, 0.0)


def test_frame_placement_is_the_three_frame_accessors_in_one() -> None:
    from tests.helpers import g1_robot, random_whole_body_q

    robot = g1_robot()
    config = Configuration(robot, random_whole_body_q(robot, 2))
    for frame in (None, robot.end_frame, "left_ankle_roll_link"):
        position, rotation, jacobian = config.frame_placement(frame)
        assert position is config.frame_position(frame)
        assert rotation is config.frame_rotation(frame)
        assert jacobian is config.frame_jacobian(frame)
    config.integrate(np.full(robot.nv, 0.1), 0.01)  # a new q: the cache follows
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, config.q)
    position, rotation, _ = config.frame_placement("left_ankle_roll_link")
    placement = data.oMf[robot.model.getFrameId("left_ankle_roll_link")]
    np.testing.assert_allclose(position, placement.translation, atol=1e-12)
    np.testing.assert_allclose(rotation, placement.rotation, atol=1e-12)
