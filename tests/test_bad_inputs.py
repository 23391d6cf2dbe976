"""Bad input never ends in a traceback: a typed error, its exit code, one line naming the cause.

Scenario files are broken one way at a time and run through the command line in process
(`clikqp.cli.main`) and through the library (`load_scenario` + `run_method`); library inputs
(targets, configurations, limits, solvers) are broken directly. Every case that runs adds a
row to `docs/bad_inputs.md`, written by this module when all of its cases ran: the table is
what the suite observed, not a promise. A Hypothesis fuzz mutates the shipped scenario files
and asserts that each mutation either loads or raises ScenarioError.

A gap found here is pinned by an xfail(strict=True) test until it is fixed; its row shows what
the user gets meanwhile (none is open now).
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clikqp.cli import main
from clikqp.configuration import Configuration
from clikqp.errors import (
    ClikqpError,
    InfeasibleQPError,
    ModelInputError,
    NonFiniteError,
    ScenarioError,
    SolverFailureError,
    SolverNotAvailableError,
    StartOutsideLimitsError,
    StepError,
)
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.methods import method_solvers, run_method
from clikqp.models.planar import PlanarArm
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.qp import available_solvers, make_backend
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.scenario import load_scenario, parse_scenario
from clikqp.simulation import simulate
from clikqp.tasks.position import PositionTask
from clikqp.trajectories import ClosedCurve, Sample, Trajectory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
TABLE_PATH = ROOT / "docs" / "bad_inputs.md"
PLANAR_TEXT = (TASKS / "paper_planar3.toml").read_text()
# The same scenario over 50 steps, so that errors met while running come fast.
BASE = PLANAR_TEXT.replace("duration = 4.0", "duration = 0.05")
assert BASE != PLANAR_TEXT

# ----------------------------------------------------------------------------------------------
# The table of what the user gets, written from the cases that ran
# ----------------------------------------------------------------------------------------------

ROW_ORDER: list[str] = []  # every case label, in the order of the table
ROWS: dict[str, tuple[str, str, str]] = {}  # label -> (exception, exit code, message)


def row(label: str) -> str:
    """Register a table row (at import time) and return its label."""
    assert label not in ROW_ORDER, label
    ROW_ORDER.append(label)
    return label


def record(label: str, outcome: BaseException | str, message: str | None = None) -> None:
    """Store what the user got for a case: a typed error, an untyped one, or a plain result."""
    if isinstance(outcome, ClikqpError):
        kind, code = type(outcome).__name__, str(outcome.exit_code)
    elif isinstance(outcome, BaseException):
        kind, code = f"{type(outcome).__name__} (untyped: a traceback)", "1"
    else:
        kind, code = outcome, "0"
    text = message if message is not None else ("" if isinstance(outcome, str) else str(outcome))
    ROWS[label] = (kind, code, text)


def _markdown_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ").strip()


def write_table() -> None:
    """Write docs/bad_inputs.md from ROWS, in ROW_ORDER."""
    lines = [
        "# Bad inputs and what the user gets",
        "",
        "Written by `tests/test_bad_inputs.py` from the cases it ran (do not edit by hand).",
        "Scenario-file cases are run as `clikqp run bad.toml --no-plots`; the message is the",
        "line printed on stderr, and the exit code is the command's. Library cases call the",
        "Python API; the message is `str(exception)`. A row whose exception is marked",
        "*untyped* would be a known gap (pinned by an xfail test in the module).",
        "",
        "| input tried | exception | exit code | message |",
        "|---|---|---|---|",
    ]
    for label in ROW_ORDER:
        kind, code, message = ROWS[label]
        lines.append(
            f"| {_markdown_cell(label)} | {_markdown_cell(kind)} | {code} | "
            f"{_markdown_cell(message)} |"
        )
    TABLE_PATH.parent.mkdir(parents=True, exist_ok=True)
    TABLE_PATH.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module", autouse=True)
def bad_inputs_table():
    """After the module: write the table, but only if every case ran (no partial tables)."""
    yield
    if all(label in ROWS for label in ROW_ORDER):
        write_table()


# ----------------------------------------------------------------------------------------------
# Running a scenario file both ways
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BadFile:
    """A scenario file broken one way: edits (old -> new, once each) of the planar base."""

    label: str
    edits: tuple[tuple[str, str], ...]
    error: type[ClikqpError]
    field: str | None = None  # the ScenarioError field; None for errors met while running
    prepend: str = ""
    text: str | None = None  # the whole file, instead of edits


def _urdf(robot_lines: str) -> tuple[str, str]:
    return ('type = "planar"\nlink_lengths = [0.5, 0.4, 0.3]', robot_lines)


LOWER = "lower = [-360, -160, -160]"
VELOCITY = "velocity_limit = [180, 180, 180]"

BAD_FILES = [
    BadFile(row("file: malformed TOML (unclosed list)"), (), ScenarioError, "(syntax)",
            text="name = [unclosed\n"),
    BadFile(row("file: a key given twice (dt)"),
            (("dt = 0.001", "dt = 0.001\ndt = 0.002"),), ScenarioError, "(syntax)"),
    BadFile(row("file: [start] given as a number (start = 5)"),
            (("[start]\nq = [180, -90, -90]", ""),), ScenarioError, "start",
            prepend="start = 5\n"),
    BadFile(row('wrong type: dt = "fast"'), (("dt = 0.001", 'dt = "fast"'),),
            ScenarioError, "simulation.dt"),
    BadFile(row('wrong type: link_lengths = "long"'),
            (("link_lengths = [0.5, 0.4, 0.3]", 'link_lengths = "long"'),),
            ScenarioError, "robot.link_lengths"),
    BadFile(row('wrong type: a start angle is a string, q = [180, "x", -90]'),
            (("q = [180, -90, -90]", 'q = [180, "x", -90]'),), ScenarioError, "start.q"),
    BadFile(row("wrong type: task gain = true"), (("gain = 100.0", "gain = true"),),
            ScenarioError, "task.gain"),
    BadFile(row("wrong type: a method name is a number"),
            (('name = "free"', "name = 3"),), ScenarioError, "methods[0].name"),
    BadFile(row('wrong type: p = "six"'), (("p = 6", 'p = "six"'),),
            ScenarioError, "methods[4].p"),
    BadFile(row("missing key: simulation.duration"), (("duration = 0.05", ""),),
            ScenarioError, "simulation.duration"),
    BadFile(row("missing key: task.gain"), (("gain = 100.0", ""),), ScenarioError, "task.gain"),
    BadFile(row("missing key: robot.type"), (('type = "planar"', ""),),
            ScenarioError, "robot.type"),
    BadFile(row("missing table: [trajectory]"),
            (('[trajectory]\ntype = "closed_curve"', "[nothing]"),), ScenarioError, "trajectory"),
    BadFile(row("missing key: a method's resolver"),
            (('name = "free"\nresolver = "projected_gradient"', 'name = "free"'),),
            ScenarioError, "methods[0].resolver"),
    BadFile(row('unknown method: resolver = "magic"'),
            (('resolver = "projected_gradient"', 'resolver = "magic"'),),
            ScenarioError, "methods[0].resolver"),
    BadFile(row('unknown objective: objective = "om_z"'),
            (('objective = "om_a"', 'objective = "om_z"'),), ScenarioError, "methods[1].objective"),
    BadFile(row('unknown limit: limits = ["position", "torque"]'),
            (('limits = ["position", "velocity"]', 'limits = ["position", "torque"]'),),
            ScenarioError, "methods[5].limits"),
    BadFile(row('unknown on_failure policy: on_failure = "retry"'),
            (('name = "QP free + bounds"', 'name = "QP free + bounds"\non_failure = "retry"'),),
            ScenarioError, "methods[5].on_failure"),
    BadFile(row("unknown field at the top: bogus = 1"), (), ScenarioError, "bogus",
            prepend="bogus = 1\n"),
    BadFile(row('unknown field in [robot]: color = "red"'),
            (('type = "planar"', 'type = "planar"\ncolor = "red"'),), ScenarioError, "robot.color"),
    BadFile(row('unknown angle unit: angles = "grad"'),
            (('angles = "deg"', 'angles = "grad"'),), ScenarioError, "angles"),
    BadFile(row("negative dt: dt = -0.001"), (("dt = 0.001", "dt = -0.001"),),
            ScenarioError, "simulation.dt"),
    BadFile(row("zero dt: dt = 0"), (("dt = 0.001", "dt = 0"),), ScenarioError, "simulation.dt"),
    BadFile(row("duration shorter than one step"), (("duration = 0.05", "duration = 0.0001"),),
            ScenarioError, "simulation.duration"),
    BadFile(row("empty limits: lower = []"), ((LOWER, "lower = []"),), ScenarioError,
            "robot.lower"),
    BadFile(row("empty robot: link_lengths = []"),
            (("link_lengths = [0.5, 0.4, 0.3]", "link_lengths = []"),),
            ScenarioError, "robot.link_lengths"),
    BadFile(row("too few limits: lower = [-360, -160]"), ((LOWER, "lower = [-360, -160]"),),
            ScenarioError, "robot.lower"),
    BadFile(row("NaN (TOML nan): dt = nan"), (("dt = 0.001", "dt = nan"),),
            ScenarioError, "simulation.dt"),
    BadFile(row("NaN (TOML nan): q = [nan, -90, -90]"),
            (("q = [180, -90, -90]", "q = [nan, -90, -90]"),), ScenarioError, "start.q"),
    BadFile(row("NaN (TOML nan): task gain = nan"), (("gain = 100.0", "gain = nan"),),
            ScenarioError, "task.gain"),
    BadFile(row("NaN (TOML nan): trajectory center = [nan, 0.4, 0.0]"),
            (("center = [0.0, 0.4, 0.0]", "center = [nan, 0.4, 0.0]"),),
            ScenarioError, "trajectory.center"),
    BadFile(row("NaN (TOML nan): k0 = nan in [defaults]"), (("k0 = 250.0", "k0 = nan"),),
            ScenarioError, "methods[0].k0"),
    BadFile(row("infinite link length: link_lengths = [inf, 0.4, 0.3]"),
            (("link_lengths = [0.5, 0.4, 0.3]", "link_lengths = [inf, 0.4, 0.3]"),),
            ScenarioError, "robot.link_lengths"),
    BadFile(row("lower > upper: lower = [-360, 170, -160]"),
            ((LOWER, "lower = [-360, 170, -160]"),), ScenarioError, "robot"),
    BadFile(row("velocity limit 0: velocity_limit = [0, 180, 180]"),
            ((VELOCITY, "velocity_limit = [0, 180, 180]"),), ScenarioError, "robot"),
    BadFile(row("negative velocity limit: velocity_limit = [-1, 180, 180]"),
            ((VELOCITY, "velocity_limit = [-1, 180, 180]"),), ScenarioError, "robot"),
    BadFile(row('URDF path that does not exist: urdf = "nowhere.urdf"'),
            (_urdf('type = "urdf"\nurdf = "nowhere.urdf"\nend_frame = "tool0"'),),
            ScenarioError, "robot"),
    BadFile(row('unknown example robot: example_robot = "r2d2"'),
            (_urdf('type = "urdf"\nexample_robot = "r2d2"'),), ScenarioError, "robot"),
    BadFile(row('unknown end frame: example_robot = "ur5", end_frame = "nope"'),
            (_urdf('type = "urdf"\nexample_robot = "ur5"\nend_frame = "nope"'),),
            ScenarioError, "robot"),
    BadFile(row("OM B with p < 2: p = 1"), (("p = 2", "p = 1"),), ScenarioError, "methods[2].p"),
    BadFile(row("position_limit_gain > 1"),
            (('name = "QP free + bounds"',
              'name = "QP free + bounds"\nposition_limit_gain = 1.5'),),
            ScenarioError, "methods[5].position_limit_gain"),
    BadFile(row("two methods with the same name"), (('name = "OM A"', 'name = "free"'),),
            ScenarioError, "methods"),
    BadFile(row("hard limits on the projected gradient"),
            (('name = "free"\nresolver = "projected_gradient"',
              'name = "free"\nresolver = "projected_gradient"\nlimits = ["position"]'),),
            ScenarioError, "methods[0].limits"),
    # Met while running, not while loading.
    BadFile(row("start outside limits: q = [180, -170, -90] (q2 >= -160)"),
            (("q = [180, -90, -90]", "q = [180, -170, -90]"),), StartOutsideLimitsError),
    BadFile(row('unknown solver in a method: solver = "nope"'),
            (('name = "QP free + bounds"', 'name = "QP free + bounds"\nsolver = "nope"'),),
            SolverNotAvailableError),
    BadFile(row('unknown solver for the file: solvers = ["nope"]'),
            (('solvers = ["daqp"]', 'solvers = ["nope"]'),), SolverNotAvailableError),
]


def scenario_text(case: BadFile) -> str:
    if case.text is not None:
        return case.text
    text = BASE
    for old, new in case.edits:
        assert old in text, (case.label, old)
        text = text.replace(old, new, 1)
    return case.prepend + text


def run_library(path: Path) -> None:
    """Load a scenario file and run each of its methods, as `clikqp run` does."""
    scenario = load_scenario(path)
    for spec in scenario.methods:
        run_method(scenario, spec, method_solvers(scenario, spec)[0])


def run_cli(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Return (exit code, stderr) of `clikqp run FILE --no-plots` run in process."""
    code = main(["run", str(path), "--no-plots", "--out", str(tmp_path / "out")])
    return code, capsys.readouterr().err


