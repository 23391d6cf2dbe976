#!/usr/bin/env python3
"""The acceleration level: the Panda's hand on a fast circle within its joint accelerations.

A full-pose task (position and orientation of ``panda_hand_tcp``) follows a 0.1 m circle with
a 20 deg swing in 1 s, twice. The velocity-level weighted QP bounds positions and velocities
only and asks for accelerations beyond the Panda's datasheet limits (7.5 to 20 rad/s^2); the
same stack resolved for joint accelerations (``AccelerationResolution``: K_P = K^2,
K_D = 2 K, the viable acceleration box of position, velocity and acceleration limits) keeps
all three and tracks within a millimetre. See ``docs/acceleration.md``.

    python examples/acceleration_level.py
"""

from __future__ import annotations

import numpy as np

from clikqp import (
    AccelerationLimit,
    AccelerationResolution,
    ClosedCurve,
    Configuration,
    LiegeoisObjective,
    ObjectiveTerm,
    PinocchioArm,
    PoseTask,
    PositionLimit,
    Tracking,
    VelocityLimit,
    WeightedQP,
    compute_metrics,
    simulate,
)

# The Panda's joint acceleration limits (rad/s^2, Franka's datasheet).
PANDA_ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


def main() -> None:
    panda = PinocchioArm.from_example_robot("panda")
    panda.set_limits(panda.joint_names, panda.lower, panda.upper, panda.velocity_limit,
                     PANDA_ACCELERATION)
    q0 = np.deg2rad([0, -45, 0, -135, 0, 90, 45])
    start = Configuration(panda, q0)
    p0 = start.frame_position("panda_hand_tcp")
    circle = ClosedCurve(1.0, p0 + np.array([0.0, -0.1, 0.0]), cos=[[0.0, 0.1, 0.0]],
                         sin=[[0.0, 0.0, 0.1]], rotation=start.frame_rotation("panda_hand_tcp"),
                         rotation_axis=(0.0, 0.0, 1.0), rotation_amplitude=np.deg2rad(20.0))
    bounds = [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]

    def weighted_qp(tasks, objectives, limits):
        return WeightedQP(tasks, objectives, limits, solver="daqp")

    results = {}
    for level in ("velocity", "acceleration"):
        hand = PoseTask("panda_hand_tcp", position_gain=100.0, orientation_gain=100.0)
        om_a = ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), gain=50.0, order=2)
        if level == "velocity":
            resolver = weighted_qp([hand], [om_a], bounds)
        else:
            resolver = AccelerationResolution(
                weighted_qp, [hand], [om_a], [*bounds, AccelerationLimit(PANDA_ACCELERATION)])
        run = simulate(panda, resolver, q0, Tracking(hand, circle), duration=2.0, dt=1e-3)
        metrics = compute_metrics(run)
        over = max(metrics["acceleration_violation_deg_s2"])
        results[level] = metrics
        print(f"{level:12s} level: max error {1e3 * metrics['max_error_m']:.4f} mm, max "
              f"acceleration {metrics['max_acceleration_deg_s2']:.0f} deg/s^2, largest excess "
              f"over a joint's limit {over:.0f} deg/s^2")
    acc = results["acceleration"]
    print(f"RESULT max_error_mm={1e3 * acc['max_error_m']:.5f} "
          f"acceleration_excess_deg_s2={max(acc['acceleration_violation_deg_s2']):.6f} "
          f"velocity_level_excess_deg_s2="
          f"{max(results['velocity']['acceleration_violation_deg_s2']):.1f}")


if __name__ == "__main__":
    main()
