"""SNS: the bounds hold, the task is met or scaled along its direction, its scale against an LP."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from clikqp.app.catalog import RESOLVERS
from clikqp.app.methods import build_resolver, run_method
from clikqp.app.scenario import load_scenario
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, NonFiniteError
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.metrics import min_task_scale
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.sns import SaturationInNullSpace, scale_intervals
from clikqp.tasks.position import PositionTask
from tests.helpers import paper_planar_arm, paper_spatial_arm, random_configuration

DT = 1e-3
ROOT = Path(__file__).resolve().parents[2]


def _lp_scale(jacobian, v, lower, upper):
    """Return max s in [0, 1] s.t. J qdot = s v, lower <= qdot <= upper (scipy's HiGHS LP)."""
    m, n = jacobian.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    equality = np.hstack((jacobian, -v[:, None]))
    bounds = [(lo, hi) for lo, hi in zip(lower, upper, strict=True)] + [(0.0, 1.0)]
    result = linprog(cost, A_eq=equality, b_eq=np.zeros(m), bounds=bounds, method="highs")
    assert result.status == 0
    return float(result.x[-1])


def _setup(make_arm, k0=250.0):
    arm = make_arm()
    axes = ("x", "y") if arm.nq == 3 else ("x", "z")
    task = PositionTask(axes=axes, gain=100.0)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), k0)
    return arm, task, term


def _random_box(rng, n):
    """A random box containing 0 (some joints tight, as near a limit or a low velocity limit)."""
    lower = -rng.uniform(0.0, 2.0, n) * (rng.random(n) < 0.8)
    upper = rng.uniform(0.0, 2.0, n) * (rng.random(n) < 0.8)
    return lower, upper


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_solve_keeps_the_box_meets_or_scales_the_task_and_is_at_most_the_lp_optimum(make_arm):
    arm, task, term = _setup(make_arm)
    sns = SaturationInNullSpace([task], [term])
    optimal = SaturationInNullSpace([task], [term], variant="optimal")
    rng = np.random.default_rng(11)
    scaled = equal = 0
    gaps = []
    for _ in range(300):
        config = Configuration(arm, random_configuration(arm, rng))
        # Targets near and far (unreachable: 2 m from the base of a 1.2 m arm).
        task.set_target(rng.uniform(-2.0, 2.0, 3), rng.uniform(-1.0, 1.0, 3))
        jacobian, v = task.compute(config)
        lower, upper = _random_box(rng, arm.nv)
        qdot0 = term.descent_velocity(config)
        qdot, scale, _ = sns.solve(jacobian, v, qdot0, lower, upper)
        assert np.all(qdot >= lower) and np.all(qdot <= upper)
        assert 0.0 <= scale <= 1.0
        np.testing.assert_allclose(jacobian @ qdot, scale * v, atol=1e-9 * (1 + np.abs(v).max()))
        optimum = _lp_scale(jacobian, v, lower, upper)
        assert scale <= optimum + 1e-7
        best, best_scale, dropped = optimal.solve(jacobian, v, qdot0, lower, upper)
        assert abs(best_scale - optimum) <= 1e-9 and not dropped
        assert np.all(best >= lower) and np.all(best <= upper)
        np.testing.assert_allclose(jacobian @ best, best_scale * v,
                                   atol=1e-9 * (1 + np.abs(v).max()))
        if optimum > 1.0 - 1e-9 and scale == 1.0:
            continue
        scaled += 1
        equal += scale >= optimum - 1e-7
        gaps.append(optimum - scale)
    # Enough saturated states to mean something; how often basic SNS reaches the LP optimum
    # (measured: 273 and 228 of 300, gaps below 0.0021 and 0.0077; the module docstring
    # quotes them), while the optimal variant is at it every time.
    assert scaled > 50
    print(f"{make_arm.__name__}: {scaled} scaled, {equal} at the LP optimum, "
          f"largest gap {max(gaps):.3g}")
    assert equal >= 0.7 * scaled and max(gaps) < 0.02


def test_feasible_task_is_met_exactly_and_unbounded_sns_is_the_projected_gradient():
    arm, task, term = _setup(paper_planar_arm)
    wide = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(3, 1e6))]
    sns = SaturationInNullSpace([task], [term], wide)
    free = SaturationInNullSpace([task], [term])
    pg = ProjectedGradient([task], [term])
    rng = np.random.default_rng(12)
    compared = 0
    for _ in range(200):
        q = rng.uniform(arm.lower + 0.2, arm.upper - 0.2)
        config = Configuration(arm, q)
        task.set_target(config.frame_position(task.frame) + rng.normal(0, 0.01, 3))
        expected = pg.velocity(config, 0.0, DT)
        jacobian, v = task.compute(config)
        np.testing.assert_allclose(free.velocity(config, 0.0, DT), expected, atol=1e-9)
        qdot = sns.velocity(config, 0.0, DT)
        lower, upper = sns._bounds.box(config, DT)
        if np.all(expected > lower) and np.all(expected < upper):
            np.testing.assert_allclose(qdot, expected, atol=1e-9)
            compared += 1
        np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-9)
        assert sns.last_scale == 1.0
    assert compared > 150 and not sns.events


