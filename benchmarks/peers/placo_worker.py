"""placo's contender, run by placo's own Python (placo 0.10.2 needs pin 3.8.0): `python
placo_worker.py PROBLEM.npz`. Standalone: it imports numpy and placo only.

The problem file holds the URDF path, the start q of the arm joints, dt, the joint-range
middle, the posture task's weight and the target placements (steps + 1, 4, 4). Commands on
stdin, one a line, answers on stdout: `block START COUNT` runs those steps and answers their
wall time (ns); `track PATH` rewinds, runs every step once and saves the arm's q after each
step to PATH (.npy); `rewind`; `quit`. The first line written is `ready <versions>`.
"""

from __future__ import annotations

import importlib.metadata
import sys
import time

import numpy as np
import placo

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


class PlacoStep:
    """placo's KinematicsSolver on the Panda: a soft frame task on panda_hand_tcp (weight 1,
    position and orientation), a soft joints task towards the joint-range middle (the
    posture cost), joint and velocity limits, fingers masked; one step sets the frame
    task's target (t + dt), solves with apply=True (q += dq) and updates the kinematics."""

    def __init__(self, problem: dict[str, np.ndarray]) -> None:
        self.robot = placo.RobotWrapper(str(problem["urdf"]), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(True)
        self.solver.dt = float(problem["dt"])
        for name in FINGER_JOINTS:
            self.solver.mask_dof(name)
        self.q0 = np.array(problem["q0"], dtype=float)
        self.targets = np.array(problem["targets"], dtype=float)
        self.rewind()
        self.frame_task = self.solver.add_frame_task("panda_hand_tcp", self.targets[0])
        self.frame_task.configure("tcp", "soft", 1.0, 1.0)
        posture = self.solver.add_joints_task()
        posture.set_joints({name: float(v) for name, v in
                            zip(ARM_JOINTS, problem["middle"], strict=True)})
        posture.configure("posture", "soft", float(problem["posture_weight"]))

    def rewind(self) -> None:
        for name, value in zip(ARM_JOINTS, self.q0, strict=True):
            self.robot.set_joint(name, float(value))
        for name in FINGER_JOINTS:
            self.robot.set_joint(name, 0.0)
        self.robot.update_kinematics()

    def step(self, k: int) -> None:
        self.frame_task.T_world_frame = self.targets[k + 1]
        self.solver.solve(True)
        self.robot.update_kinematics()

    def arm_q(self) -> np.ndarray:
        return np.array([self.robot.get_joint(name) for name in ARM_JOINTS])


def main() -> None:
    """Answer the commands of the benchmark on stdin (see the module docstring)."""
    with np.load(sys.argv[1]) as archive:
        problem = {key: archive[key] for key in archive.files}
    runner = PlacoStep(problem)
    versions = {name: importlib.metadata.version(name) for name in ("placo", "pin")}
    print("ready " + " ".join(f"{k}={v}" for k, v in versions.items()), flush=True)
    clock = time.perf_counter_ns
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        if words[0] == "block":
            start, count = int(words[1]), int(words[2])
            step = runner.step
            begin = clock()
            for k in range(start, start + count):
                step(k)
            print(clock() - begin, flush=True)
        elif words[0] == "track":
            runner.rewind()
            steps = len(runner.targets) - 1
            history = np.empty((steps, len(ARM_JOINTS)))
            for k in range(steps):
                runner.step(k)
                history[k] = runner.arm_q()
            runner.rewind()
            np.save(words[1], history)
            print("ok", flush=True)
        elif words[0] == "rewind":
            runner.rewind()
            print("ok", flush=True)
        elif words[0] == "quit":
            return
        else:
            print(f"error unknown command {words[0]!r}", flush=True)


if __name__ == "__main__":
    main()
