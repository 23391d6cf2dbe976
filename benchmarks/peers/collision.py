"""Issue 20 item 5, measured: clikqp's collision rows against mink's CollisionAvoidanceLimit
on the same capsules and pairs (`python -m benchmarks.peers.collision [--steps N]`).

The work of `benchmarks/bench_collision.py` (tasks/panda_obstacle.toml: the TCP's circle with
a ball in link 6's way; 40 pairs: 28 SRDF-filtered self-collision pairs and 12 with the ball),
with mink beside clikqp: the same URDF loaded by MuJoCo (geometry-free copy), one MuJoCo
capsule per clikqp capsule (same body, placement, radius and half-length) and the ball as a
world sphere, the same pairs, mink's limit with d_min = clikqp's safety distance and its
detection distance = clikqp's influence distance. clikqp, mink and the untimed monitor
(clearance and TCP error on clikqp's geometry) run as in bench_collision.py, interleaved.
placo's self-collision constraint is not measured here (its URDF meshes would need resolving).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from benchmarks.bench_collision import SCENARIO, ClikqpStepper, Monitor, interleaved
from benchmarks.peers.problem import geometry_free_urdf
from benchmarks.peers.runners import MinkStack
from clikqp.app.scenario import load_scenario
from clikqp.collision.bodies import PinocchioGeometry


def mujoco_with_capsules(urdf: Path, geometry: PinocchioGeometry) -> tuple[Any, list]:
    """Return (MjModel, geom pairs): the URDF's bodies with clikqp's capsules and ball."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(urdf))
    model = geometry.model.model
    geometry_model = geometry.geometry_model
    for item in geometry_model.geometryObjects:
        shape = item.geometry
        if item.parentJoint == 0:  # an obstacle fixed to the world
            body, placement = spec.worldbody, item.placement
        else:
            frame = model.frames[item.parentFrame]
            body = spec.body(frame.name)
            placement = frame.placement.inverse() * item.placement
        geom = body.add_geom()
        geom.name = item.name
        if type(shape).__name__ == "Capsule":
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom.size = [shape.radius, shape.halfLength, 0.0]
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [shape.radius, 0.0, 0.0]
        geom.pos = placement.translation
        quaternion = pin.Quaternion(placement.rotation)
        geom.quat = [quaternion.w, quaternion.x, quaternion.y, quaternion.z]
    names = [item.name for item in geometry_model.geometryObjects]
    pairs = [([names[p.first]], [names[p.second]]) for p in geometry_model.collisionPairs]
    return spec.compile(), pairs


class MinkCollisionStepper:
    """mink's solve_ik with CollisionAvoidanceLimit on the same capsules and pairs."""

    label = "mink"

    def __init__(self, scenario: Any, geometry: PinocchioGeometry, urdf: Path,
                 d_min: float, d_detect: float) -> None:
        import mink

        model, pairs = mujoco_with_capsules(urdf, geometry)
        self.mink = mink
        self.collision = mink.CollisionAvoidanceLimit(
            model, pairs, minimum_distance_from_collisions=d_min,
            collision_detection_distance=d_detect,
        )
        self.stack = MinkStack(model, scenario.model, scenario.q0, extra=[self.collision])
        self.pairs = len(self.collision.geom_id_pairs)
        self.trajectory, self.dt = scenario.trajectory, scenario.dt

    def rewind(self) -> None:
        """Go back to the start configuration."""
        self.stack.rewind()

    def current_q(self) -> np.ndarray:
        """Return the arm's joints (rad) after the last step."""
        return self.stack.arm_q()

    def step(self, k: int) -> None:
        """Run step k: target of t_{k+1}, solve_ik (daqp), integrate."""
        sample = self.trajectory.evaluate((k + 1) * self.dt)
        transform = np.eye(4)
        transform[:3, :3], transform[:3, 3] = sample.rotation, sample.position
        self.stack.solve_step(self.mink.SE3.from_matrix(transform), self.dt)


def main(argv: list[str] | None = None) -> int:
    """Time clikqp and mink with collision avoidance, interleaved; print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--block", type=int, default=100)
    args = parser.parse_args(argv)
    scenario = load_scenario(SCENARIO)
    spec = scenario.collision
    assert spec is not None
    clikqp = ClikqpStepper(scenario, spec)
    geometry = clikqp.collision.geometry
    assert isinstance(geometry, PinocchioGeometry)
    with tempfile.TemporaryDirectory(prefix="clikqp-collision-") as folder:
        urdf = geometry_free_urdf(Path(folder))
        mink_stepper = MinkCollisionStepper(scenario, geometry, urdf, spec.safety_distance,
                                            spec.influence_distance)
    steppers: list[Any] = [clikqp, mink_stepper]
    rows: list[int] = []
    monitor = Monitor(scenario, spec)
    times = interleaved(steppers, args.steps, args.block, rows, monitor)
    with_rows = np.array(rows) > 0
    print(f"Panda, {geometry.size} pairs (mink keeps {mink_stepper.pairs} of them), "
          f"{args.steps} steps in blocks of {args.block}, shared machine; clikqp had collision "
          f"rows on {int(with_rows.sum())} steps (up to {max(rows)})")
    print(f"{'':>8} {'median (us)':>12} {'median, steps with rows':>24} "
          f"{'min distance (mm)':>18} {'max TCP error (mm)':>19}")
    medians = {}
    for stepper, ns in zip(steppers, times, strict=True):
        us = ns / 1e3
        medians[stepper.label] = (float(np.median(us)), float(np.median(us[with_rows]))
                                  if with_rows.any() else float("nan"))
        print(f"{stepper.label:>8} {medians[stepper.label][0]:12.1f} "
              f"{medians[stepper.label][1]:24.1f} "
              f"{monitor.min_distance[stepper.label] * 1e3:18.2f} "
              f"{monitor.max_error[stepper.label] * 1e3:19.2f}")
    ratio = [medians["mink"][i] / medians["clikqp"][i] for i in range(2)]
    print(f"clikqp is {ratio[0]:.2f}x faster than mink (median), {ratio[1]:.2f}x on the steps "
          "with rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
