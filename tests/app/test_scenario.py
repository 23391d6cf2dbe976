"""Scenario files: the shipped ones load; a malformed one names the file and the field."""

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.scenario import load_scenario
from clikqp.errors import ScenarioError

TASKS = Path(__file__).resolve().parents[2] / "tasks"
PLANAR = (TASKS / "paper_planar3.toml").read_text()


def test_every_shipped_scenario_loads():
    # tasks/sweep_*.toml are sweep specs, not scenarios (tests/sweep/test_spec.py loads them).
    files = sorted(p for p in TASKS.glob("*.toml") if not p.name.startswith("sweep_"))
    assert files
    for path in files:
        scenario = load_scenario(path)
        assert scenario.methods, path


def test_degrees_are_converted_to_radians():
    scenario = load_scenario(TASKS / "paper_planar3.toml")
    np.testing.assert_allclose(scenario.q0, np.deg2rad([180, -90, -90]))
    np.testing.assert_allclose(scenario.model.lower, np.deg2rad([-360, -160, -160]))


def write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("dt = 0.001", "dt = -0.001", "simulation.dt"),
        ("dt = 0.001", 'dt = "fast"', "simulation.dt"),
        ("duration = 4.0", "", "simulation.duration"),
        ('type = "planar"', 'type = "scara"', "robot.type"),
        ("link_lengths = [0.5, 0.4, 0.3]", "link_lengths = []", "robot.link_lengths"),
        ("q = [180, -90, -90]", "q = [180, -90]", "start.q"),
        ('axes = ["x", "y"]', 'axes = ["x", "w"]', "task.axes"),
        ("period = 2.0", "period = 0", "trajectory.period"),
        ('resolver = "projected_gradient"', 'resolver = "magic"', "methods[0].resolver"),
        ('name = "OM B p=2"', 'name = "OM B p=2"\nbogus = 1', "methods[2].bogus"),
        ("p = 2", "p = 1", "methods[2].p"),
        ("gain = 100.0", "gain = -5", "task.gain"),
    ],
)
def test_a_malformed_field_is_named_with_the_file(tmp_path, old, new, field):
    assert old in PLANAR
    path = write(tmp_path, PLANAR.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and field in str(info.value)


def test_invalid_toml_names_the_file(tmp_path):
    path = write(tmp_path, "name = [unclosed")
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_a_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(tmp_path / "nowhere.toml")