def test_saturated_but_feasible_task_is_met_exactly_with_a_joint_at_its_bound():
    arm, task, _ = _setup(paper_planar_arm, k0=0.0)
    sns = SaturationInNullSpace([task])
    config = Configuration(arm, np.deg2rad([180.0, -90.0, -90.0]))
    task.set_target(config.frame_position(task.frame), [0.3, 0.0, 0.0])
    jacobian, v = task.compute(config)
    unbounded = np.linalg.pinv(jacobian) @ v
    i = int(np.argmax(np.abs(unbounded)))
    upper = np.full(3, 10.0)
    upper[i] = lower_i = 0.5 * abs(unbounded[i])
    lower = -upper
    lower[i] = -lower_i
    qdot, scale, _ = sns.solve(jacobian, v, np.zeros(3), lower, upper)
    assert scale == 1.0
    np.testing.assert_allclose(jacobian @ qdot, v, atol=1e-12)
    assert abs(qdot[i]) == pytest.approx(lower_i, abs=1e-12)


def test_infeasible_task_is_scaled_along_its_direction_and_recorded_once_per_run():
    arm, task, _ = _setup(paper_planar_arm)
    sns = SaturationInNullSpace([task], limits=[VelocityLimit(np.full(3, 0.2))])
    config = Configuration(arm, np.deg2rad([180.0, -90.0, -90.0]))
    task.set_target([1.5, 0.0, 0.0])  # far: K e asks for ~ 170 m/s
    for k in range(5):
        qdot = sns.velocity(config, k * DT, DT)
        jacobian, v = task.compute(config)
        s = sns.last_scale
        assert 0.0 < s < 1.0 and np.all(np.abs(qdot) <= 0.2)
        achieved = jacobian @ qdot
        np.testing.assert_allclose(achieved, s * v, atol=1e-10)
        assert achieved @ v / (np.linalg.norm(achieved) * np.linalg.norm(v)) > 1 - 1e-12
        assert s <= _lp_scale(jacobian, v, -np.full(3, 0.2), np.full(3, 0.2)) + 1e-9
        config.integrate(qdot, DT)
    (event,) = sns.events
    assert event["kind"] == "task_scaled" and event["steps"] == 5 and event["time"] == 0.0
    assert min_task_scale(sns.events) == event["scale"] <= s
    task.set_target(config.frame_position(task.frame))
    sns.velocity(config, 1.0, DT)  # met: the run of scaled steps ends
    task.set_target([1.5, 0.0, 0.0])
    sns.velocity(config, 2.0, DT)
    assert [e["time"] for e in sns.events] == [0.0, 2.0]
    sns.reset()
    assert sns.events == [] and min_task_scale(sns.events) == 1.0


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_stepping_towards_unreachable_targets_never_leaves_the_limits(make_arm):
    arm, task, term = _setup(make_arm)
    speed = np.deg2rad(180.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(arm.nv, speed))]
    sns = SaturationInNullSpace([task], [term], limits)
    rng = np.random.default_rng(13)
    for _ in range(6):
        config = Configuration(arm, random_configuration(arm, rng))
        task.set_target(rng.uniform(-3.0, 3.0, 3), rng.uniform(-2.0, 2.0, 3))
        for k in range(300):
            qdot = sns.velocity(config, k * DT, DT)
            assert np.all(np.abs(qdot) <= speed)
            config.integrate(qdot, DT)
            assert np.all(config.q >= arm.lower) and np.all(config.q <= arm.upper)


