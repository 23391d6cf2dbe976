"""The hierarchical QP on many joints: the low-rank path gives each level's own minimiser."""

from __future__ import annotations

import numpy as np
import pytest

import clikqp.resolvers.hierarchical_qp as hierarchical_qp
from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.qp import make_backend
from clikqp.qp.kkt import kkt_residuals
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.tracking import Tracking
from tests.resolvers.test_weighted_qp_low_rank import DT, chain, stack

EXACT = ("daqp", "quadprog")


def hierarchical(arm, velocity_limit_scale=1.0):
    """Return (resolver, tracking, q0): the tip's circle above OM A, position + velocity box."""
    weighted, tracking, q0 = stack(arm, velocity_limit_scale)
    (task,), (objective,) = weighted.tasks, weighted.objectives
    return HierarchicalQP([[task], [objective]], weighted.limits), tracking, q0


def dense_twin(resolver: HierarchicalQP, config: Configuration) -> HierarchicalQP:
    """Return the same resolver allocated with the low-rank path off."""
    twin = HierarchicalQP(resolver.levels, resolver.limits, solver=resolver.solver)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(hierarchical_qp, "LOW_RANK_MIN_JOINTS", 10**9)
        twin._allocate(config)
    return twin


def level_problems(resolver: HierarchicalQP, config: Configuration, t: float):
    """Return the two levels' QPs in dense form: (P1, c1), (P2, c2), lb, ub (independent of
    the resolver's assembly: the task rows, the objective's gradient and Hessian)."""
    (task,), (term,) = resolver.levels
    jacobian, v = task.compute(config)
    n = config.nv
    P1 = jacobian.T @ jacobian + resolver.level_regularization * np.eye(n)
    c1 = -jacobian.T @ v
    objective = term.objective
    P2 = (1.0 + resolver.level_regularization) * np.eye(n) + term.gain * DT * (
        objective.compute_hessian(config))
    c2 = term.gain * objective.compute_gradient(config)
    lower, upper = resolver._constraints[0].box(config, DT, t)
    return (P1, c1), (P2, c2), jacobian, np.array(lower), np.array(upper)


@pytest.mark.parametrize("n, scale", [(16, 0.125), (40, 0.125), (64, 1.0)])
def test_every_step_is_each_levels_minimiser_and_equals_the_dense_levels(n, scale):
    arm = chain(n)
    resolver, tracking, q0 = hierarchical(arm, scale)
    config = Configuration(arm, q0)
    tracking.update(0.0)  # allocation computes the task: its target must be set
    twin = dense_twin(resolver, config)
    paths = [set(), set()]
    for k in range(300):
        tracking.update(k * DT)
        qdot = resolver.velocity(config, k * DT, DT)
        for level, path in enumerate(resolver.level_paths):
            paths[level].add(path)
        np.testing.assert_allclose(qdot, twin.velocity(config, k * DT, DT), rtol=0, atol=1e-8)
        if k % 30 == 0:
            (P1, c1), (P2, c2), jacobian, lb, ub = level_problems(resolver, config, k * DT)
            for name in EXACT:
                first = make_backend(name).solve(P1, c1, lb=lb, ub=ub)
                second = make_backend(name).solve(P2, c2, A=jacobian, b=jacobian @ first,
                                                  lb=lb, ub=ub)
                np.testing.assert_allclose(qdot, second, rtol=0, atol=1e-8, err_msg=name)
            residuals = kkt_residuals(qdot, P2, c2, A=jacobian, b=jacobian @ qdot, lb=lb, ub=ub)
            assert max(residuals.values()) < 1e-9, residuals
        config.integrate(qdot, DT)
    assert "free" in paths[0] and "free" in paths[1]
    if scale < 1.0:  # tight velocity limits: the box binds, the solver answers level 2
        assert None in paths[1]


def test_a_run_equals_the_run_of_the_dense_levels():
    arm = chain(32)
    resolver, tracking, q0 = hierarchical(arm, 0.125)
    config = Configuration(arm, q0)
    twin_config = Configuration(arm, q0)
    tracking.update(0.0)  # allocation computes the task: its target must be set
    twin = dense_twin(resolver, twin_config)
    for k in range(1000):
        tracking.update(k * DT)
        config.integrate(resolver.velocity(config, k * DT, DT), DT)
        twin_config.integrate(twin.velocity(twin_config, k * DT, DT), DT)
    np.testing.assert_allclose(config.q, twin_config.q, rtol=0, atol=1e-9)


def test_levels_with_the_objective_inside_the_box_take_the_low_rank_path():
    arm = chain(24)
    q0 = np.full(24, np.deg2rad(120.0) / 24)
    config = Configuration(arm, q0)
    resolver, tracking, _ = hierarchical(arm)
    tracking.update(0.0)
    resolver.velocity(config, 0.0, DT)
    assert resolver.level_paths == ["free", "free"]
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), gain=50.0, order=2)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    task = resolver.levels[0][0]
    one_level = HierarchicalQP([[task, term]], limits)  # one level: task and objective
    qdot = one_level.velocity(config, 0.0, DT)
    assert one_level.level_paths == ["free"]
    twin = dense_twin(one_level, config)
    np.testing.assert_allclose(qdot, twin.velocity(config, 0.0, DT), rtol=0, atol=1e-9)
    assert isinstance(tracking, Tracking)
