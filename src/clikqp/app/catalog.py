"""What scenario files can name: one registration block per task, objective, limit, resolver.

Adding a kind means its own module, its test and one block here: the scenario reader takes
its name and parameters from the block, `methods.py` builds it through the block.

Builders take:
  tasks       (frame, params) -> Task
  objectives  (model, params, primary) -> Objective, `primary` the first task (or None)
  limits      (scenario, params) -> Limit, `scenario` its `.model` and scenario-wide tables
  resolvers   (stack, params) -> Resolver, `stack` a `methods.Stack`
where `params` maps each declared parameter's name to its value (radians for angles).
A resolver declares its capabilities: "qp_solver" (it runs on a QP solver; else numpy),
"limits" (it honours hard limits), "objectives" (it descends objectives), "levels",
"acceleration" (it runs at the acceleration level, `resolution = "acceleration"`); a limit
declares "acceleration" when the acceleration level takes it into its viable box.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from clikqp.app.registry import Parameter, Registry
from clikqp.errors import ModelInputError
from clikqp.limits.acceleration import acceleration_limit_of
from clikqp.limits.barrier import FORMS
from clikqp.limits.com_polygon import ComPolygonLimit
from clikqp.limits.floating_base import FloatingBaseVelocityLimit
from clikqp.limits.frame_distance import FrameDistanceLimit
from clikqp.limits.frame_position import FramePositionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.manipulability import ManipulabilityObjective, task_rows
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.sns import VARIANTS as SNS_VARIANTS
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_least_norm import WeightedLeastNorm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task
from clikqp.tasks.com import ComTask
from clikqp.tasks.damping import DampingTask, LowAccelerationTask
from clikqp.tasks.held_frame import HELD_WEIGHT, HeldFrameTask
from clikqp.tasks.linear_holonomic import JointCouplingTask
from clikqp.tasks.orientation import ORIENTATION_ERRORS, OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.relative_frame import RELATIVE_KINDS, RelativeFrameTask

TASKS = Registry("task")
OBJECTIVES = Registry("objective")
LIMITS = Registry("limit")
RESOLVERS = Registry("resolver")

_GAIN = Parameter("gain", ..., minimum=0.0, exclusive_minimum=True, summary="K (1/s)")
_WEIGHT = Parameter("weight", 1.0, minimum=0.0, summary="0 disables the task")
_ERROR = Parameter("orientation_error", "log", kind="string", choices=ORIENTATION_ERRORS)


def _orientation_gain(params: dict[str, Any]) -> float:
    """Return the orientation rows' gain: its own, else the task's gain (1/s)."""
    gain = params.get("orientation_gain")
    return float(params["gain"] if gain is None else gain)


_KP = Parameter("kp", None, minimum=0.0,
                summary="K_P (1/s^2) of the acceleration level; default gain^2")
_KD = Parameter("kd", None, minimum=0.0,
                summary="K_D (1/s) of the acceleration level; default 2 gain")


def _acceleration_gains(task: Task, params: dict[str, Any]) -> Task:
    """Return the task with the acceleration-level gains of its table (default K^2, 2 K)."""
    if params.get("kp") is not None or params.get("kd") is not None:
        task.set_acceleration_gains(params.get("kp"), params.get("kd"))
    return task


_ORIENTATION_GAIN = Parameter(
    "orientation_gain", None, minimum=0.0, exclusive_minimum=True,
    summary="K of the orientation rows (1/s); default: gain",
)

# ---------------------------------------------------------------------------------- tasks
TASKS.register(
    "position",
    lambda frame, p: _acceleration_gains(
        PositionTask(frame, p["axes"], gain=p["gain"], weight=p["weight"]), p
    ),
    (_GAIN, _WEIGHT, _KP, _KD),
    "a frame's origin on some world axes (`axes`, m)",
)
TASKS.register(
    "orientation",
    lambda frame, p: _acceleration_gains(OrientationTask(
        frame, gain=_orientation_gain(p), weight=p["weight"], error=p["orientation_error"]
    ), p),
    (_GAIN, _WEIGHT, _ORIENTATION_GAIN, _ERROR, _KP, _KD),
    "a frame's rotation (rad)",
)
TASKS.register(
    "pose",
    lambda frame, p: _acceleration_gains(PoseTask(
        frame, position_gain=p["gain"], orientation_gain=_orientation_gain(p),
        weight=p["weight"], position_cost=p["position_cost"],
        orientation_cost=p["orientation_cost"], error=p["orientation_error"],
    ), p),
    (_GAIN, _WEIGHT, _ORIENTATION_GAIN, _ERROR, _KP, _KD,
     Parameter("position_cost", 1.0, minimum=0.0),
     Parameter("orientation_cost", 1.0, minimum=0.0)),
    "a frame's position and rotation, each row kind with its cost",
)

TASKS.register(
    "com",
    lambda frame, p: _acceleration_gains(
        ComTask(tuple(p["com_axes"]), gain=p["gain"], weight=p["weight"]), p
    ),
    (_GAIN, _WEIGHT, _KP, _KD,
     Parameter("com_axes", "xyz", kind="string", choices=("xyz", "xy", "x", "y", "z"),
               summary="the world axes of the centre of mass the task controls")),
    "the centre of mass's world position on some axes (m); `frame` is not used",
    capabilities=("masses",),
)
TASKS.register(
    "relative_frame",
    lambda frame, p: RelativeFrameTask(
        frame, p["root"], p["relative"], position_gain=p["gain"],
        orientation_gain=_orientation_gain(p), weight=p["weight"],
        position_cost=p["position_cost"], orientation_cost=p["orientation_cost"],
    ),
    (_GAIN, _WEIGHT, _ORIENTATION_GAIN,
     Parameter("root", ..., kind="string", summary="the frame B the task's frame is placed in"),
     Parameter("relative", "pose", kind="string", choices=RELATIVE_KINDS),
     Parameter("position_cost", 1.0, minimum=0.0),
     Parameter("orientation_cost", 1.0, minimum=0.0)),
    "`frame`'s pose, position or orientation in the axes of frame `root` (m, rad)",
    example=lambda config: {"frame": config.model.end_frame,
                            "root": config.model.frame_names[0]},
)
TASKS.register(
    "held_frame",
    lambda frame, p: _acceleration_gains(
        HeldFrameTask(frame, gain=p["gain"], weight=p["weight"]), p
    ),
    (Parameter("gain", 10.0, minimum=0.0, exclusive_minimum=True, summary="K (1/s)"),
     Parameter("weight", HELD_WEIGHT, minimum=0.0, summary="its weight in a weighted QP"),
     _KP, _KD),
    "a frame held where it starts (a foot): put it in the top level of a hierarchical QP",
    example=lambda config: {"frame": config.model.end_frame},
)
TASKS.register(
    "damping",
    lambda frame, p: DampingTask(p["model"].nv, cost=p["damping_cost"], weight=p["weight"]),
    (_WEIGHT, Parameter("damping_cost", 1e-3, minimum=0.0, summary="cost of ||qdot||^2")),
    "penalise the joint velocity (a regulariser; weighted or hierarchical QP)",
    capabilities=("regulariser",),
)
TASKS.register(
    "low_acceleration",
    lambda frame, p: LowAccelerationTask(p["model"].nv, p["dt"], cost=p["low_acceleration_cost"],
                                         weight=p["weight"]),
    (_WEIGHT, Parameter("low_acceleration_cost", 1e-3, minimum=0.0,
                        summary="cost of ||qdot - qdot_prev||^2 (qdot_prev: the last step's)")),
    "penalise the change of joint velocity from the previous step (a regulariser; weighted or "
    "hierarchical QP)",
    capabilities=("regulariser",),
)
TASKS.register(
    "joint_coupling",
    lambda frame, p: _acceleration_gains(JointCouplingTask(
        p["model"], _names(p["coupled_joints"]), [float(r) for r in _names(p["ratios"])],
        gain=p["gain"], weight=p["weight"],
    ), p),
    (_GAIN, _WEIGHT, _KP, _KD,
     Parameter("coupled_joints", ..., kind="string", summary="joint names, comma-separated"),
     Parameter("ratios", ..., kind="string", summary="one ratio per joint, comma-separated")),
    "sum_i r_i q_i kept at its start value (rad or m)",
    example=lambda config: {"coupled_joints": ", ".join(config.model.joint_names[:2]),
                            "ratios": "1, -1"},
)


def _names(text: str) -> list[str]:
    """Return the comma-separated items of a string, stripped."""
    return [item.strip() for item in text.split(",") if item.strip()]


# ----------------------------------------------------------------------------- objectives
OBJECTIVES.register(
    "om_a",
    lambda model, p, primary: LiegeoisObjective(model.lower, model.upper),
    summary="Liegeois: mean squared normalised distance from the joint-range middles",
)
OBJECTIVES.register(
    "om_b",
    lambda model, p, primary: PNormObjective(model.lower, model.upper, p["p"]),
    (Parameter("p", 6.0, minimum=2.0, summary="the norm's order, >= 2"),),
    summary="Klein: p-norm of the normalised distances",
)
OBJECTIVES.register(
    "manipulability",
    lambda model, p, primary: ManipulabilityObjective(
        p["frame"] if p["frame"] is not None else getattr(primary, "frame", None),
        task_rows(primary) if primary is not None else ("x", "y", "z"),
        p["singular_damping"],
    ),
    (Parameter("frame", None, kind="string",
               summary="the frame whose Jacobian rows count (default: the first task's)"),
     Parameter("singular_damping", 0.0, minimum=0.0,
               summary="w = sqrt(det(J J^T + d^2 I)): finite at singularities")),
    summary="Yoshikawa's measure of the first task's rows, maximised as -log w (order 1)",
)

# --------------------------------------------------------------------------------- limits
LIMITS.register(
    "position",
    lambda scenario, p: PositionLimit(
        scenario.model.lower, scenario.model.upper, p["position_limit_gain"],
        p["position_limit_margin"],
    ),
    (Parameter("position_limit_gain", 1.0, minimum=0.0, exclusive_minimum=True, maximum=1.0,
               summary="the share of the distance to a limit one step may cover"),
     Parameter("position_limit_margin", 0.0, minimum=0.0, angle=True,
               summary="kept inside the limits (rad)")),
    "joint position limits as velocity bounds over the step",
    capabilities=("acceleration",),
)
LIMITS.register(
    "velocity",
    lambda scenario, p: VelocityLimit(scenario.model.velocity_limit, p["velocity_limit_scale"]),
    (Parameter("velocity_limit_scale", 1.0, minimum=0.0, exclusive_minimum=True),),
    "joint velocity limits (scaled)",
    capabilities=("acceleration",),
)
LIMITS.register(
    "acceleration",
    lambda scenario, p: acceleration_limit_of(scenario.model),
    (),
    "the robot's acceleration limits: braking-distance velocity bounds; the acceleration "
    "level's box",
    capabilities=("acceleration",),
)
LIMITS.register(
    "collision",
    lambda scenario, p: scenario.collision.limit(scenario.model),
    (),
    "velocity-damper rows for every close pair of the file's [[obstacles]] and [collision]",
)

_FORM = Parameter("frame_limit_form", "damper", kind="string", choices=FORMS,
                  summary="velocity damper or control barrier rows")
_FORM_GAIN = Parameter("frame_limit_gain", 0.5, minimum=0.0, exclusive_minimum=True,
                       summary="xi (m/s) of a damper, gamma (1/s) of a barrier")
_INFLUENCE = Parameter("frame_limit_influence", 0.05, minimum=0.0, exclusive_minimum=True,
                       summary="d_i (m): a damper acts within it")


def _required(p: dict[str, Any], name: str, limit: str) -> Any:
    """Return the method's parameter `name`, or raise ModelInputError if the limit lacks it."""
    if p[name] is None:
        raise ModelInputError(f"the {limit} limit needs the method field {name!r}")
    return p[name]


