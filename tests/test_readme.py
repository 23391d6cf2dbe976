"""The README's library example runs as printed and gives the numbers its comment states."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_library_example_runs_and_reproduces_case_b():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    metrics = namespace["metrics"]
    assert metrics["max_error_m"] < 1e-4
    assert metrics["drift_deg"][0] > 100.0 and metrics["drift_deg"][1] < 1e-6


def test_the_readme_one_call_example_reaches_its_target():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    namespace: dict = {}
    exec(compile(blocks[1], "README.md", "exec"), namespace)
    error = namespace["np"].linalg.norm(namespace["hand"].compute_error(namespace["config"]))
    assert error < 1e-4


def test_the_readme_acceleration_example_keeps_the_limit_and_tracks():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    namespace: dict = {}
    exec(compile(blocks[2], "README.md", "exec"), namespace)
    metrics = namespace["metrics"]
    assert metrics["max_error_m"] < 1e-5
    assert metrics["max_acceleration_deg_s2"] <= 1000.0 * (1 + 1e-6)
    assert all(v == 0.0 for v in metrics["acceleration_violation_deg_s2"])
