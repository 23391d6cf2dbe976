"""Figures: the joint-acceleration figure and when `clikqp run` writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.cli import main
from clikqp.app.methods import run_method
from clikqp.app.plots import has_accelerations, joint_accelerations, plot_joint_accelerations
from clikqp.app.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[2] / "tasks"


@pytest.fixture(scope="module")
def planar_runs():
    """A velocity-level and an acceleration-level run of case A, one period."""
    scenario = load_scenario(TASKS / "paper_planar3.toml")
    scenario.duration = 0.5
    runs = {}
    for name in ("WQP OM A + bounds", "acc WQP OM A + bounds"):
        spec = next(spec for spec in scenario.methods if spec.name == name)
        runs[name] = run_method(scenario, spec, "daqp")[0]
    return runs


def test_joint_accelerations_are_second_differences_of_the_recorded_positions(planar_runs):
    run = planar_runs["acc WQP OM A + bounds"]
    times, accelerations = joint_accelerations(run)
    q, dt = run.joint_positions, run.dt
    k = 100
    assert times[k - 1] == run.t[k]
    np.testing.assert_allclose(accelerations[k - 1], (q[k + 1] - 2 * q[k] + q[k - 1]) / dt**2)


def test_acceleration_level_rows_stay_within_the_limits_the_figure_draws(planar_runs):
    run = planar_runs["acc WQP OM A + bounds"]
    peaks = np.abs(joint_accelerations(run)[1]).max(axis=0)
    assert np.all(peaks <= run.model.acceleration_limit * (1 + 1e-6))


def test_the_figure_is_written_for_runs_with_acceleration_limits(planar_runs, tmp_path):
    assert has_accelerations(planar_runs)
    path = plot_joint_accelerations(planar_runs, tmp_path / "accelerations.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_clikqp_run_writes_it_only_where_accelerations_are_limited_or_resolved(tmp_path):
    with_limits = tmp_path / "planar"
    assert main(["run", str(TASKS / "paper_planar3.toml"), "--out", str(with_limits),
                 "--methods", "OM A"]) == 0
    assert (with_limits / "accelerations.png").exists()  # the robot declares acceleration limits
    without = tmp_path / "xarm"
    assert main(["run", str(TASKS / "xarm7_pose.toml"), "--out", str(without),
                 "--methods", "OM A"]) == 0
    assert not (without / "accelerations.png").exists()
