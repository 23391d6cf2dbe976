"""Contract tests from the catalog: every registered task, objective, limit and resolver,
built from its catalog declaration through a scenario file, on the paper's two arms and the
Panda. An entry registered tomorrow is tested by these the moment it is registered:

- tasks: row shapes, and the Jacobian against finite differences of the error;
- objectives: the gradient (and the Hessian where it has one) against finite differences;
- limits: a box with lower <= upper and no NaN, rows G (m, nv) and h (m,) finite, all of them
  satisfied by the start at rest; at the acceleration level only where declared;
- resolvers: each declared capability honoured (acceleration level, hard limits, objectives,
  levels, QP solver) and each undeclared one refused by the file reader with the field;
- every declared parameter: its range refused at each end, with the field named, and its
  ends accepted where they are valid.

An entry is built from its parameters' defaults; a parameter without a default gets a value
from its declared range or choices. One that cannot be built that way fails, saying what it
must declare: nothing is skipped.
"""

from __future__ import annotations

import copy
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from clikqp.app.catalog import LIMITS, OBJECTIVES, RESOLVERS, TASKS
from clikqp.app.methods import build_job, method_solvers, objective_terms, run_method
from clikqp.app.registry import Entry, Parameter, Registry
from clikqp.app.scenario import Scenario, parse_scenario
from clikqp.app.scenario.build import build_limits, build_task
from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError, ScenarioError
from clikqp.resolvers.acceleration import acceleration_box
from tests.objectives.derivative_check import check_objective_derivatives
from tests.test_jacobians import check_task_jacobian

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TASK_FILES = Path(__file__).resolve().parents[2] / "tasks"
PANDA_ACCELERATION = [859.4367, 429.7183, 572.9578, 716.1972, 859.4367, 1145.9156, 1145.9156]
FAR_BALL = {"type": "sphere", "name": "far", "center": [5.0, 5.0, 5.0], "radius": 0.1}


def _base(file_name: str, collision: bool = True, **robot: Any) -> dict[str, Any]:
    """Return a shipped file's document with what any entry may need (velocity and
    acceleration limits, collision geometry unless told), a 20-step run and no methods yet."""
    document = tomllib.loads((TASK_FILES / file_name).read_text())
    document["robot"].update(robot)
    if collision:
        document.setdefault("obstacles", [FAR_BALL])
        document.setdefault("collision", {"link_radius": 0.02}
                            if document["robot"]["type"] != "urdf" else {})
    document["simulation"]["duration"] = 20 * document["simulation"]["dt"]
    if "tasks" in document:  # the first task alone, as [task]
        document["task"] = {k: v for k, v in document.pop("tasks")[0].items()
                            if k not in ("name", "trajectory")}
    document.pop("defaults", None)
    document["methods"] = []
    return document


ARMS: dict[str, Callable[[], dict[str, Any]]] = {
    "planar": lambda: _base("paper_planar3_obstacle.toml",
                            acceleration_limit=[1000.0, 1000.0, 1000.0]),
    "spatial": lambda: _base("paper_spatial4.toml"),
    "panda": lambda: _base("panda_obstacle.toml", acceleration_limit=PANDA_ACCELERATION),
}


# What an entry may need of the robot (a capability it declares), the robot that has it, and
# the words of the refusal on the robots that have not.
NEEDS: dict[str, tuple[str, str]] = {
    "masses": ("panda", "no masses"),
    "floating_base": ("g1", "no floating root joint"),
}
# The G1 for what needs a floating base (without collision geometry: 0.9 s to build).
OTHER_ARMS: dict[str, Callable[[], dict[str, Any]]] = {
    "g1": lambda: _base("g1_reach.toml", collision=False),
}


def lacks(entry: Entry, document: dict[str, Any]) -> str | None:
    """Return the refusal's words if the document's robot lacks what the entry needs."""
    robot = document["robot"]
    for need, (_, words) in NEEDS.items():
        if not entry.can(need):
            continue
        if need == "masses" and robot["type"] != "urdf":
            return words
        if need == "floating_base" and robot.get("root_joint") != "free_flyer":
            return words
    return None


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request) -> tuple[str, dict[str, Any]]:
    return request.param, ARMS[request.param]()


def sample(parameter: Parameter) -> Any:
    """Return a valid value of a parameter: its default, else one from its range/choices."""
    if parameter.default is not ...:
        return parameter.default
    if parameter.choices:
        return parameter.choices[0]
    if parameter.kind == "boolean":
        return False
    if parameter.kind in ("number", "integer"):
        low, high = parameter.minimum, parameter.maximum
        if low is not None and high is not None:
            value = (low + high) / 2.0
        elif low is not None:
            value = low + 1.0
        elif high is not None:
            value = high - 1.0
        else:
            value = 1.0
        return int(np.ceil(value)) if parameter.kind == "integer" else value
    raise AssertionError(f"parameter {parameter.name!r} has no default, range or choices: "
                         "declare a default or choices so that it can be built")