def shown(message: str, tmp_path: Path) -> str:
    """Return a message with the temporary directory removed (stable table contents)."""
    return message.replace(str(tmp_path) + "/", "").replace(str(tmp_path), "")


def assert_one_error_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("clikqp: error: "), err
    return lines[0]


@pytest.mark.parametrize("case", BAD_FILES, ids=[c.label for c in BAD_FILES])
def test_a_bad_scenario_file_gives_one_typed_error_line_with_its_exit_code(
    case, tmp_path, capsys
):
    path = tmp_path / "bad.toml"
    path.write_text(scenario_text(case))
    with pytest.raises(ClikqpError) as info:
        run_library(path)
    error = info.value
    code, err = run_cli(path, tmp_path, capsys)
    line = assert_one_error_line(err)
    record(case.label, error, shown(line, tmp_path))
    assert type(error) is case.error, error
    assert code == error.exit_code != 0
    assert line == f"clikqp: error: {error}"
    if case.field is not None:
        assert isinstance(error, ScenarioError)
        assert error.field == case.field or error.field.startswith(case.field + "."), error.field
        assert f"{path}: field '{error.field}'" in line


RECOVER_START = row("start 5 deg outside the limits with outside_limits = 'recover' and "
                    "hard bounds (180 deg/s)")


