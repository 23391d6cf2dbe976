"""Malformed sweep specs: each names the file and the field before any run, the same way
through `load_spec` and through `clikqp sweep` in process (one error line, its exit code)."""

from __future__ import annotations

from functools import partial
from pathlib import Path

from clikqp.app.cli import main
from clikqp.app.sweep.spec import load_spec
from clikqp.errors import ClikqpError, ScenarioError, SolverNotAvailableError
from tests.bad_inputs._common import TASKS, one_error_line
from tests.bad_inputs.cases import Case, captured_streams, register

AREA = "sweep specs"
BASE = f'''name = "bad"
seed = 1
runs = 2

[[arms]]
scenario = "{TASKS / 'paper_planar3.toml'}"

[curve]
period = 0.2
semi_axis = [0.05, 0.1]

[defaults]
k0 = 250.0

[[methods]]
name = "OM B p=6"
resolver = "projected_gradient"
objective = "om_b"
p = 6
'''


def _run_spec(text: str, workdir: Path) -> str:
    """Try a spec both ways: raise the library's error after checking that the command line
    printed exactly it on one line, with its exit code, and ran nothing."""
    path = workdir / "bad_sweep.toml"
    path.write_text(text)
    out = workdir / "out"
    with captured_streams() as (_, err):
        code = main(["sweep", str(path), "--out", str(out), "--quiet", "--no-plots"])
    try:
        spec = load_spec(path)
    except ClikqpError as exc:
        line = one_error_line(err.getvalue())
        if line != f"clikqp: error: {exc}" or code != exc.exit_code:
            raise AssertionError(f"the CLI (exit {code}: {line}) differs from the library "
                                 f"({type(exc).__name__}: {exc})") from exc
        if (out / "runs.parquet").exists():
            raise AssertionError("a run started before the spec was checked") from exc
        raise
    return f"loads ({len(spec.jobs)} jobs per run)"


def spec_case(label: str, old: str, new: str, field: str,
              error: type[ClikqpError] = ScenarioError) -> Case:
    """A case that edits the base spec once (old -> new); the error must name `field`."""
    if old not in BASE:
        raise AssertionError(f"edit target not in the base spec: {old!r}")
    text = BASE.replace(old, new, 1)
    fragment = f"field '{field}" if error is ScenarioError else field
    return Case(f"sweep spec: {label}", AREA, partial(_run_spec, text), error, fragment)


register(
    spec_case("no seed", "seed = 1\n", "", "seed"),
    spec_case("runs = 0", "runs = 2", "runs = 0", "runs"),
    spec_case('runs = "many"', "runs = 2", 'runs = "many"', "runs"),
    spec_case("an unknown field", "seed = 1", "seed = 1\nrepeats = 3", "repeats"),
    spec_case("an unknown [curve] field", "[curve]", "[curve]\nradius = 0.1", "curve.radius"),
    spec_case("semi_axis low above high", "semi_axis = [0.05, 0.1]", "semi_axis = [0.3, 0.1]",
              "curve.semi_axis"),
    spec_case("semi_axis of three numbers", "semi_axis = [0.05, 0.1]",
              "semi_axis = [0.05, 0.1, 0.2]", "curve.semi_axis"),
    spec_case("a negative period", "period = 0.2", "period = -1.0", "curve.period"),
    spec_case("a period shorter than 4 steps", "period = 0.2", "period = 0.002", "curve.period"),
    spec_case("start margin of one half", "[curve]", "[start]\nmargin = 0.5\n\n[curve]",
              "start.margin"),
    spec_case("an arm of an unknown type", "[[arms]]\n", '[[arms]]\ntype = "delta"\n',
              "arms[0].type"),
    spec_case("an arm's scenario file missing", "paper_planar3.toml", "no_such_file.toml",
              "arms[0].scenario"),
    spec_case("random planar arm of one link",
              f'scenario = "{TASKS / "paper_planar3.toml"}"',
              'type = "random_planar"\nlinks = [1, 3]', "arms[0].links"),
    spec_case("random planar arm with a zero link length",
              f'scenario = "{TASKS / "paper_planar3.toml"}"',
              'type = "random_planar"\nlink_length = [0.0, 0.3]', "arms[0].link_length"),
    spec_case("no methods", "[[methods]]", "[[nomethods]]", "methods"),
    spec_case("a method with p = 1 (OM B needs p >= 2)", "p = 6", "p = 1", "methods[0].p"),
    spec_case("a method with an unknown resolver", 'resolver = "projected_gradient"',
              'resolver = "magic"', "methods[0].resolver"),
    spec_case("a method with hard limits on the projected gradient", "p = 6",
              'p = 6\nlimits = ["position"]', "methods[0].limits"),
    spec_case("an unknown solver", "runs = 2", 'runs = 2\nsolvers = ["cplex"]',
              "QP solver 'cplex' is not available", SolverNotAvailableError),
    spec_case("a task gain range below zero", "[defaults]", "[gains]\ntask = [-1.0, 5.0]\n\n"
              "[defaults]", "gains.task"),
    spec_case("summary claim_rate of 1", "[defaults]", "[summary]\nclaim_rate = 1.0\n\n"
              "[defaults]", "summary.claim_rate"),
)
