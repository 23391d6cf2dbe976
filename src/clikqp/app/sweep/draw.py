"""Draw run i of a sweep from (seed, i): its arm, start, gains and closed curve, as a scenario.

Every random number of run i comes from one generator, PCG64(SeedSequence([seed, i])), drawn
in a fixed order, so a run is the same on any worker, scheduler or order. The run's scenario
is a TOML-like document read by the scenario reader itself (`parse_scenario`), so every field
is checked as a scenario file's is.

Curves are reachable by construction: an ellipse through the start's tip position p0 (its
t = 0 point), in the plane of the task's axes (a random plane for three axes), semi-axes drawn
in `[curve] semi_axis`, a random orientation and direction; kept when a damped least-squares
IK along `samples` points of it, warm-started from the start and clipped to the joint limits,
reaches every point to `ik_tolerance`; otherwise start and curve are drawn again from the same
generator (up to `max_redraws` times, the count recorded as `draw_redraws`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.bench import validate_jobs
from clikqp.app.methods import method_solvers
from clikqp.app.scenario import Scenario, parse_scenario
from clikqp.app.sweep.reach import follows_curve
from clikqp.app.sweep.spec import ArmSpec, SweepSpec
from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError
from clikqp.models.base import RobotModel
from clikqp.models.planar import PlanarArm

ROBOT_ANGLE_FIELDS = ("lower", "upper", "velocity_limit")  # scaled with the file's `angles`
LINK_ANGLE_FIELDS = ("alpha", "theta_offset")
AXES = {"x": 0, "y": 1, "z": 2}


class DrawError(ClikqpError):
    """No reachable curve was found for a run within `max_redraws` draws."""

    exit_code = 3


def generator(seed: int, index: int) -> np.random.Generator:
    """Return run `index`'s random generator: PCG64 seeded by SeedSequence([seed, index])."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, index])))


def arm_of(spec: SweepSpec, index: int) -> ArmSpec:
    """Return the arm of run `index`: the arms take turns (run i has arm i mod len(arms))."""
    return spec.arms[index % len(spec.arms)]


@dataclass
class Draw:
    """What run i drew: the scenario document and the drawn parameters (draw_* columns)."""

    document: dict[str, Any]
    params: dict[str, Any] = field(default_factory=dict)


def _in_units(value: Any, scale: float) -> Any:
    return [v * scale for v in value] if isinstance(value, list) else value * scale


def robot_table(arm: ArmSpec, spec: SweepSpec, rng: np.random.Generator) -> dict[str, Any]:
    """Return the arm's [robot] table in the spec's angle unit (a random arm drawn from rng)."""
    scale = spec.angle_scale
    if arm.kind == "random_planar":
        n = int(rng.integers(arm.links[0], arm.links[1] + 1))
        lengths = [arm.link_length.draw(rng) for _ in range(n)]
        limits = [arm.limit.draw(rng) / scale for _ in range(n)]
        return {"type": "planar", "name": f"planar{n}", "link_lengths": lengths,
                "lower": [-u for u in limits], "upper": limits,
                "velocity_limit": [arm.velocity_limit / scale] * n}
    robot = copy.deepcopy(arm.document["robot"])
    if "urdf" in robot and not Path(robot["urdf"]).is_absolute():  # relative to its own file
        robot["urdf"] = str(Path(arm.path).parent / robot["urdf"])
    file_scale = np.pi / 180.0 if arm.document.get("angles") == "deg" else 1.0
    ratio = file_scale / scale
    if ratio != 1.0:
        for key in ROBOT_ANGLE_FIELDS:
            if key in robot:
                robot[key] = _in_units(robot[key], ratio)
        for link in robot.get("links", []):
            for key in LINK_ANGLE_FIELDS:
                if isinstance(link, dict) and key in link:
                    link[key] = link[key] * ratio
    return robot


def _model(arm: ArmSpec, robot: dict[str, Any], spec: SweepSpec) -> RobotModel:
    """Return the model to draw with (the scenario reader builds the run's own)."""
    if arm.kind == "random_planar":
        scale = spec.angle_scale
        return PlanarArm(robot["link_lengths"], np.multiply(robot["lower"], scale),
                         np.multiply(robot["upper"], scale))
    return _scenario_model(arm, spec)


_MODELS: dict[tuple[str, str], RobotModel] = {}