def test_bad_parameters_and_row_limits_are_refused_by_name():
    arm, task, _ = _setup(paper_planar_arm)
    for bad in (0.0, 1.0, -1e-3, float("nan"), "1e-9", True):
        with pytest.raises(ModelInputError, match="rank_tolerance"):
            SaturationInNullSpace([task], rank_tolerance=bad)
    for bad in ("best", "Optimal", None, 1):
        with pytest.raises(ModelInputError, match=r"variant.*\['basic', 'optimal'\]"):
            SaturationInNullSpace([task], variant=bad)  # type: ignore[arg-type]
    collision = CollisionLimit.__new__(CollisionLimit)
    with pytest.raises(ModelInputError, match=r"collision.*rows"):
        SaturationInNullSpace([task], limits=[collision])
    with pytest.raises(ModelInputError, match="objectives"):
        SaturationInNullSpace([task], ["om_a"])  # type: ignore[list-item]
    stretched = Configuration(arm, np.zeros(3))
    task.set_target([3.0, 0.0, 0.0])
    for variant in ("basic", "optimal"):
        with pytest.raises(NonFiniteError, match="singular"):
            SaturationInNullSpace([task], limits=[VelocityLimit(np.ones(3))],
                                  variant=variant).velocity(stretched, 0.0, DT)
    outside = Configuration(arm, np.deg2rad([0.0, -170.0, 0.0]))
    with pytest.raises(InfeasibleQPError, match="conflict"):
        SaturationInNullSpace([task], limits=[
            PositionLimit(arm.lower, arm.upper), VelocityLimit(np.full(3, 0.01))
        ]).velocity(outside, 0.0, DT)


def test_scale_intervals_match_a_scan_of_s_and_keep_both_ends():
    a = np.array([2.0, -2.0, 0.0, 1.0, 0.5, 0.0, -1.0, 4.0])
    b = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 3.0, 1.5, -3.0])
    lower, upper = -np.ones(8), np.ones(8)
    low, high = scale_intervals(a, b, lower, upper)
    # Joint 6 starts above its box and enters it for s in [0.5, 2.5]; joint 7 below, [0.5, 1].
    np.testing.assert_allclose(low, [-0.5, -0.5, -np.inf, -3.0, -2.0, np.inf, 0.5, 0.5])
    np.testing.assert_allclose(high, [0.5, 0.5, np.inf, -1.0, 2.0, -np.inf, 2.5, 1.0])
    s = np.linspace(-4.0, 4.0, 8001)[:, None]
    inside = np.abs(s * a + b) <= 1.0 + 1e-12
    np.testing.assert_array_equal(inside, (s >= low - 1e-12) & (s <= high + 1e-12))


@pytest.mark.parametrize("file", ["paper_planar3.toml", "paper_spatial4.toml"])
def test_scenario_row_keeps_every_joint_in_range_and_reports_the_error(file):
    scenario = load_scenario(ROOT / "tasks" / file)
    spec = next(m for m in scenario.methods if m.name == "SNS OM A + bounds")
    assert spec.resolver == "sns" and RESOLVERS.entry("sns")
    run, metrics = run_method(scenario, spec, "numpy")
    assert max(metrics["violation_deg"]) == 0.0 and metrics["min_margin"] >= 0.0
    speed = np.abs(np.diff(run.joint_positions, axis=0)) / run.dt
    assert np.all(speed <= scenario.model.velocity_limit + 1e-9)
    assert metrics["max_error_m"] < 1e-3
    assert 0.0 < metrics["min_task_scale"] <= 1.0


def _projection(jacobian, v, qdot0, lower, upper):
    """Return the qdot nearest qdot0 with J qdot = v inside the box, by trying every active set
    (None if the task is infeasible)."""
    n = qdot0.size
    best, distance = None, np.inf
    for pattern in itertools.product((None, 0, 1), repeat=n):
        qdot = qdot0.copy()
        free = [i for i, side in enumerate(pattern) if side is None]
        for i, side in enumerate(pattern):
            if side is not None:
                qdot[i] = (lower, upper)[side][i]
        if np.linalg.matrix_rank(jacobian[:, free]) < jacobian.shape[0]:
            continue
        qdot[free] += np.linalg.pinv(jacobian[:, free]) @ (v - jacobian @ qdot)
        if np.all(qdot >= lower - 1e-9) and np.all(qdot <= upper + 1e-9):
            if np.linalg.norm(qdot - qdot0) < distance:
                best, distance = qdot, np.linalg.norm(qdot - qdot0)
    return best


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_met_task_with_saturation_against_the_exact_projection_of_qdot0(make_arm):
    """Where the task is met, qdot is feasible and no nearer qdot_0 than the exact projection;
    it is the projection whenever the greedy saturation picks its active set (measured:
    always on case A's bound-active steps; 100 of 119 and 68 of 104 random states here).
    The optimal variant is the projection wherever the task can be met."""
    arm, task, term = _setup(make_arm)
    sns = SaturationInNullSpace([task], [term])
    optimal = SaturationInNullSpace([task], [term], variant="optimal")
    rng = np.random.default_rng(14)
    met = same = projected = 0
    for _ in range(200):
        config = Configuration(arm, random_configuration(arm, rng))
        task.set_target(config.frame_position(task.frame) + rng.normal(0, 0.005, 3))
        jacobian, v = task.compute(config)
        qdot0 = term.descent_velocity(config)
        lower, upper = _random_box(rng, arm.nv)
        lower, upper = lower + 0.3 * np.minimum(qdot0, 0), upper + 0.3 * np.maximum(qdot0, 0)
        qdot, scale, _ = sns.solve(jacobian, v, qdot0, lower, upper)
        exact = _projection(jacobian, v, qdot0, lower, upper)
        best, best_scale, _ = optimal.solve(jacobian, v, qdot0, lower, upper)
        if exact is not None:
            assert best_scale == 1.0
            np.testing.assert_allclose(best, exact, atol=1e-9)
            projected += 1
        if scale < 1.0 or exact is None:
            continue
        met += 1
        assert np.linalg.norm(qdot - qdot0) >= np.linalg.norm(exact - qdot0) - 1e-9
        same += bool(np.allclose(qdot, exact, atol=1e-9))
    print(f"{make_arm.__name__}: {met} met, {same} equal to the projection")
    assert met > 50 and same >= 0.5 * met and projected >= met


