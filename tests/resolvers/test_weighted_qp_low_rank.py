"""The weighted QP on many joints: its low-rank path gives the QP's own minimiser, every step."""

from __future__ import annotations

import numpy as np
import pytest

import clikqp.resolvers.weighted_qp as weighted_qp
from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.planar import PlanarArm
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.qp import SOLVERS as SOLVER_INFO
from clikqp.qp import available_solvers, make_backend
from clikqp.qp.kkt import kkt_residuals
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.weighted_qp import (
    LOW_RANK_ACTIVE_SET_MIN_JOINTS,
    LOW_RANK_MIN_JOINTS,
    WeightedQP,
)
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve
from tests.helpers import paper_planar_arm

DT = 1e-3


def chain(n: int, velocity_limit: float = 2.0) -> PlanarArm:
    """Return a planar chain of n links, 1 m long in all, joints within +-150 deg."""
    limit = np.deg2rad(150.0)
    return PlanarArm(np.full(n, 1.0 / n), np.full(n, -limit), np.full(n, limit),
                     np.full(n, velocity_limit))


def stack(arm: PlanarArm, velocity_scale: float = 1.0, order: int = 2):
    """Return (resolver, tracking, q0): the tip on a circle, OM A, position + velocity bounds."""
    q0 = np.full(arm.nq, np.deg2rad(120.0) / arm.nq)
    tip = Configuration(arm, q0).frame_position("tool")
    curve = ClosedCurve(1.0, tip - np.array([0.1, 0, 0]), cos=[[0.1, 0, 0]], sin=[[0, 0.1, 0]])
    task = PositionTask("tool", axes=("x", "y"), gain=100.0)
    objective = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), gain=50.0, order=order)
    limits = [PositionLimit(arm.lower, arm.upper),
              VelocityLimit(arm.velocity_limit, velocity_scale)]
    return WeightedQP([task], [objective], limits, solver="daqp"), Tracking(task, curve), q0


def assert_no_solver_does_better(qdot, qp, where):
    """Every solver's answer costs at least as much as qdot; the exact ones equal it.

    The iterative solvers (osqp, proxqp) may stop on another active set where the QP is flat
    (the objectives weigh lambda = 1e-6): 9e-5 rad/s away on one step here, at a cost 7e-15
    higher; their answers are held to the cost, the exact solvers' to the point.
    """
    def cost(x):
        return 0.5 * x @ qp.P @ x + qp.q @ x

    for name in available_solvers():
        expected = make_backend(name).solve(qp.P, qp.q, lb=qp.lb, ub=qp.ub)
        # Rounding: the bound multipliers are large (|q| ~ 100): a step in x of 1e-11, or of
        # 1e-9 where a solver keeps a bound to its primal tolerance, moves the cost.
        rounding = 1e-8 * (1.0 + np.abs(qp.q).sum() * np.abs(expected).max())
        assert cost(qdot) <= cost(expected) + rounding, (name, where)
        if SOLVER_INFO[name].exact:
            np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-8,
                                       err_msg=f"{name}, {where}")


@pytest.mark.parametrize("n", [16, 48])
def test_every_step_is_the_dense_qps_minimiser_whichever_path_answers(n):
    # A velocity limit of 0.25 rad/s makes the bounds bind along the circle.
    arm = chain(n, velocity_limit=0.25)
    resolver, tracking, q0 = stack(arm)
    config = Configuration(arm, q0)
    paths = set()
    for k in range(400):
        tracking.update(k * DT)
        qp = resolver.build_qp(config, DT, k * DT) if k else None
        qdot = resolver.velocity(config, k * DT, DT)
        if qp is not None:
            paths.add(resolver._low_rank.path)
            residuals = kkt_residuals(qdot, qp.P, qp.q, lb=qp.lb, ub=qp.ub)
            assert residuals["primal"] == 0.0
            assert max(residuals.values()) < 1e-9, (k, residuals)
            if k % 50 == 1:
                assert_no_solver_does_better(qdot, qp, f"step {k}")
        config.integrate(qdot, DT)
    assert "free" in paths
    if n >= LOW_RANK_ACTIVE_SET_MIN_JOINTS:  # where bounds bind: certified active sets
        assert "active set" in paths
    else:  # the solver, since active sets cost more than a dense solve on so few joints
        assert None in paths and "active set" not in paths


