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


def test_the_readme_imports_public_names_and_import_loads_nothing_heavy():
    import subprocess
    import sys

    import clikqp

    imported = set()
    for names in re.findall(r"from clikqp import \((.*?)\)", README.read_text(), flags=re.S):
        imported |= {name.strip() for name in names.split(",") if name.strip()}
    assert imported and imported <= set(clikqp.__all__), imported - set(clikqp.__all__)
    code = "import sys, clikqp; print('pinocchio' in sys.modules, 'qpsolvers' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_the_readme_is_short_and_links_only_inside_the_repository():
    text = README.read_text()
    assert len(text.splitlines()) <= 300
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    assert targets, "the README links its docs pages"
    for target in targets:
        assert "://" not in target and not target.startswith(".."), f"outside the repo: {target}"
        if target.startswith("#"):
            continue
        path = README.parent / target.split("#")[0]
        assert path.exists(), f"the README links {target}, which does not exist"


def test_the_readme_keeps_the_test_command():
    command = ('python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" '
               "-c .ci/constraints.txt && pytest")
    assert command in README.read_text()


def test_the_readme_first_result_names_methods_of_its_scenario():
    import shlex

    from clikqp.app.scenario.reader import tomllib  # tomli before Python 3.11

    line = next(line for line in README.read_text().splitlines()
                if line.startswith("clikqp run ") and "--methods" in line)
    words = shlex.split(line)
    scenario = README.parent / words[2]
    methods = words[words.index("--methods") + 1:words.index("--no-plots")]
    names = {m["name"] for m in tomllib.loads(scenario.read_text())["methods"]}
    assert methods and set(methods) <= names, set(methods) - names
