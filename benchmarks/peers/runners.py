"""The in-process contenders: clikqp's compiled, public and fast steps, pink and mink.

Each runner holds its own state and its own copies of the tasks; `step(k)` runs control step
k (targets sampled beforehand), `arm_q()` gives the 7 arm joints after it, `run_block` times
a run of consecutive steps, `track` runs every step once untimed and returns the joint path.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.peers.problem import ARM_JOINTS, POSTURE_COST, PeerProblem
from benchmarks.step.pink_runner import PinkRunner, pink_version
from benchmarks.step.problem import make_clikqp
from clikqp.configuration import Configuration
from clikqp.ik import solve_ik
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.resolvers import FrozenStack, WeightedQP

Array = np.ndarray


class InProcessRunner:
    """The timing and tracking loops shared by the contenders that run in this process."""

    label = "?"
    note = ""

    def step(self, k: int) -> None:  # pragma: no cover - every runner defines it
        raise NotImplementedError

    def arm_q(self) -> Array:  # pragma: no cover - every runner defines it
        raise NotImplementedError

    def rewind(self) -> None:  # pragma: no cover - every runner defines it
        raise NotImplementedError

    def run_block(self, start: int, count: int) -> int:
        """Run steps start .. start + count - 1; return their wall time (ns)."""
        step, clock = self.step, time.perf_counter_ns
        begin = clock()
        for k in range(start, start + count):
            step(k)
        return clock() - begin

    def track(self, steps: int) -> Array:
        """Rewind, run every step once and return q_{k+1} of the arm joints, (steps, 7)."""
        self.rewind()
        history = np.empty((steps, len(ARM_JOINTS)))
        for k in range(steps):
            self.step(k)
            history[k] = self.arm_q()
        self.rewind()
        return history


def _weighted_qp(problem: PeerProblem) -> WeightedQP:
    """Return a fresh weighted QP of the case's row (its own task, objective and limits)."""
    resolver, _ = make_clikqp(problem.case, "weighted_qp", "daqp")
    assert isinstance(resolver, WeightedQP)
    return resolver


class CompiledRunner(InProcessRunner):
    """clikqp's FrozenStack: the target set on the task, `stack.advance(q, dt)` (the compiled
    step, then q += dt qdot in place).

    `feed`: the target is handed over as a trajectory Sample (`task.feed`, no checks) instead
    of `task.set_target(position, rotation, twist)` (checked)."""

    def __init__(self, problem: PeerProblem, feed: bool) -> None:
        resolver = _weighted_qp(problem)
        self.stack = FrozenStack(problem.arm, resolver.tasks, resolver.objectives,
                                 resolver.limits, regularization=resolver.regularization)
        if not self.stack.compiled:
            raise RuntimeError("clikqp's compiled kernels are not built")
        self.task = resolver.tasks[0]
        self.label = "clikqp FrozenStack" + (" (feed)" if feed else " (set_target)")
        self.note = ("task.feed(sample)" if feed else "task.set_target(p, R, twist)") + \
            " + stack.advance(q, dt) (the compiled step, then q += dt qdot in place)"
        self.feed = feed
        self.samples = problem.samples()
        targets = problem.case.targets
        self.position, self.rotation = targets.position, targets.rotation
        self.twist = np.hstack((targets.velocity, targets.angular_velocity))
        self.q0, self.dt = problem.q0, problem.dt
        self.rewind()

    def step(self, k: int) -> None:
        if self.feed:
            self.task.feed(self.samples[k])
        else:
            self.task.set_target(self.position[k], self.rotation[k], self.twist[k])
        self.stack.advance(self.q, self.dt)

    def arm_q(self) -> Array:
        return self.q

    def rewind(self) -> None:
        self.q = self.q0.copy()
        self.stack.reset()


class PublicRunner(InProcessRunner):
    """clikqp's public step: `task.set_target`, `solve_ik`, `configuration.integrate`.

    `solver`: None, solve_ik's default (the compiled frozen stack for this problem), or a
    solver's name (the weighted QP with that solver)."""

    def __init__(self, problem: PeerProblem, solver: str | None = None) -> None:
        self.solver = solver
        self.label = "clikqp solve_ik" + ("" if solver is None else f" ({solver})")
        self.note = ("task.set_target(p, R, twist) + solve_ik(config, [task], dt, ..."
                     + (")" if solver is None else f", solver={solver!r})")
                     + " + config.integrate"
                     + (" (the default path: the compiled FrozenStack)" if solver is None
                        else " (the weighted QP)"))
        resolver = _weighted_qp(problem)
        self.task = resolver.tasks[0]
        self.limits, self.objectives = resolver.limits, resolver.objectives
        self.regularization = resolver.regularization
        targets = problem.case.targets
        self.position, self.rotation = targets.position, targets.rotation
        self.twist = np.hstack((targets.velocity, targets.angular_velocity))
        self.config = Configuration(problem.arm, problem.q0)
        self.q0, self.dt = problem.q0, problem.dt

    def step(self, k: int) -> None:
        self.task.set_target(self.position[k], self.rotation[k], self.twist[k])
        qdot = solve_ik(self.config, [self.task], self.dt, limits=self.limits,
                        objectives=self.objectives, solver=self.solver,
                        regularization=self.regularization)
        self.config.integrate(qdot, self.dt)

    def arm_q(self) -> Array:
        return self.config.q

    def rewind(self) -> None:
        self.config.update(self.q0)


