"""Continuous (unbounded revolute) joints, nq != nv, and joints without limits.

The Kinova arm of example-robot-data (a Jaco 2, j2s6s200: example-robot-data 6.0 ships no
Gen3) has three URDF "continuous" joints, which Pinocchio stores as (cos, sin): nq = 9,
nv = 6. Its kinematics are compared with the same URDF whose continuous joints are made
revolute (nq = nv = 6), an independent model of the same arm.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.planar import PlanarArm
from clikqp.models.robot_data import example_robot_urdf
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.objectives.manipulability import ManipulabilityObjective, manipulability_series
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate
from clikqp.tasks.position import PositionTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve

CONTINUOUS = [0, 3, 5]  # joints 1, 4 and 6
END = "j2s6s200_end_effector"
FRAMES = (END, "j2s6s200_link_3", "j2s6s200_link_5")


@cache
def kinova() -> PinocchioArm:
    return PinocchioArm.from_example_robot("kinova")


def revolute_twin(directory: Path) -> PinocchioArm:
    text = example_robot_urdf("kinova").read_text()
    path = directory / "kinova_revolute.urdf"
    path.write_text(text.replace('type="continuous"', 'type="revolute"'))
    return PinocchioArm.from_urdf(path, END)


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory) -> PinocchioArm:
    return revolute_twin(tmp_path_factory.mktemp("kinova"))


def angles(rng: np.random.Generator) -> np.ndarray:
    arm = kinova()
    return rng.uniform(np.where(np.isfinite(arm.lower), arm.lower, -3 * np.pi),
                       np.where(np.isfinite(arm.upper), arm.upper, 3 * np.pi))


def test_continuous_joints_have_two_coordinates_one_velocity_and_no_limits():
    arm = kinova()
    assert (arm.nq, arm.nv, len(arm.joint_names)) == (9, 6, 6)
    assert arm.joint_names[0] == "j2s6s200_joint_1"
    assert np.all(np.isinf(arm.lower[CONTINUOUS])) and np.all(arm.lower[CONTINUOUS] < 0)
    assert np.all(np.isinf(arm.upper[CONTINUOUS])) and np.all(arm.upper[CONTINUOUS] > 0)
    bounded = [1, 2, 4]
    np.testing.assert_allclose(arm.lower[bounded], [0.820304748437, 0.331612557879,
                                                    0.523598775598])
    np.testing.assert_allclose(arm.velocity_limit, [0.628318530718] * 3 + [0.837758040957] * 3)


def test_kinematics_equal_those_of_the_same_arm_with_revolute_joints(twin):
    arm, rng = kinova(), np.random.default_rng(0)
    assert twin.nq == twin.nv == 6
    for _ in range(5):
        theta = angles(rng)
        config = Configuration(arm, arm.from_joint_positions(theta))
        reference = Configuration(twin, theta)
        for frame in FRAMES:
            np.testing.assert_allclose(config.frame_position(frame),
                                       reference.frame_position(frame), atol=1e-12)
            np.testing.assert_allclose(config.frame_rotation(frame),
                                       reference.frame_rotation(frame), atol=1e-12)
            np.testing.assert_allclose(config.frame_jacobian(frame),
                                       reference.frame_jacobian(frame), atol=1e-12)
            np.testing.assert_allclose(
                arm.frame_kinematic_hessian(config.q, frame),
                twin.frame_kinematic_hessian(reference.q, frame), atol=1e-12,
            )


def test_joint_positions_and_configurations_convert_both_ways():
    arm, rng = kinova(), np.random.default_rng(1)
    for _ in range(5):
        theta = angles(rng)
        q = arm.from_joint_positions(theta)
        assert q.shape == (9,)
        back = arm.joint_positions(q)
        wrapped = np.angle(np.exp(1j * theta))  # (-pi, pi]
        np.testing.assert_allclose(back[CONTINUOUS], wrapped[CONTINUOUS], atol=1e-12)
        np.testing.assert_array_equal(back[[1, 2, 4]], theta[[1, 2, 4]])
        np.testing.assert_allclose(arm.check_configuration(q), q)


def test_integration_moves_a_continuous_joint_past_pi_without_a_jump(twin):
    arm = kinova()
    theta = np.array([np.pi - 0.012, 2.9, 1.3, -2.0, 1.4, 0.0])
    config = Configuration(arm, arm.from_joint_positions(theta))
    reference = Configuration(twin, theta)
    qdot, dt = np.array([1.0, 0.1, -0.1, -2.0, 0.2, 3.0]), 0.005
    unwrapped = [arm.joint_positions(config.q)]
    for _ in range(6):
        config.integrate(qdot, dt)
        reference.integrate(qdot, dt)  # q + qdot dt on the revolute twin
        unwrapped.append(arm.joint_positions(config.q))
        np.testing.assert_allclose(config.position, reference.position, atol=1e-12)
        assert np.hypot(config.q[0], config.q[1]) == pytest.approx(1.0, abs=1e-14)
    path = np.unwrap(np.array(unwrapped), axis=0)
    assert path[0, 0] < np.pi < path[-1, 0]  # joint 1 went through the +-pi cut
    np.testing.assert_allclose(np.diff(path, axis=0), np.tile(qdot * dt, (6, 1)), atol=1e-12)


@pytest.mark.parametrize(
    ("q", "match"),
    [(np.ones(9), r"j2s6s200_joint_1 \(q\[0\], q\[1\]\) has norm 1.41421"),
     (np.ones(6), r"configuration q must have shape \(9,\)"),
     (np.full(9, np.nan), "configuration q contain non-finite")],
)
def test_a_bad_configuration_is_a_model_input_error_naming_it(q, match):
    with pytest.raises(ModelInputError, match=match):
        Configuration(kinova(), q)


def test_integrate_checks_the_velocity_size_and_finiteness():
    config = Configuration(kinova(), kinova().from_joint_positions([3.0, 2.9, 1.3, -2, 1.4, 0]))
    with pytest.raises(ModelInputError, match=r"qdot must be an array of shape \(6,\)"):
        config.integrate(np.zeros(9), 0.01)
    before = config.q.copy()
    with pytest.raises(NonFiniteError, match="qdot is not finite"):
        config.integrate(np.array([np.nan, 0, 0, 0, 0, 0]), 0.01)
    np.testing.assert_array_equal(config.q, before)


def test_position_bounds_are_infinite_on_continuous_joints():
    arm = kinova()
    theta = np.array([3.0, 2.9, 1.3, -2.0, 1.4, 0.5])
    bounds, dt = np.empty((2, 6)), 1e-3
    PositionLimit(arm.lower, arm.upper).write(
        Configuration(arm, arm.from_joint_positions(theta)), dt, bounds
    )
    bounded = [1, 2, 4]
    assert np.all(bounds[0, CONTINUOUS] == -np.inf) and np.all(bounds[1, CONTINUOUS] == np.inf)
    np.testing.assert_allclose(bounds[0, bounded], (arm.lower[bounded] - theta[bounded]) / dt)
    np.testing.assert_allclose(bounds[1, bounded], (arm.upper[bounded] - theta[bounded]) / dt)


def kinova_circle_run(objectives: list[ObjectiveTerm]):
    """Track a 5 cm circle in x-y from joint 1 just below pi, with the weighted QP and the
    arm's position and velocity bounds; return (arm, run)."""
    arm = kinova()
    q0 = arm.from_joint_positions([np.pi - 0.05, 2.9, 1.3, -2.0, 1.4, 0.0])
    start, radius = Configuration(arm, q0).position, 0.05
    curve = ClosedCurve(2.0, start - np.array([0.0, radius, 0.0]), cos=[[0.0, radius, 0.0]],
                        sin=[[radius, 0.0, 0.0]])
    task = PositionTask(gain=100.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    resolver = WeightedQP([task], objectives, limits, solver="daqp")
    # simulate's start check compares q (nq,) with limits (nv,): skipped here (see report).
    return arm, simulate(arm, resolver, q0, Tracking(task, curve), 4.0, 1e-3,
                         allow_start_outside_limits=True)


def test_weighted_qp_tracks_a_circle_while_a_continuous_joint_crosses_pi():
    arm, run = kinova_circle_run([ObjectiveTerm(ManipulabilityObjective(), 1.0)])
    assert run.q.shape == (4001, 9)
    assert run.position_error.max() < 1e-5  # m
    raw = np.array([arm.joint_positions(q) for q in run.q])
    path = arm.joint_position_series(run.q)
    np.testing.assert_allclose(path, np.unwrap(raw, axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose([arm.from_joint_positions(p) for p in path], run.q, atol=1e-12)
    assert path[0, 0] < np.pi < path[:, 0].max()  # joint 1 passes +pi ...
    assert np.abs(np.diff(raw[:, 0])).max() > 6.0  # ... so atan2 wraps to -pi,
    # but the joint never jumps: each step stays within its velocity bound.
    steps = np.abs(np.diff(path, axis=0))
    assert np.all(steps <= arm.velocity_limit * 1e-3 + 1e-12)
    np.testing.assert_allclose(np.hypot(run.q[:, [0, 4, 7]], run.q[:, [1, 5, 8]]), 1.0,
                               atol=1e-12)
    bounded = [1, 2, 4]
    assert np.all(path[:, bounded] >= arm.lower[bounded] - 1e-12)
    assert np.all(path[:, bounded] <= arm.upper[bounded] + 1e-12)
    # The manipulability objective keeps w at or above its start value on this arm.
    w = manipulability_series(arm, run.q)
    assert w.min() >= w[0] - 1e-9


def test_weighted_qp_without_objectives_on_continuous_joints():
    _, run = kinova_circle_run([])
    assert run.position_error.max() < 1e-5


def test_a_planar_arm_without_limits_on_a_joint_runs_with_infinite_position_bounds():
    # Case A's arm with joint 1 unbounded: OM A ignores it, its position bound is +-inf and
    # nothing else bounds it (no velocity limit), on every solver.
    lower, upper = np.deg2rad([-360.0, -160.0, -160.0]), np.deg2rad([360.0, 160.0, 160.0])
    lower[0], upper[0] = -np.inf, np.inf
    arm = PlanarArm([0.5, 0.4, 0.3], lower, upper)
    curve = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0.0, 0.0]], sin=[[0.0, 0.3, 0.0]])
    q0 = np.deg2rad([180.0, -90.0, -90.0])
    for solver in ("daqp", "quadprog", "osqp"):
        task = PositionTask(axes=("x", "y"), gain=100.0)
        term = ObjectiveTerm(LiegeoisObjective(lower, upper), 250.0, order=2)
        resolver = WeightedQP([task], [term], [PositionLimit(lower, upper)], solver=solver)
        run = simulate(arm, resolver, q0, Tracking(task, curve), 2.0, 1e-3)
        assert np.isfinite(run.q).all() and run.position_error.max() < 1e-4, solver
        assert np.all(run.q[:, 1:] >= lower[1:]) and np.all(run.q[:, 1:] <= upper[1:])


def test_the_configuration_keeps_read_only_joint_positions_per_velocity_coordinate():
    arm = kinova()
    config = Configuration(arm, arm.from_joint_positions([3.1, 2.9, 1.3, -2.0, 1.4, 0.5]))
    config.integrate(np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 0.1)  # joint 1 past pi
    np.testing.assert_allclose(config.joint_positions, arm.joint_positions(config.q))
    assert config.joint_positions[0] == pytest.approx(3.2 - 2 * np.pi, abs=1e-12)
    with pytest.raises(ValueError, match="read-only"):
        config.joint_positions[0] = 0.0
    planar = PlanarArm([1.0, 1.0], [-1.0, -1.0], [1.0, 1.0])
    two = Configuration(planar, np.array([0.1, 0.2]))
    assert np.shares_memory(two.joint_positions, two.q)  # no copy when nq == nv