def test_a_start_outside_limits_in_recover_mode_comes_back_at_the_velocity_limit(tmp_path):
    path = tmp_path / "recover.toml"
    path.write_text(BASE.replace(
        "q = [180, -90, -90]", 'q = [180, -165, -90]\noutside_limits = "recover"', 1
    ))
    scenario = load_scenario(path)
    spec = next(m for m in scenario.methods if m.name == "WQP OM A + bounds")
    run, metrics = run_method(scenario, spec, "daqp")
    relaxed = [e for e in run.events if e["kind"] == "relaxed_bounds"]
    record(RECOVER_START, "runs", f"{len(relaxed)} 'relaxed_bounds' events (q2) in the "
           "results, then the bounds hold")
    # 5 deg at 180 deg/s: 28 steps of 1 ms at the velocity limit, one event each.
    assert [e["step"] for e in relaxed] == list(range(len(relaxed))) and len(relaxed) >= 27
    assert all(e["joints"] == ["q2"] for e in relaxed)
    inside = np.flatnonzero(run.q[:, 1] >= scenario.model.lower[1])[0]
    np.testing.assert_allclose(np.diff(run.q[: inside + 1, 1]), np.deg2rad(180.0) * 1e-3)
    assert np.all(run.q[inside:, 1] >= scenario.model.lower[1] - 1e-9)
    assert metrics["events"] == run.events


def test_an_unknown_solver_lists_the_installed_ones(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace('solvers = ["daqp"]', 'solvers = ["nope"]'))
    with pytest.raises(ClikqpError) as info:
        run_library(path)
    assert "nope" in str(info.value)
    assert all(solver in str(info.value) for solver in available_solvers())


START_OUTSIDE = next(c for c in BAD_FILES if c.error is StartOutsideLimitsError)
UNKNOWN_SOLVER = next(c for c in BAD_FILES if c.label.startswith("unknown solver in a method"))


