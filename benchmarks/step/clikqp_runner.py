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
from clikqp.tracking import Tracking

Array = np.ndarray
BREAKDOWN_PARTS = ("kin", "task", "traj", "bounds", "basis", "assembly", "solve", "call",
                   "integ", "resolver", "total")
WATCHED = ("task", "traj", "bounds", "basis", "solve", "call")


class ClikqpRunner:
    """clikqp's step as `simulate` runs it: the trajectory feeds the task its target at
    t = k dt, resolver.velocity, then Configuration.integrate (Euler step and kinematics)."""

    label = "clikqp"

    def __init__(self, case: Case, resolver_name: str, solver: str) -> None:
        self.resolver, self.tracking = make_clikqp(case, resolver_name, solver)
        self.config = Configuration(case.model, case.scenario.q0)
        self.q0 = case.scenario.q0
        self.dt = case.dt

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        dt = self.dt
        self.tracking.update(k * dt)
        self.config.integrate(self.resolver.velocity(self.config, k * dt, dt), dt)

    @property
    def q(self) -> Array:
        """Return the current configuration (rad, read-only)."""
        return self.config.q

    def after(self, k: int) -> None:
        """Nothing to record."""

    def rewind(self) -> None:
        """Go back to q0."""
        self.config.update(self.q0)


def _backends(resolver: Resolver) -> list[Any]:
    """Return the QP backends of a resolver (none for the projected gradient)."""
    backends = list(getattr(resolver, "backends", []))
    return backends or ([resolver.backend] if hasattr(resolver, "backend") else [])


def _instrument(stack: ExitStack, resolver: Resolver, tracking: Tracking,
                watches: dict[str, Stopwatch]) -> None:
    """Shim the library calls of one step with the stopwatches (undone when `stack` closes)."""
    stack.enter_context(shim(tracking.task, "compute", watches["task"]))
    stack.enter_context(shim(tracking.trajectory, "evaluate", watches["traj"]))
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


def _timed_steps(resolver: Resolver, tracking: Tracking, config: Configuration, dt: float,
                 watches: dict[str, Stopwatch], steps: int) -> tuple[dict[str, Array], int]:
    """Run `steps` instrumented steps from config; return the ns of each part and traj calls."""
    parts: dict[str, Array] = {name: np.empty(steps) for name in BREAKDOWN_PARTS}
    clock = time.perf_counter_ns
    traj_calls = 0
    kinematics = config.model.kinematics
    with gc_paused():
        for i in range(steps):
            t0 = clock()
            tracking.update(i * dt)
            qdot = resolver.velocity(config, i * dt, dt)
            t1 = clock()
            config.integrate(qdot, dt)
            t2 = clock()
            kinematics(config._q, config.position, config.rotation, config.jacobian)
            t3 = clock()
            parts["kin"][i], parts["resolver"][i] = t3 - t2, t1 - t0
            parts["integ"][i], parts["total"][i] = t2 - t1 - (t3 - t2), t2 - t0
            for name, watch in watches.items():
                parts[name][i], calls = watch.take()
                traj_calls += calls if name == "traj" else 0
    return parts, traj_calls


def breakdown_clikqp(case: Case, resolver_name: str, solver: str, warmup: int, steps: int
                     ) -> dict[str, float]:
    """Return the median us per step of each part of clikqp's step (instrumented run).

    kin: the model's kinematics (timed once more after each step, at the same q);
    resolver: feeding the target (traj: trajectory.evaluate; calls = its calls per step) and
    resolver.velocity; task: task.compute;
    bounds: Constraints.box; basis: HierarchicalQP._row_basis (rank test; SVD if deficient);
    solve: backend.solve;
    call: the solver call inside it (native backends: their update + solve, _run; a qpsolvers
    backend: qpsolvers.solve_problem); assembly: resolver.velocity - task - solve
    (so it includes bounds and basis); integ: Configuration.integrate less its kinematics;
    total: the instrumented step (feed, resolver, integrate).
    """
    resolver, tracking = make_clikqp(case, resolver_name, solver)
    config = Configuration(case.model, case.scenario.q0)
    dt = case.dt
    for k in range(warmup):  # also builds the resolver's lazily allocated buffers
        tracking.update(k * dt)
        config.integrate(resolver.velocity(config, k * dt, dt), dt)
    watches = {name: Stopwatch() for name in WATCHED}
    with ExitStack() as stack:
        _instrument(stack, resolver, tracking, watches)
        config.update(case.scenario.q0)  # rewind: the timed steps are the run from t = 0
        parts, traj_calls = _timed_steps(resolver, tracking, config, dt, watches, steps)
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
