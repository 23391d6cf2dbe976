"""Scenario files (TOML): a robot, a start, a trajectory, a task and the methods to compare.

Every error names the file and the field. Angles are radians unless the file says
`angles = "deg"`; lengths are metres, times seconds.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.catalog import LIMITS, OBJECTIVES, RESOLVERS, TASKS
from clikqp.app.registry import Entry, Parameter
from clikqp.app.scenario.collision import (
    CollisionSpec,
    check_collision_methods,
    read_collision,
)
from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError, ModelInputError, ScenarioError, SolverNotAvailableError
from clikqp.models.base import RobotModel
from clikqp.qp import available_solvers
from clikqp.simulation import MAX_STEPS, check_start, step_count
from clikqp.tasks.base import Task
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve, Trajectory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROBOT_TYPES = ("planar", "dh", "urdf")


@dataclass(frozen=True)
class ObjectiveSpec:
    """One objective of a method: its catalog name, gain k0 (1/s), model order, parameters."""

    kind: str
    k0: float
    order: int = 1
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class MethodSpec:
    """One row of the comparison: how a step is resolved, read from a [[methods]] table."""

    name: str
    resolver: str
    objective: str = "none"  # the first objective's name ("none" without objectives)
    k0: float = 0.0
    order: int = 1
    objectives: tuple[ObjectiveSpec, ...] = ()
    limits: tuple[str, ...] = ()
    solver: str | None = None
    posture_gain: float = 0.0
    levels: tuple[tuple[str, ...], ...] = ()
    on_failure: str = "raise"
    fallback_solver: str | None = None
    resolution: str = "velocity"  # or "acceleration": the step solves for qddot
    # The parameters the catalog's resolver and limit entries declare, by name (radians).
    params: dict[str, Any] = field(default_factory=dict)

    # A declared parameter reads and writes as an attribute too (spec.damping, spec.p, ...).
    # Writing replaces the dict, so copies made by copy.copy or dataclasses.replace never
    # share a change.
    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("params", {})
        if name in params:
            return params[name]
        raise AttributeError(f"MethodSpec has no field {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        params = self.__dict__.get("params")
        if params is not None and name in params:
            object.__setattr__(self, "params", {**params, name: value})
        else:
            object.__setattr__(self, name, value)


@dataclass
class Scenario:
    """A parsed scenario: everything needed to run each method on the same work."""

    path: Path
    name: str
    description: str
    model: RobotModel
    q0: np.ndarray  # rad
    trajectory: Trajectory  # the primary (first) task's
    task_specs: list[dict[str, Any]]
    dt: float
    duration: float
    methods: list[MethodSpec]
    solvers: tuple[str, ...] = ("daqp",)
    start_outside_limits: str = "reject"
    raw: dict[str, Any] = field(default_factory=dict)
    collision: CollisionSpec | None = None  # [[obstacles]] and [collision], if the file has them

    @property
    def task_spec(self) -> dict[str, Any]:
        """Return the primary (first) task's fields."""
        return self.task_specs[0]

    @property
    def task_names(self) -> tuple[str, ...]:
        """Return the tasks' names, in the file's order."""
        return tuple(spec["name"] for spec in self.task_specs)

    def make_tasks(self) -> tuple[list[Task], list[Tracking]]:
        """Return fresh tasks of this scenario and the trackings that feed them.

        The first task follows `[trajectory]`, the others their own `trajectory` table if
        they have one; a task without one holds the target it has at the start.
        """
        start = Configuration(self.model, self.q0)
        tasks, trackings = [], []
        for spec in self.task_specs:
            task = _make_task(spec)
            task.set_target_from_configuration(start)
            tasks.append(task)
            trajectory = spec.get("trajectory_object")
            if trajectory is not None:
                trackings.append(Tracking(task, trajectory))
        return tasks, trackings