@pytest.mark.parametrize(
    ("case", "field"), [(START_OUTSIDE, "start.q"), (UNKNOWN_SOLVER, "methods[5].solver")],
    ids=["start outside limits", "unknown solver"],
)
def test_errors_in_a_file_found_while_running_still_name_the_file_and_field(
    case, field, tmp_path
):
    path = tmp_path / "bad.toml"
    path.write_text(scenario_text(case))
    with pytest.raises(ClikqpError) as info:
        run_library(path)
    assert str(path) in str(info.value) and field in str(info.value)


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        (LOWER, "lower = [-360, 170, -160]", "robot.lower"),
        (VELOCITY, "velocity_limit = [0, 180, 180]", "robot.velocity_limit"),
        ("cos = [[-0.2, 0.0, 0.0]]", "cos = [[nan, 0.0, 0.0]]", "trajectory.cos"),
    ],
)
def test_a_model_level_error_names_the_exact_field(old, new, field, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field.startswith(field)


# Gaps: inputs that load silently or end in a traceback today.
ORDER_FRACTION = row("order = 1.5 (not an integer)")
DEFAULTS_TYPO = row("unknown field in [defaults]: k00 = 3 (a typo)")
HUGE_DURATION = row("duration = 1e12 s (10^15 steps)")
NESTED_LEVELS = row('levels = [[["task"]]] (a list where a name is expected)')


def test_a_fractional_objective_order_is_a_scenario_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("order = 2", "order = 1.5", 1))
    try:
        load_scenario(path)
    except ScenarioError as exc:
        record(ORDER_FRACTION, exc, shown(str(exc), tmp_path))
        assert exc.field == "methods[6].order"
    else:
        record(ORDER_FRACTION, "loads (order 1 used)")
        pytest.fail("order = 1.5 was accepted")


def test_an_unknown_field_in_defaults_is_a_scenario_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("k0 = 250.0", "k0 = 250.0\nk00 = 3", 1))
    try:
        load_scenario(path)
    except ScenarioError as exc:
        record(DEFAULTS_TYPO, exc, shown(str(exc), tmp_path))
        assert "k00" in exc.field
    else:
        record(DEFAULTS_TYPO, "loads (the key is ignored)")
        pytest.fail("[defaults] k00 was accepted")


def test_a_duration_too_long_to_store_is_a_typed_error(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("duration = 0.05", "duration = 1e12", 1))
    try:
        code, err = run_cli(path, tmp_path, capsys)
    except MemoryError as exc:
        record(HUGE_DURATION, exc, str(exc))
        raise
    record(HUGE_DURATION, "exit", shown(err.strip(), tmp_path))
    assert_one_error_line(err)
    assert code != 0


def test_a_nested_list_in_levels_is_a_scenario_error(tmp_path):
    path = tmp_path / "bad.toml"
    text = BASE.replace(
        'name = "HQP OM A + bounds"', 'name = "HQP OM A + bounds"\nlevels = [[["task"]]]', 1
    )
    path.write_text(text)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        record(NESTED_LEVELS, exc, shown(str(exc), tmp_path))
    except Exception as exc:
        record(NESTED_LEVELS, exc, str(exc))
        raise
    else:
        record(NESTED_LEVELS, "loads")
        pytest.fail("a nested list in levels was accepted")


# ----------------------------------------------------------------------------------------------
# Fuzz: any mutation of a shipped scenario loads or raises ScenarioError
# ----------------------------------------------------------------------------------------------

