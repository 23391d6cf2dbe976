"""Manipulability added to the paper's joint-limit objectives, on both paper cases.

Measured (k0 = 250 for OM A / OM B, 2 or 5 for manipulability, projected gradient unless
noted; w on the task rows, case A x-y in m^2, case B x-z in m^2):

| case | method | min w | max error (mm) |
|---|---|---|---|
| A | free | 0.10855 | 0.016 |
| A | manipulability (10) alone | 0.12576 | 0.042 |
| A | OM A | 0.11727 | 0.049 |
| A | OM A + manipulability (2) | 0.11889 | 0.050 |
| A | WQP OM A + manipulability (2) + bounds | 0.11889 | 0.052 |
| B | free | 0.05012 | 0.021 |
| B | manipulability (2) alone | 0.08367, q2 31.1 deg beyond its limit | 0.021 |
| B | OM A | 0.00882 | 0.021 |
| B | OM A + manipulability (2) | 0.07583 | 0.021 |
| B | OM B p=2 | 0.00000 (t = 4.000 s) | 4.423 (t = 4.035 s) |
| B | OM B p=2 + manipulability (5) | 0.06137 | 0.131 (t = 0.015 s; 0.0024 near t = 4 s) |

The 0.12 mm of OM B p = 2 at t = 0.015 s is its own start transient (0.122 mm without
manipulability too): the p = 2 gradient does not shrink near the middle of the ranges.
Manipulability alone is no joint-limit method: in case B it takes q2 past its limit.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from clikqp.app.scenario import load_scenario
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.manipulability import ManipulabilityObjective, manipulability_series
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import RunResult, simulate
from tests.objectives.derivative_check import tangent_differences

TASKS = Path(__file__).resolve().parents[2] / "tasks"
CASES = {"A": ("paper_planar3.toml", ("x", "y")), "B": ("paper_spatial4.toml", ("x", "z"))}
K0 = 250.0


@cache
def run_case(case: str, method: str) -> tuple[RunResult, np.ndarray]:
    """Return the run and its manipulability series (N+1,) for a method named
    "free", "om_a", "om_b2" or "manip<k0>", joined by "+", prefixed "wqp:" for the weighted
    QP."""
    file, rows = CASES[case]
    scenario = load_scenario(TASKS / file)
    model = scenario.model
    resolver_name, _, objectives = method.rpartition(":")
    qp = resolver_name == "wqp"
    terms = []
    for part in objectives.split("+"):
        if part == "om_a":  # order 2 in the QP, as the scenario files' QP rows
            terms.append(ObjectiveTerm(LiegeoisObjective(model.lower, model.upper), K0,
                                       2 if qp else 1))
        elif part == "om_b2":
            terms.append(ObjectiveTerm(PNormObjective(model.lower, model.upper, 2.0), K0))
        elif part.startswith("manip"):
            terms.append(ObjectiveTerm(ManipulabilityObjective(None, rows), float(part[5:])))
    tasks, trackings = scenario.make_tasks()
    if qp:
        limits = [PositionLimit(model.lower, model.upper), VelocityLimit(model.velocity_limit)]
        resolver = WeightedQP(tasks, terms, limits, solver="daqp")
    else:
        resolver = ProjectedGradient(tasks, terms)
    run = simulate(model, resolver, scenario.q0, trackings, scenario.duration, scenario.dt)
    return run, manipulability_series(model, run.q, None, rows)


def min_w(case: str, method: str) -> float:
    return float(run_case(case, method)[1].min())


def within_limits(case: str, method: str) -> bool:
    run = run_case(case, method)[0]
    return bool(np.all(run.q >= run.lower) and np.all(run.q <= run.upper))


def test_manipulability_series_is_the_product_of_singular_values_of_the_task_jacobian():
    # Independent check of the metric at its smallest sample: differences of positions.
    for case, method in (("A", "om_a+manip2"), ("B", "om_b2+manip5")):
        run, w = run_case(case, method)
        file, rows = CASES[case]
        model = load_scenario(TASKS / file).model
        k = int(np.argmin(w))
        linear = tangent_differences(model, run.q[k], lambda c: c.position.copy()).T
        selected = ["xyz".index(axis) for axis in rows]
        singular_values = np.linalg.svd(linear[selected], compute_uv=False)
        assert w[k] == pytest.approx(np.prod(singular_values), rel=1e-7)


def test_manipulability_alone_raises_the_smallest_w_and_leaves_the_joint_limits_to_others():
    assert min_w("A", "manip10") == pytest.approx(0.12576, abs=1e-5)
    assert min_w("A", "manip10") > min_w("A", "free") and within_limits("A", "manip10")
    assert min_w("B", "manip2") == pytest.approx(0.08367, abs=1e-5)
    assert min_w("B", "manip2") > min_w("B", "free") and not within_limits("B", "manip2")
    run = run_case("B", "manip2")[0]
    beyond = max(run.lower[1] - run.q[:, 1].min(), run.q[:, 1].max() - run.upper[1])
    assert np.rad2deg(beyond) == pytest.approx(31.1, abs=0.1)


def test_case_a_manipulability_keeps_w_above_free_motion_and_the_joint_limits():
    assert min_w("A", "free") == pytest.approx(0.10855, abs=1e-5)
    assert min_w("A", "om_a") == pytest.approx(0.11727, abs=1e-5)
    with_manip = min_w("A", "om_a+manip2")
    assert with_manip == pytest.approx(0.11889, abs=1e-5)
    assert with_manip > min_w("A", "om_a") > min_w("A", "free")
    assert min_w("A", "wqp:om_a+manip2") == pytest.approx(with_manip, abs=1e-5)
    for method in ("om_a+manip2", "wqp:om_a+manip2"):
        assert within_limits("A", method)
        assert run_case("A", method)[0].position_error.max() < 6e-5  # m


def test_case_b_manipulability_keeps_w_above_free_motion_where_om_a_nearly_loses_rank():
    assert min_w("B", "free") == pytest.approx(0.05012, abs=1e-5)
    assert min_w("B", "om_a") < 0.01  # 0.00882 at t = 4.055 s
    assert min_w("B", "om_a+manip2") == pytest.approx(0.07583, abs=1e-5)
    assert min_w("B", "om_a+manip2") > min_w("B", "free")
    assert within_limits("B", "om_a+manip2")
    assert run_case("B", "om_a+manip2")[0].position_error.max() < 3e-5  # m


def test_case_b_om_b_p2_singular_crossing_does_not_happen_with_manipulability():
    run, w = run_case("B", "om_b2")
    near = (run.t > 3.8) & (run.t < 4.3)
    assert run.position_error[near].max() == pytest.approx(4.4231e-3, rel=1e-3)
    assert w[near].min() < 1e-4  # singular: w = 0 to 5 digits at t = 4.000 s
    with_run, with_w = run_case("B", "om_b2+manip5")
    assert with_run.position_error[near].max() < 1e-5  # 0.0024 mm instead of 4.4 mm
    assert with_w.min() == pytest.approx(0.06137, abs=1e-5)
    assert with_w.min() > min_w("B", "free")
    assert within_limits("B", "om_b2+manip5")
    # The largest error left is OM B p = 2's own start transient, not manipulability's.
    start = run.t < 0.5
    assert with_run.position_error.max() == pytest.approx(
        with_run.position_error[start].max(), rel=1e-12)
    assert with_run.position_error[start].max() < 1.1 * run.position_error[start].max()

