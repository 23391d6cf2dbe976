#!/usr/bin/env python3
"""Two frames and an obstacle, from Python: the Panda's hand follows a circle while its elbow
holds its height and a ball stands in the forearm's way.

The same stack as ``tasks/panda_two_frames.toml`` plus the ball of
``tasks/panda_obstacle.toml`` (see ``docs/collision.md``): a position task on the hand's TCP
fed by a closed curve, a position task on the elbow (``panda_link4``, its height only) that
holds the target it has at the start, the joint-range objective OM A in the redundancy, the
URDF's position and velocity limits, and a velocity-damper row per pair of bodies closer than
5 cm (the ball and the robot's own links, pairs filtered by the SRDF). The run is made twice,
without and with the collision limit, to show what the limit changes.

    python examples/two_frames_obstacle.py
"""

from __future__ import annotations

import numpy as np

from clikqp import (
    ClosedCurve,
    CollisionLimit,
    Configuration,
    LiegeoisObjective,
    ObjectiveTerm,
    PinocchioArm,
    PositionLimit,
    PositionTask,
    Sphere,
    Tracking,
    VelocityLimit,
    WeightedQP,
    compute_metrics,
    make_collision_geometry,
    simulate,
)


def run(with_collision: bool) -> tuple[dict, float]:
    """Return (metrics, largest elbow height change in m) of one 4 s run."""
    panda = PinocchioArm.from_example_robot("panda")  # end frame panda_hand_tcp
    q0 = np.deg2rad([0, -45, 0, -135, 0, 90, 45])
    start = Configuration(panda, q0)

    hand = PositionTask(frame="panda_hand_tcp", gain=100.0)          # x, y, z; 1/s
    elbow = PositionTask(frame="panda_link4", axes=("z",), gain=20.0, weight=0.1)
    elbow.set_target_from_configuration(start)                        # hold the start height
    p0 = start.frame_position("panda_hand_tcp")
    circle = ClosedCurve(2.0, p0 + np.array([0.0, -0.1, 0.0]), cos=[[0.0, 0.1, 0.0]],
                         sin=[[0.0, 0.0, 0.1]])                       # 0.1 m, period 2 s

    ball = Sphere([0.19, -0.245, 0.67], 0.05, name="ball")
    geometry = make_collision_geometry(panda, [ball], self_collision=True)
    limits = [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]
    if with_collision:
        limits.append(CollisionLimit(geometry, safety_distance=0.01, influence_distance=0.05))
    om_a = ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), gain=50.0, order=2)
    resolver = WeightedQP([hand, elbow], [om_a], limits, solver="daqp")

    result = simulate(panda, resolver, q0, Tracking(hand, circle), duration=4.0, dt=1e-3)
    metrics = compute_metrics(result, collision=geometry)
    config = Configuration(panda, q0)
    heights = []
    for q in result.q[::20]:
        config.update(q)
        heights.append(config.frame_position("panda_link4")[2])
    return metrics, float(np.max(np.abs(np.array(heights) - heights[0])))


def main() -> None:
    for with_collision in (False, True):
        metrics, elbow_drop = run(with_collision)
        label = "with the collision limit   " if with_collision else "without the collision limit"
        print(f"{label}: min distance {1e3 * metrics['min_distance_m']:+.1f} mm, "
              f"{metrics['collision_steps']} steps in penetration, hand error max "
              f"{1e3 * metrics['max_error_m']:.3f} mm, elbow height change max "
              f"{1e3 * elbow_drop:.2f} mm")
    print(f"RESULT min_distance_mm={1e3 * metrics['min_distance_m']:.3f} "
          f"max_error_mm={1e3 * metrics['max_error_m']:.4f} elbow_change_mm={1e3 * elbow_drop:.3f}")


if __name__ == "__main__":
    main()
