"""A scenario file's fields, read once into the frozen specifications of `spec.py`.

Every field is checked here from what the catalog entries declare (names, parameters and
their ranges, capabilities), with errors naming the file and the field; nothing but the
robot model and the trajectories is built. Angles are radians unless the file says
`angles = "deg"`; lengths are metres, times seconds.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.catalog import LIMITS, OBJECTIVES, RESOLVERS, TASKS
from clikqp.app.registry import Entry, Parameter
from clikqp.app.scenario.collision import check_collision_methods, read_collision
from clikqp.app.scenario.reader import (
    FieldReader,
    check_document,
    did_you_mean,
    is_number,
    naming,
    read_document,
)
from clikqp.app.scenario.robot import read_robot
from clikqp.app.scenario.spec import MethodSpec, ObjectiveSpec, Scenario, TaskSpec
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, ScenarioError, SolverNotAvailableError
from clikqp.models.base import RobotModel
from clikqp.qp import available_solvers
from clikqp.simulation import MAX_STEPS, check_start, step_count
from clikqp.trajectories import ClosedCurve, Trajectory

RESOLUTIONS = ("velocity", "acceleration")
_CORE_METHOD_FIELDS = {
    "name", "resolver", "objective", "objectives", "k0", "order", "limits", "solver",
    "posture_gain", "levels", "on_failure", "fallback_solver", "resolution",
}
# The top-level fields of a sweep spec (clikqp.app.sweep.spec) that a scenario file never
# has: a document with one of them and no [robot] is a sweep spec, not a scenario.
SWEEP_FIELDS = ("arms", "runs", "seed", "chunk_runs", "curve", "gains")
# The tables of a scenario that a sweep spec never has (it takes them from its arms' files).
SCENARIO_FIELDS = ("robot", "trajectory", "task", "tasks")


def load_scenario(path: str | Path) -> Scenario:
    """Return the Scenario in a TOML file.

    Args:
        path: the scenario file.

    Returns:
        The scenario, every field checked.

    Raises:
        ScenarioError: naming the file and the field.
    """
    path = Path(path)
    return parse_scenario(read_document(path), path)


def _wrap_model_errors(root: FieldReader, key: str, build: Callable[[], Any]) -> Any:
    return naming(root.path, root.field(key), build)


def _check_not_a_sweep(root: FieldReader) -> None:
    """Raise ScenarioError naming `clikqp sweep` if the document is a sweep spec."""
    found = [key for key in SWEEP_FIELDS if root.has(key)]
    if found and not any(root.has(key) for key in SCENARIO_FIELDS):
        raise root.fail(
            found[0], "this is a sweep spec, not a scenario file (it has "
            f"{found} and no [robot]); run it with `clikqp sweep {root.path}`",
        )


def parse_scenario(data: dict[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Return the Scenario described by a parsed TOML document.

    Args:
        data: the TOML document.
        path: the file it came from (named by every error).

    Returns:
        The scenario.

    Raises:
        ScenarioError: naming the file and the field.
    """
    path = Path(path)
    check_document(data, path)
    root = FieldReader(path, data, "", 1.0)
    _check_not_a_sweep(root)
    unit = root.choice("angles", ("deg", "rad"), "rad")
    scale = np.pi / 180.0 if unit == "deg" else 1.0
    root.angle_scale = scale
    name = root.get("name", str, path.stem)
    description = root.get("description", str, "")

    model = _wrap_model_errors(root, "robot", lambda: read_robot(root.table_("robot"), path))
    start = root.table_("start")
    # One angle per velocity coordinate: continuous joints take their angle too.
    q0 = _wrap_model_errors(
        start, "q", lambda: model.from_joint_positions(start.vector("q", model.nv, angles=True))
    )
    outside_mode = start.choice("outside_limits", ("reject", "recover"), "reject")
    start.check_unknown()
    dt, duration = _read_simulation(root.table_("simulation"))

    try:
        start_config = Configuration(model, q0)
    except ModelInputError as exc:
        raise start.fail("q", str(exc)) from exc
    if outside_mode == "reject":
        check_start(model, q0, where=f"{path}: field '{start.field('q')}'")
    tasks = _read_tasks(root, model, start_config)

    solvers = _read_solvers(root, "solvers", ("daqp",))
    methods_raw = root.get("methods", list, what="a list of [[methods]] tables")
    if not methods_raw:
        raise root.fail("methods", "must list at least one method")
    defaults = root.table_("defaults", {})
    fields = method_fields() - {"name"}
    for key in defaults.table:
        if key not in fields:
            raise defaults.unknown(key, fields, "method field")
    methods = tuple(
        _read_method(path, entry, i, defaults.table, scale, tasks, dt)
        for i, entry in enumerate(methods_raw)
    )
    collision = read_collision(root, model)
    check_collision_methods(root, collision, methods)
    _check_solvers(path, methods, solvers)
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise root.fail("methods", "method names must be unique", names)
    root.check_unknown()
    scenario = Scenario(
        path=path, name=name, description=description, model=model, q0=q0,
        trajectory=tasks[0].trajectory, task_specs=tasks, dt=dt,  # type: ignore[arg-type]
        duration=duration, methods=methods, solvers=solvers, start_outside_limits=outside_mode,
        raw=data, collision=collision,
    )
    _check_loaded(scenario)
    return scenario