SHIPPED = sorted(TASKS.glob("*.toml"))
FUZZ_ROW = row("fuzz (Hypothesis): shipped scenario files with a key deleted, a value of "
               "another type, an unknown key, a line deleted or the text truncated")

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
    st.text(max_size=8), st.sampled_from([float("nan"), float("inf"), -1.0, 0.0, 1e300]),
)
_values = st.recursive(
    _scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.text(max_size=6), inner, max_size=3
    ), max_leaves=6,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path in a parsed TOML document (list indices included)."""
    found = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        path = (*prefix, key)
        found.append(path)
        if isinstance(value, dict | list):
            found += _paths(value, path)
    return found


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        data = data[key]
    return data


@st.composite
def mutated_documents(draw: st.DrawFn) -> tuple[Path, dict[str, Any]]:
    path = draw(st.sampled_from(SHIPPED))
    data = tomllib.loads(path.read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        target = draw(st.sampled_from(paths))
        parent, key = _parent(data, target), target[-1]
        action = draw(st.sampled_from(["delete", "retype", "add"]))
        if action == "delete":
            del parent[key]
        elif action == "retype":
            parent[key] = draw(_values.filter(lambda v, old=parent[key]: type(v) is not type(old)))
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(_values)
        else:
            parent.append(draw(_values))
    return path, data


@settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(mutated_documents())
def test_a_mutated_scenario_document_loads_or_raises_a_scenario_error(document):
    path, data = document
    try:
        parse_scenario(data, path)
    except ScenarioError as exc:
        assert str(path) in str(exc) and exc.field
    except (StartOutsideLimitsError, SolverNotAvailableError) as exc:
        # A mutated unit or limit can put the start outside; both errors name file and field.
        assert str(path) in str(exc) and "field '" in str(exc)
    record(FUZZ_ROW, "ScenarioError or loads", "each mutation loads or raises ScenarioError "
           "(exit 2) naming the file and the field, or StartOutsideLimitsError (exit 4) / "
           "SolverNotAvailableError (exit 9) naming them")


@given(source=st.sampled_from(SHIPPED), data=st.data())
def test_a_truncated_or_line_deleted_scenario_file_loads_or_raises_a_scenario_error(
    source, data, tmp_path_factory
):
    lines = source.read_text().splitlines(keepends=True)
    if data.draw(st.booleans()):
        del lines[data.draw(st.integers(0, len(lines) - 1))]
        text = "".join(lines)
    else:
        text = "".join(lines)[: data.draw(st.integers(0, sum(map(len, lines))))]
    path = tmp_path_factory.mktemp("fuzz") / source.name
    path.write_text(text)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert str(path) in str(exc)
    except (StartOutsideLimitsError, SolverNotAvailableError) as exc:
        # Deleting `angles = "deg"` puts the start outside; both errors name file and field.
        assert str(path) in str(exc) and "field '" in str(exc)


# ----------------------------------------------------------------------------------------------
# Library inputs: targets, configurations, limits
# ----------------------------------------------------------------------------------------------


def planar_arm(velocity_limit: list[float] | None = None) -> PlanarArm:
    return PlanarArm(
        [0.5, 0.4, 0.3], np.deg2rad([-360, -160, -160]), np.deg2rad([360, 160, 160]),
        velocity_limit=velocity_limit,
    )


START = np.deg2rad([180.0, -90.0, -90.0])
ELLIPSE = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


def expect_error(label: str, error: type[BaseException], build: Callable[[], object]) -> None:
    """Assert that build() raises `error` (a ClikqpError) and record the row."""
    with pytest.raises(error) as info:
        build()
    record(label, info.value)


NAN_CENTER = row("ClosedCurve(center=[nan, 0.4, 0])")
INF_HARMONIC = row("ClosedCurve(cos=[[inf, 0, 0]])")
NAN_PERIOD = row("ClosedCurve(period=nan)")


def test_a_nan_or_inf_closed_curve_is_rejected_at_construction():
    expect_error(NAN_CENTER, ModelInputError, lambda: ClosedCurve(2.0, [np.nan, 0.4, 0.0]))
    expect_error(
        INF_HARMONIC, ModelInputError, lambda: ClosedCurve(2.0, [0, 0, 0], cos=[[np.inf, 0, 0]])
    )
    expect_error(NAN_PERIOD, ModelInputError, lambda: ClosedCurve(np.nan, [0.0, 0.4, 0.0]))


NAN_AMPLITUDE = row("ClosedCurve(rotation_amplitude=nan)")


def test_a_nan_rotation_amplitude_is_rejected_at_construction():
    expect_error(NAN_AMPLITUDE, ModelInputError,
                 lambda: ClosedCurve(2.0, [0.0, 0.4, 0.0], rotation_amplitude=float("nan")))


class NaNAfter(Trajectory):
    """The ellipse, but NaN (or inf) from time `after` (s) on."""

    period = 2.0

    def __init__(self, after: float, value: float = float("nan")) -> None:
        self.after, self.value = after, value

    def evaluate(self, t: float) -> Sample:
        exact = ELLIPSE.sample(t)  # an independent copy: the curve's cached one stays intact
        if t >= self.after - 1e-12:
            exact.position = np.full(3, self.value)
        return exact

    sample = evaluate


NAN_TARGET_PG = row("a trajectory that returns NaN from t = 0.5 s (projected gradient)")
INF_TARGET_WQP = row("a trajectory that returns inf from t = 0.5 s (weighted QP, daqp, bounds)")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(
    ("label", "make", "value"),
    [
        (NAN_TARGET_PG, lambda task: ProjectedGradient([task]), float("nan")),
        (INF_TARGET_WQP, lambda task: WeightedQP(
            [task], limits=[VelocityLimit([3.0] * 3)], solver="daqp"), float("inf")),
    ],
    ids=["projected_gradient-nan", "weighted_qp-inf"],
)
def test_nan_target_raises_a_typed_error_with_step_and_time(label, make, value):
    arm = planar_arm()
    task = PositionTask(NaNAfter(0.5, value), axes=("x", "y"), gain=100.0)
    with pytest.raises(StepError) as info:
        simulate(arm, make(task), START, task, duration=1.0, dt=0.01)
    record(label, info.value)
    assert info.value.step == 50 and info.value.time == pytest.approx(0.5)
    assert str(info.value).startswith("step 50, t=0.5 s: ")


NAN_TARGET_HOLD = row("a trajectory that returns inf from t = 0.5 s, weighted QP wrapped in "
                      "FallbackResolver(mode='hold')")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_nan_target_is_not_mistaken_for_a_solver_failure_that_a_hold_policy_hides():
    arm = planar_arm()
    task = PositionTask(NaNAfter(0.5, float("inf")), axes=("x", "y"), gain=100.0)
    qp = WeightedQP([task], limits=[VelocityLimit([3.0] * 3)], solver="daqp")
    resolver = FallbackResolver(qp, mode="hold")
    try:
        simulate(arm, resolver, START, task, duration=1.0, dt=0.01)
    except NonFiniteError as exc:
        record(NAN_TARGET_HOLD, exc)
        return
    record(NAN_TARGET_HOLD, "runs to the end, holding",
           f"{len(resolver.events)} hold events, the first: {resolver.events[0]['error']}")
    raise AssertionError("a NaN target was held through as a solver failure")


NAN_LAST_TARGET = row("a trajectory that returns NaN only at the last sample t = duration")


def test_a_nan_target_at_the_last_sample_is_not_returned_silently():
    arm = planar_arm()
    task = PositionTask(NaNAfter(1.0), axes=("x", "y"), gain=100.0)
    try:
        run = simulate(arm, ProjectedGradient([task]), START, task, duration=1.0, dt=0.01)
    except StepError as exc:
        record(NAN_LAST_TARGET, exc)
        return
    record(NAN_LAST_TARGET, "returns a RunResult",
           f"position_error[-1] = {run.position_error[-1]}, desired_position[-1] = "
           f"{run.desired_position[-1].tolist()}")
    pytest.fail("simulate returned NaN in its result")


WRONG_SHAPE_Q = row("q of shape (2,) for a 3-joint arm")
WRONG_RANK_Q = row("q of shape (3, 1)")
STRING_Q = row('q = "abc"')
NAN_Q = row("q = [nan, 0, 0]")
INF_Q = row("q = [0, inf, 0] passed to simulate")


def test_a_configuration_of_the_wrong_shape_type_or_value_is_rejected():
    arm = planar_arm()
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    expect_error(WRONG_SHAPE_Q, ModelInputError, lambda: Configuration(arm, np.zeros(2)))
    expect_error(WRONG_RANK_Q, ModelInputError, lambda: Configuration(arm, np.zeros((3, 1))))
    expect_error(STRING_Q, ModelInputError, lambda: Configuration(arm, "abc"))
    expect_error(NAN_Q, ModelInputError, lambda: Configuration(arm, [np.nan, 0.0, 0.0]))
    expect_error(INF_Q, ModelInputError, lambda: simulate(
        arm, ProjectedGradient([task]), np.array([0.0, np.inf, 0.0]), task, 0.1, 0.01
    ))


COMPLEX_Q = row("q = np.array([1j, 0, 0]) (complex dtype)")
TEXT_Q = row('q = ["1", "2", "3"] (strings)')


@pytest.mark.parametrize(
    ("label", "q"), [(COMPLEX_Q, np.array([1j, 0.0, 0.0])), (TEXT_Q, ["1", "2", "3"])],
    ids=["complex", "strings"],
)
def test_a_configuration_of_a_non_real_dtype_is_rejected(label, q):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
            config = Configuration(planar_arm(), q)
    except ModelInputError as exc:
        record(label, exc)
        return
    record(label, "accepted", f"q becomes {config.q.tolist()}")
    pytest.fail(f"{q!r} was accepted as {config.q}")


ZERO_VELOCITY_LIMIT = row("PlanarArm(velocity_limit=[0, 1, 1])")
NEGATIVE_VELOCITY_BOUND = row("VelocityLimit([1, -1, 1])")
NAN_VELOCITY_SCALE = row("VelocityLimit([1, 1, 1], scale=nan)")
BAD_POSITION_GAIN = row("PositionLimit(lower, upper, gain=0)")


def test_velocity_limits_must_be_positive():
    expect_error(ZERO_VELOCITY_LIMIT, ModelInputError, lambda: planar_arm([0.0, 1.0, 1.0]))
    expect_error(NEGATIVE_VELOCITY_BOUND, ModelInputError, lambda: VelocityLimit([1, -1, 1]))
    expect_error(
        NAN_VELOCITY_SCALE, ModelInputError, lambda: VelocityLimit([1, 1, 1], scale=np.nan)
    )
    arm = planar_arm()
    expect_error(
        BAD_POSITION_GAIN, ModelInputError, lambda: PositionLimit(arm.lower, arm.upper, gain=0.0)
    )


# ----------------------------------------------------------------------------------------------
# Solvers: infeasible steps, failures, missing solvers
# ----------------------------------------------------------------------------------------------

INFEASIBLE_LIBRARY = row("simulate(allow_start_outside_limits=True) from q2 5 deg below its "
                         "limit, 180 deg/s bounds, relax_bounds off")
START_OUTSIDE_LIBRARY = row("simulate from q2 5 deg below its limit")


def test_an_infeasible_step_raises_with_the_step_time_and_conflicting_joint():
    """Bounds conflict only outside the limits: allowed there, without relaxation."""
    arm = planar_arm(np.deg2rad([180.0] * 3).tolist())
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    q0 = np.deg2rad([180.0, -165.0, -90.0])
    with pytest.raises(InfeasibleQPError) as info:
        simulate(arm, WeightedQP([task], limits=limits), q0, task, duration=0.1, dt=1e-3,
                 allow_start_outside_limits=True)
    record(INFEASIBLE_LIBRARY, info.value)
    assert info.value.step == 0 and info.value.exit_code == 6
    assert "q2" in str(info.value) and "conflict" in str(info.value)
    expect_error(START_OUTSIDE_LIBRARY, StartOutsideLimitsError, lambda: simulate(
        arm, WeightedQP([task], limits=limits), q0, task, duration=0.1, dt=1e-3
    ))


def weighted_qp(solver: str = "daqp") -> tuple[PlanarArm, PositionTask, WeightedQP]:
    """The paper's planar arm and ellipse, a weighted QP with 3 rad/s velocity bounds."""
    arm = planar_arm()
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    return arm, task, WeightedQP([task], limits=[VelocityLimit([3.0] * 3)], solver=solver)


