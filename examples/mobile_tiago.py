#!/usr/bin/env python3
"""The TIAGo mobile manipulator: the base drives so that the tool reaches beyond the arm.

Written the way pink's mobile-base examples are: the TIAGo on a planar root joint (x, y,
heading; its wheels locked), a position task on the tool, a light posture task, the base's
world speed bounded, one ``solve_ik`` call per control step at 200 Hz. The tool's target is
1 m ahead of where it starts, out of the arm's reach: the base has to move, at 0.5 m/s on
each world axis at the most (to 1 %: the bound holds at each step's start, and the base
turns during the step). The script prints the tool's final error (under 1 mm after 4 s),
how far the base went and its fastest speed.

    python examples/mobile_tiago.py
"""

from __future__ import annotations

import numpy as np

from clikqp import (
    Configuration,
    FloatingBaseVelocityLimit,
    PinocchioRobot,
    PositionLimit,
    PositionTask,
    PostureTask,
    VelocityLimit,
    solve_ik,
)

robot = PinocchioRobot.from_example_robot("tiago", root_joint="planar")
start = np.zeros(robot.nv)  # base x, y (m), heading; torso (m); arm joints; head
start[3:11] = [0.15, 0.2, -0.3, -0.2, 1.5, -1.0, 0.5, 0.0]
configuration = Configuration(robot, robot.from_joint_positions(start))

tool = PositionTask("arm_tool_link", gain=5.0)
tool.set_target(configuration.frame_position("arm_tool_link") + np.array([1.0, 0.0, 0.0]))
posture = PostureTask(configuration.q.copy(), gain=1.0, weight=1e-2, model=robot,
                      cost=np.r_[np.zeros(3), np.ones(robot.nv - 3)])
base_speed = 0.5  # m/s
limits = [PositionLimit(robot.lower, robot.upper), VelocityLimit(robot.velocity_limit),
          FloatingBaseVelocityLimit(linear=base_speed, angular=1.0)]

dt = 1.0 / 200.0
base_start = configuration.frame_position("root_joint").copy()
fastest = 0.0
for _ in range(int(4.0 / dt)):
    before = configuration.frame_position("root_joint").copy()
    configuration.integrate(solve_ik(configuration, [tool, posture], dt, limits), dt)
    speed = np.abs(configuration.frame_position("root_joint") - before).max() / dt
    fastest = max(fastest, float(speed))

travel = float(np.linalg.norm(configuration.frame_position("root_joint") - base_start))
error = float(np.linalg.norm(tool.compute_error(configuration)))
print(f"RESULT tool_error_mm={1e3 * error:.4f} base_travel_m={travel:.3f} "
      f"max_base_speed_m_s={fastest:.4f} base_speed_limit_m_s={base_speed}")
