"""Scenario files at the acceleration level: the resolution field, the robot's acceleration
limit, what is refused, and what every record says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import acceleration_levels, build_job, build_resolver, run_method
from clikqp.app.scenario import load_scenario
from clikqp.errors import ScenarioError
from clikqp.resolvers.acceleration import AccelerationResolution

TASKS = Path(__file__).resolve().parents[2] / "tasks"
PLANAR = (TASKS / "paper_planar3.toml").read_text().replace("duration = 4.0", "duration = 0.02")
WQP_ROW = 'name = "WQP OM A + bounds"\nresolver = "weighted_qp"'
ACCELERATION_ROW = "\nresolution = \"acceleration\""


def _load(tmp_path, text):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return load_scenario(path)


def _with(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


def test_resolution_defaults_to_velocity_and_every_record_says_it(tmp_path):
    scenario = _load(tmp_path, _with(PLANAR, WQP_ROW, WQP_ROW + '\nresolution = "acceleration"'))
    spec = next(m for m in scenario.methods if m.name == "WQP OM A + bounds")
    assert spec.resolution == "acceleration"
    unset = [m for m, row in zip(scenario.methods, scenario.raw["methods"], strict=True)
             if "resolution" not in row]
    assert unset and {m.resolution for m in unset} == {"velocity"}
    tasks, _ = scenario.make_tasks()
    assert isinstance(build_resolver(scenario, spec, "daqp", tasks), AccelerationResolution)
    run, record = run_method(scenario, spec, "daqp")
    assert record["resolution"] == "acceleration" and run.resolution == "acceleration"
    _, record = run_method(scenario, scenario.methods[0], "numpy")
    assert record["resolution"] == "velocity"


@pytest.mark.parametrize(("edit", "field", "message"), [
    ('\nresolution = "torque"', "resolution", "expected one of"),
    ('\nresolution = 2', "resolution", "expected one of"),
], ids=["unknown", "not a string"])
def test_a_bad_resolution_names_the_file_and_field(tmp_path, edit, field, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        _load(tmp_path, _with(PLANAR, WQP_ROW, WQP_ROW + edit))
    assert f"methods[7].{field}" in str(caught.value) and "scenario.toml" in str(caught.value)


def test_weighted_least_norm_has_no_acceleration_level(tmp_path):
    row = 'name = "WLN"\nresolver = "weighted_least_norm"'
    with pytest.raises(ScenarioError, match="weighted_least_norm resolver has no acceleration"):
        _load(tmp_path, _with(PLANAR, row, row + '\nresolution = "acceleration"'))


def test_collision_rows_are_refused_at_the_acceleration_level(tmp_path):
    text = (TASKS / "paper_planar3_obstacle.toml").read_text()
    row = 'limits = ["position", "velocity", "collision"]'
    with pytest.raises(ScenarioError, match="collision limit has no acceleration level") as caught:
        _load(tmp_path, _with(text, row, row + '\nresolution = "acceleration"'))
    assert ".limits" in str(caught.value)


def test_an_euler_orientation_task_is_refused_naming_the_task(tmp_path):
    """The file reads (the task is valid at the velocity level); building the job of the
    acceleration row refuses it, naming the task and the row."""
    text = (TASKS / "panda_pose.toml").read_text().replace('"log"', '"euler"')
    row = 'name = "free"\nresolver = "projected_gradient"'
    scenario = _load(tmp_path, _with(text, row, row + '\nresolution = "acceleration"'))
    with pytest.raises(ScenarioError, match="euler") as caught:
        build_job(scenario, scenario.method("free"), "numpy")
    assert "field 'task'" in str(caught.value) and "methods[0]" in str(caught.value)


def test_the_acceleration_limit_is_read_in_the_files_angle_unit(tmp_path):
    text = _with(PLANAR, "acceleration_limit = [1000, 1000, 1000]",
                 "acceleration_limit = [3600, 1800, inf]")
    scenario = _load(tmp_path, text)
    np.testing.assert_allclose(scenario.model.acceleration_limit,
                               [np.deg2rad(3600), np.deg2rad(1800), np.inf])
    bad = _with(text, "[3600, 1800, inf]", "[3600, 0, 1]")
    with pytest.raises(ScenarioError, match=r"robot\.acceleration_limit"):
        _load(tmp_path, bad)


def test_task_gains_and_the_self_motion_gain_reach_the_acceleration_level(tmp_path):
    text = _with(PLANAR, "gain = 100.0", "gain = 100.0\nkp = 2500.0\nkd = 70.0")
    text = _with(text, WQP_ROW, WQP_ROW + '\nresolution = "acceleration"\nself_motion_gain = 30')
    scenario = _load(tmp_path, text)
    spec = next(m for m in scenario.methods if m.resolution == "acceleration")
    tasks, _ = scenario.make_tasks()
    np.testing.assert_array_equal(tasks[0].kp, 2500.0)
    np.testing.assert_array_equal(tasks[0].kd, 70.0)
    assert build_resolver(scenario, spec, "daqp", tasks).self_motion_gain == 30.0


def test_the_hierarchical_levels_keep_one_damped_self_motion():
    assert acceleration_levels(()) == ()
    assert acceleration_levels((("task",), ("objective", "posture"))) == (
        ("task",), ("objective",))
    assert acceleration_levels((("task",), ("posture",), ("objective",))) == (
        ("task",), ("objective",))
    assert acceleration_levels((("hand",), ("elbow",))) == (("hand",), ("elbow",), ("objective",))


def test_a_fallback_solver_wraps_the_velocity_level_resolvers(tmp_path):
    from clikqp.resolvers.fallback import FallbackResolver

    row = WQP_ROW + ACCELERATION_ROW + '\non_failure = "fallback_solver"\nfallback_solver = "osqp"'
    scenario = _load(tmp_path, _with(PLANAR, WQP_ROW, row))
    spec = next(m for m in scenario.methods if m.resolution == "acceleration")
    resolver = build_resolver(scenario, spec, "daqp", scenario.make_tasks()[0])
    assert isinstance(resolver.inner, FallbackResolver)
    assert isinstance(resolver.initial, FallbackResolver)
