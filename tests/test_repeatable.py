"""Repeatable resolution: the joint path closes from the first period, smoothly, at the limits."""

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"
CASES = ["paper_planar3.toml", "paper_spatial4.toml"]
REPEATABLE = ["PG repeatable", "WQP repeatable + bounds", "HQP repeatable + bounds"]


def run(file_name, method, solver="daqp", **changes):
    scenario = load_scenario(TASKS / file_name)
    spec = scenario.method(method).with_changes(**changes)
    return run_method(scenario, spec, solver if spec.resolver != "projected_gradient" else "numpy")


@pytest.fixture(scope="module", params=CASES)
def case(request):
    om_a = run(request.param, "OM A")[1]
    return request.param, om_a, {name: run(request.param, name)[1] for name in REPEATABLE}


def test_repeatable_methods_close_the_joint_path_from_the_first_period(case):
    _, om_a, records = case
    for name, record in records.items():
        assert max(record["violation_deg"]) < 1e-9, name
        assert record["max_error_m"] < 1e-4, name
        assert record["drift_deg"][0] < 0.1, name
        assert record["drift_deg"][1] < 0.01, name
        assert om_a["drift_deg"][0] > 1.0  # the paper's objective alone does not close it


def test_repeatable_methods_do_not_chatter_or_leap(case):
    _, om_a, records = case
    for name, record in records.items():
        assert record["chatter_count"] == 0, name
        assert record["max_step_deg"] <= 2.0 * om_a["max_step_deg"], name


def test_a_posture_pull_of_one_per_step_with_active_bounds_stays_smooth():
    """k_p dt = 1 with velocity bounds active on many steps: the second-order model pulls at
    most k_p dt / (1 + k_p dt) = 1/2 of the way per step, so it cannot overshoot."""
    run_, record = run(
        CASES[0], "WQP repeatable + bounds", posture_gain=1000.0, velocity_limit_scale=0.6
    )
    speed = np.abs(np.diff(run_.q, axis=0)) / run_.dt
    at_bound = np.mean(np.any(speed >= 0.999 * np.deg2rad(0.6 * 180.0), axis=1))
    assert at_bound > 0.1, "the run must have its velocity bounds active"
    assert record["chatter_count"] == 0
    assert record["max_error_m"] < 1e-4
    assert record["drift_deg"][0] < 0.1


@pytest.mark.parametrize("method", ["PG repeatable", "WQP repeatable + bounds"])
def test_a_first_order_posture_at_one_per_step_chatters_where_the_default_does_not(method):
    """The run that exposes chatter: the same gain with the gradient alone (order 1) zig-zags
    on thousands of steps; clikqp's default second-order model does not."""
    first_order = run(CASES[1], method, posture_gain=1000.0, order=1)[1]
    second_order = run(CASES[1], method, posture_gain=1000.0, order=2)[1]
    assert first_order["chatter_count"] > 1000
    assert second_order["chatter_count"] == 0
    assert max(second_order["violation_deg"]) < 1e-9


def test_a_posture_gain_too_weak_to_close_the_path_is_visible_in_the_drift():
    weak = run(CASES[1], "PG repeatable", posture_gain=1.0)[1]
    default = run(CASES[1], "PG repeatable")[1]
    assert weak["drift_deg"][0] > 10 * default["drift_deg"][0]
