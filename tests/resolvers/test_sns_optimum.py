"""SNS against the largest task scale: both variants on 1008 random problems, the optimal
one equal to an LP solved independently (scipy's HiGHS), and at its point nearest qdot_0."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.sparse import block_diag

from clikqp.app.methods import build_resolver
from clikqp.app.scenario import load_scenario
from clikqp.errors import ScenarioError
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.task_scale import largest_task_scale

ROOT = Path(__file__).resolve().parents[2]
SHAPES = ((2, 2), (2, 3), (3, 3), (3, 4), (2, 5), (3, 5), (4, 6), (5, 7), (6, 7))
PER_SHAPE = 112  # 1008 problems


def _highs_scale(jacobian, v, lower, upper):
    """Return max s over (qdot, s) s.t. J qdot = s v, lower <= qdot <= upper, 0 <= s <= 1."""
    m, n = jacobian.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    result = linprog(cost, A_eq=np.hstack((jacobian, -v[:, None])), b_eq=np.zeros(m),
                     bounds=[*zip(lower, upper, strict=True), (0.0, 1.0)], method="highs")
    assert result.status == 0, result.message
    return float(result.x[-1])


def _highs_scales(problems):
    """Return the max s of every problem at once: the problems are independent, so the LP
    max sum_k s_k over the block-diagonal rows has each s_k at its own maximum."""
    blocks, bounds, scales = [], [], []
    for jacobian, v, lower, upper, _ in problems:
        blocks.append(np.hstack((jacobian, -v[:, None])))
        bounds += [*zip(lower, upper, strict=True), (0.0, 1.0)]
        scales.append(len(bounds) - 1)
    cost = np.zeros(len(bounds))
    cost[scales] = -1.0
    rows = block_diag(blocks, format="csr")
    result = linprog(cost, A_eq=rows, b_eq=np.zeros(rows.shape[0]), bounds=bounds,
                     method="highs", options={"primal_feasibility_tolerance": 1e-10,
                                              "dual_feasibility_tolerance": 1e-10})
    assert result.status == 0, result.message
    return result.x[scales]


def _problems(m, n, count, rng):
    """`count` random problems of shape (m, n): J, v, box, qdot_0, drawn at once.

    Boxes of +-0.2 to 1.5 rad/s (a third of them asymmetric, 0 kept inside); v from 0.05 to
    4 times a unit direction, so that some are feasible at s = 1 and most are not; qdot_0 is
    0 for half the problems and up to twice the box for the other half."""
    jacobians = rng.normal(size=(count, m, n))
    directions = rng.normal(size=(count, m))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    vs = directions * rng.uniform(0.05, 4.0, (count, 1))
    widths = rng.uniform(0.2, 1.5, (count, n))
    shift = rng.uniform(-0.9, 0.9, (count, n)) * (rng.random((count, 1)) < 1 / 3)
    lowers, uppers = -widths * (1.0 + shift), widths * (1.0 - shift)
    qdot0s = rng.uniform(-2.0, 2.0, (count, n)) * widths * (rng.random((count, 1)) < 0.5)
    return list(zip(jacobians, vs, lowers, uppers, qdot0s, strict=True))


def test_basic_never_above_the_lp_optimum_and_optimal_at_it_on_random_problems():
    rng = np.random.default_rng(2026)
    basic, optimal = SaturationInNullSpace([]), SaturationInNullSpace([], variant="optimal")
    problems = [p for m, n in SHAPES for p in _problems(m, n, PER_SHAPE, rng)]
    optima = _highs_scales(problems)
    for k in rng.choice(len(problems), 20, replace=False):  # the batch as the single LPs
        assert abs(optima[k] - _highs_scale(*problems[k][:4])) <= 1e-12
    # Per kind of qdot_0 (0, as in sns_ik, or not): problems, saturated ones (the
    # unconstrained step leaves the box), and how many of each basic SNS solves optimally.
    counts = {kind: dict.fromkeys(("all", "at", "saturated", "saturated_at"), 0)
              for kind in ("qdot0 = 0", "qdot0 != 0")}
    gaps = []
    for (jacobian, v, lower, upper, qdot0), optimum in zip(problems, optima, strict=True):
        scales = {}
        for sns in (basic, optimal):
            qdot, scale, _ = sns.solve(jacobian, v, qdot0, lower, upper)
            assert 0.0 <= scale <= 1.0
            assert np.all(qdot >= lower - 1e-12) and np.all(qdot <= upper + 1e-12)
            assert np.abs(jacobian @ qdot - scale * v).max() <= 1e-9
            scales[sns.variant] = scale
        assert scales["basic"] <= optimum + 1e-9
        assert abs(scales["optimal"] - optimum) <= 1e-9
        step = qdot0 + np.linalg.pinv(jacobian) @ (v - jacobian @ qdot0)
        saturated = bool(np.any((step < lower - 1e-10) | (step > upper + 1e-10)))
        at = scales["basic"] >= optimum - 1e-9
        count = counts["qdot0 = 0" if not qdot0.any() else "qdot0 != 0"]
        count["all"] += 1
        count["at"] += at
        count["saturated"] += saturated
        count["saturated_at"] += saturated and at
        gaps.append(optimum - scales["basic"])
    infeasible = int(np.sum(optima < 1.0 - 1e-9))
    print(f"{len(problems)} problems, {infeasible} infeasible at s = 1; basic SNS at the LP "
          f"optimum: {counts}; largest gap {max(gaps):.3g}")
    assert len(problems) >= 1000 and infeasible > 0.4 * len(problems)
    # Measured (module docstring): with qdot_0 = 0, 464 of 476 (97.5 %), 348 of 360 saturated
    # (96.7 %); with qdot_0 != 0, 485 of 532 (91.2 %), 426 of 473 saturated (90.1 %); largest
    # gap 0.66. Basic SNS is a greedy order, not an optimiser.
    for count in counts.values():
        assert count["saturated"] > 0.6 * count["all"]
        assert count["saturated_at"] >= 0.85 * count["saturated"]


def test_the_issue_example_reaches_the_best_scale_with_both_variants():
    """J = [[0.6, -0.7, 0.2], [0.9, 0.8, 2.0]], v = [1.1, -2.0], box -1..1, qdot_0 = 0: the
    LP gives s = 71/73 = 0.9726 at qdot = [0.9498, -1, -1]; the per-joint rule of issue 21
    (a joint outside its box at s = 0 dropped) stopped at 0.7255."""
    jacobian = np.array([[0.6, -0.7, 0.2], [0.9, 0.8, 2.0]])
    v = np.array([1.1, -2.0])
    lower, upper = -np.ones(3), np.ones(3)
    optimum = _highs_scale(jacobian, v, lower, upper)
    assert optimum == pytest.approx(71 / 73, abs=1e-12)
    for variant in ("basic", "optimal"):
        qdot, scale, dropped = SaturationInNullSpace([], variant=variant).solve(
            jacobian, v, np.zeros(3), lower, upper)
        assert scale == pytest.approx(optimum, abs=1e-12) and not dropped
        np.testing.assert_allclose(qdot, [0.94977169, -1.0, -1.0], atol=1e-8)
        np.testing.assert_allclose(jacobian @ qdot, scale * v, atol=1e-12)


def _nearest_by_enumeration(jacobian, target, qdot0, lower, upper):
    """Return the qdot nearest qdot0 with J qdot = target inside the box, by trying every
    pattern of free / lower / upper joints (the free joints' least-distance solution when
    it meets the rows, whatever their rank)."""
    best, distance = None, np.inf
    for pattern in itertools.product((None, 0, 1), repeat=qdot0.size):
        qdot = qdot0.copy()
        free = [i for i, side in enumerate(pattern) if side is None]
        for i, side in enumerate(pattern):
            if side is not None:
                qdot[i] = (lower, upper)[side][i]
        if not np.all(np.isfinite(qdot)):
            continue  # a joint at a bound it does not have
        rest = target - jacobian @ qdot
        if free:
            step = np.linalg.lstsq(jacobian[:, free], rest, rcond=None)[0]
            qdot[free] += step
        if np.abs(jacobian @ qdot - target).max() > 1e-10:
            continue
        if np.all(qdot >= lower - 1e-10) and np.all(qdot <= upper + 1e-10):
            if np.linalg.norm(qdot - qdot0) < distance:
                best, distance = qdot, np.linalg.norm(qdot - qdot0)
    return best


def test_optimal_variant_is_the_point_nearest_qdot0_at_the_largest_scale():
    """Met or scaled, the optimal step is the nearest qdot_0 of all joint velocities that
    reach the LP's scale inside the box (checked against every active set, n <= 4)."""
    rng = np.random.default_rng(7)
    optimal = SaturationInNullSpace([], variant="optimal")
    counts = {"met": 0, "scaled": 0}
    for m, n in ((2, 3), (2, 4), (3, 4)):
        for jacobian, v, lower, upper, qdot0 in _problems(m, n, 40, rng):
            qdot, scale, _ = optimal.solve(jacobian, v, qdot0, lower, upper)
            exact = _nearest_by_enumeration(jacobian, scale * v, qdot0, lower, upper)
            assert exact is not None
            np.testing.assert_allclose(qdot, exact, atol=1e-9)
            counts["met" if scale == 1.0 else "scaled"] += 1
    assert min(counts.values()) > 20, counts


