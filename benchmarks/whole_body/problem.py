"""The G1 problem, written once for clikqp and once for pink.

The Unitree G1 (example-robot-data, free-flyer root: nq = 36, nv = 35) starts as
`examples/humanoid_g1.py` does: the base 0.75 m up, hips, knees and ankles bent a little,
elbows bent. Both feet are held where they start (clikqp: `HeldFrameTask`, weight 1e3 in
the weighted QP, the top level of the hierarchical QP; pink: a `FrameTask` of cost
sqrt(1e3), or an equality constraint), the centre of mass is kept over its start on x and
y (weight 10), the right hand follows a 5 cm circle in the y-z plane (one turn a second),
a light posture task (weight 1e-3) holds the joints (not the base) at the start, and the
joint position and velocity limits bound the step.

Gains and weights are converted once, as in the scaling benchmark: pink's gain g is
clikqp's K dt, pink's cost c is sqrt(clikqp's weight), pink's damping is clikqp's
regularization (pink's objective is dt^2 times clikqp's, its variable dq = qdot dt).
clikqp's hand task gets the circle's sample at t = k dt with its velocity as feed-forward
(gain 50/s); pink has no feed-forward, so its hand task has gain 1 (dead-beat) towards the
sample at t + dt, the way pink tracks a moving target (benchmarks/step does the same).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.robot_data import example_robot_urdf
from clikqp.tasks.base import Task
from clikqp.tasks.com import ComTask
from clikqp.tasks.held_frame import HELD_WEIGHT, HeldFrameTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask

Array = np.ndarray

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
HAND = "right_rubber_hand"
FOOT_GAIN = 10.0  # 1/s, HeldFrameTask's default
COM_GAIN, COM_WEIGHT = 20.0, 10.0  # 1/s, weight
HAND_GAIN = 50.0  # 1/s (clikqp; pink: dead-beat towards t + dt)
POSTURE_GAIN, POSTURE_WEIGHT = 1.0, 1e-3  # 1/s, weight
REGULARIZATION = 1e-6  # clikqp's lambda = pink's damping
RADIUS, PERIOD = 0.05, 1.0  # m, s: the hand's circle
START_ANGLES = (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3), ("elbow", 0.8))


@dataclass(frozen=True)
class Circle:
    """The hand's targets sampled at k dt: positions (count, 3) m and velocities (count, 3) m/s."""

    position: Array
    velocity: Array


@dataclass
class G1Problem:
    """The model, the start q0 (36,), the step dt (s) and the hand's sampled circle."""

    robot: PinocchioArm
    q0: Array
    dt: float
    circle: Circle

    @property
    def urdf(self) -> str:
        """Return the path of the G1's URDF (the file clikqp loaded)."""
        return str(example_robot_urdf("g1"))

    # --- clikqp ---------------------------------------------------------------------------
    def clikqp_tasks(self, config: Configuration) -> tuple[list[HeldFrameTask], ComTask,
                                                           PositionTask, PostureTask]:
        """Return fresh clikqp tasks (feet, CoM, hand, posture), targets set at `config`."""
        robot = self.robot
        feet = [HeldFrameTask(frame, gain=FOOT_GAIN) for frame in FEET]
        com = ComTask(("x", "y"), gain=COM_GAIN, weight=COM_WEIGHT)
        hand = PositionTask(HAND, gain=HAND_GAIN)
        cost = np.r_[np.zeros(6), np.ones(robot.nv - 6)]  # the base left free, as pink's
        posture = PostureTask(self.q0.copy(), gain=POSTURE_GAIN, weight=POSTURE_WEIGHT,
                              model=robot, cost=cost)
        for task in (*feet, com, hand):
            task.set_target_from_configuration(config)
        return feet, com, hand, posture

    def clikqp_limits(self) -> list[Any]:
        """Return clikqp's joint position (gain 1) and velocity limits."""
        robot = self.robot
        return [PositionLimit(robot.lower, robot.upper), VelocityLimit(robot.velocity_limit)]

    # --- pink -----------------------------------------------------------------------------
    def pink_model(self) -> pin.Model:
        """Return the same URDF loaded by Pinocchio with a free-flyer root, for pink."""
        return pin.buildModelFromUrdf(self.urdf, pin.JointModelFreeFlyer())

    def pink_tasks(self, configuration: Any) -> tuple[list[Any], Any, Any, Any]:
        """Return fresh pink tasks (feet, CoM, hand, posture), targets set at `configuration`."""
        from pink.tasks import ComTask as PinkCom
        from pink.tasks import FrameTask
        from pink.tasks import PostureTask as PinkPosture

        dt, held = self.dt, float(np.sqrt(HELD_WEIGHT))
        feet = [FrameTask(frame, position_cost=held, orientation_cost=held, gain=FOOT_GAIN * dt)
                for frame in FEET]
        com_cost = float(np.sqrt(COM_WEIGHT))
        com = PinkCom(cost=np.array([com_cost, com_cost, 0.0]), gain=COM_GAIN * dt)
        hand = FrameTask(HAND, position_cost=1.0, orientation_cost=0.0, gain=1.0)
        posture = PinkPosture(cost=float(np.sqrt(POSTURE_WEIGHT)), gain=POSTURE_GAIN * dt)
        for task in (*feet, com, hand, posture):
            task.set_target_from_configuration(configuration)
        return feet, com, hand, posture


def g1_start(robot: PinocchioArm) -> Array:
    """Return the start configuration q (nq,) of examples/humanoid_g1.py."""
    positions = np.zeros(robot.nv)
    positions[2] = 0.75
    for side in ("left", "right"):
        for joint, angle in START_ANGLES:
            positions[robot.joint_names.index(f"{side}_{joint}_joint")] = angle
    return np.asarray(robot.from_joint_positions(positions), dtype=float)


def sample_circle(start_hand: Array, dt: float, count: int) -> Circle:
    """Return the circle through the hand's start (radius RADIUS in y-z, period PERIOD) at k dt."""
    centre = start_hand - np.array([0.0, RADIUS, 0.0])
    rate = 2.0 * np.pi / PERIOD
    angle = rate * dt * np.arange(count)
    zero = np.zeros(count)
    position = centre + RADIUS * np.column_stack([zero, np.cos(angle), np.sin(angle)])
    velocity = RADIUS * rate * np.column_stack([zero, -np.sin(angle), np.cos(angle)])
    return Circle(position, velocity)


def load_problem(dt: float, count: int) -> G1Problem:
    """Return the G1 problem with the hand's circle sampled for `count` steps of dt (s)."""
    robot = PinocchioArm.from_example_robot("g1", root_joint="free_flyer")
    q0 = g1_start(robot)
    hand = Configuration(robot, q0).frame_position(HAND).copy()
    return G1Problem(robot, q0, dt, sample_circle(hand, dt, count))


def clikqp_stack(problem: G1Problem, config: Configuration) -> tuple[list[Task], PositionTask]:
    """Return (every clikqp task, the hand task)."""
    feet, com, hand, posture = problem.clikqp_tasks(config)
    return [*feet, com, hand, posture], hand