class FastPathRunner(InProcessRunner):
    """clikqp's fastest documented path (the step benchmark's): `task.feed(sample)`,
    `WeightedQP.velocity`, `configuration.integrate`."""

    label = "clikqp fast path"
    note = "task.feed(sample) + WeightedQP.velocity(config, t, dt) + config.integrate"

    def __init__(self, problem: PeerProblem) -> None:
        self.resolver = _weighted_qp(problem)
        self.task = self.resolver.tasks[0]
        self.samples = problem.samples()
        self.config = Configuration(problem.arm, problem.q0)
        self.q0, self.dt = problem.q0, problem.dt

    def step(self, k: int) -> None:
        self.task.feed(self.samples[k])
        self.config.integrate(self.resolver.velocity(self.config, k * self.dt, self.dt),
                              self.dt)

    def arm_q(self) -> Array:
        return self.config.q

    def rewind(self) -> None:
        self.config.update(self.q0)
        self.resolver.reset()


class PinkPeer(InProcessRunner):
    """pink's step (the step benchmark's PinkRunner, daqp): target at t + dt, gain 1."""

    label = "pink"

    def __init__(self, problem: PeerProblem) -> None:
        self.runner = PinkRunner(problem.case, "daqp")
        self.note = (f"pink {pink_version()}: configuration.update + FrameTask.set_target + "
                     f"solve_ik(FrameTask + PostureTask(cost {POSTURE_COST:g}), "
                     "ConfigurationLimit + VelocityLimit, daqp) + q += v dt")

    def step(self, k: int) -> None:
        self.runner.step(k)
        if self.runner.error is not None:
            raise RuntimeError(f"pink failed: {self.runner.error}")

    def arm_q(self) -> Array:
        return self.runner.q

    def rewind(self) -> None:
        self.runner.rewind()


def mink_version() -> str | None:
    """Return mink's version if mink and mujoco import, else None."""
    try:
        import importlib.metadata

        import mink  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError:
        return None
    return importlib.metadata.version("mink")


class MinkStack:
    """mink's side of the Panda problem on a MuJoCo model: FrameTask on panda_hand_tcp (costs
    1), PostureTask (cost POSTURE_COST, the joint-range middle), ConfigurationLimit (gain 1),
    VelocityLimit and any `extra` limits; `solve_step` is one control step (daqp)."""

    def __init__(self, model: Any, arm: PinocchioArm, q0: Array, extra: Sequence[Any] = ()
                 ) -> None:
        import mink

        self.mink = mink
        self.configuration = mink.Configuration(model)
        self.index = np.array([model.joint(name).qposadr[0] for name in ARM_JOINTS])
        self.q0 = self.configuration.q.copy()
        self.q0[self.index] = q0
        self.frame_task = mink.FrameTask("panda_hand_tcp", "body", position_cost=1.0,
                                         orientation_cost=1.0)
        posture = mink.PostureTask(model, cost=POSTURE_COST)
        middle = self.q0.copy()
        middle[self.index] = arm.middle
        posture.set_target(middle)
        self.tasks = [self.frame_task, posture]
        velocity = dict(zip(ARM_JOINTS, arm.velocity_limit, strict=True))
        self.limits: list[Any] = [mink.ConfigurationLimit(model, gain=1.0),
                                  mink.VelocityLimit(model, velocity), *extra]
        self.rewind()

    def solve_step(self, target: Any, dt: float) -> None:
        """configuration.update, FrameTask.set_target(target), solve_ik, integrate_inplace."""
        configuration = self.configuration
        configuration.update()
        self.frame_task.set_target(target)
        velocity = self.mink.solve_ik(configuration, self.tasks, dt, "daqp", limits=self.limits)
        configuration.integrate_inplace(velocity, dt)

    def arm_q(self) -> Array:
        """Return the arm's 7 joints (rad)."""
        return self.configuration.q[self.index]

    def rewind(self) -> None:
        """Go back to the start configuration."""
        self.configuration.update(self.q0)


class MinkPeer(InProcessRunner):
    """mink's step on the same URDF loaded by MuJoCo (geometry-free copy, fixed links kept):
    configuration.update, FrameTask.set_target (t + dt), solve_ik (daqp), integrate_inplace."""

    label = "mink"

    def __init__(self, problem: PeerProblem, urdf: Path) -> None:
        import mink
        import mujoco

        self.stack = MinkStack(mujoco.MjModel.from_xml_path(str(urdf)), problem.arm,
                               problem.q0)
        self.dt = problem.dt
        self.targets = [mink.SE3.from_matrix(transform) for transform in problem.transforms()]
        self.note = (f"mink {mink_version()} (MuJoCo {mujoco.__version__}): "
                     "configuration.update + FrameTask.set_target + solve_ik(FrameTask + "
                     f"PostureTask(cost {POSTURE_COST:g}), ConfigurationLimit(gain 1) + "
                     "VelocityLimit, daqp) + integrate_inplace")

    def step(self, k: int) -> None:
        self.stack.solve_step(self.targets[k + 1], self.dt)

    def arm_q(self) -> Array:
        return self.stack.arm_q()

    def rewind(self) -> None:
        self.stack.rewind()
