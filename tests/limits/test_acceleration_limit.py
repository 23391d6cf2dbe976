"""The acceleration limit: the robot's A, and its braking-distance box at the velocity level."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clikqp.app.catalog import LIMITS
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits import AccelerationLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.planar import PlanarArm
from tests.helpers import paper_planar_arm, paper_spatial_arm

DT = 1e-3


def planar(lower, upper, velocity=None, acceleration=None) -> PlanarArm:
    arm = PlanarArm([0.3] * len(lower), lower, upper, velocity)
    arm.set_limits(arm.joint_names, arm.lower, arm.upper, arm.velocity_limit, acceleration)
    return arm


def box(limit, arm, q):
    bounds = np.empty((2, arm.nv))
    limit.write(Configuration(arm, np.asarray(q, dtype=float)), DT, bounds)
    return bounds


def stop_position(q: float, v: float, amax: float, dt: float = 1e-5) -> float:
    """Where a joint at (q, v) comes to rest decelerating at amax, simulated (zero-order
    hold; the last step lands at rest)."""
    while v != 0.0:
        brake = -math.copysign(min(amax, abs(v) / dt), v)
        lands = abs(v) <= amax * dt
        q += dt * v + 0.5 * dt * dt * brake
        v = 0.0 if lands else v + dt * brake
    return q


# ---------------------------------------------------------------------------------------
# The robot's acceleration limits
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [paper_planar_arm, paper_spatial_arm])
def test_every_model_has_acceleration_limits_inf_by_default(make):
    arm = make()
    assert arm.acceleration_limit.shape == (arm.nv,) and np.all(arm.acceleration_limit == np.inf)


def test_set_limits_takes_acceleration_limits_with_inf_for_none():
    arm = planar([-1.0, -1.0], [1.0, 1.0], acceleration=[10.0, np.inf])
    np.testing.assert_array_equal(arm.acceleration_limit, [10.0, np.inf])


@pytest.mark.parametrize("bad", [[0.0, 1.0], [-1.0, 1.0], [np.nan, 1.0], [1.0], "fast"])
def test_set_limits_refuses_bad_acceleration_limits(bad):
    with pytest.raises(ModelInputError, match="acceleration limits"):
        planar([-1.0, -1.0], [1.0, 1.0], acceleration=bad)


# ---------------------------------------------------------------------------------------
# The braking-distance box
# ---------------------------------------------------------------------------------------


def test_the_box_is_the_fastest_speed_that_stops_at_each_limit():
    """At the box's ends, braking at A stops on the limit (simulated)."""
    arm = planar([-1.0, -0.5, -2.0], [1.0, 0.5, 0.1], acceleration=[10.0, 3.0, 40.0])
    q = np.array([0.2, -0.45, 0.0])
    lower, upper = box(AccelerationLimit(arm.acceleration_limit), arm, q)
    for i in range(3):
        a = arm.acceleration_limit[i]
        assert stop_position(q[i], upper[i], a) == pytest.approx(arm.upper[i], abs=a * 1e-10)
        assert stop_position(q[i], lower[i], a) == pytest.approx(arm.lower[i], abs=a * 1e-10)
        assert lower[i] < 0.0 < upper[i]


def test_unlimited_sides_have_no_bound_and_a_joint_past_a_limit_may_not_go_further():
    inf = np.inf
    arm = planar([-1.0, -inf, -1.0, -1.0], [1.0, inf, 1.0, 1.0],
                 acceleration=[inf, 5.0, 5.0, 5.0])
    q = [0.5, 0.0, 1.0, 1.2]  # A = inf; a continuous joint; on the limit; beyond it
    with np.errstate(all="raise"):
        lower, upper = box(AccelerationLimit(arm.acceleration_limit), arm, q)
    np.testing.assert_array_equal(upper, [inf, inf, 0.0, 0.0])
    np.testing.assert_array_equal(lower[:2], [-inf, -inf])
    assert lower[2] == pytest.approx(-math.sqrt(2 * 5.0 * 2.0)) and lower[3] < 0.0


def test_the_limits_come_from_the_configuration_model_or_the_constructor():
    arm = planar([-1.0, -1.0], [1.0, 1.0], acceleration=[2.0, 2.0])
    from_model = AccelerationLimit(arm.acceleration_limit)
    q = [0.5, -0.5]
    r2, r6 = math.sqrt(2.0), math.sqrt(6.0)  # sqrt(2 A d) at d = 0.5 and 1.5
    np.testing.assert_allclose(box(from_model, arm, q), [[-r6, -r2], [r2, r6]])
    given_limits = AccelerationLimit([2.0, 2.0], [-0.5, -0.5], [0.5, 0.5])
    np.testing.assert_allclose(box(given_limits, arm, q), [[-2.0, 0.0], [0.0, 2.0]])
    arm.set_limits(arm.joint_names, [-0.5, -0.5], [0.5, 0.5], None, [2.0, 2.0])  # new arrays
    np.testing.assert_allclose(box(from_model, arm, q), [[-2.0, 0.0], [0.0, 2.0]])


