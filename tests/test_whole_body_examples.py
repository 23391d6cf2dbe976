"""The whole-body examples (examples/humanoid_g1.py, examples/mobile_tiago.py) run as a user
runs them and print the result their docstrings promise (one ``RESULT key=value ...`` line,
the convention of tests/test_examples.py, whose BOUNDS table these two checks can join)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_example(name: str) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])}
    result = subprocess.run([sys.executable, str(ROOT / "examples" / name)],
                            capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("RESULT ")]
    assert len(lines) == 1, result.stdout
    return dict(item.split("=", 1) for item in lines[0].split()[1:])


@pytest.mark.parametrize("name", ["humanoid_g1.py", "mobile_tiago.py"])
def test_the_whole_body_example_meets_its_bounds(name):
    r = run_example(name)
    if name == "humanoid_g1.py":
        assert float(r["max_hand_error_mm"]) < 1.0        # the circle followed to 1 mm
        assert float(r["max_foot_slip_mm"]) < 0.1         # the feet held
        assert float(r["max_com_error_mm"]) < 1.0         # the CoM over its start
        assert r["within_limits"] == "True"
    else:
        assert float(r["tool_error_mm"]) < 1.0            # the target beyond the arm reached
        assert float(r["base_travel_m"]) > 0.5            # by driving the base
        limit = float(r["base_speed_limit_m_s"])
        assert limit * 0.9 < float(r["max_base_speed_m_s"]) <= 1.01 * limit
