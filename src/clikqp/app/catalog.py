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

from clikqp.app.registry import Parameter, Registry
from clikqp.limits.acceleration import acceleration_limit_of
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
from clikqp.tasks.orientation import ORIENTATION_ERRORS, OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask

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

# ------------------------------------------------------------------------------ resolvers
_SELF_MOTION_GAIN = Parameter(
    "self_motion_gain", None, minimum=0.0, exclusive_minimum=True,
    summary="K_N (1/s) of the acceleration level's damped self-motion; default 2 K",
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