def required(entry: Entry, document: dict[str, Any] | None = None) -> dict[str, Any]:
    """Return the file fields an entry needs: its parameters without a default (from their
    ranges), then what its catalog `example` gives on the document's robot at its start."""
    fields = {p.name: sample(p) for p in entry.parameters
              if p.default is ... and (entry.example is None or p.choices or p.kind != "string")}
    if entry.example is not None and document is not None:
        fields.update(entry.example(_start(document)))
    return fields


_STARTS: dict[str, Configuration] = {}


def _start(document: dict[str, Any]) -> Configuration:
    """Return the document's robot at its start (read once per robot and start)."""
    key = json.dumps([document["robot"], document["start"], document.get("angles")],
                     sort_keys=True)
    if key not in _STARTS:
        scenario = load(with_method(document, resolver=first("objectives")))
        _STARTS[key] = Configuration(scenario.model, scenario.q0)
    return _STARTS[key]


def refused(words: str, run: Callable[[], Any]) -> None:
    """Assert that an entry is refused by name on a robot that lacks what it needs."""
    with pytest.raises(ClikqpError, match=words):
        run()


def _registered(registry: Registry) -> list[str]:
    return list(registry.names())


def load(document: dict[str, Any], name: str = "contract") -> Scenario:
    return parse_scenario(copy.deepcopy(document), Path(f"{name}.toml"))


def built_from_declaration(what: str, arm_name: str, build: Callable[[], Any]) -> Any:
    """Return build(); fail saying what the entry must declare if it cannot be built."""
    try:
        return build()
    except (ClikqpError, KeyError, TypeError, ValueError) as exc:
        pytest.fail(
            f"{what} cannot be built from its catalog declaration on the {arm_name} arm: "
            f"{type(exc).__name__}: {exc}. Every field its builder reads must be a declared "
            "Parameter with a default (or a range or choices to take a value from), and it "
            "must build on the paper's arms and the Panda from those values."
        )


def with_method(document: dict[str, Any], **row: Any) -> dict[str, Any]:
    document = copy.deepcopy(document)
    document["methods"] = [{"name": "contract", **row}]
    return document


def first(capability: str, *more: str) -> str:
    """Return the first registered resolver that declares every capability given."""
    return next(e.name for e in RESOLVERS if all(e.can(c) for c in (capability, *more)))


def inside(model, rng: np.random.Generator, margin: float = 0.1) -> np.ndarray:
    """Return a random configuration inside the joint ranges (finite ones shrunk)."""
    lower = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    upper = np.where(np.isfinite(model.upper), model.upper, np.pi)
    span = upper - lower
    return model.from_joint_positions(rng.uniform(lower + margin * span, upper - margin * span))


# --------------------------------------------------------------------------------- tasks
@pytest.mark.parametrize("name", _registered(TASKS))
def test_every_task_gives_rows_of_its_size_and_the_derivative_of_its_error(arm, name):
    arm_name, base = arm
    entry = TASKS.entry(name)
    document = copy.deepcopy(base)
    document["task"] = {"type": name, **required(entry, base)}
    if any(p.name == "gain" for p in entry.parameters) and "gain" not in document["task"]:
        document["task"]["gain"] = base["task"]["gain"]
    document = with_method(document, resolver=first("objectives"))

    def make():
        scenario = load(document)
        task = build_task(scenario, scenario.task_spec)
        task.set_target_from_configuration(Configuration(scenario.model, scenario.q0))
        return scenario, task

    missing = lacks(entry, base)
    if missing:
        refused(missing, make)
        return
    scenario, task = built_from_declaration(f"task '{name}'", arm_name, make)
    model = scenario.model
    rng = np.random.default_rng(7)
    for q in (scenario.q0, inside(model, rng), inside(model, rng)):
        config = Configuration(model, q)
        task.set_target_from_configuration(config)
        jacobian, velocity = task.compute(config)
        assert jacobian.shape == (task.dim, model.nv) and velocity.shape == (task.dim,), name
        assert task.compute_error(config).shape == (task.dim,), name
        assert np.isfinite(jacobian).all() and np.isfinite(velocity).all(), name
        if entry.can("regulariser"):  # rows J qdot = 0 on the velocity: no error to follow
            assert not task.compute_error(config).any() and not velocity.any(), name
            continue
        check_task_jacobian(task, model, q)
        if task.acceleration_problem() is None:  # its acceleration rows: same J, sized a
            jacobian = jacobian.copy()
            config.set_velocity(rng.normal(size=model.nv))
            rows, acceleration = task.compute_acceleration(config)
            assert acceleration.shape == (task.dim,) and np.isfinite(acceleration).all(), name
            np.testing.assert_allclose(rows, jacobian, rtol=1e-12, atol=1e-12, err_msg=name)