class FieldReader:
    """Typed access to one TOML table, raising ScenarioError with the full field path."""

    def __init__(self, path: Path, table: dict[str, Any], prefix: str, angle_scale: float):
        self.path, self.table, self.prefix, self.angle_scale = path, table, prefix, angle_scale
        self.used: set[str] = set()

    def field(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def fail(self, key: str, message: str, value: object = None) -> ScenarioError:
        return ScenarioError(str(self.path), self.field(key), message, value)

    def has(self, key: str) -> bool:
        return key in self.table

    def get(
        self, key: str, kind: type | tuple[type, ...], default: Any = ..., what: str = ""
    ) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise self.fail(key, f"missing; expected {what or _kind_name(kind)}")
            return default
        value = self.table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            raise self.fail(key, f"expected {what or _kind_name(kind)}", value)
        return value

    def number(
        self, key: str, default: Any = ..., positive: bool = False, nonneg: bool = False
    ) -> Any:
        value = self.get(key, float, default, "a number")
        if value is None:
            return value
        if not np.isfinite(value):
            raise self.fail(key, "must be finite", value)
        if positive and value <= 0.0:
            raise self.fail(key, "must be > 0", value)
        if nonneg and value < 0.0:
            raise self.fail(key, "must be >= 0", value)
        return float(value)

    def choice(self, key: str, options: tuple[str, ...], default: Any = ...) -> str:
        value = self.get(key, str, default, f"one of {list(options)}")
        if value not in options:
            raise self.fail(key, f"expected one of {list(options)}", value)
        return value

    def vector(
        self,
        key: str,
        size: int | None = None,
        angles: bool = False,
        default: Any = ...,
        infinite: bool = False,
    ) -> Any:
        """Return a list of numbers as an array, scaled to radians if `angles`; `infinite`
        allows +-inf (joint limits of unbounded joints), never NaN."""
        value = self.get(key, list, default, "a list of numbers")
        if value is None:
            return value
        if not value:
            raise self.fail(key, "must not be empty", value)
        if not all(_is_number(v) for v in value):
            raise self.fail(key, "expected a list of numbers", value)
        array = np.array(value, dtype=float)
        if np.isnan(array).any() or (not infinite and not np.all(np.isfinite(array))):
            raise self.fail(key, "must be numbers, +-inf allowed" if infinite
                            else "must be finite numbers", value)
        if size is not None and array.size != size:
            raise self.fail(key, f"expected {size} numbers, got {array.size}", value)
        return array * self.angle_scale if angles else array

    def table_(self, key: str, default: Any = ...) -> FieldReader:
        value = self.get(key, dict, default, "a table")
        return FieldReader(self.path, value or {}, f"{self.field(key)}.", self.angle_scale)

    def check_unknown(self, allowed: set[str] | None = None) -> None:
        known = self.used if allowed is None else allowed
        for key in self.table:
            if key not in known:
                raise self.fail(key, "unknown field")


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", float: "a number", int: "an integer", list: "a list",
             dict: "a table", bool: "true or false"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


# Limits of what a scenario file may hold, checked before any field is read.
MAX_FILE_BYTES = 1 << 20  # a scenario is a few kB; this keeps /dev/zero or a log file out
MAX_NESTING = 10  # tables and lists inside each other; a scenario needs 4
MAX_INTEGER = sys.float_info.max  # TOML integers are exact; a larger one has no float


def load_scenario(path: str | Path) -> Scenario:
    """Return the Scenario in a TOML file; raise ScenarioError naming the file and field."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ScenarioError(str(path), "(file)", f"cannot be read: {reason}") from exc
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(
            str(path), "(file)", f"larger than {MAX_FILE_BYTES} bytes; expected a scenario file"
        )
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ScenarioError(
            str(path), "(file)", f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at line {line}, "
            f"offset {exc.start}; expected a UTF-8 TOML file",
        ) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "(syntax)", f"not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise ScenarioError(
            str(path), "(syntax)",
            f"lists or tables nested too deeply to read; at most {MAX_NESTING} levels expected",
        ) from exc
    except ValueError as exc:  # an integer longer than Python converts (4300 digits)
        reason = str(exc).split(":")[0]
        raise ScenarioError(
            str(path), "(syntax)",
            f"a number cannot be read ({reason}); expected a magnitude of at most "
            f"{MAX_INTEGER:.4g}",
        ) from exc
    return parse_scenario(data, path)


def _check_document(data: dict[str, Any], path: Path) -> None:
    """Raise ScenarioError for nesting deeper than MAX_NESTING or an integer too large for a
    float, naming the field."""
    stack: list[tuple[object, str, int]] = [(data, "", 0)]
    while stack:  # iterative: a deep document must not exhaust the call stack here
        value, name, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ScenarioError(
                str(path), name, f"nested {depth} levels deep; at most {MAX_NESTING} expected"
            )
        if isinstance(value, dict):
            items = [(v, f"{name}.{k}" if name else str(k), depth + 1) for k, v in value.items()]
            stack += reversed(items)  # popped in file order: the first bad field is named
        elif isinstance(value, list):
            stack += reversed([(v, f"{name}[{i}]", depth + 1) for i, v in enumerate(value)])
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INTEGER:
            # str() of an int past 4300 digits raises: count its digits from its bits.
            digits = int(value.bit_length() * 0.30103) + 1
            raise ScenarioError(
                str(path), name,
                f"integer too large for a float: expected a magnitude of at most "
                f"{MAX_INTEGER:.4g} (got an integer of about {digits} digits)",
            )


def _check_loaded(scenario: Scenario) -> None:
    """Raise ScenarioError for a scenario or method name that cannot be printed on one line
    (a table row, an error line), a trajectory period that is not a finite number of steps,
    or a second task's own period shorter than one step (the primary's is simulate's
    check_period, which the command line meets before any method runs)."""
    path = str(scenario.path)
    names = [("name", scenario.name)]
    names += [(f"methods[{i}].name", m.name) for i, m in enumerate(scenario.methods)]
    for key, name in names:
        if not name.strip() or not name.isprintable() or len(name) > 200:
            raise ScenarioError(
                path, key, "expected 1 to 200 printable characters on one line", name[:200]
            )
    trajectories: list[tuple[str, Trajectory | None]] = [("trajectory", scenario.trajectory)]
    trajectories += [(f"{spec['field']}.trajectory", spec.get("trajectory_object"))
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


def parse_scenario(data: dict[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Return the Scenario described by a parsed TOML document."""
    path = Path(path)
    _check_document(data, path)
    root = FieldReader(path, data, "", 1.0)
    unit = root.choice("angles", ("deg", "rad"), "rad")
    scale = np.pi / 180.0 if unit == "deg" else 1.0
    root.angle_scale = scale
    name = root.get("name", str, path.stem)
    description = root.get("description", str, "")

    model = _wrap_model_errors(root, "robot", lambda: _make_model(root.table_("robot"), path))
    start = root.table_("start")
    # One angle per velocity coordinate: continuous joints take their angle too.
    q0 = _wrap_model_errors(
        start, "q", lambda: model.from_joint_positions(start.vector("q", model.nv, angles=True))
    )
    outside_mode = start.choice("outside_limits", ("reject", "recover"), "reject")
    start.check_unknown()

    sim = root.table_("simulation")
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

    try:
        start_config = Configuration(model, q0)
    except ModelInputError as exc:
        raise start.fail("q", str(exc)) from exc
    if outside_mode == "reject":
        check_start(model, q0, where=f"{path}: field '{start.field('q')}'")
    task_specs = _read_tasks(root, model)
    primary_frame = task_specs[0]["frame"]
    trajectory = _wrap_model_errors(
        root, "trajectory",
        lambda: _make_trajectory(root.table_("trajectory"), start_config, primary_frame),
    )
    task_specs[0]["trajectory_object"] = trajectory
    for spec in task_specs[1:]:
        reader = spec.pop("trajectory_reader", None)
        if reader is not None:
            frame = spec["frame"]
            spec["trajectory_object"] = _wrap_model_errors(
                root, f"{spec['field']}.trajectory",
                functools.partial(_make_trajectory, reader, start_config, frame),
            )

    solvers = _read_solvers(root, "solvers", ("daqp",))
    methods_raw = root.get("methods", list, what="a list of [[methods]] tables")
    if not methods_raw:
        raise root.fail("methods", "must list at least one method")
    defaults = root.table_("defaults", {})
    for key in defaults.table:
        if key not in method_fields() or key == "name":
            raise defaults.fail(key, "unknown method field")
    task_names = tuple(spec["name"] for spec in task_specs)
    methods = [
        _read_method(path, entry, i, defaults.table, scale, task_names)
        for i, entry in enumerate(methods_raw)
    ]
    collision = read_collision(root, model)
    check_collision_methods(root, collision, methods)
    installed = available_solvers()
    for i, method in enumerate(methods):
        for key in ("solver", "fallback_solver"):
            solver = getattr(method, key)
            if solver is not None and solver not in installed:
                raise SolverNotAvailableError(
                    solver, installed, where=f"{path}: field 'methods[{i}].{key}'"
                )
    for solver in solvers:
        if solver not in installed:
            raise SolverNotAvailableError(solver, installed, where=f"{path}: field 'solvers'")
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise root.fail("methods", "method names must be unique", names)
    root.check_unknown()
    scenario = Scenario(
        path=path, name=name, description=description, model=model, q0=q0,
        trajectory=trajectory, task_specs=task_specs, dt=dt, duration=duration,
        methods=methods, solvers=solvers, start_outside_limits=outside_mode, raw=data,
        collision=collision,
    )
    for i, method in enumerate(methods):  # a limit the robot cannot give fails here, named
        for limit in method.limits:
            _wrap_model_errors(
                root, f"methods[{i}].limits",
                functools.partial(LIMITS.entry(limit).build, scenario, method.params),
            )
    accelerating = [i for i, m in enumerate(methods) if m.resolution == "acceleration"]
    for spec in task_specs:
        task = _wrap_model_errors(root, spec["field"], functools.partial(_make_task, spec))
        problem = task.acceleration_problem() if accelerating else None
        if problem:
            raise ScenarioError(
                str(path), spec["field"],
                f"{problem} (methods[{accelerating[0]}] has resolution = 'acceleration')",
            )
    _check_loaded(scenario)
    return scenario


