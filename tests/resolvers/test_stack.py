"""The task stack in every resolver: general inequality rows, limits inside levels, disabled
tasks, several tasks on several frames, and stacks with no task at all."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from clikqp.configuration import Configuration
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.qp import available_solvers
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.position import PositionTask
from tests.helpers import paper_planar_arm, paper_spatial_arm

DT = 1e-3


class HalfSpaces(Limit):
    """Rows G qdot <= h fixed at construction: the simplest limit with general rows."""

    name = "half_spaces"
    has_box = False

    def __init__(self, G, h):
        self.G, self.h = np.atleast_2d(np.asarray(G, float)), np.atleast_1d(np.asarray(h, float))

    def inequalities(self, config, dt):
        return self.G, self.h


def reaching_task(config, offset, frame=None, axes=("x", "y")):
    task = PositionTask(frame, axes=axes, gain=10.0)
    task.set_target(config.frame_position(frame) + offset)
    return task


def weighted_cost(tasks, regularization):
    """Return the weighted QP's cost as a function of qdot (independent of the resolver)."""
    def cost(qdot, config):
        total = 0.5 * regularization * qdot @ qdot
        for task in tasks:
            jacobian, v = (a.copy() for a in task.compute(config))
            total += 0.5 * task.weight * np.sum((jacobian @ qdot - v) ** 2)
        return total
    return cost


@pytest.mark.parametrize("solver", available_solvers())
def test_weighted_qp_with_general_rows_is_the_constrained_optimum(solver):
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    task = reaching_task(config, [0.02, 0.0, -0.01], axes=("x", "y", "z"))
    rows = HalfSpaces([[1.0, 1.0, 0.0, 0.0], [0.0, -1.0, 1.0, 0.5]], [0.05, 0.02])
    box = VelocityLimit(np.full(4, 0.3))
    qdot = WeightedQP([task], limits=[rows, box], solver=solver).velocity(config, 0.0, DT)
    cost = weighted_cost([task], 1e-6)
    reference = minimize(
        cost, np.zeros(4), args=(config,), method="SLSQP", bounds=[(-0.3, 0.3)] * 4,
        constraints=[{"type": "ineq", "fun": lambda x: rows.h - rows.G @ x}],
        options={"ftol": 1e-14, "maxiter": 500},
    ).x
    assert np.all(rows.G @ qdot <= rows.h + 1e-7) and np.all(np.abs(qdot) <= 0.3 + 1e-8)
    assert np.any(np.isclose(rows.G @ qdot, rows.h, atol=1e-6)), "a row must be active"
    np.testing.assert_allclose(qdot, reference, atol=1e-5)
    assert cost(qdot, config) <= cost(reference, config) + 1e-10


def test_a_limit_inside_a_level_binds_that_level_and_the_ones_below_only():
    arm = paper_planar_arm()
    config = Configuration(arm, np.array([0.4, 0.8, -0.5]))
    task = reaching_task(config, [0.05, 0.02, 0.0])
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    cap = HalfSpaces([[0.0, 0.0, 1.0]], [-0.2])  # joint 3 must move down at 0.2 rad/s or more
    free = HierarchicalQP([[task], [term]]).velocity(config, 0.0, DT)
    inside = HierarchicalQP([[task], [term, cap]]).velocity(config, 0.0, DT)
    everywhere = HierarchicalQP([[task], [term]], limits=[cap]).velocity(config, 0.0, DT)
    jacobian, v = task.compute(config)
    # Level 1 is solved without the level-2 limit: the task is met exactly by both steps.
    np.testing.assert_allclose(jacobian @ inside, v, atol=1e-7)
    np.testing.assert_allclose(jacobian @ free, v, atol=1e-7)
    assert free[2] > -0.2 and inside[2] <= -0.2 + 1e-8
    # A global limit binds level 1 too; here it can still meet the task through the others.
    assert everywhere[2] <= -0.2 + 1e-8


@pytest.mark.parametrize("resolver", ["weighted", "hierarchical"])
def test_a_zero_weight_task_changes_nothing(resolver):
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    main = reaching_task(config, [0.01, 0.0, -0.02], axes=("x", "z"))
    other = reaching_task(config, [0.1, 0.1, 0.1], frame="link3", axes=("x", "y", "z"))
    other.set_weight(0.0)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)

    def build(tasks):
        if resolver == "weighted":
            return WeightedQP(tasks, [term])
        return HierarchicalQP([[t] for t in tasks] + [[term]])

    alone = build([main]).velocity(config, 0.0, DT)
    np.testing.assert_allclose(build([main, other]).velocity(config, 0.0, DT), alone, atol=1e-10)


