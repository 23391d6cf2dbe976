#!/usr/bin/env python3
"""The Unitree G1 humanoid: feet held, centre of mass over the feet, the right hand on a circle.

Written the way pink's humanoid examples are: one task per foot, a centre-of-mass task, a
hand task and a light posture task, one ``solve_ik`` call per control step at 200 Hz, the
configuration integrated on its Lie group (the G1 stands on a free-flyer base: q has 36
coordinates, qdot 35). clikqp's ``HeldFrameTask`` holds each foot where it starts.

The hand follows a 5 cm circle (one turn a second) for two seconds; the script prints how
closely (under 1 mm at 200 Hz), how far the feet moved (under 0.1 mm: the held rows weigh
1e3 in this weighted QP) and the centre of mass (under 1 mm):

    python examples/humanoid_g1.py
"""

from __future__ import annotations

import numpy as np

from clikqp import (
    ComTask,
    Configuration,
    HeldFrameTask,
    PinocchioRobot,
    PositionLimit,
    PositionTask,
    PostureTask,
    VelocityLimit,
    solve_ik,
)

robot = PinocchioRobot.from_example_robot("g1", root_joint="free_flyer")
# Base 0.75 m up, knees bent a little, elbows bent (joint positions: nv values).
start = np.zeros(robot.nv)
start[2] = 0.75
for side in ("left", "right"):
    for joint, angle in (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3),
                         ("elbow", 0.8)):
        start[robot.joint_names.index(f"{side}_{joint}_joint")] = angle
configuration = Configuration(robot, robot.from_joint_positions(start))

feet = [HeldFrameTask("left_ankle_roll_link"), HeldFrameTask("right_ankle_roll_link")]
com = ComTask(("x", "y"), gain=20.0, weight=10.0)
hand = PositionTask("right_rubber_hand", gain=50.0)
posture = PostureTask(configuration.q.copy(), gain=1.0, weight=1e-3, model=robot,
                      cost=np.r_[np.zeros(6), np.ones(robot.nv - 6)])  # the base left free
for task in (*feet, com, hand):
    task.set_target_from_configuration(configuration)
tasks = [*feet, com, hand, posture]
limits = [PositionLimit(robot.lower, robot.upper), VelocityLimit(robot.velocity_limit)]

dt, radius, period = 1.0 / 200.0, 0.05, 1.0
centre = configuration.frame_position("right_rubber_hand") - np.array([0.0, radius, 0.0])
feet_start = [configuration.frame_position(f.frame).copy() for f in feet]
hand_error = slip = com_error = 0.0
for step in range(int(2.0 / dt)):
    t = step * dt
    angle = 2.0 * np.pi * t / period
    rate = 2.0 * np.pi / period
    hand.set_target(centre + radius * np.array([0.0, np.cos(angle), np.sin(angle)]),
                    radius * rate * np.array([0.0, -np.sin(angle), np.cos(angle)]))
    # The error of the step's start (target and hand at time t), then the step.
    hand_error = max(hand_error, float(np.linalg.norm(hand.compute_error(configuration))))
    configuration.integrate(solve_ik(configuration, tasks, dt, limits), dt)
    slip = max(slip, *(float(np.linalg.norm(configuration.frame_position(f.frame) - p))
                       for f, p in zip(feet, feet_start, strict=True)))
    com_error = max(com_error, float(np.linalg.norm(com.compute_error(configuration))))

positions = configuration.joint_positions
inside = bool(np.all((positions >= robot.lower) & (positions <= robot.upper)))
print(f"RESULT max_hand_error_mm={1e3 * hand_error:.4f} max_foot_slip_mm={1e3 * slip:.6f} "
      f"max_com_error_mm={1e3 * com_error:.4f} within_limits={inside}")
