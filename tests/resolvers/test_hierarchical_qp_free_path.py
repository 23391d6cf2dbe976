"""The hierarchical QP's exact-minimiser path on few joints, against a lexicographic solve
done independently: each level's QP assembled here from the task's rows and the objective's
gradient and Hessian, solved by quadprog through qpsolvers, the second level with the first
level's optimal task image J x1* as equality constraints; and the KKT conditions of the
second level checked here at clikqp's answer.

The Panda (7 joints, 6 pose rows: one free direction) and the paper's planar arm, at the
velocity level and at the acceleration level, on random states where the box binds on some
steps (the solver answers) and not on others (the exact minimiser answers).
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import clikqp.resolvers.hierarchical_qp as hierarchical_qp
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from tests.test_acceleration_qp import DT, _random_state, _reference_box, _self_motion, _stack

STATES = 30


def _lexicographic(P1, c1, P2, c2, jacobian, box):
    """Return level 2's solution of the two-level lexicographic QP, by quadprog (None where
    quadprog fails on level 2: its feasible set can shrink to a point when bounds saturate)."""
    first = qpsolvers.solve_qp(P1, c1, lb=box[0], ub=box[1], solver="quadprog")
    assert first is not None
    return qpsolvers.solve_qp(P2, c2, A=jacobian, b=jacobian @ first, lb=box[0], ub=box[1],
                              solver="quadprog")


def _assert_level_kkt(x, P, c, jacobian, b, box, scale) -> bool:
    """Assert the KKT conditions of min 1/2 x'Px + c'x s.t. J x = b, box at x: feasible, and
    P x + c + J' mu pushes outward on the active bounds and vanishes on the free joints, mu
    the multiplier of the equalities fixed by the free joints; return False (stationarity
    not checked) where the free joints' columns of J do not have full row rank."""
    tol = 1e-7 * scale
    np.testing.assert_allclose(jacobian @ x, b, atol=tol)
    assert np.all(x >= box[0] - tol) and np.all(x <= box[1] + tol)
    gradient = P @ x + c
    at_lower = x <= box[0] + 1e-9 * (1 + np.abs(box[0]))
    at_upper = x >= box[1] - 1e-9 * (1 + np.abs(box[1]))
    free = ~(at_lower | at_upper)
    if np.linalg.matrix_rank(jacobian[:, free]) < jacobian.shape[0]:
        return False  # the free joints do not fix mu: the quadprog comparison alone holds
    mu = np.linalg.lstsq(jacobian[:, free].T, -gradient[free], rcond=None)[0]
    residual = gradient + jacobian.T @ mu
    assert np.all(np.abs(residual[free]) <= tol), residual
    assert np.all(residual[at_lower & ~at_upper] >= -tol)
    assert np.all(residual[at_upper & ~at_lower] <= tol)
    return True


def _check_levels(x, jacobian, rhs, regularization, P2, c2, box) -> tuple[int, int]:
    """Compare x (n,) with the lexicographic solution of level 1 (min 1/2 ||J x - rhs||^2 +
    regularization/2 ||x||^2) then level 2 (P2, c2), in the box; check level 2's KKT at x.
    Return (1 if compared, 1 if stationarity was checked)."""
    P1 = jacobian.T @ jacobian + regularization * np.eye(jacobian.shape[1])
    expected = _lexicographic(P1, -jacobian.T @ rhs, P2, c2, jacobian, box)
    if expected is None:
        return 0, 0
    size = 1.0 + np.abs(expected).max()
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-6 * size)
    return 1, int(_assert_level_kkt(x, P2, c2, jacobian, jacobian @ x, box, size))


