"""The paper's method: the task is met exactly and the objective acts only in the null space."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.position import PositionLimit
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective
from clikqp.resolvers.base import ObjectiveCost, ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.tasks.position import PositionTask
from clikqp.trajectories import ClosedCurve
from tests.helpers import paper_planar_arm, paper_spatial_arm, random_configuration

CURVE = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_null_space_projector_annihilates_the_jacobian(make_arm):
    arm = make_arm()
    rng = np.random.default_rng(5)
    for _ in range(50):
        config = Configuration(arm, random_configuration(arm, rng))
        jacobian = config.jacobian[[0, 2]] if arm.nq == 4 else config.jacobian[:2]
        projector = np.eye(arm.nq) - np.linalg.pinv(jacobian) @ jacobian
        np.testing.assert_allclose(jacobian @ projector, 0.0, atol=1e-12)


@pytest.mark.parametrize("objective", ["om_a", "om_b"])
def test_step_meets_the_task_and_moves_along_the_projected_gradient(objective):
    arm = paper_planar_arm()
    task = PositionTask(axes=("x", "y"), gain=50.0)
    task.set_target(CURVE.sample(0.3).position, CURVE.sample(0.3).velocity)
    phi = (LiegeoisObjective(arm.lower, arm.upper) if objective == "om_a"
           else PNormObjective(arm.lower, arm.upper, 6))
    resolver = ProjectedGradient([task], [ObjectiveTerm(phi, 250.0)])
    free = ProjectedGradient([task])
    rng = np.random.default_rng(6)
    for _ in range(50):
        config = Configuration(arm, random_configuration(arm, rng))
        qdot = resolver.velocity(config, 0.3, 1e-3)
        jacobian, v = task.compute(config)
        np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-9)
        pinv = np.linalg.pinv(jacobian)
        expected = pinv @ v + (np.eye(3) - pinv @ jacobian) @ (-250.0 * phi.gradient(config.q))
        np.testing.assert_allclose(qdot, expected, atol=1e-9)
        np.testing.assert_allclose(free.velocity(config, 0.3, 1e-3), pinv @ v, atol=1e-9)


def test_singular_jacobian_raises_without_damping_and_is_bounded_with_it():
    arm = paper_planar_arm()
    stretched = Configuration(arm, np.zeros(3))  # fully stretched: rank 1 in the plane
    task = PositionTask(axes=("x", "y"), gain=10.0)
    task.set_target([3.0, 0.0, 0.0])
    with pytest.raises(NonFiniteError, match="damping"):
        ProjectedGradient([task]).velocity(stretched, 0.0, 1e-3)
    qdot = ProjectedGradient([task], damping=0.05).velocity(stretched, 0.0, 1e-3)
    assert np.all(np.isfinite(qdot)) and np.linalg.norm(qdot) < 1e3


def test_damped_step_tends_to_the_pseudoinverse_as_damping_vanishes():
    arm = paper_spatial_arm()
    task = PositionTask(axes=("x", "z"), gain=20.0)
    task.set_target(CURVE.sample(0.1).position)
    config = Configuration(arm, np.array([0.4, -0.5, -0.7, 0.6]))
    exact = ProjectedGradient([task]).velocity(config, 0.1, 1e-3)
    damped = ProjectedGradient([task], damping=1e-6).velocity(config, 0.1, 1e-3)
    np.testing.assert_allclose(damped, exact, atol=1e-8)


@pytest.mark.parametrize("objective", ["om_a", "om_b", "om_a+posture"])
@pytest.mark.parametrize("order", [1, 2])
def test_descent_velocity_minimises_the_written_objective_cost(objective, order):
    arm = paper_spatial_arm()
    terms = [ObjectiveTerm(
        LiegeoisObjective(arm.lower, arm.upper) if objective != "om_b"
        else PNormObjective(arm.lower, arm.upper, 6), 250.0, order,
    )]
    if objective == "om_a+posture":
        terms.append(ObjectiveTerm(PostureObjective(arm.middle + 0.1), 100.0, order))
    resolver = ProjectedGradient([PositionTask(axes=("x", "z"))], terms)
    cost = ObjectiveCost(terms, arm.nq, scale=1.0, diagonal=1.0)
    rng = np.random.default_rng(8)
    for dt in (1e-3, 1e-3, 2e-3):  # the affine fast path caches per dt
        config = Configuration(arm, random_configuration(arm, rng))
        hessian, linear = np.empty((arm.nq, arm.nq)), np.empty(arm.nq)
        cost.write(config, dt, hessian, linear)
        np.testing.assert_allclose(
            resolver.descent_velocity(config, dt), -np.linalg.solve(hessian, linear),
            rtol=1e-12, atol=1e-12,
        )


def test_hard_limits_are_refused_by_name():
    arm = paper_planar_arm()
    with pytest.raises(ModelInputError, match=r"cannot honour hard limits.*position"):
        ProjectedGradient([PositionTask()], limits=[PositionLimit(arm.lower, arm.upper)])


def test_disabled_tasks_drop_out_and_no_task_leaves_the_objective_descent():
    arm = paper_planar_arm()
    config = Configuration(arm, np.array([0.3, 0.5, -0.4]))
    main = PositionTask(axes=("x", "y"), gain=5.0)
    extra = PositionTask("link2", axes=("x",), gain=5.0)
    main.set_target(config.position + np.array([0.01, -0.02, 0.0]))
    extra.set_target([1.0, 1.0, 0.0])
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    alone = ProjectedGradient([main], [term]).velocity(config, 0.0, 1e-3)
    extra.set_weight(0.0)
    resolver = ProjectedGradient([main, extra], [term])
    np.testing.assert_allclose(resolver.velocity(config, 0.0, 1e-3), alone, atol=1e-12)
    extra.set_weight(1.0)  # enabled again: the stack changes the step
    assert not np.allclose(resolver.velocity(config, 0.0, 1e-3), alone)
    main.set_weight(0.0)
    extra.set_weight(0.0)
    np.testing.assert_allclose(
        resolver.velocity(config, 0.0, 1e-3), term.descent_velocity(config), atol=1e-12
    )


def test_the_undamped_step_is_guarded_where_it_is_taken_not_only_in_simulate():
    from clikqp.resolvers.base import MAX_JOINT_STEP

    arm = paper_planar_arm()
    config = Configuration(arm, np.deg2rad([0.0, 1e-4, 1e-4]))  # stretched: near-singular
    task = PositionTask(axes=("x", "y"), gain=100.0)
    task.set_target(np.array([1.5, 0.3, 0.0]))  # 0.3 m beyond the reach of 1.2 m
    unguarded = ProjectedGradient([task], max_joint_step=np.inf).velocity(config, 0.0, 1e-3)
    step = np.abs(unguarded).max() * 1e-3
    assert step > MAX_JOINT_STEP  # what a direct call returned before the guard moved here
    with pytest.raises(NonFiniteError, match=r"joint-motion guard: resolver 'projected_gradient'"
                       r" would move joint q\d by [0-9.e+]+ rad"):
        ProjectedGradient([task]).velocity(config, 0.0, 1e-3)
    damped = ProjectedGradient([task], damping=0.1).velocity(config, 0.0, 1e-3)
    assert np.abs(damped).max() * 1e-3 < MAX_JOINT_STEP  # the documented way out
    with pytest.raises(ModelInputError, match="max_joint_step must be > 0"):
        ProjectedGradient([task], max_joint_step=np.nan)


def test_simulate_lends_its_max_joint_step_to_the_resolver_and_takes_it_back():
    from clikqp.simulation import simulate
    from clikqp.tracking import Tracking

    arm = paper_planar_arm()
    task = PositionTask(axes=("x", "y"), gain=100.0)
    far = ClosedCurve(2.0, [1.5, 0.3, 0.0], cos=[[0.0, 0.0, 0.0]], sin=[[0.0, 0.0, 0.0]])
    resolver = ProjectedGradient([task])
    run = simulate(arm, resolver, np.deg2rad([0.0, 30.0, 30.0]), Tracking(task, far), 0.05,
                   1e-3, max_joint_step=np.inf)
    assert np.abs(np.diff(run.q, axis=0)).max() > np.pi  # guard off: the run leaps
    assert resolver.max_joint_step == np.pi
    with pytest.raises(NonFiniteError, match="joint-motion guard"):
        simulate(arm, resolver, np.deg2rad([0.0, 30.0, 30.0]), Tracking(task, far), 0.05, 1e-3)