def _box_side(p: dict[str, Any], side: str) -> list[float]:
    """Return the box's lower or upper corner (3,) m, infinite where not given."""
    default = -float("inf") if side == "min" else float("inf")
    return [default if p[f"box_{axis}_{side}"] is None else p[f"box_{axis}_{side}"]
            for axis in "xyz"]


def _box_around(config: Any) -> dict[str, Any]:
    """Return a frame_box 0.5 m around the end frame's start position (an example)."""
    position = config.frame_position()
    fields: dict[str, Any] = {"box_frame": config.model.end_frame}
    for axis, value in zip("xyz", position, strict=True):
        fields[f"box_{axis}_min"], fields[f"box_{axis}_max"] = value - 0.5, value + 0.5
    return fields


def _apart_at(config: Any) -> dict[str, Any]:
    """Return a frame_distance of the end frame from the first frame, half their start
    distance (an example)."""
    a, b = config.model.end_frame, config.model.frame_names[0]
    distance = float(np.linalg.norm(config.frame_position(a) - config.frame_position(b)))
    return {"distance_frame_a": a, "distance_frame_b": b, "min_distance": 0.5 * distance}


def _polygon_under(config: Any) -> dict[str, Any]:
    """Return a 1 m square support polygon centred under the start's centre of mass."""
    model = config.model
    com, jacobian = np.empty(3), np.empty((3, model.nv))
    model.center_of_mass(config.q, com, jacobian)
    x, y = com[:2]
    corners = [(x - 0.5, y - 0.5), (x + 0.5, y - 0.5), (x + 0.5, y + 0.5), (x - 0.5, y + 0.5)]
    return {"support_polygon": "; ".join(f"{u:.6f} {v:.6f}" for u, v in corners)}