def _scenario_model(arm: ArmSpec, spec: SweepSpec) -> RobotModel:
    """Return the model of a scenario arm, read from the document the spec carries (no file
    is read on a worker) once per process: a URDF is parsed once per worker, not per run."""
    key = (spec.fingerprint, arm.name)
    if key not in _MODELS:
        _MODELS[key] = parse_scenario(arm.document, Path(arm.path)).model
    return _MODELS[key]


def max_joints(spec: SweepSpec) -> int:
    """Return the largest number of joints an arm of the spec can draw."""
    return max(arm.links[1] if arm.kind == "random_planar" else _scenario_model(arm, spec).nv
               for arm in spec.arms)


def _tasks(arm: ArmSpec) -> list[dict[str, Any]]:
    if arm.kind == "random_planar":
        return [{"type": "position", "axes": ["x", "y"], "gain": 100.0}]
    document = arm.document
    return copy.deepcopy(document["tasks"] if "tasks" in document else [document["task"]])


def draw_start(model: RobotModel, margin: float, rng: np.random.Generator) -> np.ndarray:
    """Return joint positions (nv,) rad drawn uniformly within the limits less `margin` of
    each range at both ends (uniform in [-pi, pi] for a joint without finite limits)."""
    lower, upper = model.lower, model.upper
    bounded = np.isfinite(lower) & np.isfinite(upper)
    span = np.where(bounded, upper - lower, 2.0 * np.pi)
    low = np.where(bounded, lower, -np.pi) + margin * span * bounded
    u = rng.uniform(size=model.nv)
    return low + u * span * (1.0 - 2.0 * margin * bounded)


