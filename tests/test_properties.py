"""Properties of the kinematics and of every resolver on random arms, poses, targets and gains.

Random planar arms (2..6 links) and random modified-DH arms (3..6 links, random alpha, a, d,
offsets and tool) at random configurations within random limits, tracking random targets with
random gains. Exactness properties skip near-singular Jacobians (smallest singular value
< 1e-3); finiteness properties do not, and also run at exactly singular configurations (a
stretched planar arm at q = 0) and at targets far out of reach.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import assume, given, reject
from hypothesis import strategies as st

from clikqp.configuration import Configuration
from clikqp.errors import NonFiniteError
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.planar import PlanarArm
from clikqp.objectives.base import Objective
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective
from clikqp.qp import SOLVERS as QP_SOLVERS
from clikqp.qp import available_solvers
from clikqp.resolvers.base import Constraints, ObjectiveTerm, Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.position import PositionTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve
from tests.helpers import finite_difference_gradient, finite_difference_jacobian

# The active-set solvers, exact on their final active set (the registry says which).
SOLVERS = tuple(name for name in available_solvers() if QP_SOLVERS[name].exact)
SINGULAR = 1e-3  # smallest singular value of J below which exactness properties are skipped
BOUND_TOLERANCE = 1e-7  # rad/s: how far a QP solution may sit outside its hard bounds


# ----------------------------------------------------------------------------------------------
# Strategies
# ----------------------------------------------------------------------------------------------


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def joint_limits(draw: st.DrawFn, n: int) -> tuple[list[float], list[float], list[float]]:
    """Limits that contain q = 0 (so the stretched pose is reachable) and velocity limits."""
    lower = draw(st.lists(_floats(-2.0 * np.pi, -0.05), min_size=n, max_size=n))
    upper = draw(st.lists(_floats(0.05, 2.0 * np.pi), min_size=n, max_size=n))
    velocity = draw(st.lists(_floats(0.2, 6.0), min_size=n, max_size=n))
    return lower, upper, velocity


@st.composite
def planar_arms(draw: st.DrawFn) -> PlanarArm:
    n = draw(st.integers(2, 6))
    lengths = draw(st.lists(_floats(0.05, 1.0), min_size=n, max_size=n))
    lower, upper, velocity = draw(joint_limits(n))
    return PlanarArm(lengths, lower, upper, velocity_limit=velocity)


@st.composite
def dh_arms(draw: st.DrawFn, prismatic: bool = False) -> ModifiedDHArm:
    n = draw(st.integers(3, 6))
    links = [
        DHLink(
            alpha=draw(_floats(-np.pi, np.pi)),
            a=draw(_floats(0.0, 0.5)),
            d=draw(_floats(-0.3, 0.3)),
            theta_offset=draw(_floats(-np.pi, np.pi)),
            prismatic=prismatic and draw(st.booleans()),
        )
        for _ in range(n)
    ]
    tool = draw(st.lists(_floats(-0.3, 0.3), min_size=3, max_size=3))
    lower, upper, velocity = draw(joint_limits(n))
    return ModifiedDHArm(links, lower, upper, tool=tool, velocity_limit=velocity)


arms = st.one_of(planar_arms(), dh_arms())


@st.composite
def configurations(draw: st.DrawFn, arm: RobotModel, singular: bool = False) -> np.ndarray:
    """A q within the limits; with `singular`, sometimes exactly q = 0 (stretched planar arm)."""
    if singular and draw(st.booleans()):
        return np.zeros(arm.nq)
    fractions = np.array(draw(st.lists(_floats(0.0, 1.0), min_size=arm.nq, max_size=arm.nq)))
    return arm.lower + fractions * (arm.upper - arm.lower)


@st.composite
def position_tasks(draw: st.DrawFn, arm: RobotModel, far: bool = False) -> PositionTask:
    """A closed-curve position task on fewer axes than joints; `far` adds unreachable targets."""
    if isinstance(arm, PlanarArm):
        axes: tuple[str, ...] = ("x", "y")
    else:
        options = [a for a in (("x", "y", "z"), ("x", "z"), ("y", "z"), ("x", "y"), ("z",))
                   if len(a) < arm.nq]
        axes = draw(st.sampled_from(options))
    reach = 20.0 if far and draw(st.booleans()) else 1.5
    center = draw(st.lists(_floats(-reach, reach), min_size=3, max_size=3))
    radius = draw(_floats(0.0, 0.5))
    curve = ClosedCurve(
        draw(_floats(0.5, 5.0)), center, cos=[[radius, 0.0, 0.0]], sin=[[0.0, radius, radius]]
    )
    task = PositionTask(axes=axes, gain=draw(_floats(0.1, 100.0)))
    task.tracking = Tracking(task, curve)  # type: ignore[attr-defined]
    return task


@st.composite
def objectives(draw: st.DrawFn, arm: RobotModel) -> Objective:
    kind = draw(st.sampled_from(["om_a", "om_b", "posture"]))
    if kind == "om_a":
        return LiegeoisObjective(arm.lower, arm.upper)
    if kind == "om_b":
        return PNormObjective(arm.lower, arm.upper, draw(_floats(2.0, 8.0)))
    return PostureObjective(draw(configurations(arm)))


@st.composite
def problems(draw: st.DrawFn, singular: bool = False):
    """(arm, q, task, objective term, t, dt): one random CLIK step."""
    arm = draw(arms)
    q = draw(configurations(arm, singular=singular))
    task = draw(position_tasks(arm, far=singular))
    term = ObjectiveTerm(draw(objectives(arm)), draw(_floats(0.0, 300.0)))
    t = draw(_floats(0.0, 5.0))
    task.tracking.update(t)  # the curve's target at t
    return arm, q, task, term, t, draw(_floats(1e-3, 1e-2))


def smallest_singular_value(jacobian: np.ndarray) -> float:
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])


def hard_limits(arm: RobotModel) -> list[Limit]:
    return [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]


# The formulas are the property: the resolver's joint-motion guard (a safety net that refuses
# steps over pi rad, tested in tests/resolvers/test_projected_gradient.py) is off here.
UNGUARDED = math.inf

ResolverFactory = Callable[[RobotModel, PositionTask, ObjectiveTerm], Resolver]

# Every resolver variant the finiteness and bound properties run on; QPs with each solver.
RESOLVERS: dict[str, ResolverFactory] = {
    "projected_gradient_damped": lambda arm, task, term: ProjectedGradient(
        [task], [term], damping=0.05, max_joint_step=UNGUARDED
    ),
}
for _solver in SOLVERS:
    for _bounded in (False, True):
        _suffix = f"{_solver}{'_bounds' if _bounded else ''}"

        def _weighted(arm, task, term, solver=_solver, bounded=_bounded):
            limits = hard_limits(arm) if bounded else []
            return WeightedQP([task], [term], limits, solver=solver)

        def _hierarchical(arm, task, term, solver=_solver, bounded=_bounded):
            limits = hard_limits(arm) if bounded else []
            return HierarchicalQP([[task], [term]], limits, solver=solver)

        RESOLVERS[f"weighted_qp_{_suffix}"] = _weighted
        RESOLVERS[f"hierarchical_qp_{_suffix}"] = _hierarchical


# ----------------------------------------------------------------------------------------------
# Kinematics and objectives against finite differences
# ----------------------------------------------------------------------------------------------


@given(st.one_of(planar_arms(), dh_arms(prismatic=True)), st.data())
def test_jacobian_matches_finite_differences_on_random_arms(arm, data):
    q = data.draw(configurations(arm))
    np.testing.assert_allclose(
        Configuration(arm, q).jacobian, finite_difference_jacobian(arm, q), atol=1e-6
    )


@given(arms, st.data())
def test_objective_gradient_and_hessian_match_finite_differences(arm, data):
    objective = data.draw(objectives(arm))
    q = data.draw(configurations(arm))
    if isinstance(objective, PNormObjective):
        # ||u||_p has a kink at u = 0 and, for p < 3, a non-Lipschitz Hessian where a u_i = 0.
        assume(np.min(np.abs(objective.normalised(q))) > 1e-3)
    np.testing.assert_allclose(
        objective.gradient(q), finite_difference_gradient(objective.value, q),
        rtol=1e-5, atol=1e-7,
    )
    numeric_hessian = np.array(
        [finite_difference_gradient(lambda x, i=i: objective.gradient(x)[i], q)
         for i in range(q.size)]
    )
    np.testing.assert_allclose(objective.hessian(q), numeric_hessian, rtol=1e-4, atol=1e-5)


# ----------------------------------------------------------------------------------------------
# The projected gradient (the paper's method): the self-motion never disturbs the task
# ----------------------------------------------------------------------------------------------


@given(problems())
def test_null_space_projector_annihilates_the_task_jacobian(problem):
    arm, q, task, _, _, _ = problem
    jacobian, _ = task.compute(Configuration(arm, q))
    assume(smallest_singular_value(jacobian) >= SINGULAR)
    projector = np.eye(arm.nq) - np.linalg.pinv(jacobian) @ jacobian
    np.testing.assert_allclose(jacobian @ projector, 0.0, atol=1e-10)


@given(problems())
def test_projected_gradient_meets_the_task_velocity_whatever_the_objective(problem):
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    jacobian, v = (a.copy() for a in task.compute(config))
    sigma = smallest_singular_value(jacobian)
    assume(sigma >= SINGULAR)
    qdot = ProjectedGradient([task], [term], max_joint_step=UNGUARDED).velocity(config, t, dt)
    # Backward-stable solve of (J J^T) y = rhs: residual ~ eps cond(J J^T) |rhs|.
    cond = (np.linalg.norm(jacobian, 2) / sigma) ** 2
    scale = np.linalg.norm(v) + np.linalg.norm(jacobian @ term.descent_velocity(config))
    np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-9 + 1e-14 * cond * scale)
    # And it is the pseudoinverse step plus the projected descent, as the paper writes it.
    pinv = np.linalg.pinv(jacobian)
    expected = pinv @ v + (np.eye(arm.nq) - pinv @ jacobian) @ term.descent_velocity(config)
    np.testing.assert_allclose(qdot, expected, atol=1e-9 + 1e-13 * cond * (scale / sigma + 1.0))


@given(problems(singular=True))
def test_projected_gradient_is_finite_or_raises_a_typed_error_only_when_singular(problem):
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    jacobian, _ = task.compute(config)
    singular_values = np.linalg.svd(jacobian, compute_uv=False)
    try:
        qdot = ProjectedGradient([task], [term], max_joint_step=UNGUARDED).velocity(config, t, dt)
    except NonFiniteError:
        assert singular_values[-1] <= 1e-8 * max(1.0, singular_values[0])
    else:
        assert np.all(np.isfinite(qdot))


def test_undamped_projected_gradient_raises_at_the_stretched_planar_pose():
    arm = PlanarArm([0.5, 0.4, 0.3], [-3.0] * 3, [3.0] * 3)
    task = PositionTask(axes=("x", "y"), gain=10.0)
    task.set_target([5.0, 0.0, 0.0])
    with pytest.raises(NonFiniteError, match="damping"):
        ProjectedGradient([task]).velocity(Configuration(arm, np.zeros(3)), 0.0, 1e-3)


# ----------------------------------------------------------------------------------------------
# Every resolver: finite steps, also at singularities and for unreachable targets; hard bounds
# ----------------------------------------------------------------------------------------------


# No known gaps: a lower hierarchical level whose feasible set the bounds shrink to a point
# used to be reported infeasible (mostly by quadprog); HierarchicalQP now keeps the higher
# level's step there and records an event (see the pinned-level test below).
KNOWN_GAPS: dict[str, tuple[type[Exception], ...]] = {}


def step(kind: str, arm: RobotModel, task: PositionTask, term: ObjectiveTerm,
         config: Configuration, t: float, dt: float) -> np.ndarray:
    """Return one step of a RESOLVERS variant, rejecting the example on a known gap."""
    try:
        return RESOLVERS[kind](arm, task, term).velocity(config, t, dt)
    except KNOWN_GAPS.get(kind, ()):
        reject()


@pytest.mark.parametrize("kind", sorted(RESOLVERS))
@given(problem=problems(singular=True))
def test_every_resolver_returns_a_finite_step_even_at_singularities(kind, problem):
    arm, q, task, term, t, dt = problem
    qdot = step(kind, arm, task, term, Configuration(arm, q), t, dt)
    assert qdot.shape == (arm.nq,)
    assert np.all(np.isfinite(qdot)), qdot


@pytest.mark.parametrize("kind", sorted(k for k in RESOLVERS if k.endswith("_bounds")))
@given(problem=problems(singular=True))
def test_hard_bounds_hold_to_solver_tolerance(kind, problem):
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    qdot = step(kind, arm, task, term, config, t, dt)
    lower, upper = Constraints(hard_limits(arm), arm.nq).box(config, dt)
    assert np.all(qdot >= lower - BOUND_TOLERANCE), (qdot - lower).min()
    assert np.all(qdot <= upper + BOUND_TOLERANCE), (upper - qdot).min()
    # Hence the next configuration stays within the joint limits.
    q_next = q + dt * qdot
    assert np.all(q_next >= arm.lower - dt * BOUND_TOLERANCE)
    assert np.all(q_next <= arm.upper + dt * BOUND_TOLERANCE)


def test_every_resolver_is_finite_for_a_stretched_arm_and_an_unreachable_target():
    arm = PlanarArm([0.5, 0.4, 0.3], [-3.0] * 3, [3.0] * 3, velocity_limit=[3.0] * 3)
    task = PositionTask(axes=("x", "y"), gain=100.0)
    task.set_target([5.0, 1.0, 0.0])
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    config = Configuration(arm, np.zeros(3))
    for kind, factory in RESOLVERS.items():
        qdot = factory(arm, task, term).velocity(config, 0.0, 1e-3)
        assert np.all(np.isfinite(qdot)), kind


def test_hierarchical_qp_with_quadprog_solves_a_level_pinned_at_its_bounds():
    # Found by the finiteness property (about 1 example in 16 with quadprog, none with daqp):
    # joint 1 is at its lower limit, the target is out of reach, and the level-1 optimum
    # saturates the velocity bounds of joints 1 and 2 (and q3 at its limit allows only
    # qdot3 >= 0). Level 2 keeps J qdot = J qdot_1 within the same bounds: a feasible set
    # that is (nearly) the single point qdot_1, which quadprog reports as inconsistent.
    # HierarchicalQP keeps the higher level's qdot there (it is feasible and optimal for every
    # level above, and the only point of level 2's feasible set) and records the event.
    arm = PlanarArm(
        [0.3010800269133037, 0.07939916530106461, 0.23927433141286653],
        [-1.1734936635350541, -3.192837858105326, -4.397648100042355],
        [1.7189673125459295, 1.9679626911450294, 2.9941469493086634],
        velocity_limit=[3.553303372797553, 1.7690942472045972, 2.1246105948613856],
    )
    q = np.array([-1.1734936635350541, -2.693409690682657, -4.397648100042355])
    task = PositionTask(axes=("x", "y"), gain=11.599794101488882)
    task.set_target([0.7298988246289824, 1.422883555854018, 0.7607704326845566])
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 282.0128259448701)
    config = Configuration(arm, q)
    daqp = HierarchicalQP([[task], [term]], hard_limits(arm), solver="daqp")
    expected = daqp.velocity(config, 0.0, 0.00857885158914904)
    resolver = HierarchicalQP([[task], [term]], hard_limits(arm), solver="quadprog")
    qdot = resolver.velocity(config, 0.0, 0.00857885158914904)
    np.testing.assert_allclose(qdot, expected, atol=1e-7)


# ----------------------------------------------------------------------------------------------
# The QPs agree with the projected gradient where the theory says they must
# ----------------------------------------------------------------------------------------------


# How many times eps * cond(P) * |x| each solver's answer may be off on an unconstrained QP with
# Hessian P. A backward-stable Cholesky solve (numpy, quadprog) stays within ~2; DAQP was
# measured up to ~300 times that on J'J + l I with l = 1e-9 (relative null-space error 1e-4
# where numpy has 4e-7), so its factor is 1e3.
SOLVER_ACCURACY = {"daqp": 1e3, "quadprog": 10.0}
EPS = float(np.finfo(float).eps)


def solve_tolerance(solver: str, jacobian: np.ndarray, regularization: float, x: np.ndarray):
    """Return the error (rad/s) a solver may make on min 1/2 x'(J'J + l I)x + q'x."""
    cond = (np.linalg.norm(jacobian, 2) ** 2 + regularization) / regularization
    return 1e-10 + SOLVER_ACCURACY[solver] * EPS * cond * np.linalg.norm(x)