LIMITS.register(
    "floating_base_velocity",
    lambda scenario, p: FloatingBaseVelocityLimit(p["base_linear_velocity"],
                                                  p["base_angular_velocity"]),
    (Parameter("base_linear_velocity", None, minimum=0.0, exclusive_minimum=True,
               summary="m/s, each world axis"),
     Parameter("base_angular_velocity", None, minimum=0.0, exclusive_minimum=True,
               summary="rad/s, each world axis")),
    "rows on the floating base's world velocity",
    capabilities=("floating_base",),
    example=lambda config: {"base_linear_velocity": 1.0, "base_angular_velocity": 1.0},
)
LIMITS.register(
    "frame_box",
    lambda scenario, p: FramePositionLimit(
        _required(p, "box_frame", "frame_box"), _box_side(p, "min"), _box_side(p, "max"),
        p["frame_limit_form"], p["frame_limit_gain"], p["frame_limit_influence"],
    ),
    (Parameter("box_frame", None, kind="string", summary="the frame kept in the box"),
     *(Parameter(f"box_{axis}_{side}", None, summary="m, world; default: no bound")
       for axis in "xyz" for side in ("min", "max")),
     _FORM, _FORM_GAIN, _INFLUENCE),
    "a frame's origin kept in a world box (damper or barrier rows)",
    example=lambda config: _box_around(config),
)
LIMITS.register(
    "frame_distance",
    lambda scenario, p: FrameDistanceLimit(
        _required(p, "distance_frame_a", "frame_distance"),
        _required(p, "distance_frame_b", "frame_distance"),
        _required(p, "min_distance", "frame_distance"),
        p["frame_limit_form"], p["frame_limit_gain"], p["frame_limit_influence"],
    ),
    (Parameter("distance_frame_a", None, kind="string"),
     Parameter("distance_frame_b", None, kind="string"),
     Parameter("min_distance", None, minimum=0.0, exclusive_minimum=True, summary="m"),
     _FORM, _FORM_GAIN, _INFLUENCE),
    "two frames' origins kept apart (damper or barrier rows)",
    example=lambda config: _apart_at(config),
)