SOLVER_RAISES = row("QP backend raises SolverFailureError at t = 0.05 s (monkeypatched)")
SOLVER_NAN = row("QP backend returns NaN at t = 0.05 s (monkeypatched solve)")


def _failing_from(step: int, result: Callable[[np.ndarray], np.ndarray], solve: Callable):
    calls = {"n": 0}

    def patched(P, q, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > step:
            return result(q)
        return solve(P, q, *args, **kwargs)

    return patched


def _raise_failure(q: np.ndarray) -> np.ndarray:
    raise SolverFailureError("QP solver daqp failed (status monkeypatched)")


def test_a_solver_failure_raises_with_the_step_and_time(monkeypatch):
    arm, task, resolver = weighted_qp()
    monkeypatch.setattr(resolver.backend, "solve", _failing_from(5, _raise_failure,
                                                                 resolver.backend.solve))
    with pytest.raises(SolverFailureError) as info:
        simulate(arm, resolver, START, task, duration=0.1, dt=0.01)
    record(SOLVER_RAISES, info.value)
    assert info.value.step == 5 and str(info.value).startswith("step 5, t=0.05 s: ")


def test_a_solver_returning_nan_raises_a_non_finite_error_with_the_step(monkeypatch):
    arm, task, resolver = weighted_qp()
    nan = _failing_from(5, lambda q: np.full(q.size, np.nan), resolver.backend.solve)
    monkeypatch.setattr(resolver.backend, "solve", nan)
    with pytest.raises(NonFiniteError) as info:
        simulate(arm, resolver, START, task, duration=0.1, dt=0.01)
    record(SOLVER_NAN, info.value)
    assert info.value.step == 5 and "non-finite" in str(info.value)


DAQP_NAN = row("DAQP itself returns a NaN solution (monkeypatched daqp run)")
QPSOLVERS_RAISES = row("qpsolvers raises ValueError inside the quadprog backend")


def test_backends_turn_a_nan_or_raising_solver_into_a_solver_failure(monkeypatch):
    from clikqp.qp import daqp_backend, qpsolvers_backend

    P, q = np.eye(2), np.ones(2)
    backend = make_backend("daqp")
    monkeypatch.setattr(backend, "_run", lambda P, q, warm: (1, np.full(2, np.nan)))
    expect_error(DAQP_NAN, SolverFailureError, lambda: backend.solve(P, q))
    assert isinstance(backend, daqp_backend.DaqpBackend)

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("matrix G is not positive definite")

    monkeypatch.setattr(qpsolvers_backend.qpsolvers, "solve_problem", broken)
    quadprog = make_backend("quadprog", fast=False)
    expect_error(QPSOLVERS_RAISES, SolverFailureError, lambda: quadprog.solve(P, q))
    assert "ValueError" in ROWS[QPSOLVERS_RAISES][2]


MISSING_SOLVER = row('make_backend("nope")')


def test_a_missing_solver_lists_the_installed_ones():
    expect_error(MISSING_SOLVER, SolverNotAvailableError, lambda: make_backend("nope"))
    message = ROWS[MISSING_SOLVER][2]
    assert "'nope'" in message
    assert all(name in message for name in available_solvers())
    with pytest.raises(SolverNotAvailableError):
        weighted_qp("nope")


DAQP_TWICE = row("the daqp backend asked to solve an unconstrained QP a second time")


def test_the_daqp_backend_solves_an_unconstrained_qp_twice():
    """It once failed its warm update without constraint rows (every weighted QP without
    limits then failed at step 1)."""
    backend = make_backend("daqp")
    P, q = np.eye(2), np.array([1.0, -2.0])
    np.testing.assert_allclose(backend.solve(P, q), [-1.0, 2.0])
    try:
        second = backend.solve(P, q)
    except ClikqpError as exc:
        record(DAQP_TWICE, exc)
        raise
    record(DAQP_TWICE, "solved", str(second.tolist()))
    np.testing.assert_allclose(second, [-1.0, 2.0])


PIQP_READ_ONLY = row("hierarchical QP with hard bounds and solver piqp")


@pytest.mark.skipif("piqp" not in available_solvers(), reason="piqp is not installed")
def test_a_hierarchical_qp_with_piqp_and_bounds_gives_a_finite_step_or_a_typed_error():
    """hierarchical_qp.py clips the backend's returned array in place; piqp's was read-only
    (a ValueError traceback) until the qpsolvers backend returned its own copy."""
    from clikqp.resolvers.hierarchical_qp import HierarchicalQP

    arm = planar_arm([3.0] * 3)
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    resolver = HierarchicalQP([[task], [term]], limits, solver="piqp")
    try:
        qdot = resolver.velocity(Configuration(arm, START), 0.0, 1e-3)
    except ClikqpError as exc:
        record(PIQP_READ_ONLY, exc)
        return
    except Exception as exc:
        record(PIQP_READ_ONLY, exc)
        raise
    record(PIQP_READ_ONLY, "finite step", str(np.round(qdot, 6).tolist()))
    assert np.all(np.isfinite(qdot))


# ----------------------------------------------------------------------------------------------
# FallbackResolver: a failed step falls back to another solver or holds, and is recorded
# ----------------------------------------------------------------------------------------------


class Scripted(Resolver):
    """A resolver that fails (raises `error`, or returns NaN) at chosen times, else moves."""

    def __init__(self, fail_at: set[float], error: Exception | None, name: str = "scripted"):
        self.fail_at, self.error, self.name = fail_at, error, name
        self.resets = 0
        self.calls: list[float] = []

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        self.calls.append(t)
        if any(abs(t - f) < 1e-9 for f in self.fail_at):
            if self.error is None:
                return np.full(config.nq, np.nan)
            raise self.error
        return np.full(config.nq, 0.1 if self.name == "scripted" else 0.2)

    def reset(self) -> None:
        self.resets += 1


def _fallback_run(resolver: Resolver):
    arm = planar_arm()
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    return simulate(arm, resolver, START, task, duration=0.05, dt=0.01)


def test_a_failed_step_is_solved_by_the_fallback_and_recorded():
    primary = Scripted({0.02}, SolverFailureError("QP solver daqp failed (status 7)"))
    fallback = Scripted(set(), None, name="other")
    resolver = FallbackResolver(primary, fallback)
    run = _fallback_run(resolver)
    steps = np.diff(run.q, axis=0) / 0.01
    np.testing.assert_allclose(steps[:, 0], [0.1, 0.1, 0.2, 0.1, 0.1])
    assert resolver.events == [{
        "time": 0.02, "kind": "fallback_solver", "error": "QP solver daqp failed (status 7)",
        "error_type": "SolverFailureError",
    }]
    assert fallback.calls == [0.02]


def test_hold_mode_keeps_the_position_on_an_infeasible_step_and_records_it():
    primary = Scripted({0.01, 0.03}, InfeasibleQPError("joint velocity bounds conflict"))
    resolver = FallbackResolver(primary, mode="hold")
    run = _fallback_run(resolver)
    steps = np.diff(run.q, axis=0) / 0.01
    np.testing.assert_allclose(steps[:, 0], [0.1, 0.0, 0.1, 0.0, 0.1])
    assert [(e["time"], e["kind"], e["error_type"]) for e in resolver.events] == [
        (0.01, "hold", "InfeasibleQPError"), (0.03, "hold", "InfeasibleQPError")
    ]


def test_a_non_finite_primary_velocity_counts_as_a_solver_failure():
    resolver = FallbackResolver(Scripted({0.0}, None), mode="hold")
    run = _fallback_run(resolver)
    assert np.all(np.isfinite(run.q))
    assert resolver.events[0]["error_type"] == "SolverFailureError"
    assert "non-finite" in resolver.events[0]["error"]


def test_when_the_fallback_fails_too_hold_mode_holds_and_the_other_mode_raises():
    failure = SolverFailureError("primary failed")
    holding = FallbackResolver(
        Scripted({0.02}, failure), Scripted({0.02}, InfeasibleQPError("fallback failed")),
        mode="hold",
    )
    _fallback_run(holding)
    assert holding.events == [{
        "time": 0.02, "kind": "hold", "error": "primary failed",
        "error_type": "SolverFailureError", "fallback_error": "fallback failed",
        "fallback_error_type": "InfeasibleQPError",
    }]
    raising = FallbackResolver(
        Scripted({0.02}, SolverFailureError("primary failed")),
        Scripted({0.02}, InfeasibleQPError("fallback failed")),
    )
    with pytest.raises(InfeasibleQPError, match=r"^step 2, t=0.02 s: fallback failed$"):
        _fallback_run(raising)


def test_errors_that_are_not_solver_failures_are_not_hidden():
    resolver = FallbackResolver(
        Scripted({0.01}, NonFiniteError("singular task Jacobian")), mode="hold"
    )
    with pytest.raises(NonFiniteError, match="step 1"):
        _fallback_run(resolver)
    assert resolver.events == []


def test_reset_resets_both_resolvers_and_starts_a_new_event_list():
    primary, fallback = Scripted({0.0}, SolverFailureError("x")), Scripted(set(), None, "other")
    resolver = FallbackResolver(primary, fallback)
    _fallback_run(resolver)  # simulate resets first
    first_run_events = resolver.events
    assert len(first_run_events) == 1
    resolver.reset()
    assert resolver.events == [] and len(first_run_events) == 1
    assert primary.resets >= 2 and fallback.resets == 2


def test_the_fallback_resolver_rejects_an_unknown_mode_or_a_missing_fallback():
    with pytest.raises(ModelInputError, match="mode"):
        FallbackResolver(Scripted(set(), None), mode="retry")
    with pytest.raises(ModelInputError, match="needs a fallback"):
        FallbackResolver(Scripted(set(), None), None, mode="fallback_solver")


def test_a_daqp_run_with_every_solve_failing_matches_the_quadprog_run(monkeypatch):
    arm, task, _ = weighted_qp("daqp")
    objective = [ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)]
    limits = [VelocityLimit([3.0] * 3)]
    primary = WeightedQP([task], objective, limits, solver="daqp")
    monkeypatch.setattr(primary.backend, "solve", _failing_from(0, _raise_failure, None))
    fallback = WeightedQP([task], objective, limits, solver="quadprog")
    resolver = FallbackResolver(primary, fallback)
    run = simulate(arm, resolver, START, task, duration=0.2, dt=0.01)
    reference = simulate(arm, WeightedQP([task], objective, limits, solver="quadprog"), START,
                         task, duration=0.2, dt=0.01)
    np.testing.assert_allclose(run.q, reference.q, atol=1e-9)
    assert len(resolver.events) == 20
    assert {e["kind"] for e in resolver.events} == {"fallback_solver"}