@pytest.mark.parametrize("solver", available_solvers())
def test_a_stack_without_tasks_stands_still_or_descends_its_objectives(solver):
    arm = paper_planar_arm()
    config = Configuration(arm, np.array([0.4, 0.8, -0.5]))
    np.testing.assert_allclose(WeightedQP([], solver=solver).velocity(config, 0.0, DT), 0.0,
                               atol=1e-9)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 2.0)
    qdot = WeightedQP([], [term], solver=solver).velocity(config, 0.0, DT)
    np.testing.assert_allclose(qdot, term.descent_velocity(config), rtol=1e-5, atol=1e-9)
    disabled = reaching_task(config, [0.1, 0.0, 0.0])
    disabled.set_weight(0.0)
    qdot = WeightedQP([disabled], [term], solver=solver).velocity(config, 0.0, DT)
    np.testing.assert_allclose(qdot, term.descent_velocity(config), rtol=1e-5, atol=1e-9)


def test_two_tasks_on_two_frames_are_both_met_when_the_arm_can():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    tip = reaching_task(config, [0.01, 0.0, -0.01], axes=("x", "z"))
    elbow = reaching_task(config, [0.0, 0.0, 0.005], frame="link3", axes=("z",))
    qdot = WeightedQP([tip, elbow], regularization=1e-10).velocity(config, 0.0, DT)
    for task in (tip, elbow):
        jacobian, v = task.compute(config)
        np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-6)


def test_a_resolver_built_for_another_arm_size_is_caught_at_its_first_step():
    planar = paper_planar_arm()
    limits = [PositionLimit(planar.lower, planar.upper)]
    spatial = Configuration(paper_spatial_arm(), np.array([0.3, -0.8, -0.6, 0.4]))
    term = ObjectiveTerm(LiegeoisObjective(planar.lower, planar.upper), 1.0)
    from clikqp.errors import ModelInputError

    with pytest.raises(ModelInputError, match=r"3 joints|joints"):
        WeightedQP([reaching_task(spatial, [0.0] * 3)], [term]).velocity(spatial, 0.0, DT)
    with pytest.raises(ModelInputError, match=r"limit|joints|shape"):
        WeightedQP([reaching_task(spatial, [0.0] * 3)], limits=limits).velocity(spatial, 0.0, DT)


@pytest.mark.parametrize("dt", [0.0, -1e-3, np.nan, np.inf])
def test_a_bad_time_step_is_a_typed_error(dt):
    from clikqp.errors import ModelInputError

    config = Configuration(paper_planar_arm(), np.array([0.4, 0.8, -0.5]))
    with pytest.raises(ModelInputError, match="dt"):
        WeightedQP([reaching_task(config, [0.0] * 3)]).velocity(config, 0.0, dt)


@pytest.mark.parametrize("solver", available_solvers())
def test_the_qp_of_a_step_can_be_inspected_and_its_solution_is_the_step(solver):
    from clikqp.qp import kkt_residuals

    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.8, -0.6, 0.4]))
    task = reaching_task(config, [0.02, 0.0, -0.01], axes=("x", "y", "z"))
    rows = HalfSpaces([[1.0, 1.0, 0.0, 0.0]], [0.05])
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0, order=2)
    resolver = WeightedQP([task], [term], [rows, VelocityLimit(np.full(4, 0.3))], solver=solver)
    qp = resolver.build_qp(config, DT)
    assert qp.P.shape == (4, 4) and qp.G.shape == (1, 4)
    np.testing.assert_allclose(qp.lb, -0.3)
    np.testing.assert_allclose(qp.ub, 0.3)
    jacobian, v = task.compute(config)
    hessian = term.objective.hessian(config.q)
    expected_P = jacobian.T @ jacobian + 1e-6 * (np.eye(4) + 250.0 * DT * hessian)
    np.testing.assert_allclose(qp.q, -jacobian.T @ v + 1e-6 * 250.0 * term.objective.gradient(
        config.q), rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(qp.P, expected_P, rtol=1e-12, atol=1e-15)
    qdot = resolver.velocity(config, 0.0, DT)
    residuals = kkt_residuals(qdot, qp.P, qp.q, qp.G, qp.h, lb=qp.lb, ub=qp.ub)
    assert max(residuals.values()) < 1e-6, residuals
