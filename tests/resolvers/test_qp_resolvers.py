"""Weighted and hierarchical QPs: the paper's step when no bound is active, exact priorities."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.qp import available_solvers
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve
from tests.helpers import paper_planar_arm, paper_spatial_arm, random_configuration

SOLVERS = available_solvers()
CURVE_A = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])
CURVE_B = ClosedCurve(4.0, [0.15, 0, 0.3914], cos=[[-0.15, 0, 0]], sin=[[0, 0, -0.15]])
DT = 1e-3


def cases():
    # Random states are far from the curve: a unit gain keeps task velocities near 1 m/s.
    yield "planar3", paper_planar_arm(), following(PositionTask(axes=("x", "y"), gain=1.0), CURVE_A)
    yield "spatial4", paper_spatial_arm(), following(
        PositionTask(axes=("x", "z"), gain=1.0), CURVE_B
    )


def following(task, curve):
    """Return the task with a tracking that well_conditioned_states uses to set its target."""
    task.tracking = Tracking(task, curve)
    return task


def well_conditioned_states(arm, task, count, seed, sigma=0.05):
    """Yield (config, t) with the task's target set to its curve at t."""
    rng = np.random.default_rng(seed)
    found = 0
    while found < count:
        config = Configuration(arm, random_configuration(arm, rng))
        jacobian, _ = task.compute(config)
        if np.linalg.svd(jacobian, compute_uv=False).min() > sigma:
            found += 1
            t = float(rng.uniform(0.0, 4.0))
            task.tracking.update(t)
            yield config, t


def test_all_six_solvers_are_installed():
    expected = {"daqp", "proxqp", "quadprog", "osqp", "clarabel", "piqp"}
    missing = sorted(expected - set(available_solvers()))
    assert not missing, f"QP solvers missing from this install: {missing}"


@pytest.mark.parametrize(("name", "arm", "task"), list(cases()), ids=lambda x: str(x)[:8])
@pytest.mark.parametrize("objective", ["om_a", "om_b"])
# The equivalence needs lambda ~ 1e-9, a condition number of ~1e9: the active-set solvers
# solve such a QP exactly; the iterative ones (proxqp, osqp, ...) are tested at lambda = 1e-6.
@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_weighted_qp_without_active_bounds_reproduces_the_projected_gradient_step(
    name, arm, task, objective, solver
):
    phi = (LiegeoisObjective(arm.lower, arm.upper) if objective == "om_a"
           else PNormObjective(arm.lower, arm.upper, 6))
    # The QP trades the objective against the task by lambda / sigma^2: with lambda = 1e-9,
    # k0 = 10 and sigma_min > 0.1 that leak is ~1e-7 rad/s, below the 1e-6 asked for.
    term = ObjectiveTerm(phi, 10.0, order=1)
    paper = ProjectedGradient([task], [term])
    qp = WeightedQP([task], [term], solver=solver, regularization=1e-9)
    for config, t in well_conditioned_states(arm, task, 30, seed=7, sigma=0.1):
        np.testing.assert_allclose(
            qp.velocity(config, t, DT), paper.velocity(config, t, DT), atol=1e-6, rtol=0
        )


@pytest.mark.parametrize(("name", "arm", "task"), list(cases()), ids=lambda x: str(x)[:8])
@pytest.mark.parametrize("objective", ["om_a", "om_b"])
def test_hierarchical_qp_task_then_objective_is_the_projected_gradient_step(
    name, arm, task, objective
):
    # Order 1: level 2 is min 1/2 ||qdot + k0 grad||^2 on {J qdot = J qdot_1}, whose solution
    # is exactly J+ v + (I - J+ J) qdot_0. (Order 2 weights that projection by I + k0 dt H.)
    phi = (LiegeoisObjective(arm.lower, arm.upper) if objective == "om_a"
           else PNormObjective(arm.lower, arm.upper, 6))
    term = ObjectiveTerm(phi, 250.0, order=1)
    paper = ProjectedGradient([task], [term])
    hqp = HierarchicalQP([[task], [term]], solver="daqp")
    for config, t in well_conditioned_states(arm, task, 30, seed=8):
        # Exact up to level 1's 1e-9 regularisation, a relative bias of 1e-9 / sigma^2 < 1e-6.
        expected = paper.velocity(config, t, DT)
        np.testing.assert_allclose(
            hqp.velocity(config, t, DT), expected,
            atol=1e-6 * max(1.0, np.abs(expected).max()), rtol=0,
        )


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "proxqp"])
def test_lower_levels_never_disturb_the_optimum_of_higher_levels_with_bounds_active(solver):
    """Level 1 alone and level 1 followed by a conflicting level 2 reach the same residual."""
    arm = paper_spatial_arm()
    task = following(PositionTask(axes=("x", "z"), gain=1.0), CURVE_B)
    # A posture far from the state asks for large motion in every joint: it conflicts.
    posture = PostureTask(np.deg2rad([-200.0, 80.0, 80.0, -150.0]), gain=50.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(4, 1.0))]
    alone = HierarchicalQP([[task]], limits, solver=solver, level_regularization=1e-9)
    stacked = HierarchicalQP([[task], [posture]], limits, solver=solver)
    active = 0
    for config, t in well_conditioned_states(arm, task, 40, seed=9):
        jacobian, v = (a.copy() for a in task.compute(config))
        first = alone.velocity(config, t, DT)
        both = stacked.velocity(config, t, DT)
        best = np.linalg.norm(jacobian @ first - v)
        assert np.linalg.norm(jacobian @ both - v) <= best + 1e-7
        assert np.all(np.abs(both) <= 1.0 + 1e-8)
        active += int(np.any(np.isclose(np.abs(both), 1.0, atol=1e-8)))
    assert active > 10, "the test must exercise active velocity bounds"


def test_weighted_qp_respects_hard_bounds_that_the_paper_method_violates():
    arm = paper_planar_arm()
    task = following(PositionTask(axes=("x", "y"), gain=1.0), CURVE_A)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(3, 0.5))]
    qp = WeightedQP([task], [], limits, solver="daqp")
    for config, t in well_conditioned_states(arm, task, 30, seed=10):
        qdot = qp.velocity(config, t, DT)
        assert np.all(np.abs(qdot) <= 0.5 + 1e-9)
        q_next = config.q + DT * qdot
        assert np.all(q_next >= arm.lower - 1e-12) and np.all(q_next <= arm.upper + 1e-12)


@pytest.mark.parametrize("resolver", ["weighted", "hierarchical"])
def test_every_solver_gives_the_same_step_with_active_bounds(resolver):
    arm = paper_spatial_arm()
    task = following(PositionTask(axes=("x", "z"), gain=1.0), CURVE_B)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0, order=2)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(4, 0.8))]

    def build(solver):
        if resolver == "weighted":
            return WeightedQP([task], [term], limits, solver=solver)
        return HierarchicalQP([[task], [term]], limits, solver=solver)

    resolvers = {solver: build(solver) for solver in SOLVERS}
    active = 0
    for config, t in well_conditioned_states(arm, task, 25, seed=11):
        steps = {solver: r.velocity(config, t, DT) for solver, r in resolvers.items()}
        reference = steps["quadprog"]
        for solver, qdot in steps.items():
            np.testing.assert_allclose(qdot, reference, atol=1e-6, rtol=0, err_msg=solver)
        active += int(np.any(np.isclose(np.abs(reference), 0.8, atol=1e-7)))
    assert active > 5, "the test must exercise active bounds"