def _polygon(text: str) -> list[list[float]]:
    """Return the vertices of "x y; x y; ..." (m) as a list of [x, y], or raise naming it."""
    try:
        vertices = [[float(v) for v in point.split()] for point in text.split(";")
                    if point.strip()]
    except ValueError as exc:
        raise ModelInputError(
            f"support_polygon must read \"x y; x y; ...\" (m), got {text!r}") from exc
    return vertices


LIMITS.register(
    "com_polygon",
    lambda scenario, p: ComPolygonLimit(
        _polygon(_required(p, "support_polygon", "com_polygon")), p["support_margin"],
        p["frame_limit_form"], p["frame_limit_gain"], p["frame_limit_influence"],
    ),
    (Parameter("support_polygon", None, kind="string",
               summary='convex polygon "x y; x y; ..." (m, world) the centre of mass stays over'),
     Parameter("support_margin", 0.0, minimum=0.0, summary="m kept inside its edges"),
     _FORM, _FORM_GAIN, _INFLUENCE),
    "the centre of mass's ground projection kept in a convex polygon (the feet)",
    capabilities=("masses",),
    example=lambda config: _polygon_under(config),
)

# ------------------------------------------------------------------------------ resolvers
_SELF_MOTION_GAIN = Parameter(
    "self_motion_gain", None, minimum=0.0, exclusive_minimum=True,
    summary="K_N (1/s) of the acceleration level's damped self-motion; default: the "
            "largest task K_D (2 K)",
)
RESOLVERS.register(
    "projected_gradient",
    lambda stack, p: ProjectedGradient(stack.tasks, stack.all_objectives, damping=p["damping"],
                                       limits=stack.limits),
    (Parameter("damping", 0.0, minimum=0.0, summary="damped least squares (0: pseudoinverse)"),
     _SELF_MOTION_GAIN),
    "the paper's method: pseudoinverse plus projected objective gradient",
    capabilities=("objectives", "acceleration"),
)
RESOLVERS.register(
    "weighted_qp",
    lambda stack, p: WeightedQP(
        stack.tasks, stack.all_objectives, stack.limits, solver=stack.solver,
        regularization=p["regularization"], fast=stack.fast, relax_bounds=stack.relax,
    ),
    (Parameter("regularization", 1e-6, minimum=0.0, exclusive_minimum=True,
               summary="lambda: velocity damping and the objectives' weight"),
     _SELF_MOTION_GAIN),
    "one QP: tasks and objectives as costs, limits as constraints",
    capabilities=("qp_solver", "limits", "objectives", "acceleration"),
)
RESOLVERS.register(
    "hierarchical_qp",
    lambda stack, p: HierarchicalQP(
        stack.levels(), stack.limits, solver=stack.solver, fast=stack.fast,
        relax_bounds=stack.relax,
    ),
    (_SELF_MOTION_GAIN,),
    "strict priorities, one QP per level (`levels`)",
    capabilities=("qp_solver", "limits", "objectives", "levels", "acceleration"),
)
RESOLVERS.register(
    "sns",
    lambda stack, p: SaturationInNullSpace(
        stack.tasks, stack.all_objectives, stack.limits, relax_bounds=stack.relax,
        rank_tolerance=p["rank_tolerance"], variant=p["sns_variant"],
    ),
    (Parameter("rank_tolerance", 1e-9, minimum=0.0, exclusive_minimum=True, maximum=0.5,
               summary="SNS: smallest relative singular value of the unsaturated task"),
     Parameter("sns_variant", "basic", kind="string", choices=SNS_VARIANTS,
               summary="SNS: 'basic' (greedy saturation, best scale kept) or 'optimal' "
                       "(the LP's largest scale, the nearest qdot_0 at it)"),
     _SELF_MOTION_GAIN),
    "saturation in the null space: saturate critical joints at the limits' box, scale the task",
    capabilities=("limits", "objectives", "acceleration"),
)
RESOLVERS.register(
    "weighted_least_norm",
    lambda stack, p: WeightedLeastNorm(stack.tasks, damping=p["damping"],
                                       objectives=stack.all_objectives, limits=stack.limits),
    (Parameter("damping", 0.0, minimum=0.0, summary="damped least squares (0: pseudoinverse)"),),
    "Chan and Dubey: joints weighted 1 + |dH/dq| on their way into a limit",
    capabilities=(),
)
