"""clikqp's step, timed as a runner, and its breakdown (an instrumented run with timing shims)."""

from __future__ import annotations

import time
from contextlib import ExitStack
from typing import Any

import numpy as np
import qpsolvers

from benchmarks.step.problem import Case, make_clikqp
from benchmarks.step.timing import Stopwatch, gc_paused, shim
from clikqp.configuration import Configuration
from clikqp.resolvers.base import Resolver
from clikqp.tasks.base import Task

Array = np.ndarray
BREAKDOWN_PARTS = ("kin", "task", "traj", "bounds", "basis", "assembly", "solve", "call",
                   "integ", "resolver", "total")
WATCHED = ("task", "traj", "bounds", "basis", "solve", "call")


class ClikqpRunner:
    """clikqp's step: Configuration.update(q), resolver.velocity, q += dt qdot."""

    label = "clikqp"

    def __init__(self, case: Case, resolver_name: str, solver: str) -> None:
        self.resolver, _ = make_clikqp(case, resolver_name, solver)
        self.config = Configuration(case.model, case.scenario.q0)
        self.q0 = case.scenario.q0
        self.q = self.q0.copy()
        self.dt = case.dt

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        dt = self.dt
        self.config.update(self.q)
        qdot = self.resolver.velocity(self.config, k * dt, dt)
        self.q += dt * qdot

    def after(self, k: int) -> None:
        """Nothing to record."""

    def rewind(self) -> None:
        """Go back to q0."""
        self.q = self.q0.copy()


def _backends(resolver: Resolver) -> list[Any]:
    """Return the QP backends of a resolver (none for the projected gradient)."""
    backends = list(getattr(resolver, "backends", []))
    return backends or ([resolver.backend] if hasattr(resolver, "backend") else [])


def _instrument(stack: ExitStack, resolver: Resolver, task: Task,
                watches: dict[str, Stopwatch]) -> None:
    """Shim the library calls of one step with the stopwatches (undone when `stack` closes)."""
    stack.enter_context(shim(task, "compute", watches["task"]))
    # The tasks' hot path reads the trajectory through evaluate() (cached by t) where the
    # library has it, else through sample().
    trajectory = task.trajectory
    sampler = "evaluate" if hasattr(trajectory, "evaluate") else "sample"
    stack.enter_context(shim(trajectory, sampler, watches["traj"]))
    if hasattr(resolver, "_bounds"):
        stack.enter_context(shim(resolver._bounds, "update", watches["bounds"]))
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


def _timed_steps(resolver: Resolver, config: Configuration, q: Array, dt: float,
                 watches: dict[str, Stopwatch], steps: int) -> tuple[dict[str, Array], int]:
    """Run `steps` instrumented steps from q; return the ns of each part and the traj calls."""
    parts: dict[str, Array] = {name: np.empty(steps) for name in BREAKDOWN_PARTS}
    clock = time.perf_counter_ns
    traj_calls = 0
    with gc_paused():
        for i in range(steps):
            t0 = clock()
            config.update(q)
            t1 = clock()
            qdot = resolver.velocity(config, i * dt, dt)
            t2 = clock()
            q += dt * qdot
            t3 = clock()
            parts["kin"][i], parts["resolver"][i] = t1 - t0, t2 - t1
            parts["integ"][i], parts["total"][i] = t3 - t2, t3 - t0
            for name, watch in watches.items():
                parts[name][i], calls = watch.take()
                traj_calls += calls if name == "traj" else 0
    return parts, traj_calls


def breakdown_clikqp(case: Case, resolver_name: str, solver: str, warmup: int, steps: int
                     ) -> dict[str, float]:
    """Return the median us per step of each part of clikqp's step (instrumented run).

    kin: Configuration.update; task: task.compute (includes traj: trajectory.evaluate, or
    .sample in older trees; calls = its calls per step);
    bounds: BoxBounds.update; basis: HierarchicalQP._row_basis (rank test; SVD if deficient);
    solve: backend.solve;
    call: the solver call inside it (native backends: their update + solve, _run; a qpsolvers
    backend: qpsolvers.solve_problem); assembly: resolver.velocity - task - solve
    (so it includes bounds and basis); integ: q += dt qdot; total: the instrumented step.
    """
    resolver, task = make_clikqp(case, resolver_name, solver)
    config = Configuration(case.model, case.scenario.q0)
    q, dt = case.scenario.q0.copy(), case.dt
    for k in range(warmup):  # also builds the resolver's lazily allocated buffers
        config.update(q)
        q += dt * resolver.velocity(config, k * dt, dt)
    watches = {name: Stopwatch() for name in WATCHED}
    with ExitStack() as stack:
        _instrument(stack, resolver, task, watches)
        # rewind: the timed steps are the run from t = 0
        parts, traj_calls = _timed_steps(resolver, config, case.scenario.q0.copy(), dt,
                                         watches, steps)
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
