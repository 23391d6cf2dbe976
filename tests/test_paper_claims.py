"""The paper's claims, asserted from the metrics of the shipped scenario files."""

from pathlib import Path

import pytest

from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def _metrics(file_name: str) -> dict[str, dict]:
    scenario = load_scenario(TASKS / file_name)
    return {
        spec.name: run_method(scenario, spec, method_solvers(scenario, spec)[0])[1]
        for spec in scenario.methods
    }


@pytest.fixture(scope="module")
def case_a():
    return _metrics("paper_planar3.toml")


@pytest.fixture(scope="module")
def case_b():
    return _metrics("paper_spatial4.toml")


def test_case_a_free_motion_drives_joints_2_and_3_below_their_lower_limits(case_a):
    free = case_a["free"]
    assert free["q_min_deg"][1] < -160.0 and free["q_min_deg"][2] < -160.0
    assert free["violation_deg"][1] > 0.0 and free["violation_deg"][2] > 0.0


@pytest.mark.parametrize("method", ["OM A", "OM B p=2", "OM B p=4", "OM B p=6"])
def test_case_a_objectives_keep_every_joint_in_range_and_come_back_at_t_2(case_a, method):
    record = case_a[method]
    assert record["violation_deg"] == [0.0, 0.0, 0.0]
    assert record["min_margin"] > 0.0
    # Back near the start after one period, unlike free motion; the second period repeats.
    assert record["drift_deg"][0] < 20.0 < case_a["free"]["drift_deg"][0]
    assert record["drift_deg"][1] < 0.1
    assert record["max_error_m"] < 1e-3


def test_case_a_om_b_p6_keeps_joint_3_farther_from_its_lower_limit_than_om_a(case_a):
    assert case_a["OM B p=6"]["q_min_deg"][2] > case_a["OM A"]["q_min_deg"][2] + 5.0


def test_case_a_free_motion_does_not_come_back_at_t_2(case_a):
    assert case_a["free"]["drift_deg"][0] > 45.0


def test_case_b_free_motion_drives_q3_below_its_lower_limit(case_b):
    assert case_b["free"]["q_min_deg"][2] < -100.0
    assert case_b["free"]["violation_deg"][2] > 0.0


@pytest.mark.parametrize("method", ["OM A", "OM B p=6"])
def test_case_b_objectives_keep_joints_in_range_and_repeat_in_the_second_period(case_b, method):
    record = case_b[method]
    assert record["violation_deg"] == [0.0, 0.0, 0.0, 0.0]
    assert record["drift_deg"][1] < 0.01
    # As in the paper, q(4) differs from q(0): the first period does not close.
    assert record["drift_deg"][0] > 10.0
    assert record["max_error_m"] < 1e-3


@pytest.mark.parametrize("case", ["case_a", "case_b"])
def test_hard_bounds_keep_every_qp_method_in_range(case, request):
    for name, record in request.getfixturevalue(case).items():
        if "bounds" in name:
            assert max(record["violation_deg"]) < 1e-9, name  # rounding of q + qdot dt
            if "free" not in name:  # task-only rows are trapped at the limits (README)
                assert record["max_error_m"] < 1e-3, name


@pytest.mark.parametrize("case", ["case_a", "case_b"])
def test_task_only_qp_with_bounds_stays_in_range_but_is_trapped_at_the_limits(case, request):
    """Greedy minimum-norm steps run the joints into their limits, where the task is lost:
    the bounds hold, the error grows to centimetres. The objective is what avoids the trap."""
    record = request.getfixturevalue(case)["QP free + bounds"]
    assert max(record["violation_deg"]) < 1e-9
    assert record["min_margin"] < 1e-6
    assert record["max_error_m"] > 1e-2