@pytest.mark.parametrize("n, velocity_limit", [(16, 2.0), (32, 0.25), (64, 0.25)])
def test_a_run_equals_the_run_of_the_dense_qp(monkeypatch, n, velocity_limit):
    arm = chain(n, velocity_limit)
    runs = {}
    for path, threshold in (("low rank", LOW_RANK_MIN_JOINTS), ("dense", 10**9)):
        monkeypatch.setattr(weighted_qp, "LOW_RANK_MIN_JOINTS", threshold)
        resolver, tracking, q0 = stack(arm)
        config = Configuration(arm, q0)
        qs, seen = [], set()
        for k in range(1000):
            tracking.update(k * DT)
            config.integrate(resolver.velocity(config, k * DT, DT), DT)
            qs.append(config.q.copy())
            seen.add(None if resolver._low_rank is None else resolver._low_rank.path)
        runs[path] = (np.array(qs), seen)
    assert runs["dense"][1] == {None}
    assert "free" in runs["low rank"][1]
    np.testing.assert_allclose(runs["low rank"][0], runs["dense"][0], rtol=0, atol=1e-9)


def test_the_solver_answers_what_the_low_rank_path_declines():
    # A tight box: most joints at a bound on most steps. The low-rank path certifies those
    # from the previous step's active set; every third step it is made to decline, so that
    # the solver answers with the same bounds and hands its active set on.
    arm = chain(LOW_RANK_ACTIVE_SET_MIN_JOINTS, velocity_limit=0.02)
    resolver, tracking, q0 = stack(arm)
    config = Configuration(arm, q0)
    tracking.update(0.0)
    resolver.velocity(config, 0.0, DT)  # allocates
    low_rank = resolver._low_rank
    certify = low_rank.solve
    calls = []

    def declining(*args, **kwargs):
        calls.append(1)
        return None if len(calls) % 3 == 0 else certify(*args, **kwargs)

    low_rank.solve = declining
    paths = []
    for k in range(200):
        tracking.update(k * DT)
        qp = resolver.build_qp(config, DT, k * DT)
        qdot = resolver.velocity(config, k * DT, DT)
        paths.append("solver" if len(calls) % 3 == 0 else low_rank.path)
        if k % 10 == 1:
            # (daqp's own answer can be 3e-9 off here: nearly every joint at a bound)
            assert_no_solver_does_better(qdot, qp, f"step {k}")
        config.integrate(qdot, DT)
    assert paths.count("solver") > 60 and paths.count("active set") > 100


def test_objectives_without_a_constant_diagonal_hessian_and_small_arms_keep_the_dense_path():
    arm = chain(16)
    q0 = np.full(16, 0.1)
    task = PositionTask("tool", axes=("x", "y"), gain=10.0)
    task.set_target_from_configuration(Configuration(arm, q0))
    p_norm = ObjectiveTerm(PNormObjective(arm.lower, arm.upper, p=6.0), gain=5.0, order=2)
    resolver = WeightedQP([task], [p_norm], [PositionLimit(arm.lower, arm.upper)])
    resolver.velocity(Configuration(arm, q0), 0.0, DT)
    assert resolver._low_rank is None
    small = paper_planar_arm()
    task = PositionTask("tool", axes=("x", "y"), gain=10.0)
    config = Configuration(small, np.deg2rad([90, -90, -90]))
    task.set_target_from_configuration(config)
    resolver = WeightedQP([task], limits=[PositionLimit(small.lower, small.upper)])
    resolver.velocity(config, 0.0, DT)
    assert resolver._low_rank is None