def test_the_lp_reports_infeasible_when_no_scale_fits_the_box():
    """A box without 0 that J qdot = s v cannot meet for any s in [0, 1]: J = [1, 1], box
    [1, 2] x [1, 2] gives J qdot >= 2 while s v <= 1."""
    jacobian, v = np.array([[1.0, 1.0]]), np.array([1.0])
    lower, upper = np.ones(2), np.full(2, 2.0)
    assert largest_task_scale(jacobian, v, lower, upper) is None
    result = linprog([0.0, 0.0, -1.0], A_eq=[[1.0, 1.0, -1.0]], b_eq=[0.0],
                     bounds=[(1.0, 2.0), (1.0, 2.0), (0.0, 1.0)], method="highs")
    assert result.status == 2  # HiGHS agrees: infeasible
    for variant in ("basic", "optimal"):
        qdot, scale, _ = SaturationInNullSpace([], variant=variant).solve(
            jacobian, v, np.zeros(2), lower, upper)
        assert scale == 0.0 and np.array_equal(qdot, lower)


def test_scenario_files_choose_the_variant_and_a_bad_name_is_refused(tmp_path):
    text = (ROOT / "tasks" / "paper_planar3.toml").read_text()
    row = 'name = "SNS OM A + bounds"\nresolver = "sns"\n'
    assert row in text
    path = tmp_path / "optimal.toml"
    path.write_text(text.replace(row, row + 'sns_variant = "optimal"\n'))
    scenario = load_scenario(path)
    spec = next(m for m in scenario.methods if m.name == "SNS OM A + bounds")
    tasks, _ = scenario.make_tasks()
    assert build_resolver(scenario, spec, "numpy", tasks).variant == "optimal"
    other = next(m for m in scenario.methods if m.name == "SNS free + bounds")
    assert build_resolver(scenario, other, "numpy", tasks).variant == "basic"
    path.write_text(text.replace(row, row + 'sns_variant = "best"\n'))
    with pytest.raises(ScenarioError, match=r"sns_variant.*\['basic', 'optimal'\].*best"):
        load_scenario(path)


