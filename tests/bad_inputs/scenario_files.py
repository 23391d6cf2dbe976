"""Scenario files broken one way at a time, run by `clikqp run bad.toml --no-plots` in process
and by the library (`load_scenario` + `run_method`); both must give the same typed error."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario
from clikqp.errors import (
    ClikqpError,
    ModelInputError,
    NonFiniteError,
    ScenarioError,
    SolverFailureError,
    SolverNotAvailableError,
    StartOutsideLimitsError,
)
from clikqp.qp import daqp_backend
from tests.bad_inputs._common import PLANAR_TEXT, edited, run_file
from tests.bad_inputs.cases import Case, register

AREA = "scenario file"
LOWER = "lower = [-360, -160, -160]"
VELOCITY = "velocity_limit = [180, 180, 180]"
LINKS = "link_lengths = [0.5, 0.4, 0.3]"


def _robot(robot_lines: str) -> tuple[str, str]:
    return ('type = "planar"\n' + LINKS, robot_lines)


def _method(name: str, line: str) -> tuple[str, str]:
    """An edit adding a line to the method named `name`."""
    return (f'name = "{name}"', f'name = "{name}"\n{line}')


def _run_text(text: str, workdir: Path) -> str:
    return run_file(workdir, text)


def file_case(
    label: str,
    edits: tuple[tuple[str, str], ...] = (),
    error: type[ClikqpError] | None = ScenarioError,
    field: str | None = None,
    prepend: str = "",
    text: str | None = None,
    fragment: str = "",
    gap: str | None = None,
) -> Case:
    """A case that writes the base scenario with `edits` (or `text`) and runs it both ways;
    a ScenarioError's message must name `field` (a prefix of the reported field)."""
    source = text if text is not None else edited(edits, prepend)
    if field is not None:
        fragment = f"field '{field}"
    return Case(label, AREA, partial(_run_text, source), error, fragment, gap)