@pytest.mark.parametrize("name, scale", [("planar", 0.5), ("panda", 0.6)])
def test_velocity_levels_are_the_lexicographic_solution(name, scale):
    arm, task, term, _, vmax, _ = _stack(name, k0=50.0)
    # Tight velocity limits: the box binds on some states.
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(scale * vmax)]
    resolver = HierarchicalQP([[task], [term]], limits)
    rng = np.random.default_rng(21)
    paths: set = set()
    checked = compared = 0
    for _ in range(STATES):
        config = _random_state(arm, task, vmax, rng, tracked=True)
        qdot = resolver.velocity(config, 0.0, DT)
        paths.add(resolver.level_paths[1])
        for free in resolver._free:
            free.skip = 0  # each state is a new problem: try the exact path on every one
        jacobian, v = task.compute(config)
        regularization = resolver.level_regularization
        P2 = ((1.0 + regularization) * np.eye(arm.nv)
              + term.gain * DT * term.objective.compute_hessian(config))
        c2 = term.gain * term.objective.compute_gradient(config)
        q, gain, bound = config.joint_positions, limits[0].gain, scale * vmax
        box = np.array([np.maximum(gain * (arm.lower - q) / DT, -bound),
                        np.minimum(gain * (arm.upper - q) / DT, bound)])
        counts = _check_levels(qdot, jacobian, v, regularization, P2, c2, box)
        compared, checked = compared + counts[0], checked + counts[1]
    assert {"free", None} <= paths, paths
    assert compared >= STATES // 2 and checked >= compared // 2, (compared, checked)


@pytest.mark.parametrize("name", ["planar", "panda"])
def test_acceleration_levels_are_the_lexicographic_solution(name):
    """In qddot: level 1 min 1/2 ||J x - a||^2 + lambda/2 ||x||^2, level 2 min (1 + lambda)/2
    ||x||^2 - qddot_N' x with J x = J x1*, both in the viable box (the resolver's problem in
    delta = dt qddot, divided by dt^2)."""
    arm, task, term, limits, vmax, _ = _stack(name, k0=50.0)
    resolver = AccelerationResolution(lambda t, o, lim: HierarchicalQP([t, o], lim),
                                      [task], [term], limits)
    inner = resolver.inner
    rng = np.random.default_rng(22)
    paths: set = set()
    checked = compared = 0
    for _ in range(STATES):
        config = _random_state(arm, task, vmax, rng, tracked=True, speed=0.2)
        qddot = resolver.acceleration(config, 0.0, DT).copy()
        paths.add(inner.level_paths[1])
        for free in inner._free:
            free.skip = 0  # each state is a new problem: try the exact path on every one
        jacobian, a = task.compute_acceleration(config)
        regularization = inner.level_regularization
        P2 = (1.0 + regularization) * np.eye(arm.nv)
        c2 = -_self_motion(config, term, resolver.self_motion_gain)
        box = _reference_box(config, limits, DT)
        counts = _check_levels(qddot, jacobian, a, regularization, P2, c2, box)
        compared, checked = compared + counts[0], checked + counts[1]
    assert {"free", None} <= paths, paths
    assert compared >= STATES // 2 and checked >= compared // 2, (compared, checked)


def test_the_exact_path_run_equals_the_solver_run_on_the_panda():
    """A run of 300 steps along a moving target: the same joint path with the exact
    minimiser path on (the resolver's default) and off (every level through daqp)."""
    arm, task, term, limits, vmax, _ = _stack("panda", k0=50.0)
    rng = np.random.default_rng(23)
    config = _random_state(arm, task, vmax, rng, tracked=True, speed=0.0, near=0.0)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(hierarchical_qp, "LOW_RANK_MIN_JOINTS", 10**9)
        dense = AccelerationResolution(lambda t, o, lim: HierarchicalQP([t, o], lim),
                                       [task], [term], limits)
        dense.acceleration(config, 0.0, DT)  # allocates with the path off
    fast = AccelerationResolution(lambda t, o, lim: HierarchicalQP([t, o], lim),
                                  [task], [term], limits)
    assert all(free is None for free in dense.inner._free)
    states = [(config.q.copy(), config.velocity.copy())] * 2
    paths: set = set()
    for k in range(300):
        results = []
        for index, resolver in enumerate((fast, dense)):
            q, qdot = states[index]
            config.update(q, qdot)
            qddot = resolver.acceleration(config, k * DT, DT)
            results.append(qddot.copy())
            config.integrate_acceleration(qddot, DT)
            states[index] = (config.q.copy(), config.velocity.copy())
        paths.add(fast.inner.level_paths[1])
        np.testing.assert_allclose(results[0], results[1], rtol=0,
                                   atol=1e-7 * (1.0 + np.abs(results[1]).max()))
    np.testing.assert_allclose(states[0][0], states[1][0], rtol=0, atol=1e-9)
    assert "free" in paths
