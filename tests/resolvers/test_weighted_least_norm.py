"""Weighted least norm: H and its gradient, the weight rule, the task met, case A's joint range."""

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.weighted_least_norm import (
    JointRangeCriterion,
    WeightedLeastNorm,
    wln_weights,
)
from clikqp.tasks.position import PositionTask
from tests.helpers import paper_planar_arm, paper_spatial_arm, random_configuration
from tests.objectives.derivative_check import check_objective_derivatives, tangent_differences

DT = 1e-3
ROOT = Path(__file__).resolve().parents[2]


def _h_by_formula(q, lower, upper):
    return sum((u - lo) ** 2 / (4 * (u - x) * (x - lo)) for x, lo, u in zip(q, lower, upper,
                                                                        strict=True))


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_criterion_value_gradient_and_hessian_against_formula_and_differences(make_arm):
    arm = make_arm()
    h = JointRangeCriterion(arm.lower, arm.upper)
    rng = np.random.default_rng(21)
    for _ in range(30):
        q = rng.uniform(arm.lower + 0.05, arm.upper - 0.05)
        assert h.value(q) == pytest.approx(_h_by_formula(q, arm.lower, arm.upper), rel=1e-12)
        r = arm.upper - arm.lower
        formula = r**2 * (2 * q - arm.upper - arm.lower) / (
            4 * (arm.upper - q) ** 2 * (q - arm.lower) ** 2)
        np.testing.assert_allclose(h.gradient(q), formula, rtol=1e-12)
        check_objective_derivatives(h, arm, q, rtol=1e-5, atol=1e-6)
        fd = tangent_differences(arm, q, h.compute_value)
        np.testing.assert_allclose(h.compute_gradient(Configuration(arm, q)), fd, rtol=1e-5,
                                   atol=1e-6)
    middle = 0.5 * (arm.lower + arm.upper)
    assert h.value(middle) == pytest.approx(arm.nv) and not h.gradient(middle).any()


def test_unbounded_joints_add_nothing():
    h = JointRangeCriterion(np.array([-np.inf, -1.0]), np.array([np.inf, 1.0]))
    q = np.array([5.0, 0.5])
    assert h.value(q) == pytest.approx(4.0 / (4 * 0.5 * 1.5))
    assert h.gradient(q)[0] == 0.0


def test_weight_rule_follows_its_definition():
    gradient = np.array([0.5, -3.0, 2.0, -1.0])
    previous = np.array([0.2, -4.0, 2.0, 0.5])
    np.testing.assert_array_equal(wln_weights(gradient, previous), [1.5, 1.0, 1.0, 2.0])
    np.testing.assert_array_equal(wln_weights(gradient, None), np.ones(4))


def _task_at(config, rng):
    task = PositionTask(axes=("x", "y"), gain=100.0)
    task.set_target(config.frame_position(task.frame) + rng.normal(0, 0.01, 3),
                    rng.normal(0, 0.2, 3))
    return task


def test_first_step_is_the_pseudoinverse_and_later_steps_meet_the_task_with_their_weights():
    arm = paper_planar_arm()
    rng = np.random.default_rng(22)
    for _ in range(50):
        config = Configuration(arm, random_configuration(arm, rng))
        task = _task_at(config, rng)
        wln = WeightedLeastNorm([task])
        jacobian, v = task.compute(config)
        first = wln.velocity(config, 0.0, DT)  # no previous gradient: W = I
        np.testing.assert_allclose(first, np.linalg.pinv(jacobian) @ v, atol=1e-9)
        config.integrate(first, DT)
        previous = wln.criterion.gradient(config.q - first * DT)
        qdot = wln.velocity(config, DT, DT)
        jacobian, v = task.compute(config)
        np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-9)
        inverse = np.diag(1.0 / wln.weights)
        expected = inverse @ jacobian.T @ np.linalg.solve(jacobian @ inverse @ jacobian.T, v)
        np.testing.assert_allclose(qdot, expected, atol=1e-9)
        gradient = wln.criterion.gradient(config.q)
        np.testing.assert_array_equal(wln.weights, wln_weights(gradient, previous))


def test_damping_bounds_the_step_at_a_singularity_and_bad_inputs_are_refused():
    arm = paper_planar_arm()
    task = PositionTask(axes=("x", "y"), gain=10.0)
    task.set_target([3.0, 0.0, 0.0])
    stretched = Configuration(arm, np.zeros(3))
    with pytest.raises(NonFiniteError, match="damping"):
        WeightedLeastNorm([task]).velocity(stretched, 0.0, DT)
    qdot = WeightedLeastNorm([task], damping=0.05).velocity(stretched, 0.0, DT)
    assert np.all(np.isfinite(qdot)) and np.linalg.norm(qdot) < 1e3
    for bad in (-1.0, float("nan"), "0.1", True):
        with pytest.raises(ModelInputError, match="damping"):
            WeightedLeastNorm([task], damping=bad)
    with pytest.raises(ModelInputError, match="velocity"):
        WeightedLeastNorm([task], limits=[VelocityLimit(np.ones(3))])
    with pytest.raises(ModelInputError, match="om_a"):
        WeightedLeastNorm([task], objectives=[
            ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 1.0)])


def test_case_a_stays_in_range_through_the_first_period_then_two_joints_reach_their_limits():
    """Measured: free motion leaves the range in the first period; WLN keeps q2 and q3 out of
    their limits until t = 3.896 s, when both reach -160 deg together and q1 alone cannot
    meet the two task rows, so the weights (finite) no longer stop them."""
    scenario = load_scenario(ROOT / "tasks" / "paper_planar3.toml")
    specs = {m.name: m for m in scenario.methods}
    free, _ = run_method(scenario, specs["free"], "numpy")
    run, metrics = run_method(scenario, specs["WLN"], "numpy")
    half = run.t <= 2.0
    lower, upper = run.lower, run.upper
    assert np.any(free.q[half] < lower) or np.any(free.q[half] > upper)
    assert np.all((run.q[half] >= lower) & (run.q[half] <= upper))
    outside = np.flatnonzero(np.any((run.q < lower) | (run.q > upper), axis=1))
    assert run.t[outside[0]] == pytest.approx(3.896, abs=0.01)
    assert metrics["max_error_m"] < 1e-3
    assert metrics["min_task_scale"] == 1.0  # only sns scales the task