def _read_simulation(sim: FieldReader) -> tuple[float, float]:
    """Return dt and duration (s) of `[simulation]`, a whole number of steps."""
    dt = sim.number("dt", positive=True)
    duration = sim.number("duration", positive=True)
    if duration < dt:
        raise sim.fail("duration", f"must be at least one step (dt = {dt} s)", duration)
    if duration / dt > MAX_STEPS:
        raise sim.fail("duration", f"more than {MAX_STEPS:.0e} steps of dt = {dt} s", duration)
    try:
        step_count(duration, dt)
    except ModelInputError as exc:
        raise sim.fail("duration", str(exc), duration) from exc
    sim.check_unknown()
    return dt, duration


def _check_solvers(
    path: Path, methods: Sequence[MethodSpec], solvers: tuple[str, ...]
) -> None:
    """Raise SolverNotAvailableError for a solver the file names that is not installed."""
    installed = available_solvers()
    for method in methods:
        for key in ("solver", "fallback_solver"):
            solver = getattr(method, key)
            if solver is not None and solver not in installed:
                raise SolverNotAvailableError(
                    solver, installed, where=f"{path}: field '{method.where}.{key}'"
                )
    for solver in solvers:
        if solver not in installed:
            raise SolverNotAvailableError(solver, installed, where=f"{path}: field 'solvers'")


def _check_loaded(scenario: Scenario) -> None:
    """Raise ScenarioError for a scenario or method name that cannot be printed on one line
    (a table row, an error line), a trajectory period that is not a finite number of steps,
    or a second task's own period shorter than one step (the primary's is simulate's
    check_period, which the command line meets before any method runs)."""
    path = str(scenario.path)
    names = [("name", scenario.name)]
    names += [(f"{m.where}.name", m.name) for m in scenario.methods]
    for key, name in names:
        if not name.strip() or not name.isprintable() or len(name) > 200:
            raise ScenarioError(
                path, key, "expected 1 to 200 printable characters on one line", name[:200]
            )
    trajectories: list[tuple[str, Trajectory | None]] = [("trajectory", scenario.trajectory)]
    trajectories += [(f"{spec.field}.trajectory", spec.trajectory)
                     for spec in scenario.task_specs[1:]]
    for key, trajectory in trajectories:
        period = getattr(trajectory, "period", None)
        if period is not None and not (
            (period >= scenario.dt or key == "trajectory") and np.isfinite(period / scenario.dt)
        ):
            raise ScenarioError(
                path, f"{key}.period",
                f"must be at least one step (dt = {scenario.dt} s) and a finite number of "
                "steps", period,
            )


def _make_trajectory(table: FieldReader, start: Configuration, frame: str | None) -> Trajectory:
    table.choice("type", ("closed_curve",))
    relative = table.get("relative_to_start", bool, False)
    center = table.vector("center", 3)
    harmonics = {}
    for key in ("cos", "sin"):
        rows = table.get(key, list, [])
        for i, row in enumerate(rows):
            if not (isinstance(row, list) and len(row) == 3 and all(is_number(v) for v in row)):
                raise table.fail(f"{key}[{i}]", "expected 3 numbers (m)", row)
            if not all(np.isfinite(row)):
                raise table.fail(f"{key}[{i}]", "must be finite numbers", row)
        harmonics[key] = rows
    curve = ClosedCurve(
        period=table.number("period", positive=True),
        center=center + start.frame_position(frame) if relative else center,
        cos=harmonics["cos"],
        sin=harmonics["sin"],
        rotation=start.frame_rotation(frame).copy() if relative else None,
        rotation_axis=table.vector("rotation_axis", 3, default=[0.0, 0.0, 1.0]),
        rotation_amplitude=table.number("rotation_amplitude", 0.0) * table.angle_scale,
    )
    table.check_unknown()
    return curve