register(
    file_case("file: malformed TOML (unclosed list)", text="name = [unclosed\n",
              field="(syntax)"),
    file_case("file: a key given twice (dt)", (("dt = 0.001", "dt = 0.001\ndt = 0.002"),),
              field="(syntax)"),
    file_case("file: [start] given as a number (start = 5)",
              (("[start]\nq = [180, -90, -90]", ""),), field="start", prepend="start = 5\n"),
    file_case('wrong type: dt = "fast"', (("dt = 0.001", 'dt = "fast"'),), field="simulation.dt"),
    file_case('wrong type: link_lengths = "long"', ((LINKS, 'link_lengths = "long"'),),
              field="robot.link_lengths"),
    file_case('wrong type: a start angle is a string, q = [180, "x", -90]',
              (("q = [180, -90, -90]", 'q = [180, "x", -90]'),), field="start.q"),
    file_case("wrong type: task gain = true", (("gain = 100.0", "gain = true"),),
              field="task.gain"),
    file_case("wrong type: a method name is a number", (('name = "free"', "name = 3"),),
              field="methods[0].name"),
    file_case('wrong type: p = "six"', (("p = 6", 'p = "six"'),), field="methods[4].p"),
    file_case("missing key: simulation.duration", (("duration = 0.05", ""),),
              field="simulation.duration"),
    file_case("missing key: task.gain", (("gain = 100.0", ""),), field="task.gain"),
    file_case("missing key: robot.type", (('type = "planar"', ""),), field="robot.type"),
    file_case("missing table: [trajectory]",
              (('[trajectory]\ntype = "closed_curve"', "[nothing]"),), field="trajectory"),
    file_case("missing key: a method's resolver",
              (('name = "free"\nresolver = "projected_gradient"', 'name = "free"'),),
              field="methods[0].resolver"),
    file_case('unknown method: resolver = "magic"',
              (('resolver = "projected_gradient"', 'resolver = "magic"'),),
              field="methods[0].resolver"),
    file_case('unknown objective: objective = "om_z"',
              (('objective = "om_a"', 'objective = "om_z"'),), field="methods[1].objective"),
    file_case('unknown limit: limits = ["position", "torque"]',
              (('limits = ["position", "velocity"]', 'limits = ["position", "torque"]'),),
              field="methods[5].limits"),
    file_case('unknown on_failure policy: on_failure = "retry"',
              (_method("QP free + bounds", 'on_failure = "retry"'),),
              field="methods[5].on_failure"),
    file_case("unknown field at the top: bogus = 1", field="bogus", prepend="bogus = 1\n"),
    file_case('unknown field in [robot]: color = "red"',
              (('type = "planar"', 'type = "planar"\ncolor = "red"'),), field="robot.color"),
    file_case('unknown angle unit: angles = "grad"', (('angles = "deg"', 'angles = "grad"'),),
              field="angles"),
    file_case("negative dt: dt = -0.001", (("dt = 0.001", "dt = -0.001"),),
              field="simulation.dt"),
    file_case("zero dt: dt = 0", (("dt = 0.001", "dt = 0"),), field="simulation.dt"),
    file_case("duration shorter than one step", (("duration = 0.05", "duration = 0.0001"),),
              field="simulation.duration"),
    file_case("empty limits: lower = []", ((LOWER, "lower = []"),), field="robot.lower"),
    file_case("empty robot: link_lengths = []", ((LINKS, "link_lengths = []"),),
              field="robot.link_lengths"),
    file_case("too few limits: lower = [-360, -160]", ((LOWER, "lower = [-360, -160]"),),
              field="robot.lower"),
    file_case("NaN (TOML nan): dt = nan", (("dt = 0.001", "dt = nan"),), field="simulation.dt"),
    file_case("NaN (TOML nan): q = [nan, -90, -90]",
              (("q = [180, -90, -90]", "q = [nan, -90, -90]"),), field="start.q"),
    file_case("NaN (TOML nan): task gain = nan", (("gain = 100.0", "gain = nan"),),
              field="task.gain"),
    file_case("NaN (TOML nan): trajectory center = [nan, 0.4, 0.0]",
              (("center = [0.0, 0.4, 0.0]", "center = [nan, 0.4, 0.0]"),),
              field="trajectory.center"),
    file_case("NaN (TOML nan): k0 = nan in [defaults]", (("k0 = 250.0", "k0 = nan"),),
              field="methods[0].k0"),
    file_case("infinite link length: link_lengths = [inf, 0.4, 0.3]",
              ((LINKS, "link_lengths = [inf, 0.4, 0.3]"),), field="robot.link_lengths"),
    file_case("lower > upper: lower = [-360, 170, -160]",
              ((LOWER, "lower = [-360, 170, -160]"),), field="robot.lower"),
    file_case("velocity limit 0: velocity_limit = [0, 180, 180]",
              ((VELOCITY, "velocity_limit = [0, 180, 180]"),), field="robot.velocity_limit"),
    file_case("negative velocity limit: velocity_limit = [-1, 180, 180]",
              ((VELOCITY, "velocity_limit = [-1, 180, 180]"),), field="robot.velocity_limit"),
    file_case('URDF path that does not exist: urdf = "nowhere.urdf"',
              (_robot('type = "urdf"\nurdf = "nowhere.urdf"\nend_frame = "tool0"'),),
              field="robot"),
    file_case('unknown example robot: example_robot = "r2d2"',
              (_robot('type = "urdf"\nexample_robot = "r2d2"'),), field="robot"),
    file_case('unknown end frame: example_robot = "ur5", end_frame = "nope"',
              (_robot('type = "urdf"\nexample_robot = "ur5"\nend_frame = "nope"'),),
              field="robot"),
    file_case("OM B with p < 2: p = 1", (("p = 2", "p = 1"),), field="methods[2].p"),
    file_case("position_limit_gain > 1",
              (_method("QP free + bounds", "position_limit_gain = 1.5"),),
              field="methods[5].position_limit_gain"),
    file_case("two methods with the same name", (('name = "OM A"', 'name = "free"'),),
              field="methods"),
    file_case("hard limits on the projected gradient",
              (('name = "free"\nresolver = "projected_gradient"',
                'name = "free"\nresolver = "projected_gradient"\nlimits = ["position"]'),),
              field="methods[0].limits"),
    file_case("order = 1.5 (not an integer)", (("order = 2", "order = 1.5"),),
              field="methods[6].order"),
    file_case("unknown field in [defaults]: k00 = 3 (a typo)",
              (("k0 = 250.0", "k0 = 250.0\nk00 = 3"),), field="defaults.k00"),
    file_case('levels = [[["task"]]] (a list where a name is expected)',
              (_method("HQP OM A + bounds", 'levels = [[["task"]]]'),), field="methods[8]"),
    file_case("duration = 1e12 s (10^15 steps)", (("duration = 0.05", "duration = 1e12"),),
              field="simulation.duration"),
    # Met while running, not while loading.
    file_case("start outside limits: q = [180, -170, -90] (q2 >= -160)",
              (("q = [180, -90, -90]", "q = [180, -170, -90]"),), StartOutsideLimitsError,
              fragment="field 'start.q'"),
    file_case('unknown solver in a method: solver = "nope"',
              (_method("QP free + bounds", 'solver = "nope"'),), SolverNotAvailableError,
              fragment="field 'methods[5].solver'"),
    file_case('unknown solver for the file: solvers = ["nope"]',
              (('solvers = ["daqp"]', 'solvers = ["nope"]'),), SolverNotAvailableError,
              fragment="field 'solvers'"),
)


