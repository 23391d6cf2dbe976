"""The whole-body scenario files (G1 humanoid, TIAGo mobile base), shortened, and the
catalog's whole-body tasks and limits named from a file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from clikqp.app.bench import validate_jobs
from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import load_scenario
from clikqp.errors import ScenarioError
from clikqp.limits.frame_position import FramePositionLimit
from clikqp.tasks.held_frame import HeldFrameTask

TASKS = Path(__file__).resolve().parents[2] / "tasks"
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


def shortened(tmp_path: Path, name: str, duration: float, edits: dict[str, str] | None = None
              ) -> Path:
    text = (TASKS / f"{name}.toml").read_text()
    text = text.replace("duration = 4.0", f"duration = {duration}").replace(
        "duration = 8.0", f"duration = {duration}")
    for old, new in (edits or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("method", [0, 1])
def test_g1_tracks_with_its_feet_held_and_its_com_kept(tmp_path, method):
    scenario = load_scenario(shortened(tmp_path, "g1_reach", 0.3))
    assert scenario.model.root_joint == "root_joint" and scenario.model.nv == 35
    run, metrics = run_method(scenario, scenario.methods[method], "daqp")
    assert metrics["max_error_m"] < 1e-3
    assert max(metrics["violation_deg"]) == 0.0
    for foot in FEET:
        assert metrics[f"{foot}_slip_m"] < 1e-3
        assert metrics[f"{foot}_slip_per_step_m"] < 1e-6
    assert metrics["com_error_m"] < 1e-3
    assert 0.05 < metrics["com_support_margin_m"] < 0.08  # CoM x = 0.029 m, back edge -0.04
    # The slip metric against Pinocchio's own forward kinematics of the last sample.
    model = scenario.model.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, run.q[0])
    start = data.oMf[model.getFrameId(FEET[0])].translation.copy()
    pin.framesForwardKinematics(model, data, run.q[-1])
    end = data.oMf[model.getFrameId(FEET[0])].translation
    assert np.linalg.norm(end - start) <= metrics[f"{FEET[0]}_slip_m"] + 1e-12


def test_tiago_drives_its_base_to_reach_beyond_its_arm(tmp_path):
    scenario = load_scenario(shortened(tmp_path, "tiago_reach", 1.0))
    run, metrics = run_method(scenario, scenario.methods[0], "daqp")
    assert metrics["max_error_m"] < 1e-3
    assert np.ptp(run.q[:, 0]) > 0.2  # the base drove forward
    base_speed = np.abs(np.diff(run.q[:, :2], axis=0)).max() / scenario.dt
    assert base_speed <= 1.5 + 1e-6  # floating_base_velocity: 1.5 m/s on each world axis


def test_the_base_drift_is_the_roots_displacement_over_each_period(tmp_path):
    path = shortened(tmp_path, "tiago_reach", 0.5, {"period = 4.0": "period = 0.25"})
    scenario = load_scenario(path)
    run, metrics = run_method(scenario, scenario.methods[0], "daqp")
    # A planar root's world position is (x, y, 0): q's first two coordinates, every 250 steps.
    expected = np.linalg.norm(np.diff(run.q[::250, :2], axis=0), axis=1)
    np.testing.assert_allclose(metrics["base_drift_m"], expected, atol=1e-12)
    assert len(expected) == 2 and expected.max() > 1e-4  # the base moved: not a zero test


def test_the_catalog_builds_the_whole_body_tasks_and_limits(tmp_path):
    extra = """
[[tasks]]
name = "hand_in_torso"
type = "relative_frame"
frame = "left_rubber_hand"
root = "torso_link"
relative = "position"
gain = 5.0
weight = 0.1

[[tasks]]
name = "shoulders"
type = "joint_coupling"
coupled_joints = "left_shoulder_roll_joint, right_shoulder_roll_joint"
ratios = "1, 1"
gain = 5.0

[[tasks]]
name = "damping"
type = "damping"
damping_cost = 1e-4