def test_several_weighted_tasks_and_a_posture_row_stack_with_their_weights():
    arm = chain(24)
    q0 = np.full(24, np.deg2rad(120.0) / 24)
    config = Configuration(arm, q0)
    tip = PositionTask("tool", axes=("x", "y"), gain=10.0, weight=3.0)
    middle = PositionTask("link12", axes=("x", "y"), gain=10.0, weight=0.5, cost=[1.0, 4.0])
    # 24 rows of J = I: too many for the rows, they join the diagonal part instead
    posture = PostureTask(np.zeros(24), gain=1.0, weight=1e-4, cost=np.linspace(0.5, 2.0, 24))
    for task in (tip, middle):
        task.set_target(config.frame_position(task.frame) + np.array([0.005, -0.002, 0.0]))
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(24, 0.3))]
    objective = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), gain=50.0, order=2)
    for tasks, path in (([tip, middle], {"free", "active set"}),
                        ([tip, posture], {"free", "active set"}),
                        ([tip, middle, posture], {"free", "active set"})):
        resolver = WeightedQP(tasks, [objective], limits)
        resolver.velocity(config, 0.0, DT)  # the first step allocates (dense)
        qp = resolver.build_qp(config, DT)
        qdot = resolver.velocity(config, 0.0, DT)
        assert resolver._low_rank.path in path
        expected = make_backend("quadprog").solve(qp.P, qp.q, lb=qp.lb, ub=qp.ub)
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-9)


def test_the_g1_step_with_a_free_base_posture_takes_the_low_rank_path():
    """Feet, CoM, hand (17 rows) and a posture whose base rows cost 0 (its Jacobian diagonal):
    the low-rank path answers, with the dense QP's minimiser (quadprog, KKT)."""
    from clikqp.tasks.com import ComTask
    from clikqp.tasks.held_frame import HeldFrameTask
    from tests.helpers import g1_robot, random_whole_body_q

    robot = g1_robot()
    config = Configuration(robot, random_whole_body_q(robot, 7))
    feet = [HeldFrameTask(f) for f in ("left_ankle_roll_link", "right_ankle_roll_link")]
    com = ComTask(("x", "y"), gain=20.0, weight=10.0)
    hand = PositionTask("right_rubber_hand", gain=50.0)
    posture = PostureTask(random_whole_body_q(robot, 8), gain=1.0, weight=1e-3, model=robot,
                          cost=np.r_[np.zeros(6), np.ones(robot.nv - 6)])
    for task in (*feet, com):
        task.set_target_from_configuration(config)
    hand.set_target(config.frame_position("right_rubber_hand") + 0.002)
    limits = [PositionLimit(robot.lower, robot.upper), VelocityLimit(robot.velocity_limit)]
    resolver = WeightedQP([*feet, com, hand, posture], [], limits)
    resolver.velocity(config, 0.0, DT)  # the first step allocates (dense)
    qp = resolver.build_qp(config, DT)
    qdot = resolver.velocity(config, 0.0, DT)
    assert resolver._low_rank.path == "free"
    expected = make_backend("quadprog").solve(qp.P, qp.q, lb=qp.lb, ub=qp.ub)
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-9)
    residuals = kkt_residuals(qdot, qp.P, qp.q, lb=qp.lb, ub=qp.ub)
    assert max(residuals.values()) < 1e-8, residuals
    # The posture's w d^2 is kept between steps: after a new weight, the step is that of a
    # resolver built with it (its first low-rank step), and the new QP's minimiser.
    posture.weight = 5e-4
    qdot = resolver.velocity(config, 0.0, DT)
    assert resolver._low_rank.path == "free"
    fresh = WeightedQP([*feet, com, hand, posture], [], limits)
    fresh.velocity(config, 0.0, DT)
    np.testing.assert_array_equal(qdot, fresh.velocity(config, 0.0, DT))
    qp = resolver.build_qp(config, DT)
    residuals = kkt_residuals(qdot, qp.P, qp.q, lb=qp.lb, ub=qp.ub)
    assert max(residuals.values()) < 1e-8, residuals
