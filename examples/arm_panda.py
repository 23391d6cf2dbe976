#!/usr/bin/env python3
"""The Franka Panda's hand reaching a pose, with its position and velocity limits.

clikqp's port of pink's ``examples/arm_panda.py``: a pose task on the hand's TCP, a light
posture task toward the start, one ``solve_ik`` call per control step at 200 Hz. Where pink
moves the target with a mouse, this script gives it a fixed goal (10 cm forward, 15 cm down
and 30 deg about the vertical from the "ready" posture) and prints how close the hand gets.

The URDF is the one the ``example-robot-data`` package installs (fingers locked), read from
disk, never the network; ``PinocchioArm.from_urdf(path, end_frame)`` loads any other.

    python examples/arm_panda.py             # prints the result line
    python examples/arm_panda.py --meshcat   # also shows the motion in meshcat (a browser tab)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from clikqp import (
    Configuration,
    PinocchioArm,
    PoseTask,
    PositionLimit,
    PostureTask,
    VelocityLimit,
    solve_ik,
)


def rotation_z(angle: float) -> np.ndarray:
    """Return the rotation matrix (3, 3) of `angle` rad about the world's z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def meshcat_display(panda: PinocchioArm):
    """Return (a function q -> None drawing the Panda in meshcat, a function stopping its
    server), or None when meshcat or Pinocchio's visualizer is not installed."""
    try:
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError:
        print("meshcat display: pinocchio's MeshcatVisualizer is not installed; skipped")
        return None
    from clikqp.models import example_robot_urdf
    from clikqp.models.robot_data import example_robot_package_dir

    urdf = str(example_robot_urdf("panda"))
    packages = [str(example_robot_package_dir().parent.parent)]
    visual = pin.buildGeomFromUrdf(panda.model, urdf, pin.GeometryType.VISUAL, None, packages)
    viz = MeshcatVisualizer(panda.model, visual, visual)
    viz.initViewer(open=True)  # starts meshcat's local server and prints its URL
    viz.loadViewerModel()

    def stop() -> None:
        process = getattr(viz.viewer.window, "server_proc", None)
        if process is not None:
            process.kill()
            process.wait()

    return viz.display, stop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--meshcat", action="store_true", help="show the motion in meshcat")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds of motion")
    args = parser.parse_args()

    panda = PinocchioArm.from_example_robot("panda")  # end frame panda_hand_tcp, fingers locked
    frame = "panda_hand_tcp"
    config = Configuration(panda, np.deg2rad([0, -45, 0, -135, 0, 90, 45]))  # "ready"

    # pink's FrameTask(position_cost=1, orientation_cost=1) and PostureTask(cost=1e-3) at
    # 200 Hz: clikqp's gains are rates (1/s) and its costs weight the squared residual.
    dt = 1.0 / 200.0
    hand = PoseTask(frame, position_gain=20.0, orientation_gain=20.0)
    posture = PostureTask(config.q.copy(), gain=5.0, weight=1e-6)  # pink cost 1e-3, squared
    goal_position = config.frame_position(frame) + np.array([0.10, 0.0, -0.15])
    goal_rotation = rotation_z(np.deg2rad(30.0)) @ config.frame_rotation(frame)
    hand.set_target(goal_position, goal_rotation)
    limits = [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]

    viewer = meshcat_display(panda) if args.meshcat else None
    display = viewer[0] if viewer is not None else None
    start = time.perf_counter()
    fastest = 0.0
    for _ in range(round(args.duration / dt)):
        qdot = solve_ik(config, [hand, posture], dt, limits=limits, solver="daqp")
        fastest = max(fastest, float(np.max(np.abs(qdot) / panda.velocity_limit)))
        config.integrate(qdot, dt)
        if display is not None:
            display(config.q)
            time.sleep(dt)
    elapsed = time.perf_counter() - start
    if viewer is not None:
        input("meshcat: press Enter to close the viewer")
        viewer[1]()

    error = hand.compute_error(config)  # (6,): position (m), then rotation vector (rad)
    position_mm = 1e3 * float(np.linalg.norm(error[:3]))
    rotation_deg = float(np.rad2deg(np.linalg.norm(error[3:])))
    q = panda.joint_positions(config.q)
    inside = bool(np.all((q >= panda.lower) & (q <= panda.upper)))
    print(f"{round(args.duration / dt)} steps in {elapsed:.2f} s; largest joint speed "
          f"{100 * fastest:.0f} % of its limit; joints within limits: {inside}")
    print(f"RESULT position_error_mm={position_mm:.4f} orientation_error_deg={rotation_deg:.4f} "
          f"within_limits={inside} max_speed_ratio={fastest:.4f}")


if __name__ == "__main__":
    main()