@pytest.mark.parametrize("solver", SOLVERS)
@given(problem=problems())
def test_weighted_qp_null_space_step_is_the_descent_of_the_objective(solver, problem):
    """(J'J + l I) qdot = J'v - l k0 g and N J' = 0, so N qdot = -k0 N g for any l."""
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    jacobian, _ = (a.copy() for a in task.compute(config))
    assume(smallest_singular_value(jacobian) >= SINGULAR)
    regularization = 1e-6  # the default: the property holds for any value
    qdot = WeightedQP([task], [term], solver=solver, regularization=regularization).velocity(
        config, t, dt
    )
    null = np.eye(arm.nq) - np.linalg.pinv(jacobian) @ jacobian
    descent = term.descent_velocity(config)
    tolerance = solve_tolerance(solver, jacobian, regularization, qdot)
    np.testing.assert_allclose(null @ qdot, null @ descent, rtol=0.0, atol=tolerance)


@pytest.mark.parametrize("solver", SOLVERS)
@given(problem=problems())
def test_weighted_qp_tends_to_the_projected_gradient_step_as_regularization_vanishes(
    solver, problem
):
    """The row-space part differs from J+ v by about l / sigma^2 (relative)."""
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    jacobian, v = (a.copy() for a in task.compute(config))
    sigma = smallest_singular_value(jacobian)
    assume(sigma >= SINGULAR)
    regularization = 1e-8
    qdot = WeightedQP([task], [term], solver=solver, regularization=regularization).velocity(
        config, t, dt
    )
    expected = ProjectedGradient([task], [term], max_joint_step=UNGUARDED).velocity(config, t, dt)
    descent = term.descent_velocity(config)
    bias = regularization / sigma**2 * (np.linalg.norm(v) / sigma + np.linalg.norm(descent))
    tolerance = solve_tolerance(solver, jacobian, regularization, qdot) + 2.0 * bias
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=tolerance)


@pytest.mark.parametrize("solver", SOLVERS)
@given(problem=problems())
def test_hierarchical_qp_task_then_objective_is_the_projected_gradient_step(solver, problem):
    """Level 2 keeps J qdot of level 1 and is free in the null space: -k0 N g there."""
    arm, q, task, term, t, dt = problem
    config = Configuration(arm, q)
    jacobian, v = (a.copy() for a in task.compute(config))
    sigma = smallest_singular_value(jacobian)
    assume(sigma >= SINGULAR)
    resolver = HierarchicalQP([[task], [term]], solver=solver)
    qdot = resolver.velocity(config, t, dt)
    expected = ProjectedGradient([task], [term], max_joint_step=UNGUARDED).velocity(config, t, dt)
    # Level 1 carries a small regularization: a row-space bias of l / sigma^2 relative.
    regularization = resolver.level_regularization
    bias = regularization / sigma**2 * np.linalg.norm(v) / sigma
    tolerance = solve_tolerance(solver, jacobian, regularization, qdot) + 2.0 * bias
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=tolerance)