# ----------------------------------------------------------------------------------------------
# Files that run: a documented result
# ----------------------------------------------------------------------------------------------


def recover_start(workdir: Path) -> str:
    """A start 5 deg below q2's limit, recovered at the 180 deg/s velocity bound."""
    path = workdir / "recover.toml"
    path.write_text(edited((("q = [180, -90, -90]",
                             'q = [180, -165, -90]\noutside_limits = "recover"'),)))
    scenario = load_scenario(path)
    spec = next(m for m in scenario.methods if m.name == "WQP OM A + bounds")
    run, metrics = run_method(scenario, spec, "daqp")
    relaxed = [e for e in run.events if e["kind"] == "relaxed_bounds"]
    # 5 deg at 180 deg/s: 28 steps of 1 ms at the velocity limit, one event each.
    assert [e["step"] for e in relaxed] == list(range(len(relaxed))) and len(relaxed) >= 27
    assert all(e["joints"] == ["q2"] for e in relaxed)
    inside = np.flatnonzero(run.q[:, 1] >= scenario.model.lower[1])[0]
    np.testing.assert_allclose(np.diff(run.q[: inside + 1, 1]), np.deg2rad(180.0) * 1e-3)
    assert np.all(run.q[inside:, 1] >= scenario.model.lower[1] - 1e-9)
    assert metrics["events"] == run.events
    return f"runs: {len(relaxed)} 'relaxed_bounds' events (q2) in the results, then the bounds hold"


def hold_when_every_solve_fails(workdir: Path) -> str:
    """on_failure = "hold" with every daqp solve failing: the run holds q0 and says so."""
    from unittest import mock

    path = workdir / "hold.toml"
    path.write_text(edited((_method("QP free + bounds", 'on_failure = "hold"'),)))

    def failing(self: object, *args: object, **kwargs: object) -> None:
        raise SolverFailureError("QP solver daqp failed (status monkeypatched)")

    scenario = load_scenario(path)
    spec = next(m for m in scenario.methods if m.name == "QP free + bounds")
    with mock.patch.object(daqp_backend.DaqpBackend, "solve", failing):
        run, metrics = run_method(scenario, spec, "daqp")
    assert len(run.events) == 50 and metrics["events"] == run.events
    assert [e["step"] for e in run.events] == list(range(50))
    assert all(e["kind"] == "hold" and e["error_type"] == "SolverFailureError"
               for e in run.events)
    np.testing.assert_array_equal(run.q, np.broadcast_to(scenario.q0, run.q.shape))
    return f"runs, holding q0: {len(metrics['events'])} 'hold' events in the results, one per step"


register(
    Case("start 5 deg outside the limits with outside_limits = 'recover' and hard bounds "
         "(180 deg/s)", AREA, recover_start, None, "relaxed_bounds"),
    Case('on_failure = "hold" in a scenario, every QP solve failing', AREA,
         hold_when_every_solve_fails, None, "'hold' events"),
)


# ----------------------------------------------------------------------------------------------
# Numerics in a file: steps, periods and large parameters
# ----------------------------------------------------------------------------------------------

