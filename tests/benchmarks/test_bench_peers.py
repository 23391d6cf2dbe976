"""Smoke tests of the peers benchmark (benchmarks/peers/): every contender runs a few steps
of the same problem, and a tiny run prints its table and writes its records.

No timing is asserted: the benchmark's numbers are for reading, not for CI. placo runs only
where its own environment exists (the skip says how to make it).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks.peers.cli import build, main
from benchmarks.peers.placo_runner import PlacoProcess, default_placo_python, placo_missing
from benchmarks.peers.problem import load_problem
from benchmarks.peers.runners import mink_version
from benchmarks.step.pink_runner import pink_version
from clikqp import kernels

STEPS = 30


@pytest.fixture(scope="module")
def problem():
    return load_problem(STEPS)


def paths(problem, names, tmp_path):
    runners, skipped = build(names, problem, tmp_path, default_placo_python())
    try:
        return {runner.label: runner.track(STEPS) for runner in runners}, skipped
    finally:
        for runner in runners:
            if isinstance(runner, PlacoProcess):
                runner.close()


@pytest.mark.skipif(not kernels.COMPILED, reason=kernels.describe())
def test_clikqps_three_steps_follow_one_joint_path(problem, tmp_path):
    """The compiled stack, solve_ik (its default path and daqp's) and the fast path solve the
    same QPs: the same path."""
    found, skipped = paths(problem, ["compiled", "compiled_feed", "public", "public_daqp",
                                     "fast"], tmp_path)
    assert not skipped
    reference = found["clikqp fast path"]
    for label, q in found.items():
        np.testing.assert_allclose(q, reference, rtol=0.0, atol=1e-9, err_msg=label)
    errors = problem.tracking_errors(reference)
    assert errors["position_max_mm"] < 0.05 and errors["orientation_max_deg"] < 0.01


@pytest.mark.skipif(pink_version() is None or mink_version() is None,
                    reason="pink, mink or mujoco is not installed (the bench extra)")
def test_mink_on_the_urdf_through_mujoco_follows_pinks_path(problem, tmp_path):
    """mink (MuJoCo's copy of the URDF) and pink (Pinocchio's) solve the same QP: the same
    joints follow the same path, and both track the target."""
    found, skipped = paths(problem, ["pink", "mink"], tmp_path)
    assert not skipped
    np.testing.assert_allclose(found["mink"], found["pink"], rtol=0.0, atol=1e-6)
    for q in found.values():
        assert problem.tracking_errors(q)["position_max_mm"] < 0.05


def test_placo_runs_in_its_own_environment_and_tracks(problem, tmp_path):
    reason = placo_missing(default_placo_python())
    if reason:
        print(f"placo skipped: {reason}")
        pytest.skip(reason)
    found, skipped = paths(problem, ["placo"], tmp_path)
    assert not skipped
    errors = problem.tracking_errors(found["placo"])
    assert errors["position_max_mm"] < 0.05 and errors["orientation_max_deg"] < 0.01


def test_a_tiny_run_prints_the_table_and_writes_its_records(tmp_path, capsys):
    out = tmp_path / "peers.json"
    assert main(["--steps", "20", "--block", "10", "--repeats", "1", "--contenders", "fast",
                 "compiled_feed", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "interleaved every 10 steps" in printed and "clikqp fast path" in printed
    records = json.loads(out.read_text())
    if kernels.COMPILED:  # the ratio to the fastest path, from the records' own times
        fast, feed = records[0], records[1]
        assert fast["ratio_to_fastest"] == pytest.approx(fast["step_us"] / feed["step_us"])
        assert feed["ratio_to_fastest"] == 1.0
    assert [r["contender"] for r in records] == (
        ["clikqp fast path", "clikqp FrozenStack (feed)"] if kernels.COMPILED
        else ["clikqp fast path"])
    for record in records:
        assert record["step_us"] > 0.0 and record["steps"] == 20
        assert np.isfinite(record["position_max_mm"])


@pytest.mark.skipif(mink_version() is None, reason="mink or mujoco is not installed")
def test_mujocos_capsules_are_clikqps_geometry(tmp_path):
    """The collision comparison's MuJoCo model: every pair's distance equals coal's on
    clikqp's geometry, at random states."""
    import mujoco
    import pinocchio as pin

    from benchmarks.bench_collision import SCENARIO, ClikqpStepper
    from benchmarks.peers.collision import mujoco_with_capsules
    from benchmarks.peers.problem import ARM_JOINTS, geometry_free_urdf
    from clikqp.app.scenario import load_scenario

    scenario = load_scenario(SCENARIO)
    geometry = ClikqpStepper(scenario, scenario.collision).collision.geometry
    model, pairs = mujoco_with_capsules(geometry_free_urdf(tmp_path), geometry)
    data = mujoco.MjData(model)
    arm = scenario.model.model
    arm_data, geometry_data = arm.createData(), pin.GeometryData(geometry.geometry_model)
    index = [model.joint(name).qposadr[0] for name in ARM_JOINTS]
    rng = np.random.default_rng(0)
    assert len(pairs) == 40
    for _ in range(5):
        q = scenario.q0 + rng.normal(0.0, 0.3, 7)
        data.qpos[:] = 0.0
        data.qpos[index] = q
        mujoco.mj_kinematics(model, data)
        pin.computeDistances(arm, arm_data, geometry.geometry_model, geometry_data, q)
        for k, (a, b) in enumerate(pairs):
            distance = mujoco.mj_geomDistance(model, data, model.geom(a[0]).id,
                                              model.geom(b[0]).id, 10.0, None)
            assert distance == pytest.approx(
                geometry_data.distanceResults[k].min_distance, abs=1e-9)