# ---------------------------------------------------------------------------- objectives
@pytest.mark.parametrize("name", _registered(OBJECTIVES))
def test_every_objective_gradient_and_hessian_are_the_derivatives_of_its_value(arm, name):
    arm_name, base = arm
    entry = OBJECTIVES.entry(name)
    document = with_method(base, resolver=first("objectives"), objective=name, k0=1.0,
                           **required(entry, base))

    def make(order: int) -> tuple[Scenario, list]:
        document["methods"][0]["order"] = order
        scenario = load(document)
        tasks, _ = scenario.make_tasks()
        return scenario, objective_terms(scenario, scenario.methods[0], tasks[0])

    scenario, terms = built_from_declaration(f"objective '{name}'", arm_name, lambda: make(1))
    objective = terms[0].objective
    rng = np.random.default_rng(8)
    for _ in range(2):  # the Hessian too, where the objective has one
        check_objective_derivatives(objective, scenario.model, inside(scenario.model, rng),
                                    rtol=1e-5, atol=1e-6)
    if getattr(objective, "has_hessian", True):
        assert make(2)[1][0].order == 2
    else:  # order 2 (Newton) is refused by name
        with pytest.raises(ClikqpError, match=f"'{name}' has no Hessian"):
            make(2)


# -------------------------------------------------------------------------------- limits
@pytest.mark.parametrize("name", _registered(LIMITS))
def test_every_limit_is_ordered_finite_sized_and_met_by_the_start_at_rest(arm, name):
    arm_name, base = arm
    check_limit(name, arm_name, base)


@pytest.mark.parametrize("need", sorted(NEEDS))
def test_an_entry_that_needs_more_of_the_robot_is_tested_on_a_robot_that_has_it(need):
    arm_name = NEEDS[need][0]
    base = (ARMS.get(arm_name) or OTHER_ARMS[arm_name])()
    for name in (e.name for e in LIMITS if e.can(need)):
        check_limit(name, arm_name, base)
    for entry in (e for e in TASKS if e.can(need)):
        document = copy.deepcopy(base)
        document["task"] = {"type": entry.name, **required(entry, base)}
        if any(p.name == "gain" for p in entry.parameters):
            document["task"].setdefault("gain", 10.0)
        scenario = built_from_declaration(f"task '{entry.name}'", arm_name, lambda d=document:
                                          load(with_method(d, resolver=first("objectives"))))
        task = build_task(scenario, scenario.task_spec)
        config = Configuration(scenario.model, scenario.q0)
        task.set_target_from_configuration(config)
        check_task_jacobian(task, scenario.model, scenario.q0)


def load_limit(name: str, base: dict[str, Any]) -> tuple[Scenario, Any]:
    """Return the scenario of one method row with the limit, and the limit built once."""
    entry = LIMITS.entry(name)
    document = with_method(base, resolver=first("limits"), limits=[name],
                           **required(entry, base))
    scenario = load(document)
    (limit,) = build_limits(scenario, scenario.methods[0])
    return scenario, limit


def check_limit(name: str, arm_name: str, base: dict[str, Any]) -> None:
    """Check the limit's contract on the document's robot (or its refusal by name there)."""
    entry = LIMITS.entry(name)
    missing = lacks(entry, base)
    if missing:  # refused when built or at its first rows
        def first_rows() -> None:
            scenario, limit = load_limit(name, base)
            config = Configuration(scenario.model, scenario.q0)
            limit.check_model(scenario.model.nv)
            if limit.has_box:
                limit.write(config, scenario.dt, np.empty((2, scenario.model.nv)))
            if limit.gives_rows:
                limit.inequalities(config, scenario.dt)

        refused(missing, first_rows)
        return
    scenario, limit = built_from_declaration(f"limit '{name}'", arm_name,
                                             lambda: load_limit(name, base))
    model, dt = scenario.model, scenario.dt
    limit.check_model(model.nv)
    config = Configuration(model, scenario.q0)  # at rest
    assert limit.has_box or limit.gives_rows, f"limit '{name}' gives neither a box nor rows"
    if limit.has_box:
        bounds = np.full((2, model.nv), np.nan)
        limit.write(config, dt, bounds)
        assert not np.isnan(bounds).any(), f"{name}: NaN bounds {bounds.tolist()}"
        assert (bounds[0] <= bounds[1]).all(), f"{name}: lower above upper {bounds.tolist()}"
        assert (bounds[0] <= 0.0).all() and (bounds[1] >= 0.0).all(), (
            f"{name}: the start at rest (qdot = 0) is outside the box {bounds.tolist()}")
    rows = limit.inequalities(config, dt) if limit.gives_rows else None
    if rows is not None:
        G, h = rows
        assert G.ndim == 2 and G.shape[1] == model.nv and h.shape == (G.shape[0],), name
        assert np.isfinite(G).all() and np.isfinite(h).all(), name
        assert (h >= 0.0).all(), f"{name}: qdot = 0 violates rows with h = {h.tolist()}"


