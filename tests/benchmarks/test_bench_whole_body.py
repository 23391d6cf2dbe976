"""Smoke tests of the whole-body benchmark (benchmarks/whole_body/): one problem for clikqp and
pink, and the records of a tiny run. No timing is asserted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from benchmarks.whole_body.cli import main
from benchmarks.whole_body.problem import FEET, HAND, load_problem
from benchmarks.whole_body.runners import ClikqpRunner, PinkRunner

pytest.importorskip("pink")
BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
STEPS = 20
HAND_AGREEMENT = 5e-4  # m: the hands' distance after 20 steps (each has moved ~6 mm)


def _hand(runner: ClikqpRunner | PinkRunner) -> np.ndarray:
    if isinstance(runner, ClikqpRunner):
        return runner.config.frame_position(HAND).copy()
    return runner.configuration.data.oMf[runner.hand_id].translation.copy()


def test_clikqp_and_pink_load_the_same_robot_and_start() -> None:
    problem = load_problem(1e-3, 4)
    clikqp, pink = ClikqpRunner(problem, "weighted_qp", "daqp"), PinkRunner(problem, "daqp")
    assert pink.model.nq == problem.robot.nq == 36 and pink.model.nv == 35
    for frame in (HAND, *FEET):
        placement = pink.configuration.data.oMf[pink.model.getFrameId(frame)]
        np.testing.assert_allclose(placement.translation, clikqp.config.frame_position(frame),
                                   atol=1e-12)
    com = pin.centerOfMass(pink.model, pink.model.createData(), problem.q0)
    np.testing.assert_allclose(com, clikqp.com.center_of_mass(clikqp.config), atol=1e-12)


def test_every_contender_solves_the_same_step() -> None:
    """After 20 steps the hands of clikqp's QPs and pink's variants are within 0.5 mm of each
    other and of the target, the feet have moved less than 1e-4 m."""
    problem = load_problem(1e-3, STEPS + 2)
    runners = [ClikqpRunner(problem, "weighted_qp", "daqp"),
               ClikqpRunner(problem, "hierarchical_qp", "daqp"),
               PinkRunner(problem, "daqp"), PinkRunner(problem, "daqp", constraints=True)]
    start = _hand(runners[0])
    for runner in runners:
        for k in range(STEPS):
            runner.step(k)
            runner.after(k)
        assert getattr(runner, "error", None) is None, runner.label
    hands = [_hand(runner) for runner in runners]
    target = problem.circle.position[STEPS]
    assert np.linalg.norm(target - start) > 5e-3  # the target moved: the check can fail
    for runner, hand in zip(runners, hands, strict=True):
        assert np.linalg.norm(hand - hands[0]) < HAND_AGREEMENT, runner.label
        assert np.linalg.norm(hand - target) < HAND_AGREEMENT, runner.label
        assert runner.errors.slip < 1e-4, runner.label
        assert runner.errors.com < 1e-4, runner.label


def test_a_tiny_run_writes_a_record_per_contender(tmp_path, capsys) -> None:
    path = tmp_path / "whole_body.json"
    code = main(["--steps", "10", "--warmup", "2", "--block", "5", "--repeats", "2",
                 "--pink-solvers", "daqp", "--json", str(path)])
    assert code == 0
    stdout = capsys.readouterr().out
    assert "pink daqp / clikqp WQP = " in stdout and "load average" in stdout
    records = json.loads(path.read_text())
    assert [r["contender"] for r in records] == [
        "clikqp WQP", "clikqp HQP", "pink daqp", "pink daqp (feet = constraints)"]
    for r in records:
        assert "error" not in r, r
        assert len(r["repeat_us"]) == 2 and r["step_us"] == np.median(r["repeat_us"])
        assert r["max_foot_slip_m"] < 1e-4 and r["max_hand_error_m"] < 1e-3, r
    assert all(r["ratio_to_wqp"] == r["step_us"] / records[0]["step_us"] for r in records[1:])


def test_the_script_entry_parses_its_options() -> None:
    result = subprocess.run([sys.executable, str(BENCHMARKS / "bench_whole_body.py"), "--help"],
                            capture_output=True, text=True, check=True, cwd="/")
    assert "--pink-solvers" in result.stdout and "--repeats" in result.stdout
