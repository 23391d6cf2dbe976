"""clikqp: closed-loop inverse kinematics for redundant arms, one quadratic program per step."""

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
from clikqp.ik import solve_ik
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.metrics import compute_metrics
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.planar import PlanarArm
from clikqp.objectives.base import Objective
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective, equilibrium_reference
from clikqp.posture import PostureReference
from clikqp.qp import available_solvers, make_backend
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.scenario import load_scenario
from clikqp.simulation import RunResult, simulate
from clikqp.tasks.base import Task
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve, Trajectory

__version__ = "0.1.0"

__all__ = [
    "ClikqpError", "ClosedCurve", "Configuration", "DHLink", "FallbackResolver",
    "HierarchicalQP", "InfeasibleQPError", "LiegeoisObjective", "Limit", "ModelInputError",
    "ModifiedDHArm", "NonFiniteError", "Objective", "ObjectiveTerm", "OrientationTask",
    "PNormObjective", "PinocchioArm", "PlanarArm", "PoseTask", "PositionLimit", "PositionTask",
    "PostureObjective", "PostureReference", "PostureTask", "ProjectedGradient", "RunResult",
    "ScenarioError",
    "SolverFailureError", "SolverNotAvailableError", "StartOutsideLimitsError", "StepError",
    "Task", "Tracking", "Trajectory", "VelocityLimit", "WeightedQP", "available_solvers",
    "compute_metrics", "equilibrium_reference", "load_scenario", "make_backend", "simulate",
    "solve_ik",
]