def _read_tasks(
    root: FieldReader, model: RobotModel, start: Configuration
) -> tuple[TaskSpec, ...]:
    """Return the tasks of `[[tasks]]` (or of the single `[task]` table), checked, the first
    following `[trajectory]`, the others their own `trajectory` table if they have one."""
    if root.has("tasks"):
        if root.has("task"):
            raise root.fail("task", "give either [task] or [[tasks]], not both")
        entries = root.get("tasks", list, what="a list of [[tasks]] tables")
        if not entries:
            raise root.fail("tasks", "must list at least one task")
        readers = []
        for i, entry in enumerate(entries):
            if not isinstance(entry, dict):
                raise root.fail(f"tasks[{i}]", "expected a table", entry)
            readers.append(FieldReader(root.path, entry, f"tasks[{i}].", root.angle_scale))
        fields = [f"tasks[{i}]" for i in range(len(entries))]
    else:
        readers, fields = [root.table_("task")], ["task"]
    read = []
    for i, (reader, key) in enumerate(zip(readers, fields, strict=True)):
        spec = _read_task(reader, model, key, f"task{i + 1}")
        own = reader.table_("trajectory") if i > 0 and reader.has("trajectory") else None
        reader.check_unknown()
        read.append((spec, own))
    specs = []
    for i, (spec, own) in enumerate(read):
        if i == 0 or own is not None:
            where = "trajectory" if i == 0 else f"{spec.field}.trajectory"
            table = root.table_("trajectory") if own is None else own
            curve = _wrap_model_errors(
                root, where, functools.partial(_make_trajectory, table, start, spec.frame)
            )
            spec = replace(spec, trajectory=curve)
        specs.append(spec)
    names = [spec.name for spec in specs]
    if len(set(names)) != len(names):
        raise root.fail("tasks", "task names must be unique", names)
    reserved = {"task", "objective", "posture"} & set(names)
    if reserved:
        raise root.fail("tasks", f"task names {sorted(reserved)} are reserved level names")
    return tuple(specs)


def _read_task(table: FieldReader, model: RobotModel, field: str, default_name: str) -> TaskSpec:
    """Return one task's spec (no trajectory yet); unknown fields are checked by the caller."""
    kind = table.choice("type", TASKS.names())
    name = table.get("name", str, default_name)
    frame = table.get("frame", str, None)
    try:
        frame = None if frame is None else model.check_frame(frame)
    except ModelInputError as exc:
        raise table.fail("frame", str(exc), frame) from exc
    params: dict[str, Any] = {}
    if kind == "position":
        axes = table.get("axes", list, ["x", "y", "z"])
        if not axes or any(a not in ("x", "y", "z") for a in axes) or len(set(axes)) != len(axes):
            raise table.fail("axes", "expected a non-empty subset of [\"x\", \"y\", \"z\"]", axes)
        params["axes"] = tuple(axes)
    if kind == "pose" and table.has("orientation_weight"):
        # orientation_weight is the older name of orientation_cost.
        if table.has("orientation_cost"):
            raise table.fail("orientation_weight", "give orientation_cost or its older name")
        table.table["orientation_cost"] = table.number("orientation_weight", positive=True)
    params.update(_read_parameters(table, [TASKS.entry(kind)]))
    if params.get("orientation_gain", 0.0) is None:
        params["orientation_gain"] = params["gain"]
    return TaskSpec(kind, name, field, frame, params)


