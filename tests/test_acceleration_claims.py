"""Issue #11's claims for the acceleration level, asserted on the shipped scenario files.

The acceleration-level rows with position, velocity and acceleration limits violate none of
the three on both paper cases and on the Panda, and track within 1 mm over the whole run;
beside them the velocity-level rows' accelerations are reported, and exceed the limit the
acceleration level keeps. Each limit is checked twice: by the record's metrics (finite
differences of the recorded q) and by the run's own state (q samples, the integrated joint
velocity, and qddot = its difference / dt, exact under the zero-order hold).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"
FILES = ("paper_planar3.toml", "paper_spatial4.toml", "panda_pose.toml")
THREE = {"position", "velocity", "acceleration"}
VELOCITY_LEVEL = ("WQP OM A + bounds", "OM A")


def _runs(file_name: str) -> dict:
    scenario = load_scenario(TASKS / file_name)
    runs = {}
    for spec in scenario.methods:
        bounded = spec.resolution == "acceleration" and THREE <= set(spec.limits)
        if bounded or spec.name in VELOCITY_LEVEL:
            runs[spec.name] = run_method(scenario, spec, method_solvers(scenario, spec)[0])
    return {"model": scenario.model, "dt": scenario.dt, "runs": runs}


@pytest.fixture(scope="module", params=FILES)
def case(request):
    return _runs(request.param)


def _bounded_rows(case):
    rows = [name for name, (run, _) in case["runs"].items() if run.resolution == "acceleration"]
    assert len(rows) >= 2, "every file has weighted and hierarchical QP rows"
    return rows


def test_the_bounded_acceleration_rows_violate_no_limit_and_track_within_1_mm(case):
    model, dt = case["model"], case["dt"]
    tolerance = 1e-9
    for name in _bounded_rows(case):
        run, record = case["runs"][name]
        assert record["resolution"] == "acceleration"
        assert record["violation_deg"] == [0.0] * model.nv, name
        assert record["velocity_violation_deg_s"] == [0.0] * model.nv, name
        assert record["acceleration_violation_deg_s2"] == [0.0] * model.nv, name
        assert record["max_error_m"] < 1e-3, (name, record["max_error_m"])
        q, velocity = run.joint_positions, run.joint_velocity
        assert np.all(q >= model.lower - tolerance) and np.all(q <= model.upper + tolerance)
        assert np.all(np.abs(velocity) <= model.velocity_limit * (1 + tolerance)), name
        qddot = np.diff(velocity, axis=0) / dt
        assert np.all(np.abs(qddot) <= model.acceleration_limit * (1 + 1e-7)), name
        assert not [e for e in record["events"] if e["kind"] == "nonviable_state"], name


def test_the_velocity_level_rows_accelerations_are_reported_beside_them(case):
    """On the paper's cases the velocity-level rows exceed the acceleration limit that the
    acceleration-level rows keep; on the Panda both stay within the datasheet's."""
    model = case["model"]
    limit = np.rad2deg(model.acceleration_limit)
    paper = model.nv < 7
    for name in VELOCITY_LEVEL:
        record = case["runs"][name][1]
        assert record["resolution"] == "velocity"
        assert record["max_acceleration_deg_s2"] is not None
        exceeds = record["max_acceleration_deg_s2"] > limit.min()
        assert exceeds == paper, (name, record["max_acceleration_deg_s2"])
    for name in _bounded_rows(case):
        record = case["runs"][name][1]
        assert record["max_acceleration_deg_s2"] <= limit.max() * (1 + 1e-7)


def _acceleration_sns(tmp_path, file_name, variant, extra=""):
    """Return the record of an acceleration-level SNS OM A row with the three limits."""
    text = (TASKS / file_name).read_text() + (
        '\n[[methods]]\nname = "acc SNS OM A + bounds"\nresolver = "sns"\nobjective = "om_a"\n'
        'order = 2\nlimits = ["position", "velocity", "acceleration"]\n'
        f'resolution = "acceleration"\nsns_variant = "{variant}"\n{extra}'
    )
    path = tmp_path / f"{variant}_{len(extra)}_{file_name}"
    path.write_text(text)
    scenario = load_scenario(path)
    spec = scenario.methods[-1]
    _, record = run_method(scenario, spec, method_solvers(scenario, spec)[0])
    assert record["violation_deg"] == [0.0] * scenario.model.nv
    assert record["acceleration_violation_deg_s2"] == [0.0] * scenario.model.nv
    return record


def test_sns_at_the_acceleration_level_meets_case_a_and_scales_case_b_optimally(tmp_path):
    """The documented trade-off (docs/acceleration.md): with the damped self-motion far outside
    the acceleration box, basic SNS meets case A's task; on case B the optimal variant takes
    the largest feasible scale of every step and tracks within 1 mm; no row ships either."""
    record = _acceleration_sns(tmp_path, "paper_planar3.toml", "basic")
    assert record["min_task_scale"] == 1.0 and record["max_error_m"] < 1e-5
    optimal = _acceleration_sns(tmp_path, "paper_spatial4.toml", "optimal")
    assert 0.1 < optimal["min_task_scale"] < 1.0 and optimal["max_error_m"] < 1e-3


@pytest.mark.slow
def test_basic_sns_at_the_acceleration_level_scales_case_b_down_to_zero(tmp_path):
    """Its greedy order fixes joints at the bound their nominal motion exceeds: on case B it
    stops the task where the optimal variant keeps a scale above 0.1 (4 s of saturated steps);
    with K_N = 5/s it tracks both cases."""
    basic = _acceleration_sns(tmp_path, "paper_spatial4.toml", "basic")
    assert basic["min_task_scale"] < 0.01 and basic["max_error_m"] > 0.01
    # A slower self-motion (K_N = 5/s) lets it track both cases.
    slow = "self_motion_gain = 5.0\n"
    record = _acceleration_sns(tmp_path, "paper_planar3.toml", "basic", slow)
    assert record["min_task_scale"] == 1.0 and record["max_error_m"] < 1e-5
    record = _acceleration_sns(tmp_path, "paper_spatial4.toml", "basic", slow)
    assert 0.2 < record["min_task_scale"] < 1.0 and record["max_error_m"] < 5e-4