def _plane(axes: list[str], rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Return an orthonormal pair spanning the curve's plane: the task's two axes, a random
    plane for three, the axis itself (and no second direction) for one."""
    if len(axes) == 3:
        basis, _ = np.linalg.qr(rng.normal(size=(3, 2)))
        return basis[:, 0], basis[:, 1]
    first = np.eye(3)[AXES[axes[0]]]
    second = np.eye(3)[AXES[axes[1]]] if len(axes) == 2 else np.zeros(3)
    return first, second


def _ellipse(
    spec: SweepSpec, axes: list[str], rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, float]:
    """Return the ellipse's cos and sin coefficients a, b (3,) m and its period (s)."""
    e1, e2 = _plane(axes, rng)
    angle = rng.uniform(0.0, 2.0 * np.pi)
    direction = 1.0 if rng.uniform() < 0.5 else -1.0
    r1, r2 = spec.semi_axis.draw(rng), spec.semi_axis.draw(rng)
    a = r1 * (np.cos(angle) * e1 + np.sin(angle) * e2)
    b = direction * r2 * (-np.sin(angle) * e1 + np.cos(angle) * e2)
    period = round(spec.period.draw(rng) / spec.dt) * spec.dt
    return a, b, period


def _task_rows(task: dict[str, Any]) -> list[str]:
    return list(task.get("axes", ["x", "y", "z"])) if task["type"] == "position" else [
        "x", "y", "z"]


def _document(
    spec: SweepSpec, index: int, robot: dict[str, Any], tasks: list[dict[str, Any]],
    positions: np.ndarray, trajectory: dict[str, Any], defaults: dict[str, Any],
) -> dict[str, Any]:
    return {
        "name": f"{spec.name} run {index}", "angles": spec.angles,
        "solvers": list(spec.solvers), "robot": robot,
        "start": {"q": (positions / spec.angle_scale).tolist()},
        "trajectory": trajectory, "tasks": tasks,
        "simulation": {"dt": spec.dt, "duration": spec.periods * trajectory["period"]},
        "defaults": defaults, "methods": copy.deepcopy(spec.methods),
    }


def _start(spec: SweepSpec, index: int, rng: np.random.Generator) -> tuple[
    ArmSpec, dict[str, Any], RobotModel, list[dict[str, Any]], dict[str, Any], dict[str, Any]
]:
    """Return run i's arm, robot table, model, tasks, method defaults and drawn gains."""
    arm = arm_of(spec, index)
    robot = robot_table(arm, spec, rng)
    model = _model(arm, robot, spec)
    tasks = _tasks(arm)
    params: dict[str, Any] = {"draw_seed": spec.seed, "draw_arm_type": arm.kind,
                              "draw_n_joints": model.nv}
    if arm.kind == "random_planar":
        params["draw_link_lengths_m"] = robot["link_lengths"]
        params["draw_limit_deg"] = np.rad2deg(
            np.multiply(robot["upper"], spec.angle_scale)).tolist()
    defaults = copy.deepcopy(spec.defaults)
    if spec.task_gain is not None:
        tasks[0]["gain"] = spec.task_gain.draw(rng)
    params["draw_task_gain"] = tasks[0].get("gain")
    if spec.k0 is not None:
        defaults["k0"] = spec.k0.draw(rng)
    params["draw_k0"] = defaults.get("k0")
    return arm, robot, model, tasks, defaults, params


def draw_run(spec: SweepSpec, index: int) -> Draw:
    """Return run `index`'s scenario document and drawn parameters; raise DrawError (with
    the parameters drawn so far in `.params`) when no reachable curve was found."""
    rng = generator(spec.seed, index)
    _, robot, model, tasks, defaults, params = _start(spec, index, rng)
    frame = model.check_frame(tasks[0].get("frame"))
    axes = _task_rows(tasks[0])
    rows = np.array([AXES[a] for a in axes])
    orientation = tasks[0]["type"] == "pose"
    for redraw in range(spec.max_redraws):
        positions = draw_start(model, spec.start_margin, rng)
        q0 = model.from_joint_positions(positions)
        a, b, period = _ellipse(spec, axes, rng)
        axis = rng.normal(size=3) if orientation else np.array([0.0, 0.0, 1.0])
        axis /= np.linalg.norm(axis)
        amplitude = spec.rotation_amplitude.draw(rng) if orientation else 0.0
        p0 = Configuration(model, q0).frame_position(frame).copy()
        phase = 2.0 * np.pi * np.arange(1, spec.samples + 1) / spec.samples
        targets = p0 - a + np.outer(np.cos(phase), a) + np.outer(np.sin(phase), b)
        params.update({
            "draw_redraws": redraw, "draw_q0_deg": np.rad2deg(positions).tolist(),
            "draw_period_s": period, "draw_curve_cos_m": a.tolist(),
            "draw_curve_sin_m": b.tolist(), "draw_start_position_m": p0.tolist(),
            "draw_rotation_axis": axis.tolist(),
            "draw_rotation_amplitude_deg": float(np.rad2deg(amplitude)),
        })
        if follows_curve(model, q0, frame, rows, targets[:, rows], spec.ik_tolerance):
            trajectory = {
                "type": "closed_curve", "relative_to_start": True, "period": period,
                "center": (-a).tolist(), "cos": [a.tolist()], "sin": [b.tolist()],
                "rotation_axis": axis.tolist(),
                "rotation_amplitude": amplitude / spec.angle_scale,
            }
            return Draw(_document(spec, index, robot, tasks, positions, trajectory, defaults),
                        params)
    error = DrawError(
        f"run {index}: no reachable curve in {spec.max_redraws} draws (the IK along "
        f"{spec.samples} samples did not reach {spec.ik_tolerance} m)"
    )
    error.params = params  # type: ignore[attr-defined]
    raise error


def probe_scenario(spec: SweepSpec, index: int) -> Scenario:
    """Return run `index`'s scenario with its drawn start and a curve of zero size: what
    every run of that arm shares (robot, tasks, methods, solvers), for checking."""
    rng = generator(spec.seed, index)
    _, robot, model, tasks, defaults, _ = _start(spec, index, rng)
    positions = draw_start(model, spec.start_margin, rng)
    trajectory = {"type": "closed_curve", "relative_to_start": True,
                  "period": round(spec.period.low / spec.dt) * spec.dt, "center": [0.0] * 3}
    document = _document(spec, index, robot, tasks, positions, trajectory, defaults)
    return parse_scenario(document, Path(spec.path))


def check_jobs(spec: SweepSpec) -> tuple[tuple[str, str, str], ...]:
    """Build the first run of every arm through the scenario reader and every method x
    solver job once (raise ScenarioError naming the spec and the field); return the jobs
    (method, resolver, solver) every run has."""
    jobs: tuple[tuple[str, str, str], ...] = ()
    for index in range(len(spec.arms)):
        scenario = probe_scenario(spec, index)
        pairs = [(m, s) for m in scenario.methods for s in method_solvers(scenario, m)]
        validate_jobs([(scenario, m, s) for m, s in pairs])
        jobs = tuple((m.name, m.resolver, s) for m, s in pairs)
    return jobs