[simulation]"""
    path = shortened(tmp_path, "g1_reach", 0.05, {
        "\n[simulation]": extra,
        'limits = ["position", "velocity", "com_polygon"]':
            'limits = ["position", "velocity", "com_polygon", "frame_box", "frame_distance"]\n'
            'box_frame = "right_rubber_hand"\nbox_z_max = 2.0\n'
            'distance_frame_a = "right_rubber_hand"\ndistance_frame_b = "torso_link"\n'
            'min_distance = 0.05\nframe_limit_form = "barrier"\nframe_limit_gain = 10.0',
        'resolution = "acceleration"': "",  # the relative frame task has no such rows
    })
    scenario = load_scenario(path)
    tasks, _ = scenario.make_tasks()
    assert [type(t).__name__ for t in tasks] == [
        "PositionTask", "HeldFrameTask", "HeldFrameTask", "ComTask", "RelativeFrameTask",
        "JointCouplingTask", "DampingTask"]
    held = tasks[1]
    assert isinstance(held, HeldFrameTask) and held.weight == 1e3
    _, metrics = run_method(scenario, scenario.methods[0], "daqp")
    assert metrics["max_error_m"] < 1e-3


def load_and_build(path):
    """Load a scenario and build each method's job once, as `clikqp run` does before any run:
    what only a built task or limit finds is refused there, naming the file and field."""
    scenario = load_scenario(path)
    return validate_jobs([(scenario, m, method_solvers(scenario, m)[0])
                          for m in scenario.methods])


def test_a_frame_box_without_its_frame_is_refused_by_name(tmp_path):
    path = shortened(tmp_path, "g1_reach", 0.05, {
        'limits = ["position", "velocity", "com_polygon"]': 'limits = ["position", "frame_box"]'})
    with pytest.raises(ScenarioError, match="box_frame"):
        load_and_build(path)


def test_frame_box_corners_default_to_no_bound(tmp_path):
    from clikqp.app.catalog import LIMITS

    scenario = load_scenario(shortened(tmp_path, "g1_reach", 0.05))
    params = {**scenario.methods[0].params, "box_frame": "right_rubber_hand", "box_z_max": 1.0}
    limit = LIMITS.entry("frame_box").build(scenario, params)
    assert isinstance(limit, FramePositionLimit)
    np.testing.assert_array_equal(limit.upper, [np.inf, np.inf, 1.0])
    assert np.all(np.isinf(limit.lower))


def test_the_acceleration_level_refuses_a_relative_frame_task_by_name(tmp_path):
    task = '[[tasks]]\nname = "rel"\ntype = "relative_frame"\nframe = "left_rubber_hand"\n' \
        'root = "torso_link"\ngain = 1.0\n\n[simulation]'
    path = shortened(tmp_path, "g1_reach", 0.05, {"\n[simulation]": "\n" + task})
    with pytest.raises(ScenarioError, match=r"RelativeFrameTask has no acceleration-level rows"):
        load_and_build(path)


@pytest.mark.parametrize("polygon", ['"a b; c d; e f"', '"0 0; 1 0"'])
def test_a_malformed_support_polygon_is_refused_by_name(tmp_path, polygon):
    path = shortened(tmp_path, "g1_reach", 0.05, {
        'support_polygon = "-0.04 -0.15; 0.13 -0.15; 0.13 0.15; -0.04 0.15"':
            f"support_polygon = {polygon}"})
    with pytest.raises(ScenarioError, match=r"support_polygon|com_polygon limit"):
        load_and_build(path)


def test_the_tiago_arm_alone_cannot_follow_the_curve(tmp_path):
    """The same curve, start and method with the base fixed: the tool falls 0.6 m short."""
    from dataclasses import replace

    from clikqp.models.pinocchio_arm import PinocchioRobot

    scenario = load_scenario(shortened(tmp_path, "tiago_reach", 2.0))
    whole = scenario.model
    arm = PinocchioRobot.from_example_robot(
        "tiago", locked_joints=("torso_lift_joint", "wheel_left_joint", "wheel_right_joint"))
    positions = dict(zip(whole.joint_names, whole.joint_positions(scenario.q0), strict=True))
    scenario = replace(scenario, model=arm, q0=arm.from_joint_positions(
        [positions[name] for name in arm.joint_names]))
    spec = replace(scenario.methods[0], limits=("position", "velocity"))
    _, metrics = run_method(scenario, spec, "daqp")
    assert metrics["max_error_m"] > 0.3
