"""Hard limits as velocity bounds for one step: position limits over dt, velocity limits."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.resolvers.base import Constraints
from tests.helpers import paper_planar_arm

ARM = paper_planar_arm()
DT = 1e-3


def bounds_of(limit, q):
    bounds = np.empty((2, ARM.nq))
    limit.write(Configuration(ARM, q), DT, bounds)
    return bounds


def test_a_step_at_the_position_bound_lands_exactly_on_the_limit():
    q = np.deg2rad([10.0, 150.0, -159.0])
    lower, upper = bounds_of(PositionLimit(ARM.lower, ARM.upper), q)
    np.testing.assert_allclose(q + upper * DT, ARM.upper, rtol=0, atol=1e-15)
    np.testing.assert_allclose(q + lower * DT, ARM.lower, rtol=0, atol=1e-15)


def test_gain_and_margin_shrink_the_position_bounds():
    q = np.deg2rad([10.0, 150.0, -159.0])
    margin, gain = np.deg2rad(2.0), 0.5
    lower, upper = bounds_of(PositionLimit(ARM.lower, ARM.upper, gain=gain, margin=margin), q)
    np.testing.assert_allclose(upper, gain * (ARM.upper - margin - q) / DT, rtol=1e-15)
    np.testing.assert_allclose(lower, gain * (ARM.lower + margin - q) / DT, rtol=1e-15)


@pytest.mark.parametrize(("gain", "margin"), [(0.0, 0.0), (1.5, 0.0), (1.0, -0.1), (1.0, 3.0)])
def test_position_limits_reject_a_gain_outside_0_1_or_a_margin_without_range(gain, margin):
    with pytest.raises(ModelInputError):
        PositionLimit(ARM.lower, ARM.upper, gain=gain, margin=margin)


def test_velocity_limits_only_tighten_bounds_that_are_looser():
    limit = VelocityLimit(np.array([1.0, 2.0, 3.0]), scale=0.5)
    bounds = np.array([[-4.0, -0.2, -np.inf], [0.1, 4.0, np.inf]])
    limit.intersect(Configuration(ARM, ARM.middle), DT, bounds)
    np.testing.assert_array_equal(bounds, [[-0.5, -0.2, -1.5], [0.1, 1.0, 1.5]])
    np.testing.assert_array_equal(bounds_of(limit, ARM.middle), [[-0.5, -1.0, -1.5],
                                                                 [0.5, 1.0, 1.5]])


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_velocity_limits_must_be_positive(bad):
    with pytest.raises(ModelInputError):
        VelocityLimit(np.array([1.0, bad, 1.0]))


def test_box_bounds_are_the_intersection_of_every_limit():
    q = np.deg2rad([0.0, 159.9, 0.0])
    limits = [PositionLimit(ARM.lower, ARM.upper), VelocityLimit(np.full(3, 2.0))]
    box = Constraints(limits, ARM.nq)
    lower, upper = box.box(Configuration(ARM, q), DT)
    position = bounds_of(limits[0], q)
    np.testing.assert_allclose(lower, np.maximum(position[0], -2.0), rtol=1e-15)
    np.testing.assert_allclose(upper, np.minimum(position[1], 2.0), rtol=1e-15)
    assert upper[1] < 2.0  # the joint 0.1 deg from its limit is held by the position bound


def test_conflicting_bounds_outside_the_limits_are_named_or_relaxed():
    q = ARM.middle.copy()
    q[2] = ARM.upper[2] + 0.01  # 0.01 rad beyond, but only 1 rad/s * 1 ms back per step
    limits = [PositionLimit(ARM.lower, ARM.upper), VelocityLimit(np.full(3, 1.0))]
    config = Configuration(ARM, q)
    strict = Constraints(limits, ARM.nq)
    lower, upper = strict.box(config, DT)
    assert lower[2] > upper[2]
    with pytest.raises(InfeasibleQPError, match="q3"):
        strict.explain(config)
    relaxed = Constraints(limits, ARM.nq, relax=True)
    lower, upper = relaxed.box(config, DT, t=0.25)
    assert lower[2] == upper[2] == -1.0  # back at the velocity limit
    assert relaxed.events == [{"time": 0.25, "kind": "relaxed_bounds", "joints": ["q3"]}]


# ----------------------------------------------------------------------------------------------
# Unlimited joints: Pinocchio's +-1.8e308 is no limit (issue 21)
# ----------------------------------------------------------------------------------------------

HUGE = np.finfo(float).max  # 1.797e308, what Pinocchio writes for an unlimited joint


def test_pinocchio_s_largest_double_reads_as_no_limit_everywhere_without_overflow():
    from clikqp.ik import solve_ik
    from clikqp.models.planar import PlanarArm
    from clikqp.objectives.joint_range import LiegeoisObjective
    from clikqp.resolvers.base import ObjectiveTerm
    from clikqp.tasks.position import PositionTask

    lower, upper = np.array([-HUGE, -2.8, -1e301]), np.array([HUGE, 2.8, 2.8])
    with np.errstate(all="raise"):
        arm = PlanarArm([0.5, 0.4, 0.3], lower, upper, velocity_limit=[HUGE, 3.0, 3.0])
        np.testing.assert_array_equal(arm.lower, [-np.inf, -2.8, -np.inf])
        np.testing.assert_array_equal(arm.velocity_limit, [np.inf, 3.0, 3.0])
        q = np.array([0.4, 0.5, -0.6])
        limit = PositionLimit(lower, upper, gain=0.5, margin=0.1)
        bounds = bounds_of(limit, q)
        np.testing.assert_array_equal(bounds[:, 0], [-np.inf, np.inf])  # joint 1: no bound
        np.testing.assert_allclose(bounds[:, 1], 0.5 * (np.array([-2.7, 2.7]) - 0.5) / DT)
        assert bounds[0, 2] == -np.inf
        velocity = VelocityLimit([HUGE, 3.0, 3.0], scale=2.0)  # 2 x 1.8e308 would overflow
        np.testing.assert_array_equal(velocity.bound, [np.inf, 6.0, 6.0])
        objective = LiegeoisObjective(lower, upper)
        # only joint 2 has a range: grad = (2/n) (q - mid) / range^2 there, 0 elsewhere
        expected = np.array([0.0, 2.0 / 3.0 * 0.5 / 5.6**2, 0.0])
        np.testing.assert_allclose(objective.gradient(q), expected, rtol=1e-12)
        config = Configuration(arm, q)
        task = PositionTask(axes=("x", "y"), gain=10.0)
        task.set_target(config.position + np.array([0.02, -0.01, 0.0]))
        qdot = solve_ik(config, [task], DT, objectives=[ObjectiveTerm(objective, 5.0, 2)])
        assert np.isfinite(qdot).all()
        np.testing.assert_allclose(config.jacobian[:2] @ qdot, task.compute(config)[1],
                                   atol=1e-4)  # the task is met (up to lambda's trade-off)


def test_limits_have_a_repr_with_their_size_and_settings():
    assert repr(PositionLimit(ARM.lower, ARM.upper, gain=0.5, margin=0.1)) == (
        "PositionLimit('position', joints=3, gain=0.5)")
    assert repr(VelocityLimit(np.ones(3))) == "VelocityLimit('velocity', joints=3)"
