"""Time the Panda step with collision avoidance: clikqp's CollisionLimit against pink's barrier.

    python benchmarks/bench_collision.py [--steps 4000] [--block 100] [--json PATH]

Both run tasks/panda_obstacle.toml's work: the TCP follows the full-pose circle while a ball
stands in link 6's way, with the Panda's SRDF-filtered self-collision pairs plus the ball's
pairs, on the same Pinocchio GeometryModel (clikqp's, capped cylinders as capsules), daqp as
the QP solver, position and velocity limits.

- clikqp: WeightedQP(pose task, OM A order 2, PositionLimit + VelocityLimit +
  CollisionLimit(d_s = 1 cm, d_i = 5 cm, xi = 0.5 m/s)), one velocity-damper row per pair
  closer than d_i.  Step: target feed, resolver.velocity, Configuration.integrate.
- pink: solve_ik(FrameTask (costs 1), PostureTask (cost 1e-3), ConfigurationLimit,
  VelocityLimit, SelfCollisionBarrier over every pair of the same GeometryModel (d_min =
  d_s)) through qpsolvers with daqp.  Step: Configuration.update(q) (which computes the
  pair distances), target, solve_ik, q += v dt.  A second pink run ("pink-N") gives the
  barrier rows for the ``--closest`` N closest pairs only (about as many as clikqp's rows).

Both keep their own q along the same targets and take turns every ``--block`` steps in one
loop, so that both see the same machine load; the garbage collector is paused. Medians are
over all steps and over the steps where clikqp had at least one collision row. This file is
a benchmark, not a test.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from clikqp.app.methods import objective_terms
from clikqp.app.scenario import load_scenario
from clikqp.collision.bodies import PinocchioGeometry
from clikqp.configuration import Configuration
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.resolvers.weighted_qp import WeightedQP

SCENARIO = Path(__file__).resolve().parents[1] / "tasks" / "panda_obstacle.toml"
METHOD = "WQP OM A + bounds + collision"


class ClikqpStepper:
    """clikqp's weighted QP with the collision limit; counts the collision rows of each step."""

    label = "clikqp"

    def __init__(self, scenario: Any, spec: Any) -> None:
        method = next(m for m in scenario.methods if m.name == METHOD)
        model = scenario.model
        self.tasks, self.trackings = scenario.make_tasks()
        self.collision = spec.limit(model)
        limits = [PositionLimit(model.lower, model.upper), VelocityLimit(model.velocity_limit),
                  self.collision]
        self.resolver = WeightedQP(self.tasks, objective_terms(scenario, method), limits,
                                   solver="daqp")
        self.config = Configuration(model, scenario.q0)
        self.q0, self.dt = scenario.q0, scenario.dt
        self.rows = 0

    def rewind(self) -> None:
        """Go back to the start configuration."""
        self.config.update(self.q0)
        self.resolver.reset()

    def step(self, k: int) -> None:
        """Run step k: targets at t_k, solve, integrate."""
        t = k * self.dt
        for tracking in self.trackings:
            tracking.update(t)
        self.config.integrate(self.resolver.velocity(self.config, t, self.dt), self.dt)

    def current_q(self) -> np.ndarray:
        """Return the joint vector (rad) after the last step."""
        return self.config.q

    def count_rows(self) -> int:
        """Return how many collision rows the configuration reached by the last step gives."""
        rows = self.collision.inequalities(self.config, self.dt)
        return 0 if rows is None else int(rows[0].shape[0])


class PinkStepper:
    """pink's solve_ik with SelfCollisionBarrier on the same geometry and pairs."""

    def __init__(
        self, scenario: Any, geometry: PinocchioGeometry, d_min: float, closest: int | None
    ) -> None:
        import pink
        from pink.barriers import SelfCollisionBarrier
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        arm = scenario.model
        model = pin.Model(arm.model)  # pink attaches attributes to its model: give it a copy
        geometry_model = geometry.geometry_model.copy()
        self.configuration = pink.Configuration(
            model, model.createData(), scenario.q0, collision_model=geometry_model,
            collision_data=pin.GeometryData(geometry_model),
        )
        self.frame_task = FrameTask(arm.end_frame, position_cost=1.0, orientation_cost=1.0)
        posture = PostureTask(cost=1e-3)
        posture.set_target(arm.middle)
        self.tasks = [self.frame_task, posture]
        self.limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]
        pairs = len(geometry_model.collisionPairs)
        self.label = "pink" if closest is None else f"pink-{closest}"
        self.barriers = [SelfCollisionBarrier(
            n_collision_pairs=pairs if closest is None else min(closest, pairs), gain=1.0,
            safe_displacement_gain=1.0, d_min=d_min,
        )]
        self.solve_ik = pink.solve_ik
        self.trajectory = scenario.trajectory
        self.q0, self.dt = scenario.q0, scenario.dt
        self.rewind()

    def rewind(self) -> None:
        """Go back to the start configuration."""
        self.q = self.q0.copy()

    def current_q(self) -> np.ndarray:
        """Return the joint vector (rad) after the last step."""
        return self.q

    def step(self, k: int) -> None:
        """Run step k: update (distances), target of t_{k+1}, solve_ik, integrate."""
        self.configuration.update(self.q)
        sample = self.trajectory.evaluate((k + 1) * self.dt)
        self.frame_task.set_target(pin.SE3(sample.rotation, sample.position))
        v = self.solve_ik(self.configuration, self.tasks, self.dt, solver="daqp",
                          limits=self.limits, barriers=self.barriers, safety_break=False)
        self.q += self.dt * v