def test_degenerate_problems_a_locked_joint_twin_columns_and_half_open_boxes():
    """A joint that does not move the task, two joints with the same column, a joint locked
    at 0, a joint without one of its bounds, v = 0: the optimal variant still equals HiGHS's
    scale and the nearest point found by enumeration; basic stays feasible and below it."""
    rng = np.random.default_rng(3)
    basic, optimal = SaturationInNullSpace([]), SaturationInNullSpace([], variant="optimal")
    for k in range(100):
        m, n = (1, 3) if k % 2 else (2, 4)
        jacobian, v = rng.normal(size=(m, n)), rng.normal(size=m) * rng.uniform(0.1, 4.0)
        lower, upper = -rng.uniform(0.2, 1.5, n), rng.uniform(0.2, 1.5, n)
        kind = k % 5
        if kind == 0:
            jacobian[:, 1] = 0.0
        elif kind == 1:
            jacobian[:, 2] = jacobian[:, 0]
        elif kind == 2:
            lower[1] = upper[1] = 0.0
        elif kind == 3:
            lower[0], upper[2] = -np.inf, np.inf
        else:
            v[:] = 0.0
        qdot0 = rng.normal(size=n)
        bounded = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
                   for lo, hi in zip(lower, upper, strict=True)]
        result = linprog(np.r_[np.zeros(n), -1.0], A_eq=np.hstack((jacobian, -v[:, None])),
                         b_eq=np.zeros(m), bounds=[*bounded, (0.0, 1.0)], method="highs")
        assert result.status == 0
        qdot, scale, _ = optimal.solve(jacobian, v, qdot0, lower, upper)
        assert abs(scale - result.x[-1]) <= 1e-9
        exact = _nearest_by_enumeration(jacobian, scale * v, qdot0, lower, upper)
        np.testing.assert_allclose(qdot, exact, atol=1e-9)
        qdot, scale, _ = basic.solve(jacobian, v, qdot0, lower, upper)
        assert np.all(qdot >= lower) and np.all(qdot <= upper)
        assert scale <= result.x[-1] + 1e-9
        assert np.abs(jacobian @ qdot - scale * v).max() <= 1e-9
