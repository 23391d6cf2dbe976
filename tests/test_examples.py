"""Every script of examples/ runs as a user would run it and prints the result it promises.

Each example ends with one line ``RESULT key=value ...``; the bounds below are the ones its
docstring states, checked against that line. A script with no entry here fails the test, so
a new example comes with its bounds.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))

# script name -> check of its RESULT values
BOUNDS: dict[str, Callable[[dict[str, str]], None]] = {}


def bound(name: str):
    def register(check: Callable[[dict[str, str]], None]):
        BOUNDS[name] = check
        return check
    return register


@bound("arm_panda.py")
def _(r: dict[str, str]) -> None:
    assert float(r["position_error_mm"]) < 1.0          # the pose reached to 1 mm
    assert float(r["orientation_error_deg"]) < 0.1      # and 0.1 deg
    assert r["within_limits"] == "True"
    assert float(r["max_speed_ratio"]) <= 1.0 + 1e-9    # the velocity limit held


@bound("two_frames_obstacle.py")
def _(r: dict[str, str]) -> None:
    assert float(r["min_distance_mm"]) > 9.0            # the 10 mm safety distance, to 1 mm
    assert float(r["max_error_mm"]) < 1.0               # the hand still tracks
    assert float(r["elbow_change_mm"]) < 1.0            # the elbow holds its height


@bound("acceleration_level.py")
def _(r: dict[str, str]) -> None:
    assert float(r["max_error_mm"]) < 1.0
    assert float(r["acceleration_excess_deg_s2"]) < 1e-6   # within the acceleration limits
    assert float(r["velocity_level_excess_deg_s2"]) > 1.0  # which the velocity level is not


@bound("compare_solvers.py")
def _(r: dict[str, str]) -> None:
    assert int(r["solvers"]) >= 2
    assert float(r["max_joint_difference_rad"]) < 1e-6  # every solver gives the same motion


@bound("humanoid_g1.py")
def _(r: dict[str, str]) -> None:
    assert float(r["max_hand_error_mm"]) < 1.0        # the circle followed to 1 mm
    assert float(r["max_foot_slip_mm"]) < 0.1         # the feet held
    assert float(r["max_com_error_mm"]) < 1.0         # the CoM over its start
    assert r["within_limits"] == "True"


@bound("mobile_tiago.py")
def _(r: dict[str, str]) -> None:
    assert float(r["tool_error_mm"]) < 1.0            # the target beyond the arm reached
    assert float(r["base_travel_m"]) > 0.5            # by driving the base
    limit = float(r["base_speed_limit_m_s"])
    assert limit * 0.9 < float(r["max_base_speed_m_s"]) <= 1.01 * limit


def result_line(stdout: str) -> dict[str, str]:
    lines = [line for line in stdout.splitlines() if line.startswith("RESULT ")]
    assert len(lines) == 1, f"expected one RESULT line in:\n{stdout}"
    return dict(item.split("=", 1) for item in lines[0].split()[1:])


def test_there_are_examples_and_each_has_its_bounds():
    names = {path.name for path in EXAMPLES}
    assert {"arm_panda.py", "two_frames_obstacle.py", "acceleration_level.py",
            "compare_solvers.py", "humanoid_g1.py", "mobile_tiago.py"} <= names
    assert names <= set(BOUNDS), f"examples without bounds here: {sorted(names - set(BOUNDS))}"


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda path: path.name)
def test_the_example_runs_and_meets_its_bounds(script: Path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])}
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=120, cwd=ROOT, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    BOUNDS[script.name](result_line(result.stdout))


def test_a_missing_result_line_is_caught():
    with pytest.raises(AssertionError):
        result_line("no result here\n")
    assert result_line("x\nRESULT a=1 b=True\n") == {"a": "1", "b": "True"}