register(
    file_case("duration = 0.0505 s, not a whole number of 1 ms steps",
              (("duration = 0.05", "duration = 0.0505"),), ScenarioError,
              field="simulation.duration"),
    file_case("duration = 0.0505 s: the message names the nearest whole durations",
              (("duration = 0.05", "duration = 0.0505"),), ScenarioError,
              fragment="not a whole number of steps of dt = 0.001 s (50.5 steps); use "
              "duration = 0.05 s or 0.051 s"),
    file_case("trajectory period = 0.0005 s, shorter than one step",
              (("period = 2.0", "period = 0.0005"),), ModelInputError,
              fragment="period = 0.0005 s is shorter than one step dt = 0.001 s"),
    file_case("trajectory period = 0.0025 s (2.5 steps: a 400 Hz ellipse)",
              (("period = 2.0", "period = 0.0025"),), NonFiniteError,
              fragment="joint-motion guard"),
    file_case("dt = 1e-300 (10^297 steps)", (("dt = 0.001", "dt = 1e-300"),),
              field="simulation.duration"),
    file_case("OM B with p = 1000 (its gradient once underflowed to zero)",
              (("p = 6", "p = 1000"),), None, fragment="loads and runs"),
    file_case("OM B with p = 1e308", (("p = 6", "p = 1e308"),), None,
              fragment="loads and runs"),
    file_case("OM B with p = inf", (("p = 6", "p = inf"),), field="methods[4].p"),
    file_case("regularization = 1e200 (finite, large)",
              (_method("WQP OM A", "regularization = 1e200"),), None, fragment="loads and runs"),
    file_case("negative k0 = -1 in [defaults]", (("k0 = 250.0", "k0 = -1.0"),),
              field="methods[0].k0"),
    file_case("task gain = 0 (no feedback)", (("gain = 100.0", "gain = 0.0"),),
              field="task.gain"),
    file_case("negative task gain = -100", (("gain = 100.0", "gain = -100.0"),),
              field="task.gain"),
    file_case("start.q with 4 angles for a 3-joint arm",
              (("q = [180, -90, -90]", "q = [180, -90, -90, 0]"),), field="start.q"),
    file_case("upper with 4 numbers for a 3-joint arm",
              (("upper = [360, 160, 160]", "upper = [360, 160, 160, 10]"),),
              field="robot.upper"),
    file_case("velocity_limit with 2 numbers", ((VELOCITY, "velocity_limit = [180, 180]"),),
              field="robot.velocity_limit"),
    file_case("a zero link length: link_lengths = [0.5, 0.0, 0.3]",
              ((LINKS, "link_lengths = [0.5, 0.0, 0.3]"),), field="robot"),
    file_case('task axes = ["x", "w"]', (('axes = ["x", "y"]', 'axes = ["x", "w"]'),),
              field="task.axes"),
    file_case("task axes = [] (no rows)", (('axes = ["x", "y"]', "axes = []"),),
              field="task.axes"),
    file_case("trajectory cos with 2 numbers: cos = [[-0.2, 0.0]]",
              (("cos = [[-0.2, 0.0, 0.0]]", "cos = [[-0.2, 0.0]]"),), field="trajectory.cos"),
    file_case("negative period: period = -2", (("period = 2.0", "period = -2.0"),),
              field="trajectory.period"),
    file_case("damping = -0.1 on a projected gradient",
              (_method("OM A", "damping = -0.1"),), field="methods[1].damping"),
    file_case("velocity_limit_scale = 0", (_method("QP free + bounds",
                                                   "velocity_limit_scale = 0.0"),),
              field="methods[5].velocity_limit_scale"),
    file_case("position_limit_margin = -0.1", (_method("QP free + bounds",
                                                       "position_limit_margin = -0.1"),),
              field="methods[5].position_limit_margin"),
    file_case("negative posture_gain = -1", (_method("OM A", "posture_gain = -1.0"),),
              field="methods[1].posture_gain"),
    file_case('an unknown level name: levels = [["task"], ["speed"]]',
              (_method("HQP OM A + bounds", 'levels = [["task"], ["speed"]]'),),
              field="methods[8].levels"),
    file_case("regularization = 0", (_method("WQP OM A", "regularization = 0.0"),),
              field="methods[6].regularization"),
    file_case("the whole file is empty", text="", field="robot"),
    file_case("a method table that is empty ([[methods]] with no key)",
              prepend="", text=PLANAR_TEXT.replace("duration = 4.0", "duration = 0.05")
              + "\n[[methods]]\n", field=f"methods[{PLANAR_TEXT.count('[[methods]]')}]"),
)
