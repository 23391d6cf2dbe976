"""The work timed by the scaling benchmark: planar chains of n links, the Panda with 1 to 4 tasks.

A workload gives, for clikqp and for pink alike, fresh task stacks on the same model: the
tracked task (the chain's tip on a circle, the Panda's hand on `tasks/panda_pose.toml`'s
curve) and the tasks held at their start (the Panda's elbow and wrist positions, its posture).
Gains and weights are converted once (pink's gain g is clikqp's K = g / dt, pink's cost c is
clikqp's weight c^2); the joint-range objective (OM A, order 2), which pink has not, is a
light posture task towards the middle of the ranges on pink's side, as in benchmarks/step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from benchmarks.scaling.chain import JOINT_VELOCITY, TIP_FRAME, chain_start, write_chain
from benchmarks.step.floor.spec import Targets
from benchmarks.step.problem import sample_targets
from clikqp.app.scenario import load_scenario
from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve, Trajectory

REPO = Path(__file__).resolve().parents[2]
DT = 1e-3  # s
TRACKING_GAIN = 100.0  # 1/s, the tracked task's K
HELD_GAIN = 10.0  # 1/s, the held tasks' K
K0 = 50.0  # 1/s, OM A's gain (order 2)
PINK_MIDDLE_COST = 1e-3  # pink's stand-in for OM A: a posture task to the middle of the ranges
PG_DAMPING = 0.01  # the projected gradient's damped inverse where the rows outnumber the joints
RESOLVERS = ("projected_gradient", "weighted_qp", "hierarchical_qp")
# The Panda's held tasks, added in this order: (name, frame or None for the posture, weight).
PANDA_HELD = (("elbow", "panda_link4", 0.1), ("wrist", "panda_link6", 0.1),
              ("posture", None, 1e-3))


@dataclass(frozen=True)
class HeldTask:
    """A task held at its start value: a frame's position (3 rows) or the posture (n rows)."""

    name: str
    frame: str | None
    weight: float


@dataclass
class Stack:
    """One runner's tasks: the tracked one (with its tracking) and the held ones."""

    tracked: Task
    tracking: Tracking
    held: list[Task] = field(default_factory=list)

    @property
    def tasks(self) -> list[Task]:
        """Return every task, the tracked one first."""
        return [self.tracked, *self.held]


@dataclass
class Workload:
    """One size of the benchmark: the arm, its start, the tracked trajectory, the held tasks."""

    family: str  # "chain" or "panda"
    arm: PinocchioArm
    q0: np.ndarray
    trajectory: Trajectory
    tracked: Callable[[], Task]  # a fresh tracked task (its target comes from the trajectory)
    held: Sequence[HeldTask] = ()
    targets: Targets | None = None

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self.arm.nv

    @property
    def task_count(self) -> int:
        """Return the number of tasks (tracked and held)."""
        return 1 + len(self.held)

    def rows(self) -> int:
        """Return the number of task rows of the stack."""
        return sum(task.dim for task in self.stack().tasks)

    @property
    def label(self) -> str:
        """Return the row label: 'n = 16' or '3 tasks'."""
        if self.family == "chain":
            return f"n = {self.n}"
        return f"{self.task_count} task{'s' if self.task_count > 1 else ''}"

    def sample(self, count: int) -> None:
        """Sample the trajectory at k dt for k < count (pink's targets)."""
        self.targets = sample_targets(self.trajectory, DT, count)

    def stack(self) -> Stack:
        """Return fresh tasks: the tracked one following the trajectory, the held ones at q0."""
        tracked = self.tracked()
        config = Configuration(self.arm, self.q0)
        held: list[Task] = []
        for item in self.held:
            if item.frame is None:
                held.append(PostureTask(self.q0.copy(), gain=HELD_GAIN, weight=item.weight))
            else:
                task = PositionTask(item.frame, gain=HELD_GAIN, weight=item.weight)
                task.set_target_from_configuration(config)
                held.append(task)
        return Stack(tracked, Tracking(tracked, self.trajectory), held)

    def resolver(self, name: str, stack: Stack, solver: str) -> Resolver:
        """Return clikqp's resolver `name` on the stack, OM A and the position + velocity box."""
        arm = self.arm
        objective = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), gain=K0, order=2)
        limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
        if name == "projected_gradient":
            damping = PG_DAMPING if self.rows() > self.n else 0.0
            return ProjectedGradient(stack.tasks, [objective], damping=damping)
        if name == "weighted_qp":
            return WeightedQP(stack.tasks, [objective], limits, solver=solver)
        if name == "hierarchical_qp":
            return HierarchicalQP([[stack.tracked], [*stack.held, objective]], limits,
                                  solver=solver)
        raise ValueError(f"no resolver {name!r} in the scaling benchmark")

    def pink_tasks(self) -> tuple[Any, list[Any]]:
        """Return (pink's tracked FrameTask, every pink task) of the same stack."""
        from pink.tasks import FrameTask
        from pink.tasks import PostureTask as PinkPosture

        arm = self.arm
        if self.family == "chain":  # the tip's x and y, as clikqp's two rows
            tracked = FrameTask(TIP_FRAME, position_cost=[1.0, 1.0, 0.0], orientation_cost=0.0,
                                gain=TRACKING_GAIN * DT)
        else:
            tracked = FrameTask(arm.end_frame, position_cost=1.0, orientation_cost=1.0,
                                gain=TRACKING_GAIN * DT)
        middle = PinkPosture(cost=PINK_MIDDLE_COST)
        middle.set_target(arm.middle)
        tasks = [tracked, middle]
        config = Configuration(arm, self.q0)
        for item in self.held:
            cost = float(np.sqrt(item.weight))
            if item.frame is None:
                posture = PinkPosture(cost=cost, gain=HELD_GAIN * DT)
                posture.set_target(self.q0.copy())
                tasks.append(posture)
            else:
                held = FrameTask(item.frame, position_cost=cost, orientation_cost=0.0,
                                 gain=HELD_GAIN * DT)
                held.set_target(pin.SE3(config.frame_rotation(item.frame),
                                        config.frame_position(item.frame)))
                tasks.append(held)
        return tracked, tasks


def chain_workload(n: int, folder: Path, velocity: float = JOINT_VELOCITY) -> Workload:
    """Return the chain of n links (URDF written into folder, joint velocity limit `velocity`
    rad/s): its tip on a 5 cm circle."""
    arm = PinocchioArm.from_urdf(write_chain(n, folder, velocity), TIP_FRAME, name=f"planar{n}")
    q0 = chain_start(n)
    tip = Configuration(arm, q0).frame_position(TIP_FRAME)
    curve = ClosedCurve(2.0, tip - np.array([0.05, 0.0, 0.0]), cos=[[0.05, 0.0, 0.0]],
                        sin=[[0.0, 0.05, 0.0]])
    return Workload("chain", arm, q0, curve,
                    lambda: PositionTask(TIP_FRAME, axes=("x", "y"), gain=TRACKING_GAIN))


def panda_workloads() -> list[Workload]:
    """Return the Panda with 1 to 4 tasks: the hand's pose, then elbow, wrist, posture held."""
    scenario = load_scenario(REPO / "tasks" / "panda_pose.toml")
    arm = scenario.model
    assert isinstance(arm, PinocchioArm)

    def hand() -> Task:
        tasks, _ = scenario.make_tasks()
        return tasks[0]

    held = [HeldTask(*item) for item in PANDA_HELD]
    return [Workload("panda", arm, np.array(scenario.q0, dtype=float), scenario.trajectory,
                     hand, held[:count]) for count in range(len(held) + 1)]