@pytest.mark.parametrize("name", _registered(LIMITS))
def test_a_limit_runs_at_the_acceleration_level_only_if_it_declares_it(name):
    base = ARMS["planar"]()
    entry = LIMITS.entry(name)
    document = with_method(base, resolver=first("limits", "acceleration"), limits=[name],
                           resolution="acceleration",
                           **({} if entry.can("masses") else required(entry, base)))
    if not entry.can("acceleration"):
        with pytest.raises(ScenarioError, match=f"the {name} limit has no acceleration level"
                           ) as caught:
            load(document)
        assert caught.value.field == "methods[0].limits"
        return
    scenario = built_from_declaration(f"limit '{name}'", "planar", lambda: load(document))
    box = acceleration_box(build_limits(scenario, scenario.methods[0]))
    assert box is not None
    bounds = np.full((2, scenario.model.nv), np.nan)
    box.write(Configuration(scenario.model, scenario.q0), scenario.dt, bounds)  # at rest
    assert not box.nonviable.any() and not np.isnan(bounds).any(), bounds.tolist()
    assert (bounds[0] <= 0.0).all() and (bounds[1] >= 0.0).all(), bounds.tolist()
    run, _ = run_method(scenario, scenario.methods[0],
                        method_solvers(scenario, scenario.methods[0])[0])
    assert run.resolution == "acceleration" and np.isfinite(run.q).all()


# ----------------------------------------------------------------------------- resolvers
CAPABILITY_ROWS: dict[str, tuple[dict[str, Any], str, str]] = {
    # capability: (the method fields that need it, the field refused, the refusal's words)
    "acceleration": ({"resolution": "acceleration"}, "resolution", "has no acceleration level"),
    "limits": ({"limits": ["position", "velocity"]}, "limits", "has no hard bounds"),
    "objectives": ({"objective": "om_a", "k0": 1.0}, "objective", "takes no objectives"),
    "levels": ({"levels": [["task"], ["objective"]]}, "levels", "has no levels"),
}


def test_every_capability_a_resolver_may_declare_is_tested():
    declared = {c for entry in RESOLVERS for c in entry.capabilities}
    assert declared <= {*CAPABILITY_ROWS, "qp_solver"}, (
        f"capabilities {sorted(declared - {*CAPABILITY_ROWS, 'qp_solver'})} have no contract "
        "test: add them to CAPABILITY_ROWS")


@pytest.mark.parametrize("capability", sorted(CAPABILITY_ROWS))
@pytest.mark.parametrize("name", _registered(RESOLVERS))
def test_a_resolver_honours_what_it_declares_and_is_refused_what_it_does_not(
    arm, name, capability
):
    arm_name, base = arm
    entry = RESOLVERS.entry(name)
    fields, refused, words = CAPABILITY_ROWS[capability]
    document = with_method(base, resolver=name, **fields, **required(entry, base))
    if not entry.can(capability):
        with pytest.raises(ScenarioError, match=f"the {name} resolver {words}") as caught:
            load(document)
        assert caught.value.field == f"methods[0].{refused}"
        return
    scenario = built_from_declaration(f"resolver '{name}' with {fields}", arm_name,
                                      lambda: load(document))
    spec = scenario.methods[0]
    solver = method_solvers(scenario, spec)[0]
    job = build_job(scenario, spec, solver)
    run, record = run_method(scenario, spec, solver, job=job)
    assert np.isfinite(run.q).all() and record["max_error_m"] < 0.05, record
    if capability == "acceleration":
        assert job.resolver.level == "acceleration" and run.resolution == "acceleration"
        assert run.joint_velocity is not None
    if capability == "limits":
        assert max(record["violation_deg"]) <= 1e-9, record["violation_deg"]
        assert max(record["velocity_violation_deg_s"]) <= 1e-6, record
    if capability == "objectives":
        assert spec.objectives and spec.objectives[0].kind == "om_a"