class Monitor:
    """Untimed checks after each step: smallest pair distance and TCP position error."""

    def __init__(self, scenario: Any, spec: Any) -> None:
        self.geometry = spec.geometry(scenario.model)
        self.config = Configuration(scenario.model, scenario.q0)
        self.trajectory, self.dt = scenario.trajectory, scenario.dt
        self.min_distance: dict[str, float] = {}
        self.max_error: dict[str, float] = {}

    def record(self, label: str, k: int, q: np.ndarray) -> None:
        """Record the state q reached by step k (at t_{k+1})."""
        self.config.update(q)
        distance = self.geometry.min_distance(self.config)
        target = self.trajectory.evaluate((k + 1) * self.dt).position
        error = float(np.linalg.norm(self.config.position - target))
        self.min_distance[label] = min(self.min_distance.get(label, np.inf), distance)
        self.max_error[label] = max(self.max_error.get(label, 0.0), error)


def interleaved(
    steppers: list[Any], steps: int, block: int, rows: list[int], monitor: Monitor
) -> list[np.ndarray]:
    """Return per-step times (ns) of each stepper, taking turns every `block` steps."""
    times = [np.empty(steps, dtype=np.int64) for _ in steppers]
    clock = time.perf_counter_ns
    gc.disable()
    try:
        for start in range(0, steps, block):
            for stepper, out in zip(steppers, times, strict=True):
                for k in range(start, min(start + block, steps)):
                    begin = clock()
                    stepper.step(k)
                    out[k] = clock() - begin
                    monitor.record(stepper.label, k, stepper.current_q())
                    if stepper.label == "clikqp":
                        rows.append(stepper.count_rows())
    finally:
        gc.enable()
    return times


def main() -> None:
    """Run the comparison and print one table (and a JSON record with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--block", type=int, default=100)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--closest", type=int, default=4,
                        help="pink's second run: barrier rows for this many closest pairs only")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    scenario = load_scenario(SCENARIO)
    spec = scenario.collision
    assert spec is not None
    clikqp_stepper = ClikqpStepper(scenario, spec)
    geometry = clikqp_stepper.collision.geometry
    assert isinstance(geometry, PinocchioGeometry)
    steppers: list[Any] = [clikqp_stepper,
                           PinkStepper(scenario, geometry, spec.safety_distance, None),
                           PinkStepper(scenario, geometry, spec.safety_distance, args.closest)]
    for stepper in steppers:  # warm-up, then back to the start
        for k in range(args.warmup):
            stepper.step(k)
        stepper.rewind()
    rows: list[int] = []
    monitor = Monitor(scenario, spec)
    times = interleaved(steppers, args.steps, args.block, rows, monitor)
    with_rows = np.array(rows) > 0
    self_pairs = sum(1 for a, b in geometry.pair_names if "ball" not in (a, b))
    record: dict[str, Any] = {
        "scenario": str(SCENARIO.name), "steps": args.steps, "block": args.block,
        "pairs": geometry.size, "self_collision_pairs": self_pairs,
        "obstacle_pairs": geometry.size - self_pairs,
        "steps_with_rows": int(with_rows.sum()), "max_rows": int(max(rows)),
        "versions": {d: importlib.metadata.version(d) for d in ("pin", "pin-pink", "daqp", "coal")},
    }
    print(f"Panda, {record['pairs']} pairs ({self_pairs} SRDF self-collision, "
          f"{record['obstacle_pairs']} with the ball), {args.steps} steps in blocks of "
          f"{args.block}; clikqp had collision rows on {record['steps_with_rows']} steps "
          f"(up to {record['max_rows']})")
    print(f"{'':>8} {'median (us)':>12} {'p95 (us)':>10} {'median, steps with rows':>24}"
          f" {'min distance (mm)':>18} {'max TCP error (mm)':>19}")
    for stepper, ns in zip(steppers, times, strict=True):
        us = ns / 1e3
        row: dict[str, Any] = {
            "median_us": float(np.median(us)), "p95_us": float(np.percentile(us, 95)),
            "median_with_rows_us": float(np.median(us[with_rows])) if with_rows.any() else None,
            "min_distance_m": monitor.min_distance[stepper.label],
            "max_position_error_m": monitor.max_error[stepper.label],
        }
        record[stepper.label] = row
        shown = "-" if row["median_with_rows_us"] is None else f"{row['median_with_rows_us']:.1f}"
        print(f"{stepper.label:>8} {row['median_us']:12.1f} {row['p95_us']:10.1f} {shown:>24}"
              f" {row['min_distance_m'] * 1e3:18.2f} {row['max_position_error_m'] * 1e3:19.2f}")
    for stepper in steppers[1:]:
        pink, ours = record[stepper.label], record["clikqp"]
        pink["speedup"] = pink["median_us"] / ours["median_us"]
        line = f"clikqp is {pink['speedup']:.2f}x faster than {stepper.label} (median)"
        if with_rows.any():
            pink["speedup_with_rows"] = pink["median_with_rows_us"] / ours["median_with_rows_us"]
            line += f", {pink['speedup_with_rows']:.2f}x on the steps with rows"
        print(line)
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