def test_the_wrapped_resolvers_own_events_are_not_lost_behind_the_wrapper():
    arm = planar_arm(np.deg2rad([180.0] * 3).tolist())
    task = PositionTask(ELLIPSE, axes=("x", "y"), gain=100.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    q0 = np.deg2rad([180.0, -165.0, -90.0])

    def run_with(resolver: Resolver):
        return simulate(arm, resolver, q0, task, duration=0.05, dt=1e-3,
                        allow_start_outside_limits=True)

    bare = run_with(WeightedQP([task], limits=limits, relax_bounds=True))
    wrapped = run_with(FallbackResolver(
        WeightedQP([task], limits=limits, relax_bounds=True), mode="hold"
    ))
    assert len(bare.events) > 20 and {e["kind"] for e in bare.events} == {"relaxed_bounds"}
    assert wrapped.events == bare.events
    np.testing.assert_array_equal(wrapped.q, bare.q)


ON_FAILURE_HOLD = row('on_failure = "hold" in a scenario, every QP solve failing')


def test_a_scenario_on_failure_policy_wraps_the_resolver_and_reports_events(
    tmp_path, monkeypatch
):
    from clikqp.qp import daqp_backend

    path = tmp_path / "hold.toml"
    path.write_text(BASE.replace(
        'name = "QP free + bounds"', 'name = "QP free + bounds"\non_failure = "hold"', 1
    ))
    monkeypatch.setattr(
        daqp_backend.DaqpBackend, "solve", lambda self, *a, **k: _raise_failure(np.zeros(1))
    )
    scenario = load_scenario(path)
    spec = next(m for m in scenario.methods if m.name == "QP free + bounds")
    try:
        run, metrics = run_method(scenario, spec, "daqp")
    except ClikqpError as exc:
        record(ON_FAILURE_HOLD, exc)
        raise
    record(ON_FAILURE_HOLD, "runs, holding q0",
           f"{len(metrics['events'])} 'hold' events in the results, one per step")
    assert len(run.events) == 50 and metrics["events"] == run.events
    assert [e["step"] for e in run.events] == list(range(50))
    assert all(e["kind"] == "hold" and e["error_type"] == "SolverFailureError"
               for e in run.events)
    np.testing.assert_array_equal(run.q, np.broadcast_to(scenario.q0, run.q.shape))

