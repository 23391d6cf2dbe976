"""Real URDF arms from example-robot-data track their closed curves within their limits."""

from dataclasses import replace
from pathlib import Path

import pytest

from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.mark.parametrize("file_name", ["panda_pose.toml", "panda_position.toml", "xarm7_pose.toml"])
def test_every_method_tracks_the_first_half_period_within_the_urdf_limits(file_name):
    scenario = load_scenario(TASKS / file_name)
    assert scenario.model.nq == 7
    scenario = replace(scenario, duration=1.0)
    for spec in scenario.methods:
        _, record = run_method(scenario, spec, method_solvers(scenario, spec)[0])
        assert record["max_error_m"] < 1e-4, spec.name
        assert max(record["violation_deg"]) < 1e-9, spec.name
        if record["max_orientation_error_deg"] is not None:
            assert record["max_orientation_error_deg"] < 0.01, spec.name
