"""What a scenario file's errors say: the closest field ("did you mean"), the method, the right
command for a sweep spec, the field a too large acceleration-level gain comes from; and how
often a job's objects are built."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.cli import main
from clikqp.app.scenario import load_scenario
from clikqp.app.sweep.spec import load_spec
from clikqp.errors import ModelInputError, ScenarioError
from clikqp.limits.acceleration import AccelerationLimit
from clikqp.limits.position import PositionLimit

TASKS = Path(__file__).resolve().parents[2] / "tasks"
PLANAR = (TASKS / "paper_planar3.toml").read_text().replace("duration = 4.0", "duration = 0.01")
WQP_ROW = 'name = "WQP OM A + bounds"\nresolver = "weighted_qp"'
ACCELERATION = '\nresolution = "acceleration"'


def _write(tmp_path: Path, old: str, new: str, text: str = PLANAR) -> Path:
    assert old in text
    path = tmp_path / "scenario.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def _error(path: Path) -> str:
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    return str(caught.value)


@pytest.mark.parametrize(("old", "new", "field", "hint"), [
    (WQP_ROW, WQP_ROW + "\nregularisation = 1e-6", "methods[7].regularisation",
     "unknown field of method 'WQP OM A + bounds'; did you mean 'regularization'?"),
    ('objective = "om_a"\norder = 2', 'objectiv = "om_a"\norder = 2', "methods[6].objectiv",
     "unknown field of method 'WQP OM A'; did you mean 'objective'?"),
    ("k0 = 250.0", "k0 = 250.0\nposture_gian = 1", "defaults.posture_gian",
     "did you mean 'posture_gain'?"),
    ('type = "planar"', 'type = "planar"\nlink_length = [1]', "robot.link_length",
     "did you mean 'link_lengths'?"),
    ("gain = 100.0", "gain = 100.0\nwieght = 2", "task.wieght", "did you mean 'weight'?"),
    ("dt = 0.001", "dt = 0.001\nduraton = 1", "simulation.duraton",
     "did you mean 'duration'?"),
    ('resolver = "weighted_qp"', 'resolver = "weighted_q"', "methods[5].resolver",
     "did you mean 'weighted_qp'?"),
    ('limits = ["position", "velocity"]', 'limits = ["position", "velocty"]',
     "methods[5].limits", "did you mean 'velocity'?"),
])
def test_a_misspelt_field_names_the_closest_one_and_the_method(tmp_path, old, new, field, hint):
    message = _error(_write(tmp_path, old, new))
    assert f"field '{field}'" in message and hint in message, message


def test_a_field_far_from_every_known_one_gets_no_guess(tmp_path):
    message = _error(_write(tmp_path, WQP_ROW, WQP_ROW + "\nzzzzzzzz = 1"))
    assert "unknown field of method 'WQP OM A + bounds'" in message
    assert "did you mean" not in message


def test_a_sweep_spec_given_to_run_names_the_sweep_command(tmp_path, capsys):
    spec = TASKS / "sweep_paper_planar3.toml"
    message = _error(spec)
    assert "field 'arms'" in message and f"clikqp sweep {spec}" in message
    assert main(["run", str(spec), "--no-plots", "--out", str(tmp_path)]) == 2
    assert f"clikqp sweep {spec}" in capsys.readouterr().err


def test_a_scenario_given_to_sweep_names_the_run_command(tmp_path, capsys):
    scenario = TASKS / "paper_planar3.toml"
    with pytest.raises(ScenarioError, match=r"field 'robot': this is a scenario file") as caught:
        load_spec(scenario)
    assert f"clikqp run {scenario}" in str(caught.value)
    assert main(["sweep", str(scenario), "--out", str(tmp_path / "sweep")]) == 2
    assert f"clikqp run {scenario}" in capsys.readouterr().err


@pytest.mark.parametrize(("task_line", "field"), [
    ("kd = 1e300", "task.kd"),  # K_N defaults to the largest K_D: the file's kd
    ("kd = 2000", "task.kd"),  # K_N dt = 2
])
def test_a_huge_kd_is_blamed_on_kd_not_on_self_motion_gain(tmp_path, task_line, field):
    text = PLANAR.replace("gain = 100.0", f"gain = 100.0\n{task_line}", 1)
    message = _error(_write(tmp_path, WQP_ROW, WQP_ROW + ACCELERATION, text))
    assert f"field '{field}'" in message and "self_motion_gain" in message
    assert "methods[7].self_motion_gain" in message  # the way out: set it


def test_a_huge_task_gain_at_the_acceleration_level_is_blamed_on_the_gain(tmp_path):
    text = PLANAR.replace("gain = 100.0", "gain = 600.0", 1)  # K_D = 2 K = 1200, K_D dt = 1.2
    message = _error(_write(tmp_path, WQP_ROW, WQP_ROW + ACCELERATION, text))
    assert "field 'task.gain'" in message and "K_D = 2 gain = 1200" in message
    # K_D dt = 0.8: within one step's reach, accepted.
    assert load_scenario(_write(tmp_path, "gain = 100.0", "gain = 400.0"))


def test_a_huge_self_motion_gain_is_refused_naming_it(tmp_path):
    row = WQP_ROW + ACCELERATION + "\nself_motion_gain = 1e300"
    message = _error(_write(tmp_path, WQP_ROW, row))
    assert "field 'methods[7].self_motion_gain'" in message and "K_N dt" in message
    # An explicit K_N within one step's reach (here for every row) wins over a large default.
    text = PLANAR.replace("gain = 100.0", "gain = 100.0\nkd = 5000", 1)
    assert load_scenario(_write(tmp_path, "k0 = 250.0", "k0 = 250.0\nself_motion_gain = 100",
                                text))


@pytest.mark.parametrize("make", [
    lambda: PositionLimit([np.nan, -1.0, -1.0], [1.0, 1.0, 1.0]),
    lambda: PositionLimit([-1.0, -1.0, -1.0], [1.0, np.nan, 1.0]),
    lambda: AccelerationLimit([1.0, np.nan, 1.0]),
], ids=["position lower", "position upper", "acceleration"])
def test_nan_in_a_limit_is_said_as_nan_not_as_a_wrong_shape(make):
    with pytest.raises(ModelInputError, match="NaN") as caught:
        make()
    assert "shape" not in str(caught.value)


def test_nan_in_the_files_limits_names_the_field(tmp_path):
    for old, field in (("acceleration_limit = [1000, 1000, 1000]", "robot.acceleration_limit"),
                       ("lower = [-360, -160, -160]", "robot.lower")):
        new = old.replace("1000,", "nan,", 1).replace("-360", "nan")
        message = _error(_write(tmp_path, old, new))
        assert f"field '{field}'" in message and "+-inf allowed" in message


def _count_constructions(monkeypatch, cls: type) -> list[int]:
    count = [0]
    original = cls.__init__

    def counted(self, *args, **kwargs):
        count[0] += 1
        original(self, *args, **kwargs)

    monkeypatch.setattr(cls, "__init__", counted)
    return count


def test_a_one_method_run_builds_its_position_limit_and_task_once(monkeypatch, tmp_path):
    from clikqp.tasks.position import PositionTask

    limits = _count_constructions(monkeypatch, PositionLimit)
    tasks = _count_constructions(monkeypatch, PositionTask)
    path = tmp_path / "scenario.toml"
    path.write_text(PLANAR)
    code = main(["run", str(path), "--methods", "WQP OM A + bounds", "--no-plots",
                 "--out", str(tmp_path / "out")])
    assert code == 0
    assert (limits[0], tasks[0]) == (1, 1)
    # Reading the file (12 rows with a position limit) builds none.
    load_scenario(path)
    assert (limits[0], tasks[0]) == (1, 1)


def test_the_scenario_files_page_lists_every_catalog_entry_and_parameter():
    from clikqp.app.catalog import LIMITS, OBJECTIVES, RESOLVERS, TASKS

    page = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text()
    for registry in (TASKS, OBJECTIVES, LIMITS, RESOLVERS):
        for entry in registry:
            assert f"`{entry.name}`" in page or f'"{entry.name}"' in page, entry.name
            for parameter in entry.parameters:
                assert f"`{parameter.name}`" in page, (entry.name, parameter.name)