def test_intersect_only_tightens():
    arm = planar([-1.0, -1.0], [1.0, 1.0], acceleration=[2.0, 2.0])
    bounds = np.array([[-0.5, -np.inf], [np.inf, 0.1]])
    AccelerationLimit(arm.acceleration_limit).intersect(Configuration(arm, [0.5, 0.0]), DT,
                                                        bounds)
    np.testing.assert_allclose(bounds, [[-0.5, -2.0], [math.sqrt(2.0), 0.1]])


@given(
    st.lists(st.tuples(st.floats(0.05, 3.0), st.floats(0.5, 50.0), st.floats(0.1, 4.0),
                       st.floats(0.0, 1.0)), min_size=1, max_size=4),
    st.integers(0, 2**32 - 1),
)
def test_velocity_level_steps_inside_the_boxes_stay_inside_and_able_to_brake(joints, seed):
    """Random velocities in the intersection of the position (gain 1), velocity and
    acceleration boxes, 150 Euler steps: the joints stay within their limits and, at every
    sample, braking at A from (q, qdot) stops inside them."""
    half, amax, vmax, start = (np.array(column) for column in zip(*joints, strict=True))
    arm = planar(-half, half, vmax, amax)
    q = (2.0 * start - 1.0) * half
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit),
              AccelerationLimit(arm.acceleration_limit)]
    rng = np.random.default_rng(seed)
    bounds, dt = np.empty((2, arm.nv)), 0.02
    config = Configuration(arm, q)
    for _ in range(150):
        config.update(q)
        bounds[0].fill(-np.inf)
        bounds[1].fill(np.inf)
        for limit in limits:
            limit.intersect(config, dt, bounds)
        assert np.all(bounds[0] <= bounds[1])
        pick = rng.integers(0, 3, arm.nv)
        qdot = np.choose(pick, [bounds[0], bounds[1], rng.uniform(bounds[0], bounds[1])])
        rest = q + qdot * np.abs(qdot) / (2.0 * amax)  # the stop's end, as simulated above
        assert np.all(np.abs(rest) <= half + 1e-12)
        q = q + dt * qdot
        assert np.all(np.abs(q) <= half + 1e-12)


@pytest.mark.parametrize("bad", [[0.0], [-1.0], [np.nan], []])
def test_the_limit_refuses_acceleration_limits_that_are_not_positive(bad):
    with pytest.raises(ModelInputError, match="acceleration limits"):
        AccelerationLimit(bad)


def test_the_limit_refuses_one_position_limit_without_the_other_or_another_size():
    with pytest.raises(ModelInputError, match="both"):
        AccelerationLimit([1.0], lower=[-1.0])
    with pytest.raises(ModelInputError, match="2 joints"):
        AccelerationLimit([1.0], lower=[-1.0, -1.0], upper=[1.0, 1.0])
    with pytest.raises(ModelInputError, match="3"):
        AccelerationLimit([1.0, 1.0]).check_model(3)


# ---------------------------------------------------------------------------------------
# The scenario name
# ---------------------------------------------------------------------------------------


def test_acceleration_is_a_limit_name_built_from_the_robots_acceleration_limits():
    arm = planar([-1.0, -1.0], [1.0, 1.0], acceleration=[4.0, np.inf])
    limit = LIMITS.entry("acceleration").build(SimpleNamespace(model=arm), {})
    assert isinstance(limit, AccelerationLimit) and limit.name == "acceleration"
    np.testing.assert_array_equal(limit.acceleration_limit, [4.0, np.inf])


def test_the_acceleration_limit_name_needs_a_robot_with_acceleration_limits():
    arm = paper_planar_arm()
    with pytest.raises(ModelInputError, match=r"declares none; set \[robot\] acceleration_limit"):
        LIMITS.entry("acceleration").build(SimpleNamespace(model=arm), {})


def braking_excess(scenario, run) -> float:
    """Return how far (rad/s) any step's qdot exceeds the braking bound sqrt(2 A d)."""
    q, model = run.joint_positions, scenario.model
    velocity = np.diff(q, axis=0) / run.dt
    up = np.sqrt(2.0 * model.acceleration_limit * np.maximum(model.upper - q[:-1], 0.0))
    down = np.sqrt(2.0 * model.acceleration_limit * np.maximum(q[:-1] - model.lower, 0.0))
    return float(max((velocity - up).max(), (-velocity - down).max()))


def test_sns_with_the_braking_bound_keeps_every_joint_able_to_stop_on_case_a():
    """Issue 11, item 1: with "acceleration" in its limits, SNS moves each joint no faster
    than it can brake before its limit, sqrt(2 A d). The task-only row drives q2 and q3 into
    their limits: without the bound it arrives 2.8 rad/s too fast to stop at 1000 deg/s^2."""
    from clikqp.app.methods import run_method
    from clikqp.app.scenario import load_scenario
    from tests.app.test_cli import PLANAR

    scenario = load_scenario(PLANAR)
    spec = next(spec for spec in scenario.methods if spec.name == "SNS free + bounds")
    run, _ = run_method(scenario, spec, "daqp")
    assert braking_excess(scenario, run) > 1.0
    spec = spec.with_changes(limits=("position", "velocity", "acceleration"))
    run, record = run_method(scenario, spec, "daqp")
    assert braking_excess(scenario, run) <= 1e-9
    assert all(v == 0.0 for v in record["violation_deg"])
    assert all(v == 0.0 for v in record["velocity_violation_deg_s"])
