#!/usr/bin/env python3
"""Every installed QP solver on the same problem, from Python: step times and agreement.

The Panda's hand follows a 0.1 m circle with a 20 deg swing (the full pose), with the
joint-range objective OM A and the URDF's position and velocity limits, solved by the weighted
QP once per solver that ``available_solvers()`` lists. Each run's median step time (one full
control step: kinematics, QP assembly, solve, integration) and its largest joint difference
from the first solver's run (daqp's, when installed) are printed. The times are this
machine's, as loaded now.

    python examples/compare_solvers.py
"""

from __future__ import annotations

import numpy as np

from clikqp import (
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
    available_solvers,
    compute_metrics,
    simulate,
)


def main() -> None:
    panda = PinocchioArm.from_example_robot("panda")
    q0 = np.deg2rad([0, -45, 0, -135, 0, 90, 45])
    start = Configuration(panda, q0)
    center = start.frame_position("panda_hand_tcp") + np.array([0.0, -0.1, 0.0])
    circle = ClosedCurve(2.0, center,
                         cos=[[0.0, 0.1, 0.0]], sin=[[0.0, 0.0, 0.1]],
                         rotation=start.frame_rotation("panda_hand_tcp"),
                         rotation_axis=(0.0, 0.0, 1.0), rotation_amplitude=np.deg2rad(20.0))
    limits = [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]

    solvers = sorted(available_solvers(), key=lambda name: name != "daqp")  # daqp first
    reference = None
    worst = 0.0
    print(f"{'solver':10s} {'median step (us)':>17s} {'max error (mm)':>15s} "
          f"{'max |q - q_' + solvers[0] + '| (rad)':>24s}")
    for solver in solvers:
        hand = PoseTask("panda_hand_tcp", position_gain=100.0, orientation_gain=100.0)
        om_a = ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), gain=50.0, order=2)
        resolver = WeightedQP([hand], [om_a], limits, solver=solver)
        run = simulate(panda, resolver, q0, Tracking(hand, circle), duration=2.0, dt=1e-3)
        metrics = compute_metrics(run)
        if reference is None:
            reference = run.q
        difference = float(np.max(np.abs(run.q - reference)))
        worst = max(worst, difference)
        print(f"{solver:10s} {metrics['step_time_median_us']:17.1f} "
              f"{1e3 * metrics['max_error_m']:15.4f} {difference:24.2e}")
    print(f"RESULT solvers={len(solvers)} max_joint_difference_rad={worst:.3e}")


if __name__ == "__main__":
    main()
