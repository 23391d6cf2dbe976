"""clikqp's step, timed as a runner, and its breakdown (an instrumented run with timing shims)."""

from __future__ import annotations

import time
from contextlib import ExitStack
from typing import Any

import numpy as np
import qpsolvers

from benchmarks.step.problem import Case, make_clikqp, start_velocity
from benchmarks.step.timing import Stopwatch, gc_paused, shim
from clikqp.configuration import Configuration
from clikqp.resolvers.base import Resolver
from clikqp.tracking import Tracking

Array = np.ndarray
BREAKDOWN_PARTS = ("kin", "task", "traj", "bounds", "basis", "assembly", "solve", "call",
                   "integ", "resolver", "total")
WATCHED = ("task", "traj", "bounds", "basis", "solve", "call")


def is_accelerating(resolver: Resolver) -> bool:
    """Return whether the resolver gives qddot (simulate's test)."""
    return getattr(resolver, "level", "velocity") == "acceleration"


def _core(resolver: Resolver) -> Resolver:
    """Return the resolver that assembles and solves the step (an acceleration level's inner)."""
    return getattr(resolver, "inner", resolver)


class ClikqpRunner:
    """clikqp's step as `simulate` runs it: the trajectory feeds the task its target at
    t = k dt, resolver.velocity, then Configuration.integrate (the Euler step; the kinematics
    when next read); at the acceleration level resolver.acceleration, then
    Configuration.integrate_acceleration (the zero-order hold on (q, qdot)), from simulate's
    start velocity."""

    label = "clikqp"

    def __init__(self, case: Case, resolver_name: str, solver: str) -> None:
        self.resolver, self.tracking = make_clikqp(case, resolver_name, solver)
        self.config = Configuration(case.model, case.scenario.q0)
        self.q0 = case.scenario.q0
        self.dt = case.dt
        self.accelerating = is_accelerating(self.resolver)
        self.velocity0 = (start_velocity(case, resolver_name, solver) if self.accelerating
                          else None)
        self.rewind()

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        dt, config = self.dt, self.config
        self.tracking.update(k * dt)
        if self.accelerating:
            config.integrate_acceleration(self.resolver.acceleration(config, k * dt, dt), dt)
        else:
            config.integrate(self.resolver.velocity(config, k * dt, dt), dt)

    @property
    def q(self) -> Array:
        """Return the current configuration (rad, read-only)."""
        return self.config.q

    def after(self, k: int) -> None:
        """Nothing to record."""

    def rewind(self) -> None:
        """Go back to q0 (and the start velocity, at the acceleration level)."""
        self.config.update(self.q0, self.velocity0)


def _backends(resolver: Resolver) -> list[Any]:
    """Return the QP backends of a resolver (none for the projected gradient)."""
    resolver = _core(resolver)
    backends = list(getattr(resolver, "backends", []))
    return backends or ([resolver.backend] if hasattr(resolver, "backend") else [])


def _instrument(stack: ExitStack, resolver: Resolver, tracking: Tracking,
                watches: dict[str, Stopwatch]) -> None:
    """Shim the library calls of one step with the stopwatches (undone when `stack` closes)."""
    method = "compute_acceleration" if is_accelerating(resolver) else "compute"
    stack.enter_context(shim(tracking.task, method, watches["task"]))
    stack.enter_context(shim(tracking.trajectory, "evaluate", watches["traj"]))
    resolver = _core(resolver)
    if hasattr(resolver, "_bounds"):
        stack.enter_context(shim(resolver._bounds, "box", watches["bounds"]))
    if hasattr(resolver, "_row_basis"):
        stack.enter_context(shim(resolver, "_row_basis", watches["basis"]))
    via_qpsolvers = False
    for backend in _backends(resolver):
        stack.enter_context(shim(backend, "solve", watches["solve"]))
        if "qpsolvers" in type(backend).__module__:
            via_qpsolvers = True
        elif hasattr(backend, "_run"):
            stack.enter_context(shim(backend, "_run", watches["call"]))
    if via_qpsolvers:
        stack.enter_context(shim(qpsolvers, "solve_problem", watches["call"]))


def _timed_steps(runner: ClikqpRunner, watches: dict[str, Stopwatch], steps: int
                 ) -> tuple[dict[str, Array], int]:
    """Run `steps` instrumented steps of the runner; return the ns of each part and traj calls."""
    parts: dict[str, Array] = {name: np.empty(steps) for name in BREAKDOWN_PARTS}
    clock = time.perf_counter_ns
    traj_calls = 0
    resolver, tracking, config, dt = runner.resolver, runner.tracking, runner.config, runner.dt
    accelerating = runner.accelerating
    with gc_paused():
        for i in range(steps):
            t0 = clock()
            tracking.update(i * dt)
            if accelerating:
                qddot = resolver.acceleration(config, i * dt, dt)
            else:
                qdot = resolver.velocity(config, i * dt, dt)
            t1 = clock()
            if accelerating:
                config.integrate_acceleration(qddot, dt)
            else:
                config.integrate(qdot, dt)
            t2 = clock()
            config.frame_jacobian()  # the end frame's lazy kinematics (the next step reads it)
            t3 = clock()
            parts["kin"][i], parts["resolver"][i] = t3 - t2, t1 - t0
            parts["integ"][i], parts["total"][i] = t2 - t1, t3 - t0
            for name, watch in watches.items():
                parts[name][i], calls = watch.take()
                traj_calls += calls if name == "traj" else 0
    return parts, traj_calls


def breakdown_clikqp(case: Case, resolver_name: str, solver: str, warmup: int, steps: int
                     ) -> dict[str, float]:
    """Return the median us per step of each part of clikqp's step (instrumented run).

    kin: the model's kinematics of the end frame (computed lazily: timed as the first read
    after the integration);
    resolver: feeding the target (traj: trajectory.evaluate; calls = its calls per step) and
    resolver.velocity (or .acceleration); task: task.compute (or .compute_acceleration, with
    the drift);
    bounds: Constraints.box; basis: HierarchicalQP._row_basis (rank test; SVD if deficient);
    solve: backend.solve;
    call: the solver call inside it (native backends: their update + solve, _run; a qpsolvers
    backend: qpsolvers.solve_problem); assembly: resolver.velocity - task - solve
    (so it includes bounds and basis); integ: Configuration.integrate (no kinematics);
    total: the instrumented step (feed, resolver, integrate).
    """
    runner = ClikqpRunner(case, resolver_name, solver)
    for k in range(warmup):  # also builds the resolver's lazily allocated buffers
        runner.step(k)
    watches = {name: Stopwatch() for name in WATCHED}
    with ExitStack() as stack:
        _instrument(stack, runner.resolver, runner.tracking, watches)
        runner.rewind()  # the timed steps are the run from t = 0
        parts, traj_calls = _timed_steps(runner, watches, steps)
    resolver = _core(runner.resolver)
    parts["assembly"] = parts["resolver"] - parts["task"] - parts["solve"]
    result = {f"{name}_us": float(np.median(values)) / 1e3 for name, values in parts.items()}
    if not _backends(resolver):
        result.update(solve_us=float("nan"), call_us=float("nan"))
    if not hasattr(resolver, "_bounds"):
        result["bounds_us"] = float("nan")
    if not hasattr(resolver, "_row_basis"):
        result["basis_us"] = float("nan")
    result["traj_calls"] = traj_calls / steps
    return result
