"""Figures: the joint-acceleration figure and when `clikqp run` writes it."""

from __future__ import annotations

from dataclasses import replace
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
    scenario = replace(scenario, duration=0.5)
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


def test_joint_figures_of_a_floating_base_have_one_panel_per_velocity_coordinate(tmp_path):
    """A planar base (nq = nv + 1): the figures plot the nv joint positions, not q."""
    from clikqp.app.plots import plot_joint_comparison

    urdf = tmp_path / "rover.urdf"
    urdf.write_text("""<robot name="rover">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"/><link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>""")
    scenario = load_scenario(TASKS / "paper_planar3.toml")
    from clikqp.models.pinocchio_arm import PinocchioRobot

    model = PinocchioRobot.from_urdf(urdf, "tip", root_joint="planar")
    scenario = replace(scenario, model=model, duration=0.05,
                       q0=model.from_joint_positions([0.0, 0.0, 0.0, 0.5]))
    spec = next(spec for spec in scenario.methods if spec.resolver == "weighted_qp")
    run = run_method(scenario, spec, "daqp")[0]
    assert run.q.shape[1] == 5 and run.joint_positions.shape[1] == 4
    assert plot_joint_comparison({"a": run}, tmp_path / "compared.png").is_file()