@pytest.mark.parametrize("name", _registered(RESOLVERS))
def test_a_resolver_runs_on_a_qp_solver_exactly_when_it_declares_one(name):
    base = ARMS["planar"]()
    entry = RESOLVERS.entry(name)
    scenario = load(with_method(base, resolver=name, **required(entry, base)))
    solvers = method_solvers(scenario, scenario.methods[0])
    assert solvers == (scenario.solvers if entry.can("qp_solver") else ("numpy",))


# ---------------------------------------------------------------------------- parameters
def _parameter_cases() -> list[tuple[str, str, Parameter]]:
    cases = []
    for registry in (TASKS, OBJECTIVES, LIMITS, RESOLVERS):
        for entry in registry:
            for parameter in entry.parameters:
                cases.append((registry.kind, entry.name, parameter))
    return cases


def _place(kind: str, entry: str, parameter: Parameter, value: Any) -> tuple[dict, str]:
    """Return a document with `value` for the parameter, and its field path (the planar
    arm's, the Panda's for an entry that needs masses)."""
    registry = {"task": TASKS, "objective": OBJECTIVES, "limit": LIMITS, "resolver": RESOLVERS}
    declared = registry[kind].entry(entry)
    base = ARMS["panda" if declared.can("masses") else "planar"]()
    if kind == "task":
        task = {"type": entry, **required(declared, base), parameter.name: value}
        if any(p.name == "gain" for p in declared.parameters):
            task.setdefault("gain", base["task"]["gain"])
        base["task"] = task
        return with_method(base, resolver=first("objectives")), f"task.{parameter.name}"
    row: dict[str, Any] = {"resolver": first("objectives", "limits")}
    if kind == "resolver":
        row["resolver"] = entry
    elif kind == "objective":
        row.update(objective=entry, k0=1.0)
    elif kind == "limit":
        row["limits"] = [entry]
    row.update(required(declared, base))
    row[parameter.name] = value
    return with_method(base, **row), f"methods[0].{parameter.name}"


def _ends(parameter: Parameter) -> list[tuple[Any, bool]]:
    """Return (value, valid) pairs at each end of the parameter's declared range."""
    ends: list[tuple[Any, bool]] = []
    if parameter.choices:
        bad = "not-a-choice" if parameter.kind == "string" else max(parameter.choices) + 1
        ends += [(parameter.choices[0], True), (parameter.choices[-1], True), (bad, False)]
    if parameter.kind == "number":
        low, high = parameter.minimum, parameter.maximum
        if low is not None:
            step = 0.5 * max(1.0, abs(low))
            ends += [(low, not parameter.exclusive_minimum), (low - step, False),
                     (low + step if high is None else (low + high) / 2, True)]
        if high is not None:
            ends += [(high, True), (high + 0.5 * max(1.0, abs(high)), False)]
    return ends


PARAMETERS = _parameter_cases()
RANGED = [(k, e, p) for k, e, p in PARAMETERS if _ends(p)]


def test_every_parameter_has_a_default_or_a_range_to_take_one_from():
    """A number without a declared range is unbounded (nothing to check at its ends), but
    every parameter must give the tests a value to build its entry with: its default, its
    range or choices, or the entry's `example`."""
    registry = {"task": TASKS, "objective": OBJECTIVES, "limit": LIMITS, "resolver": RESOLVERS}
    for kind, entry, parameter in PARAMETERS:
        if registry[kind].entry(entry).example is not None and parameter.kind == "string":
            continue  # the example names it (a frame, a joint list)
        try:
            sample(parameter)
        except AssertionError as exc:
            raise AssertionError(f"{kind} '{entry}': {exc}; or declare example=") from None


@pytest.mark.parametrize(("kind", "entry", "parameter"), RANGED,
                         ids=[f"{k}-{e}-{p.name}" for k, e, p in RANGED])
def test_every_parameter_range_is_enforced_at_both_ends(kind, entry, parameter):
    for value, valid in _ends(parameter):
        document, field = _place(kind, entry, parameter, value)
        if valid:
            built_from_declaration(f"{kind} '{entry}' with {parameter.name} = {value!r}",
                                   "planar", lambda document=document: load(document))
            continue
        with pytest.raises(ScenarioError) as caught:
            load(document)
        assert caught.value.field == field, (value, str(caught.value))
        assert "must be" in str(caught.value) or "expected one of" in str(caught.value)