def _wrap_model_errors(root: FieldReader, key: str, build: Callable[[], Any]) -> Any:
    try:
        return build()
    except ScenarioError:
        raise
    except ClikqpError as exc:
        raise root.fail(key, str(exc)) from exc


def _make_model(robot: FieldReader, path: Path) -> RobotModel:
    kind = robot.choice("type", ROBOT_TYPES)
    name = robot.get("name", str, kind)
    if kind == "urdf":
        from clikqp.models.pinocchio_arm import PinocchioArm

        locked = tuple(robot.get("locked_joints", list, []))
        end_frame = robot.get("end_frame", str, None)
        root_joint = robot.get("root_joint", str, None)  # "free_flyer" or "planar"
        if robot.has("example_robot"):
            model: RobotModel = PinocchioArm.from_example_robot(
                robot.get("example_robot", str), end_frame=end_frame,
                locked_joints=locked or None, root_joint=root_joint,
            )
        else:
            urdf = Path(robot.get("urdf", str, what="a path (or set example_robot)"))
            if not urdf.is_absolute():
                urdf = path.parent / urdf
            if end_frame is None:
                raise robot.fail("end_frame", "missing; expected the end frame's name")
            model = PinocchioArm.from_urdf(urdf, end_frame, locked_joints=locked, name=name,
                                           root_joint=root_joint)
        lower, upper, velocity = _read_limits(
            robot, model.nv, (model.lower, model.upper, model.velocity_limit)
        )
        model.set_limits(model.joint_names, lower, upper, velocity)
        _set_acceleration_limit(robot, model)
        robot.check_unknown()
        return model
    if kind == "planar":
        from clikqp.models.planar import PlanarArm

        lengths = robot.vector("link_lengths")
        lower, upper, velocity = _read_limits(robot, lengths.size)
        model = PlanarArm(lengths, lower, upper, velocity, name=name)
    else:
        from clikqp.models.dh import DHLink, ModifiedDHArm

        rows = robot.get("links", list, what="a list of {alpha, a, d, theta_offset} tables")
        links = []
        for i, row in enumerate(rows):
            if not isinstance(row, dict):
                raise robot.fail(f"links[{i}]", "expected a table {alpha, a, d}", row)
            link = FieldReader(path, row, f"{robot.field('links')}[{i}].", robot.angle_scale)
            links.append(DHLink(
                alpha=link.number("alpha") * robot.angle_scale,
                a=link.number("a"),
                d=link.number("d", 0.0),
                theta_offset=link.number("theta_offset", 0.0) * robot.angle_scale,
                prismatic=link.get("prismatic", bool, False),
            ))
            link.check_unknown()
        lower, upper, velocity = _read_limits(robot, len(links))
        model = ModifiedDHArm(
            links, lower, upper, tool=robot.vector("tool", 3, default=[0.0, 0.0, 0.0]),
            velocity_limit=velocity, name=name,
        )
    _set_acceleration_limit(robot, model)
    robot.check_unknown()
    return model