def _read_solvers(root: FieldReader, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    solvers = root.get(key, list, list(default), "a list of solver names")
    if not solvers or not all(isinstance(s, str) for s in solvers):
        raise root.fail(key, "expected a non-empty list of solver names", solvers)
    return tuple(solvers)


def _method_parameters() -> dict[str, Parameter]:
    """Return the parameters that resolvers, limits and objectives declare, by name."""
    return {**OBJECTIVES.parameters(), **LIMITS.parameters(), **RESOLVERS.parameters()}


def method_fields() -> set[str]:
    """Return every field a [[methods]] table (or [defaults]) may hold."""
    return _CORE_METHOD_FIELDS | set(_method_parameters())


def _read_parameter(reader: FieldReader, parameter: Parameter) -> Any:
    """Return a declared parameter's value from a table, checked, angles in radians."""
    key, default = parameter.name, parameter.default
    if parameter.kind == "number":
        value = reader.number(key, default)
        if value is not None and parameter.angle:
            value *= reader.angle_scale
    elif parameter.kind == "integer":
        value = reader.get(key, int, default, "an integer")
    elif parameter.kind == "boolean":
        value = reader.get(key, bool, default)
    else:
        value = reader.get(key, str, default)
    if value is not None and value is not ...:
        raw = value / reader.angle_scale if parameter.angle else value
        problem = parameter.check(raw)
        if problem:
            raise reader.fail(key, problem, reader.table.get(key, value))
    return value


def _read_parameters(reader: FieldReader, entries: Sequence[Entry]) -> dict[str, Any]:
    """Return the values of the parameters the entries declare (each read once)."""
    values: dict[str, Any] = {}
    for entry in entries:
        for parameter in entry.parameters:
            if parameter.name not in values:
                values[parameter.name] = _read_parameter(reader, parameter)
    return values


def _read_objectives(m: FieldReader, scale: float) -> tuple[ObjectiveSpec, ...]:
    """Return the method's objectives: `objectives = [{type, k0, order, ...}]` (k0 and order
    default to the method's) or the single `objective` with the method's `k0`, `order` and
    the objective's parameters."""
    order = m.get("order", int, 1, "1 or 2")
    if order not in (1, 2):
        raise m.fail("order", "expected 1 (gradient) or 2 (gradient and Hessian)", order)
    k0 = m.number("k0", 0.0, nonneg=True)
    names = ("none", *OBJECTIVES.names())
    if m.has("objectives"):
        if m.has("objective"):
            raise m.fail("objective", "give either objective or objectives, not both")
        rows = m.get("objectives", list, what="a list of {type, k0, ...} tables")
        found = []
        for i, row in enumerate(rows):
            if not isinstance(row, dict):
                raise m.fail(f"objectives[{i}]", "expected a table {type, k0, ...}", row)
            table = FieldReader(m.path, row, f"{m.field('objectives')}[{i}].", scale, m.owner)
            kind = table.choice("type", OBJECTIVES.names())
            gain = table.number("k0", k0 if k0 > 0.0 else ..., positive=True)
            row_order = table.get("order", int, order, "1 or 2")
            if row_order not in (1, 2):
                raise table.fail("order", "expected 1 or 2", row_order)
            params = _read_parameters(table, [OBJECTIVES.entry(kind)])
            table.check_unknown()
            found.append(ObjectiveSpec(kind, gain, row_order, params))
        return tuple(found)
    kind = m.choice("objective", names, "none")
    if kind == "none":
        return ()
    if k0 <= 0.0:
        raise m.fail("k0", f"objective '{kind}' needs a gain k0 > 0", k0)
    return (ObjectiveSpec(kind, k0, order, _read_parameters(m, [OBJECTIVES.entry(kind)])),)


def _read_method(
    path: Path,
    entry: object,
    index: int,
    defaults: dict[str, Any],
    scale: float,
    tasks: Sequence[TaskSpec],
    dt: float,
) -> MethodSpec:
    where = f"methods[{index}]"
    if not isinstance(entry, dict):
        raise ScenarioError(str(path), where, "expected a table", entry)
    merged = {**defaults, **entry}
    m = FieldReader(path, merged, f"{where}.", scale)
    name = m.get("name", str)
    m.owner = f"method '{name}'"
    resolver_name = m.choice("resolver", RESOLVERS.names())
    resolver = RESOLVERS.entry(resolver_name)
    objectives = _read_objectives(m, scale)
    limits = m.get("limits", list, [], "a list of limit names")
    for limit in limits:
        if limit not in LIMITS:
            raise m.fail(
                "limits", f"unknown limit; expected a subset of {list(LIMITS.names())}"
                f"{did_you_mean(str(limit), LIMITS.names())}", limit,
            )
    if limits and not resolver.can("limits"):
        raise m.fail("limits", f"the {resolver_name} resolver has no hard bounds; use a QP")
    # Every declared parameter, read (and checked) whether or not the row's entries use it,
    # so that a bad value in [defaults] is caught whatever the row.
    params = {
        key: _read_parameter(m, parameter) for key, parameter in _method_parameters().items()
    }
    solver = m.get("solver", str, None)
    posture_gain = m.number("posture_gain", 0.0, nonneg=True)
    if not resolver.can("objectives"):
        for key, given in (("objective", objectives), ("posture_gain", posture_gain)):
            if given:
                raise m.fail(key, f"the {resolver_name} resolver takes no objectives")
    levels = _read_levels(m, resolver, tasks)
    resolution = m.choice("resolution", RESOLUTIONS, "velocity")
    on_failure = m.choice("on_failure", ("raise", "fallback_solver", "hold"), "raise")
    if resolution == "acceleration":
        _check_acceleration(m, resolver, tuple(limits), params, tasks, dt, on_failure)
    fallback_solver = m.get("fallback_solver", str, None)
    if on_failure == "fallback_solver" and fallback_solver is None:
        raise m.fail("fallback_solver", "on_failure = 'fallback_solver' needs a solver name")
    fields = method_fields()
    for key in entry:
        if key not in fields:
            raise m.unknown(key, fields)
    return MethodSpec(
        name=name, resolver=resolver_name,
        objective=objectives[0].kind if objectives else "none",
        k0=objectives[0].k0 if objectives else m.number("k0", 0.0, nonneg=True),
        order=m.get("order", int, 1), objectives=objectives, limits=tuple(limits),
        solver=solver, posture_gain=posture_gain, levels=levels, on_failure=on_failure,
        fallback_solver=fallback_solver, resolution=resolution, params=params, where=where,
    )


def _read_levels(
    m: FieldReader, resolver: Entry, tasks: Sequence[TaskSpec]
) -> tuple[tuple[str, ...], ...]:
    levels = m.get("levels", list, [], "a list of levels, each a list of names")
    allowed = {"task", "objective", "posture", *(task.name for task in tasks)}
    for i, level in enumerate(levels):
        if not isinstance(level, list) or not level or any(
            not isinstance(x, str) or x not in allowed for x in level
        ):
            raise m.fail(f"levels[{i}]", f"expected a non-empty list of {sorted(allowed)}", level)
    if levels and not resolver.can("levels"):
        raise m.fail("levels", f"the {resolver.name} resolver has no levels")
    return tuple(tuple(level) for level in levels)


def _check_acceleration(
    m: FieldReader,
    resolver: Entry,
    limits: tuple[str, ...],
    params: dict[str, Any],
    tasks: Sequence[TaskSpec],
    dt: float,
    on_failure: str,
) -> None:
    """Raise ScenarioError for what the acceleration level cannot take: a resolver or a
    limit without it, 'hold', or a self-motion gain K_N with K_N dt > 1, naming the field
    K_N comes from (the method's self_motion_gain, else the task's kd or gain)."""
    if not resolver.can("acceleration"):
        raise m.fail(
            "resolution", f"the {resolver.name} resolver has no acceleration level; "
            f"expected one of {[e.name for e in RESOLVERS if e.can('acceleration')]}",
            "acceleration",
        )
    for limit in limits:
        if not LIMITS.entry(limit).can("acceleration"):
            raise m.fail(
                "limits", f"the {limit} limit has no acceleration level (it bounds the "
                "velocity only): use resolution = 'velocity' for it", limit,
            )
    if on_failure == "hold":
        raise m.fail(
            "on_failure", "'hold' (qdot = 0 for the failed step) has no acceleration-level "
            "counterpart within the acceleration limits; use 'fallback_solver' or 'raise'",
            on_failure,
        )
    gain = params.get("self_motion_gain")
    if gain is not None:
        if gain * dt > 1.0:
            raise m.fail(
                "self_motion_gain", f"K_N dt = {gain * dt:.4g} is above 1 (dt = {dt} s): the "
                "damped self-motion would overshoot; lower it or dt", gain,
            )
        return
    task = max(tasks, key=lambda t: t.default_kd()[0])
    kd, key = task.default_kd()
    if kd * dt > 1.0:
        what = "K_D" if key == "kd" else f"K_D = 2 {key}"
        raise ScenarioError(
            str(m.path), f"{task.field}.{key}",
            f"{what} = {kd:g} 1/s times dt = {dt} s is above 1: the acceleration level's "
            f"self-motion gain K_N defaults to the largest task K_D and would overshoot "
            f"({m.field('resolution')} = 'acceleration'); lower it or dt, or set "
            f"{m.field('self_motion_gain')}",
            task.params.get(key),
        )
