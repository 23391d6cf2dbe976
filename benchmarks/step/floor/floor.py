"""The floor step for one configuration, its runner (with active-set statistics), its breakdown."""

from __future__ import annotations

import time

import numpy as np

from benchmarks.step.floor.resolvers import NATIVES_PER_RESOLVER, make_resolver
from benchmarks.step.floor.solvers import NATIVE_SOLVERS, NativeSolver
from benchmarks.step.floor.spec import FloorProblem
from benchmarks.step.floor.tasks import make_task
from benchmarks.step.timing import Stopwatch, gc_paused

Array = np.ndarray
ACTIVE_TOLERANCE = 1e-7  # rad/s: a bound counts as active this close to the solution


class Floor:
    """The floor step: kinematics, task, QP, native solve."""

    def __init__(self, problem: FloorProblem, solver: str) -> None:
        self.kinematics = problem.kinematics()
        self.task, rows = make_task(problem.task, problem.targets)
        count = NATIVES_PER_RESOLVER[problem.resolver.kind]
        self.natives: list[NativeSolver] = [NATIVE_SOLVERS[solver]() for _ in range(count)]
        self.resolver = make_resolver(problem.joints, problem.resolver, problem.dt,
                                      self.natives, rows)

    def step(self, q: Array, k: int) -> Array:
        """Return qdot (n,) rad/s at q, step k."""
        p, rotation, jacobian = self.kinematics(q)
        jacobian, v = self.task(p, rotation, jacobian, k)
        return self.resolver.velocity(q, jacobian, v)

    @property
    def inexact(self) -> int:
        """Return the number of "almost solved" answers kept so far."""
        return sum(native.inexact for native in self.natives)


class FloorRunner:
    """The floor's step, plus (untimed) statistics of the active bounds along the run."""

    label = "floor"

    def __init__(self, problem: FloorProblem, solver: str, q0: Array) -> None:
        self.floor = Floor(problem, solver)
        self.q0 = q0
        self.dt = problem.dt
        self.rewind()

    def rewind(self) -> None:
        """Go back to q0 and clear the statistics."""
        self.q = self.q0.copy()
        self.qdot = np.zeros_like(self.q)
        self.active_steps = 0
        self.active_changes = 0
        self.timed_steps = 0
        self._previous = b""

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        self.qdot = self.floor.step(self.q, k)
        self.q += self.dt * self.qdot

    def after(self, k: int) -> None:
        """Count the timed steps with an active bound and the changes of the active set."""
        resolver = self.floor.resolver
        if resolver.lb is None or resolver.ub is None:
            return
        mask = ((self.qdot - resolver.lb) < ACTIVE_TOLERANCE) | (
            (resolver.ub - self.qdot) < ACTIVE_TOLERANCE
        )
        key = mask.tobytes()
        self.active_steps += bool(mask.any())
        self.active_changes += self.timed_steps > 0 and key != self._previous
        self.timed_steps += 1
        self._previous = key

    @property
    def active_share(self) -> float:
        """Return the share of timed steps with at least one active bound (NaN: no bounds)."""
        return self.active_steps / self.timed_steps if self.timed_steps else float("nan")


def breakdown_floor(problem: FloorProblem, solver: str, q0: Array, warmup: int, steps: int
                    ) -> dict[str, float]:
    """Return the median us of the floor's kinematics, task + QP build and native solve."""
    floor = Floor(problem, solver)
    watch = Stopwatch()
    for native in floor.natives:
        native.solve = watch.wrap(native.solve)  # type: ignore[method-assign]
    q, dt, clock = q0.copy(), problem.dt, time.perf_counter_ns
    kin, build, solve = np.empty(steps), np.empty(steps), np.empty(steps)
    with gc_paused():
        for k in range(warmup):
            q += dt * floor.step(q, k)
        q = q0.copy()  # rewind: the timed steps are the run from t = 0
        watch.take()
        for k in range(steps):
            t0 = clock()
            p, rotation, jacobian = floor.kinematics(q)
            t1 = clock()
            jacobian, v = floor.task(p, rotation, jacobian, k)
            qdot = floor.resolver.velocity(q, jacobian, v)
            t2 = clock()
            q += dt * qdot
            solve_ns, _ = watch.take()
            kin[k], build[k], solve[k] = t1 - t0, t2 - t1 - solve_ns, solve_ns
    return {
        "floor_kin_us": float(np.median(kin)) / 1e3,
        "floor_build_us": float(np.median(build)) / 1e3,
        "floor_solve_us": float(np.median(solve)) / 1e3 if floor.natives else float("nan"),
    }