def _set_acceleration_limit(robot: FieldReader, model: RobotModel) -> None:
    """Give the model the file's `acceleration_limit` (nv,) rad/s^2, if it has one."""
    limit = robot.vector("acceleration_limit", model.nv, angles=True, default=None,
                         infinite=True)
    if limit is None:
        return
    if np.any(limit <= 0.0):
        raise robot.fail("acceleration_limit", "must be > 0 for every joint (inf: none)",
                         robot.table["acceleration_limit"])
    model.set_limits(model.joint_names, model.lower, model.upper, model.velocity_limit,
                     acceleration_limit=limit)


def _read_limits(
    robot: FieldReader, n: int, defaults: tuple[Any, Any, Any] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Return lower, upper (n,) rad and velocity limits (n,) rad/s (or None), each checked."""
    given = defaults is not None
    lower = robot.vector("lower", n, angles=True, default=None if given else ..., infinite=True)
    upper = robot.vector("upper", n, angles=True, default=None if given else ..., infinite=True)
    velocity = robot.vector("velocity_limit", n, angles=True, default=None)
    if defaults is not None:
        lower = defaults[0] if lower is None else lower
        upper = defaults[1] if upper is None else upper
        velocity = defaults[2] if velocity is None else velocity
    if np.any(lower >= upper):
        bad = np.flatnonzero(lower >= upper).tolist()
        raise robot.fail("lower", f"must be below 'upper' for every joint (not joints {bad})")
    if velocity is not None and np.any(velocity <= 0.0):
        raise robot.fail("velocity_limit", "must be > 0 for every joint", velocity.tolist())
    return lower, upper, velocity


def _make_trajectory(table: FieldReader, start: Configuration, frame: str | None) -> Trajectory:
    table.choice("type", ("closed_curve",))
    relative = table.get("relative_to_start", bool, False)
    center = table.vector("center", 3)
    harmonics = {}
    for key in ("cos", "sin"):
        rows = table.get(key, list, [])
        for i, row in enumerate(rows):
            if not (isinstance(row, list) and len(row) == 3 and all(_is_number(v) for v in row)):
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


def _read_tasks(root: FieldReader, model: RobotModel) -> list[dict[str, Any]]:
    """Return the task fields of `[[tasks]]` (or of the single `[task]` table), checked."""
    if root.has("tasks"):
        if root.has("task"):
            raise root.fail("task", "give either [task] or [[tasks]], not both")
        entries = root.get("tasks", list, what="a list of [[tasks]] tables")
        if not entries:
            raise root.fail("tasks", "must list at least one task")
        specs = []
        for i, entry in enumerate(entries):
            if not isinstance(entry, dict):
                raise root.fail(f"tasks[{i}]", "expected a table", entry)
            reader = FieldReader(root.path, entry, f"tasks[{i}].", root.angle_scale)
            specs.append(_read_task(reader, model, f"tasks[{i}]", f"task{i + 1}", i > 0))
    else:
        specs = [_read_task(root.table_("task"), model, "task", "task1", False)]
    names = [spec["name"] for spec in specs]
    if len(set(names)) != len(names):
        raise root.fail("tasks", "task names must be unique", names)
    reserved = {"task", "objective", "posture"} & set(names)
    if reserved:
        raise root.fail("tasks", f"task names {sorted(reserved)} are reserved level names")
    return specs


def _read_task(
    table: FieldReader, model: RobotModel, field: str, default_name: str, own_trajectory: bool
) -> dict[str, Any]:
    kind = table.choice("type", TASKS.names())
    spec: dict[str, Any] = {"type": kind, "field": field, "model": model}
    spec["name"] = table.get("name", str, default_name)
    frame = table.get("frame", str, None)
    try:
        spec["frame"] = None if frame is None else model.check_frame(frame)
    except ModelInputError as exc:
        raise table.fail("frame", str(exc), frame) from exc
    if kind == "position":
        axes = table.get("axes", list, ["x", "y", "z"])
        if not axes or any(a not in ("x", "y", "z") for a in axes) or len(set(axes)) != len(axes):
            raise table.fail("axes", "expected a non-empty subset of [\"x\", \"y\", \"z\"]", axes)
        spec["axes"] = tuple(axes)
    if kind == "pose" and table.has("orientation_weight"):
        # orientation_weight is the older name of orientation_cost.
        if table.has("orientation_cost"):
            raise table.fail("orientation_weight", "give orientation_cost or its older name")
        table.table["orientation_cost"] = table.number("orientation_weight", positive=True)
    spec.update(_read_parameters(table, [TASKS.entry(kind)]))
    if spec.get("orientation_gain", 0.0) is None:
        spec["orientation_gain"] = spec["gain"]
    if own_trajectory and table.has("trajectory"):
        spec["trajectory_reader"] = table.table_("trajectory")
    table.check_unknown()
    return spec


def _make_task(spec: dict[str, Any]) -> Task:
    task: Task = TASKS.entry(spec["type"]).build(spec["frame"], spec)
    return task


def _read_solvers(root: FieldReader, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    solvers = root.get(key, list, list(default), "a list of solver names")
    if not solvers or not all(isinstance(s, str) for s in solvers):
        raise root.fail(key, "expected a non-empty list of solver names", solvers)
    return tuple(solvers)


_CORE_METHOD_FIELDS = {
    "name", "resolver", "objective", "objectives", "k0", "order", "limits", "solver",
    "posture_gain", "levels", "on_failure", "fallback_solver", "resolution",
}
RESOLUTIONS = ("velocity", "acceleration")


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
            table = FieldReader(m.path, row, f"{m.field('objectives')}[{i}].", scale)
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
    task_names: tuple[str, ...] = (),
) -> MethodSpec:
    prefix = f"methods[{index}]."
    if not isinstance(entry, dict):
        raise ScenarioError(str(path), f"methods[{index}]", "expected a table", entry)
    merged = {**defaults, **entry}
    m = FieldReader(path, merged, prefix, scale)
    spec = MethodSpec(name=m.get("name", str), resolver=m.choice("resolver", RESOLVERS.names()))
    spec.objectives = _read_objectives(m, scale)
    spec.objective = spec.objectives[0].kind if spec.objectives else "none"
    spec.k0 = spec.objectives[0].k0 if spec.objectives else m.number("k0", 0.0, nonneg=True)
    spec.order = m.get("order", int, 1)
    limits = m.get("limits", list, [], "a list of limit names")
    for limit in limits:
        if limit not in LIMITS:
            raise m.fail(
                "limits", f"unknown limit; expected a subset of {list(LIMITS.names())}", limit
            )
    spec.limits = tuple(limits)
    resolver = RESOLVERS.entry(spec.resolver)
    if spec.limits and not resolver.can("limits"):
        raise m.fail("limits", f"the {spec.resolver} resolver has no hard bounds; use a QP")
    # Every declared parameter, read (and checked) whether or not the row's entries use it,
    # so that a bad value in [defaults] is caught whatever the row.
    spec.params = {
        name: _read_parameter(m, parameter) for name, parameter in _method_parameters().items()
    }
    spec.solver = m.get("solver", str, None)
    spec.posture_gain = m.number("posture_gain", 0.0, nonneg=True)
    if not resolver.can("objectives"):
        for key, given in (("objective", spec.objectives), ("posture_gain", spec.posture_gain)):
            if given:
                raise m.fail(key, f"the {spec.resolver} resolver takes no objectives")
    levels = m.get("levels", list, [], "a list of levels, each a list of names")
    allowed = {"task", "objective", "posture", *task_names}
    for i, level in enumerate(levels):
        if not isinstance(level, list) or not level or any(
            not isinstance(x, str) or x not in allowed for x in level
        ):
            raise m.fail(f"levels[{i}]", f"expected a non-empty list of {sorted(allowed)}", level)
    spec.levels = tuple(tuple(level) for level in levels)
    if spec.levels and not resolver.can("levels"):
        raise m.fail("levels", f"the {spec.resolver} resolver has no levels")
    spec.resolution = m.choice("resolution", RESOLUTIONS, "velocity")
    if spec.resolution == "acceleration":
        if not resolver.can("acceleration"):
            raise m.fail(
                "resolution", f"the {spec.resolver} resolver has no acceleration level; "
                f"expected one of {[e.name for e in RESOLVERS if e.can('acceleration')]}",
                spec.resolution,
            )
        for limit in spec.limits:
            if not LIMITS.entry(limit).can("acceleration"):
                raise m.fail(
                    "limits", f"the {limit} limit has no acceleration level (it bounds the "
                    "velocity only): use resolution = 'velocity' for it", limit,
                )
    spec.on_failure = m.choice("on_failure", ("raise", "fallback_solver", "hold"), "raise")
    if spec.on_failure == "hold" and spec.resolution == "acceleration":
        raise m.fail(
            "on_failure", "'hold' (qdot = 0 for the failed step) has no acceleration-level "
            "counterpart within the acceleration limits; use 'fallback_solver' or 'raise'",
            spec.on_failure,
        )
    spec.fallback_solver = m.get("fallback_solver", str, None)
    if spec.on_failure == "fallback_solver" and spec.fallback_solver is None:
        raise m.fail("fallback_solver", "on_failure = 'fallback_solver' needs a solver name")
    fields = method_fields()
    for key in entry:
        if key not in fields:
            raise m.fail(key, "unknown field")
    return spec