def _bound_active_steps(file):
    """Yield (basic SNS, its optimal twin, config, t, dt, qdot, lower, upper) at every step of the
    file's OM A row where basic SNS's qdot has a joint at a bound of its box."""
    scenario = load_scenario(ROOT / "tasks" / file)
    spec = next(m for m in scenario.methods if m.name == "SNS OM A + bounds")
    run, _ = run_method(scenario, spec, "numpy")
    tasks, trackings = scenario.make_tasks()
    sns = build_resolver(scenario, spec, "numpy", tasks)
    optimal = build_resolver(scenario, spec.with_changes(sns_variant="optimal"), "numpy", tasks)
    assert (sns.variant, optimal.variant) == ("basic", "optimal")
    for k in range(run.t.size - 1):
        config = Configuration(scenario.model, run.q[k])
        for tracking in trackings:
            tracking.update(run.t[k])
        qdot = sns.velocity(config, run.t[k], scenario.dt)
        lower, upper = (bound.copy() for bound in sns._bounds.box(config, scenario.dt))
        if np.any(np.isclose(qdot, lower, atol=1e-9) | np.isclose(qdot, upper, atol=1e-9)):
            yield sns, optimal, config, run.t[k], scenario.dt, qdot, lower, upper


def test_case_a_bound_active_steps_are_the_exact_projection():
    active = 0
    for sns, _, config, _, _, qdot, lower, upper in _bound_active_steps("paper_planar3.toml"):
        active += 1
        jacobian, v = sns.tasks[0].compute(config)
        exact = _projection(jacobian, v, sns._qdot0, lower, upper)
        np.testing.assert_allclose(qdot, exact, atol=1e-12)
    assert active > 100


def test_case_b_bound_active_steps_are_the_optimal_variants():
    """Along case B's OM A row, where qdot_0 is several times the velocity limit, basic SNS's
    step is on every bound-active step the optimal variant's (the point of {J qdot = v, box}
    nearest qdot_0, tested against every active set on random problems)."""
    active = 0
    for sns, optimal, config, t, dt, qdot, _, _ in _bound_active_steps("paper_spatial4.toml"):
        active += 1
        np.testing.assert_allclose(qdot, optimal.velocity(config, t, dt), atol=1e-12)
        assert sns.last_scale == 1.0
    print(f"case B: {active} bound-active steps")
    assert active > 100


@pytest.mark.slow
@pytest.mark.parametrize("file", ["paper_planar3.toml", "paper_spatial4.toml"])
def test_task_only_rows_are_the_same_with_the_optimal_variant(file):
    """docs/constrained_methods.md: the task-only rows stop in their corner (scale down to 0)
    with either variant, so the largest feasible scale is 0 there, and the runs are one."""
    scenario = load_scenario(ROOT / "tasks" / file)
    spec = next(m for m in scenario.methods if m.name == "SNS free + bounds")
    runs = {}
    for variant in ("basic", "optimal"):
        runs[variant] = run_method(scenario, spec.with_changes(sns_variant=variant), "numpy")
    (basic, basic_record), (optimal, optimal_record) = runs["basic"], runs["optimal"]
    assert basic_record["min_task_scale"] == optimal_record["min_task_scale"] == 0.0
    np.testing.assert_allclose(basic.q, optimal.q, rtol=0, atol=1e-12)
    steps = sum(e["steps"] for e in basic_record["events"] if e["kind"] == "task_scaled")
    assert steps == sum(e["steps"] for e in optimal_record["events"]
                        if e["kind"] == "task_scaled")
    print(f"{file}: {steps} steps scaled, error {basic_record['max_error_m'] * 1e3:.1f} mm")
