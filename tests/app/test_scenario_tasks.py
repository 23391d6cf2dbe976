"""Scenario files with several tasks: [[tasks]] on named frames, ranked or weighted."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario
from clikqp.errors import ScenarioError

TASKS = Path(__file__).resolve().parents[2] / "tasks"
TWO_FRAMES = (TASKS / "panda_two_frames.toml").read_text().replace("duration = 4.0",
                                                                   "duration = 0.3")


def write(tmp_path, text):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_each_task_names_its_frame_and_only_the_first_follows_the_trajectory(tmp_path):
    scenario = load_scenario(write(tmp_path, TWO_FRAMES))
    assert scenario.task_names == ("tcp", "elbow")
    tasks, trackings = scenario.make_tasks()
    assert [t.frame for t in tasks] == ["panda_hand_tcp", "panda_link4"]
    assert len(trackings) == 1 and trackings[0].task is tasks[0]
    assert tasks[1].weight == 0.1


@pytest.mark.parametrize("method", [0, 1, 2])
def test_every_method_tracks_the_tcp_and_roughly_holds_the_elbow(tmp_path, method):
    scenario = load_scenario(write(tmp_path, TWO_FRAMES))
    run, metrics = run_method(scenario, scenario.methods[method], "daqp")
    assert metrics["max_error_m"] < 1e-3
    elbow_height = []
    for q in run.q[:: 50]:
        from clikqp.configuration import Configuration

        elbow_height.append(Configuration(scenario.model, q).frame_position("panda_link4")[2])
    assert np.ptp(elbow_height) < 0.02, np.ptp(elbow_height)


def test_the_hierarchy_holds_the_elbow_better_than_the_free_weighting(tmp_path):
    from clikqp.configuration import Configuration

    scenario = load_scenario(write(tmp_path, TWO_FRAMES))
    drift = {}
    for method in scenario.methods[:2]:
        run, _ = run_method(scenario, method, "daqp")
        heights = [Configuration(scenario.model, q).frame_position("panda_link4")[2]
                   for q in run.q[::25]]
        drift[method.name] = np.ptp(heights)
    weighted, ranked = drift.values()
    assert ranked <= weighted + 1e-6, drift


def test_the_single_task_table_still_reads():
    scenario = load_scenario(TASKS / "paper_planar3.toml")
    assert scenario.task_names == ("task1",)
    assert scenario.task_spec["frame"] is None


@pytest.mark.parametrize(("old", "new", "field"), [
    ('frame = "panda_link4"', 'frame = "panda_link44"', "tasks[1].frame"),
    ('name = "elbow"', 'name = "tcp"', "tasks"),
    ('name = "elbow"', 'name = "objective"', "tasks"),
    ("weight = 0.1", "weight = -0.1", "tasks[1].weight"),
    ('levels = [["tcp"], ["elbow"], ["objective"]]', 'levels = [["tcp"], ["knee"]]',
     "methods[1].levels[1]"),
    ('[[tasks]]\nname = "tcp"', '[task]\ntype = "pose"\ngain = 1.0\n\n[[tasks]]\nname = "tcp"',
     "task"),
])
def test_a_malformed_task_is_named_with_its_field(tmp_path, old, new, field):
    assert old in TWO_FRAMES
    path = write(tmp_path, TWO_FRAMES.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field, str(info.value)


def test_a_planar_joint_without_limits_reads_and_runs(tmp_path):
    """lower/upper may say -inf/inf: objectives ignore that joint, bounds leave it free."""
    base = (TASKS / "paper_planar3.toml").read_text().replace("duration = 4.0", "duration = 0.2")
    text = base.replace("lower = [-360, -160, -160]", "lower = [-inf, -160, -160]").replace(
        "upper = [360, 160, 160]", "upper = [inf, 160, 160]")
    assert text != base
    scenario = load_scenario(write(tmp_path, text))
    assert np.isinf(scenario.model.lower[0]) and np.isinf(scenario.model.upper[0])
    for name in ("OM A", "WQP OM A + bounds"):
        spec = next(m for m in scenario.methods if m.name == name)
        _, metrics = run_method(scenario, spec, "daqp")
        assert metrics["max_error_m"] < 1e-3
        assert metrics["violation_deg"] == [0.0, 0.0, 0.0]
        assert 0.0 < metrics["min_margin"] < 0.5  # over joints 2 and 3 only


def test_nan_limits_in_a_file_are_refused(tmp_path):
    text = (TASKS / "paper_planar3.toml").read_text().replace(
        "lower = [-360, -160, -160]", "lower = [nan, -160, -160]")
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    assert info.value.field == "robot.lower"


def test_a_low_acceleration_task_reads_with_the_run_s_dt_and_smooths_the_motion(tmp_path):
    from clikqp.tasks import LowAccelerationTask

    text = (TASKS / "paper_planar3.toml").read_text()
    text = text.replace("[task]\n", "[[tasks]]\n", 1).replace("duration = 4.0", "duration = 0.5")
    smooth = text.replace("[simulation]", '[[tasks]]\ntype = "low_acceleration"\n'
                          "low_acceleration_cost = 1e-2\n\n[simulation]", 1)
    velocity_change = {}
    for label, body in (("plain", text), ("smooth", smooth)):
        scenario = load_scenario(write(tmp_path, body))
        method = next(m for m in scenario.methods if m.name == "WQP OM A + bounds")
        run, metrics = run_method(scenario, method, "daqp")
        assert metrics["max_error_m"] < 1e-3, label
        at_rest_before = np.vstack([run.q[:1], run.q])  # the start from rest counts
        velocity_change[label] = np.abs(np.diff(at_rest_before, n=2, axis=0)).max() / scenario.dt**2
        if label == "smooth":
            task = scenario.make_tasks()[0][1]
            assert isinstance(task, LowAccelerationTask) and task.dt == scenario.dt
    assert velocity_change["smooth"] < velocity_change["plain"], velocity_change
