"""Time one full clikqp control step against a hand-written floor and against pink.

    python benchmarks/bench_step.py [--steps 5000] [--warmup 500] [--json PATH]
        [--robots panda planar3 spatial4] [--solvers daqp proxqp quadprog osqp clarabel piqp]
        [--resolvers projected_gradient weighted_qp hierarchical_qp] [--check-steps 20]

One step is: kinematics update (Configuration.update), task Jacobian and error, QP assembly,
solve, integration q += dt qdot.  Each resolver (projected_gradient, weighted_qp,
hierarchical_qp; the QP ones with every solver) is driven along its scenario's trajectory, t
advancing by dt (the trajectories are periodic, so runs longer than the scenario go on around
the curve), so the active bounds change as they do in a real run.  Per configuration:

- clikqp: median and p95 (perf_counter_ns) over ``--steps`` steps from t = 0, after
  ``--warmup`` untimed steps of the same trajectory and a rewind to q0 (solvers stay set up).
- floor: the same step written with the least possible Python: one Pinocchio
  computeFrameJacobian + data.oMf read (the closed-form kinematics kernel for the paper's arms), the
  same QP (same P, q, bounds) built with a few numpy calls into preallocated arrays, solved by the
  solver's own API with the solver object kept alive between steps.  The targets are sampled
  beforehand, so the floor pays nothing for the trajectory.
- pink (Panda, daqp and proxqp, only if ``import pink`` works) on the same model and target.
- clikqp, the floor and pink run interleaved in one loop (each keeps its own q), so that their
  ratios hold even when the load on the machine changes during the run.
- a breakdown of clikqp's step (instrumented second run, timing shims on the library's calls)
  and of the floor's.
- one 4000-step tracking run of the Panda scenario through ``clikqp.methods.run_method``.

Before timing, clikqp, the floor and an exact reference (the floor's QP solved by daqp) run in
lockstep on the same q for ``--check-steps`` steps: a loud warning says if clikqp's and the
floor's qdot differ by more than 1e-6, and which of the two is off.  The garbage collector is
paused during every timed loop.  This file is a benchmark, not a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import clarabel
import daqp
import numpy as np
import osqp
import pinocchio as pin
import piqp
import qpsolvers
import quadprog
from proxsuite import proxqp

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError
from clikqp.methods import build_resolver, run_method
from clikqp.models.base import RobotModel
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.qp import available_solvers
from clikqp.qp.csc import StackedCSC, UpperTriangleCSC
from clikqp.qp.qpsolvers_backend import QpsolversBackend
from clikqp.qp.registry import NATIVE_SETTINGS, SOLVER_SETTINGS
from clikqp.resolvers.base import Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.scenario import MethodSpec, Scenario, load_scenario
from clikqp.tasks.base import Task
from clikqp.trajectories import Trajectory

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = {
    "panda": REPO / "tasks" / "panda_pose.toml",
    "planar3": REPO / "tasks" / "paper_planar3.toml",
    "spatial4": REPO / "tasks" / "paper_spatial4.toml",
}
WQP_METHOD = "WQP OM A + bounds"
HQP_METHOD = "HQP OM A + bounds"
RESOLVERS = ("projected_gradient", "weighted_qp", "hierarchical_qp")
SOLVERS = ("daqp", "proxqp", "quadprog", "osqp", "clarabel", "piqp")
PINK_SOLVERS = ("daqp", "proxqp")
NUMPY = "numpy"  # the "solver" of the projected-gradient method
CHECK_TOLERANCE = 1e-6  # floor vs clikqp qdot, inf-norm relative to max(1, |qdot|)
ACTIVE_TOLERANCE = 1e-7  # rad/s: a bound counts as active this close to the solution
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
VERSIONED = (
    "numpy", "scipy", "pin", "example-robot-data", "qpsolvers", "daqp", "proxsuite", "osqp",
    "quadprog", "clarabel", "piqp", "pin-pink", "clikqp",
)

Array = np.ndarray


class FloorSolveError(RuntimeError):
    """A native solver did not report an optimal solution in the floor."""


# ----------------------------------------------------------------------------------------------
# The work: one robot, its scenario, its three methods, its targets sampled once
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Targets:
    """The trajectory sampled at t_k = k dt: arrays with one row per step k."""

    position: Array  # (N, 3) m
    velocity: Array  # (N, 3) m/s
    rotation: Array  # (N, 3, 3)
    angular_velocity: Array  # (N, 3) rad/s

    @classmethod
    def sample(cls, trajectory: Trajectory, dt: float, count: int) -> Targets:
        """Return the samples of `trajectory` at k dt for k = 0 .. count - 1."""
        samples = [trajectory.sample(k * dt) for k in range(count)]
        return cls(
            position=np.array([s.position for s in samples]),
            velocity=np.array([s.velocity for s in samples]),
            rotation=np.array([s.rotation for s in samples]),
            angular_velocity=np.array([s.angular_velocity for s in samples]),
        )


@dataclass
class Case:
    """One robot: its scenario, the method row of each resolver, the sampled targets."""

    robot: str
    scenario: Scenario
    specs: dict[str, MethodSpec]
    targets: Targets

    @property
    def dt(self) -> float:
        """Return the control period (s)."""
        return self.scenario.dt

    @property
    def model(self) -> RobotModel:
        """Return the robot model."""
        return self.scenario.model

    def describe(self) -> str:
        """Return a one-line description of the robot, task, objective and bounds."""
        spec, task = self.specs["weighted_qp"], self.scenario.task_spec
        rows = "pose (6 rows)" if task["type"] == "pose" else (
            f"position {''.join(task.get('axes', ('x', 'y', 'z')))} "
            f"({len(task.get('axes', 'xyz'))} rows)"
        )
        return (
            f"{self.robot}: {self.model.nq} joints, {rows} task K={task['gain']:g}/s, "
            f"{spec.objective.replace('om_a', 'OM A')} order {spec.order} k0={spec.k0:g}, "
            f"hard bounds {'+'.join(spec.limits)}, dt={self.dt * 1e3:g} ms "
            f"(scenario {self.scenario.path.relative_to(REPO)})"
        )


def load_case(robot: str, count: int) -> Case:
    """Return the case of `robot` with targets for `count` steps."""
    scenario = load_scenario(SCENARIOS[robot])
    by_name = {spec.name: spec for spec in scenario.methods}
    wqp, hqp = by_name[WQP_METHOD], by_name[HQP_METHOD]
    # The paper's method with the same objective (order 2, same k0) as the QP rows, no bounds.
    pg = dataclasses.replace(
        wqp, name="PG OM A order 2", resolver="projected_gradient", limits=(), solver=None
    )
    specs = {"projected_gradient": pg, "weighted_qp": wqp, "hierarchical_qp": hqp}
    return Case(robot, scenario, specs, Targets.sample(scenario.trajectory, scenario.dt, count))


def make_clikqp(case: Case, resolver: str, solver: str) -> tuple[Resolver, Task]:
    """Return a fresh clikqp resolver (and its primary task) for one configuration."""
    task = case.scenario.make_task()
    spec = case.specs[resolver]
    return build_resolver(case.scenario, spec, solver if solver != NUMPY else "daqp", task), task


# ----------------------------------------------------------------------------------------------
# Timing helpers
# ----------------------------------------------------------------------------------------------


@contextmanager
def gc_paused() -> Iterator[None]:
    """Collect once, then keep the garbage collector off for a timed loop."""
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


class Stopwatch:
    """Accumulates the time (ns) and number of calls of the functions it wraps."""

    def __init__(self) -> None:
        self.ns = 0
        self.calls = 0

    def wrap(self, function: Callable[..., Any]) -> Callable[..., Any]:
        """Return `function` with its wall time added to this stopwatch on every call."""
        clock = time.perf_counter_ns

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                self.ns += clock() - start
                self.calls += 1

        return timed

    def take(self) -> tuple[int, int]:
        """Return (ns, calls) since the last take and reset both."""
        ns, calls = self.ns, self.calls
        self.ns = self.calls = 0
        return ns, calls


@contextmanager
def shim(owner: Any, name: str, watch: Stopwatch) -> Iterator[None]:
    """Replace owner.name by a timed wrapper for the duration of the block."""
    original = getattr(owner, name)
    own = name in getattr(owner, "__dict__", {})
    setattr(owner, name, watch.wrap(original))
    try:
        yield
    finally:
        if own:
            setattr(owner, name, original)
        else:
            delattr(owner, name)


def median_p95(ns: Array) -> tuple[float, float]:
    """Return (median, p95) of per-step times in ns, in microseconds."""
    return float(np.median(ns)) / 1e3, float(np.percentile(ns, 95)) / 1e3


# ----------------------------------------------------------------------------------------------
# clikqp runs
# ----------------------------------------------------------------------------------------------


class Stepper(Protocol):
    """One way of running the control step, holding its own state q."""

    label: str

    def step(self, k: int) -> None:
        """Run the full step k (timed)."""
        ...

    def after(self, k: int) -> None:
        """Bookkeeping after timed step k, outside the timed window."""
        ...

    def rewind(self) -> None:
        """Go back to the start q0 (t = 0); solver objects and warm starts stay alive."""
        ...


def time_interleaved(
    steppers: Sequence[Stepper], warmup: int, steps: int, block: int = 1
) -> list[Array]:
    """Return the per-step ns of each stepper over the timed steps, steps run interleaved.

    The warm-up runs the first `warmup` steps of the trajectory untimed; then every stepper
    rewinds to q0 and the timed run covers steps 0 .. steps - 1 from t = 0, the run that
    simulate() does (start transient included), with solver objects already set up.  The
    steppers take turns every `block` steps (the order alternates between turns), so that
    clikqp, the floor and pink see the same machine conditions even when the load on the
    machine changes; a block of consecutive steps is what a control loop runs, with its data
    warm in the caches (block = 1 interleaves every single step).
    """
    clock = time.perf_counter_ns
    times = np.empty((len(steppers), steps), dtype=np.int64)
    forward = list(enumerate(steppers))
    backward = forward[::-1]
    with gc_paused():
        for k in range(warmup):
            for stepper in steppers:
                stepper.step(k)
        for stepper in steppers:
            stepper.rewind()
        for turn, first in enumerate(range(0, steps, block)):
            ks = range(first, min(first + block, steps))
            for i, stepper in forward if turn % 2 == 0 else backward:
                for k in ks:
                    start = clock()
                    stepper.step(k)
                    times[i, k] = clock() - start
                    stepper.after(k)  # untimed, before the stepper's next step
    return list(times)


class ClikqpStepper:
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


BREAKDOWN_PARTS = ("kin", "task", "traj", "bounds", "basis", "assembly", "solve", "call",
                   "integ", "resolver", "total")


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
    q = case.scenario.q0.copy()
    dt = case.dt
    for k in range(warmup):  # also builds the resolver's lazily allocated buffers
        config.update(q)
        q += dt * resolver.velocity(config, k * dt, dt)
    q = case.scenario.q0.copy()  # rewind: the timed steps are the run from t = 0

    watches = {name: Stopwatch() for name in ("task", "traj", "bounds", "basis", "solve", "call")}
    backends = list(getattr(resolver, "backends", [])) or (
        [resolver.backend] if hasattr(resolver, "backend") else []
    )
    calls_per_step = 0.0
    parts: dict[str, Array] = {name: np.empty(steps) for name in BREAKDOWN_PARTS}
    with ExitStack() as stack:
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
        native_via_qpsolvers = False
        for backend in backends:
            stack.enter_context(shim(backend, "solve", watches["solve"]))
            if isinstance(backend, QpsolversBackend):
                native_via_qpsolvers = True
            elif hasattr(backend, "_run"):
                stack.enter_context(shim(backend, "_run", watches["call"]))
        if native_via_qpsolvers:
            stack.enter_context(shim(qpsolvers, "solve_problem", watches["call"]))
        clock = time.perf_counter_ns
        traj_calls = 0
        with gc_paused():
            for i in range(steps):
                t = i * dt
                t0 = clock()
                config.update(q)
                t1 = clock()
                qdot = resolver.velocity(config, t, dt)
                t2 = clock()
                q += dt * qdot
                t3 = clock()
                parts["kin"][i] = t1 - t0
                parts["resolver"][i] = t2 - t1
                parts["integ"][i] = t3 - t2
                parts["total"][i] = t3 - t0
                for name, watch in watches.items():
                    ns, calls = watch.take()
                    parts[name][i] = ns
                    if name == "traj":
                        traj_calls += calls
        calls_per_step = traj_calls / steps
    parts["assembly"] = parts["resolver"] - parts["task"] - parts["solve"]
    result = {f"{name}_us": float(np.median(values)) / 1e3 for name, values in parts.items()}
    if not backends:
        result.update(solve_us=float("nan"), call_us=float("nan"))
    if not hasattr(resolver, "_bounds"):
        result["bounds_us"] = float("nan")
    if not hasattr(resolver, "_row_basis"):
        result["basis_us"] = float("nan")
    result["traj_calls"] = calls_per_step
    return result


# ----------------------------------------------------------------------------------------------
# The floor: kinematics, task, QP, native solvers
# ----------------------------------------------------------------------------------------------


class PinocchioKinematics:
    """One computeFrameJacobian (LOCAL_WORLD_ALIGNED) and a read of data.oMf[frame].

    computeFrameJacobian refreshes data.oMf[frame]; when the bindings hand out live views of
    its translation and rotation (Pinocchio 4.1 does), they are taken once and read for free.
    """

    def __init__(self, arm: PinocchioArm) -> None:
        self.model = arm.model
        self.data = arm.model.createData()
        self.frame_id = arm.frame_id
        placement = self.data.oMf[self.frame_id]
        self.translation, self.rotation = placement.translation, placement.rotation
        self.live = False
        q = arm.middle + 0.3 * (arm.upper - arm.lower)
        self(q)
        reference = self.model.createData()
        pin.framesForwardKinematics(self.model, reference, q)
        expected = reference.oMf[self.frame_id]
        self.live = bool(
            np.allclose(self.translation, expected.translation, rtol=0.0, atol=1e-12)
            and np.allclose(self.rotation, expected.rotation, rtol=0.0, atol=1e-12)
        )

    def __call__(self, q: Array) -> tuple[Array, Array, Array]:
        """Return (position (3,), rotation (3, 3), Jacobian (6, n)) at q."""
        jacobian = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, LOCAL_WORLD_ALIGNED
        )
        if self.live:
            return self.translation, self.rotation, jacobian
        placement = self.data.oMf[self.frame_id]
        return placement.translation, placement.rotation, jacobian


class ClosedFormKinematics:
    """The model's own closed-form kinematics (clikqp's DH kernel) into preallocated arrays."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.position = np.empty(3)
        self.rotation = np.empty((3, 3))
        self.jacobian = np.empty((6, model.nq))

    def __call__(self, q: Array) -> tuple[Array, Array, Array]:
        """Return (position (3,), rotation (3, 3), Jacobian (6, n)) at q."""
        self.model.kinematics(q, self.position, self.rotation, self.jacobian)
        return self.position, self.rotation, self.jacobian


class FloorPoseTask:
    """v = [pdot_d + K (p_d - p); w_d + K log3(R_d R^T)], J the full 6-row Jacobian."""

    def __init__(self, targets: Targets, gain: float, orientation_gain: float) -> None:
        self.targets = targets
        self.gain = gain
        self.orientation_gain = orientation_gain
        self.velocity = np.empty(6)

    def __call__(self, p: Array, rotation: Array, jacobian: Array, k: int) -> tuple[Array, Array]:
        """Return (J (6, n), v (6,)) at step k."""
        targets, v = self.targets, self.velocity
        v[:3] = targets.velocity[k] + self.gain * (targets.position[k] - p)
        v[3:] = targets.angular_velocity[k] + self.orientation_gain * pin.log3(
            targets.rotation[k] @ rotation.T
        )
        return jacobian, v


class FloorPositionTask:
    """v = pdot_d + K (p_d - p) and J on the task's axes (a strided view when possible)."""

    def __init__(self, targets: Targets, axes: Sequence[str], gain: float) -> None:
        rows = ["xyz".index(a) for a in axes]
        step = rows[1] - rows[0] if len(rows) > 1 else 1
        if step > 0 and rows == list(range(rows[0], rows[-1] + 1, step)):
            self.rows: slice | list[int] = slice(rows[0], rows[-1] + 1, step)
        else:
            self.rows = rows
        self.velocity = targets.velocity[:, self.rows].copy()
        self.position = targets.position[:, self.rows].copy()
        self.gain = gain

    def __call__(self, p: Array, rotation: Array, jacobian: Array, k: int) -> tuple[Array, Array]:
        """Return (J (m, n), v (m,)) at step k."""
        rows = self.rows
        return jacobian[rows], self.velocity[k] + self.gain * (self.position[k] - p[rows])


class NativeSolver(Protocol):
    """min 1/2 x'Px + c'x s.t. lb <= x <= ub (and A x = b), the solver object kept alive.

    `inexact` counts the solves accepted with an "almost solved" status (OSQP, Clarabel).
    """

    name: str
    inexact: int

    def solve(
        self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
        b: Array | None = None,
    ) -> Array:
        """Return the minimiser x (n,); raise FloorSolveError if not solved."""
        ...


class DaqpNative:
    """daqp.Model: setup once, then update(H, f, [A], bupper, blower) + solve."""

    name = "daqp"

    def __init__(self) -> None:
        self.inexact = 0
        self._model: Any = None
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            self._upper, self._lower = np.empty(n + m), np.empty(n + m)
            self._sense = np.zeros(n + m, dtype=np.intc)
            self._sense[n:] = 5  # equality rows: active and immutable
            self._model = None
        upper, lower = self._upper, self._lower
        upper[:n] = ub
        lower[:n] = lb
        if m:
            upper[n:] = b
            lower[n:] = b
        if self._model is None:
            model = daqp.Model()
            model.settings = dict(SOLVER_SETTINGS["daqp"])
            flag, _ = model.setup(P, c, np.empty((0, n)) if A is None else A, upper, lower,
                                  self._sense)
            if flag < 0:
                raise FloorSolveError(f"daqp setup exitflag {flag}")
            self._model = model
        else:
            self._model.update(H=P, f=c, A=A, bupper=upper, blower=lower)
        x, _, exitflag, _ = self._model.solve()
        if exitflag != 1:
            raise FloorSolveError(f"daqp exitflag {exitflag}")
        return x


class ProxqpNative:
    """proxqp.dense.QP with box constraints: init once, then update + warm-started solve."""

    name = "proxqp"

    def __init__(self) -> None:
        self.inexact = 0
        self._qp: Any = None
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,) (a view on the solver's memory)."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            qp = proxqp.dense.QP(n, m, 0, True)
            for key, value in NATIVE_SETTINGS["proxqp"].items():
                setattr(qp.settings, key, value)
            qp.settings.verbose = False
            qp.settings.compute_timings = False
            qp.settings.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.init(H=P, g=c, A=A, b=b, l_box=lb, u_box=ub)
            qp.solve()
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp = qp
        else:
            self._qp.update(H=P, g=c, A=A, b=b, l_box=lb, u_box=ub)
            self._qp.solve()
        status = self._qp.results.info.status
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise FloorSolveError(f"proxqp status {status}")
        return self._qp.results.x


class QuadprogNative:
    """quadprog.solve_qp (no persistent object): min 1/2 x'Gx - a'x s.t. C'x >= b, meq first."""

    name = "quadprog"

    def __init__(self) -> None:
        self.inexact = 0
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            self._C = np.zeros((n, m + 2 * n))
            self._C[:, m:m + n] = np.eye(n)
            self._C[:, m + n:] = -np.eye(n)
            self._b = np.empty(m + 2 * n)
            self._a = np.empty(n)
        C, bvec = self._C, self._b
        if m:
            C[:, :m] = A.T
            bvec[:m] = b
        bvec[m:m + n] = lb
        np.negative(ub, out=bvec[m + n:])
        np.negative(c, out=self._a)
        try:
            return quadprog.solve_qp(P, self._a, C, bvec, m)[0]
        except ValueError as exc:
            raise FloorSolveError(f"quadprog: {exc}") from exc


class OsqpNative:
    """osqp.OSQP: setup once, then update(Px, q, l, u, [Ax]) + warm-started solve."""

    name = "osqp"

    def __init__(self) -> None:
        self.inexact = 0
        settings = dict(SOLVER_SETTINGS["osqp"])
        self._raise_error = bool(settings.pop("raise_error", False))
        settings["verbose"] = False
        self._settings = settings
        self._solver: Any = None
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,)."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            self._p = UpperTriangleCSC(n)
            self._a = StackedCSC(n, m, [(1.0, None)])
            self._l, self._u = np.empty(m + n), np.empty(m + n)
            self._solver = None
        lower, upper = self._l, self._u
        if m:
            self._a.set_rows(0, A)
            lower[:m] = b
            upper[:m] = b
        lower[m:] = lb
        upper[m:] = ub
        px = self._p.values(P)
        if self._solver is None:
            solver = osqp.OSQP()
            solver.setup(
                P=self._p.matrix(), q=c, A=self._a.matrix(), l=lower, u=upper, **self._settings
            )
            self._solver = solver
        elif m:
            self._solver.update(Px=px, q=c, l=lower, u=upper, Ax=self._a.data)
        else:
            self._solver.update(Px=px, q=c, l=lower, u=upper)
        result = self._solver.solve(raise_error=self._raise_error)
        if result.info.status_val == osqp.SolverStatus.OSQP_SOLVED_INACCURATE:
            self.inexact += 1  # kept: the floor is for timing; the count is reported
        elif result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            raise FloorSolveError(f"osqp status {result.info.status}")
        return result.x


class ClarabelNative:
    """clarabel.DefaultSolver built once, then update(P, q, [A], b) + solve."""

    name = "clarabel"

    def __init__(self) -> None:
        self.inexact = 0
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in SOLVER_SETTINGS["clarabel"].items():
            setattr(settings, key, value)
        self._settings = settings
        self._solver: Any = None
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,): A x + s = [b; ub; -lb], s in {0}^m x R+^2n."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            self._p = UpperTriangleCSC(n)
            self._a = StackedCSC(n, m, [(1.0, None), (-1.0, None)])
            self._rhs = np.empty(m + 2 * n)
            self._cones = ([clarabel.ZeroConeT(m)] if m else []) + [
                clarabel.NonnegativeConeT(2 * n)
            ]
            self._solver = None
        rhs = self._rhs
        if m:
            self._a.set_rows(0, A)
            rhs[:m] = b
        rhs[m:m + n] = ub
        np.negative(lb, out=rhs[m + n:])
        px = self._p.values(P)
        if self._solver is None or not self._solver.is_data_update_allowed():
            self._solver = clarabel.DefaultSolver(
                self._p.matrix(), c, self._a.matrix(), rhs, self._cones, self._settings
            )
        elif m:
            self._solver.update(P=px, q=c, A=self._a.data, b=rhs)
        else:
            self._solver.update(P=px, q=c, b=rhs)
        solution = self._solver.solve()
        if solution.status == clarabel.SolverStatus.AlmostSolved:
            self.inexact += 1  # kept: the floor is for timing; the count is reported
        elif solution.status != clarabel.SolverStatus.Solved:
            raise FloorSolveError(f"clarabel status {solution.status}")
        return np.array(solution.x)


class PiqpNative:
    """piqp.DenseSolver: setup once, then update(P, c, [A, b], x_l, x_u) + solve."""

    name = "piqp"

    def __init__(self) -> None:
        self.inexact = 0
        self._solver: Any = None
        self._structure = (-1, -1)

    def solve(self, P: Array, c: Array, lb: Array, ub: Array, A: Array | None = None,
              b: Array | None = None) -> Array:
        """Return the minimiser x (n,) (a view on the solver's memory)."""
        n, m = c.shape[0], 0 if A is None else A.shape[0]
        if self._structure != (n, m):
            self._structure = (n, m)
            self._a = np.empty((m, n), order="F")
            self._solver = None
        # PIQP takes column-major matrices: P is symmetric, so P.T is the same values in F order.
        a_matrix = None
        if m:
            self._a[...] = A
            a_matrix = self._a
        if self._solver is None:
            solver = piqp.DenseSolver()
            solver.settings.verbose = False
            for key, value in SOLVER_SETTINGS["piqp"].items():
                setattr(solver.settings, key, value)
            solver.setup(P.T, c, A=a_matrix, b=b, x_l=lb, x_u=ub)
            self._solver = solver
        else:
            self._solver.update(P=P.T, c=c, A=a_matrix, b=b, x_l=lb, x_u=ub)
        status = self._solver.solve()
        if status != piqp.PIQP_SOLVED:
            raise FloorSolveError(f"piqp status {status}")
        return self._solver.result.x


NATIVE_SOLVERS: dict[str, Callable[[], NativeSolver]] = {
    "daqp": DaqpNative,
    "proxqp": ProxqpNative,
    "quadprog": QuadprogNative,
    "osqp": OsqpNative,
    "clarabel": ClarabelNative,
    "piqp": PiqpNative,
}


class FloorBounds:
    """lb = max(g (q_min - q) / dt, -v_max), ub = min(g (q_max - q) / dt, v_max), in place."""

    def __init__(self, model: RobotModel, spec: MethodSpec, dt: float) -> None:
        if set(spec.limits) != {"position", "velocity"}:
            raise ValueError(f"the floor expects position and velocity bounds, got {spec.limits}")
        self.lower = model.lower + spec.position_limit_margin
        self.upper = model.upper - spec.position_limit_margin
        self.scale = spec.position_limit_gain / dt
        self.vmax = spec.velocity_limit_scale * model.velocity_limit
        self.minus_vmax = -self.vmax
        self.lb = np.empty(model.nq)
        self.ub = np.empty(model.nq)

    def __call__(self, q: Array) -> tuple[Array, Array]:
        """Return (lb, ub) (n,) rad/s at q."""
        lb, ub = self.lb, self.ub
        np.subtract(self.lower, q, out=lb)
        lb *= self.scale
        np.maximum(lb, self.minus_vmax, out=lb)
        np.subtract(self.upper, q, out=ub)
        ub *= self.scale
        np.minimum(ub, self.vmax, out=ub)
        return lb, ub


def _om_a(model: RobotModel) -> tuple[Array, Array]:
    """Return (Hessian diagonal 2 / (n range^2), middle) of OM A: grad = h (q - middle)."""
    span = model.upper - model.lower
    return 2.0 / (model.nq * span**2), 0.5 * (model.lower + model.upper)


class FloorWeightedQP:
    """P = J'J + lam (I + k0 dt H), c = lam k0 grad - J'v, box bounds; one native solve."""

    def __init__(self, model: RobotModel, spec: MethodSpec, dt: float, regularization: float,
                 native: NativeSolver) -> None:
        n = model.nq
        h, self.middle = _om_a(model)
        curvature = spec.k0 * dt if spec.order == 2 else 0.0
        self.p_const = regularization * np.diag(1.0 + curvature * h)
        self.grad_scale = regularization * spec.k0 * h
        self.bounds = FloorBounds(model, spec, dt)
        self.native = native
        self.P = np.empty((n, n))
        self.c = np.empty(n)
        self.lb, self.ub = self.bounds.lb, self.bounds.ub

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s."""
        P, c = self.P, self.c
        np.matmul(jacobian.T, jacobian, out=P)
        P += self.p_const
        np.subtract(q, self.middle, out=c)
        c *= self.grad_scale
        c -= v @ jacobian
        lb, ub = self.bounds(q)
        return self.native.solve(P, c, lb, ub)


class FloorHierarchicalQP:
    """Level 1: the task (J'J + reg I) in the box; level 2: OM A with J's row space kept."""

    def __init__(self, model: RobotModel, spec: MethodSpec, dt: float, level_regularization: float,
                 rank_tolerance: float, level1: NativeSolver, level2: NativeSolver) -> None:
        n = model.nq
        h, self.middle = _om_a(model)
        curvature = spec.k0 * dt if spec.order == 2 else 0.0
        self.n = n
        self.reg = level_regularization
        self.rank_tolerance = rank_tolerance
        self.p2 = np.diag(level_regularization + 1.0 + curvature * h)
        self.grad_scale = spec.k0 * h
        self.bounds = FloorBounds(model, spec, dt)
        self.level1, self.level2 = level1, level2
        self.P1 = np.empty((n, n))
        self.c1 = np.empty(n)
        self.c2 = np.empty(n)
        self.lb, self.ub = self.bounds.lb, self.bounds.ub

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s: the level-2 solution (level 1 if J has full column rank)."""
        lb, ub = self.bounds(q)
        P1 = np.matmul(jacobian.T, jacobian, out=self.P1)
        P1.flat[:: self.n + 1] += self.reg
        c1 = np.matmul(v, jacobian, out=self.c1)
        np.negative(c1, out=c1)
        x1 = self.level1.solve(P1, c1, lb, ub)
        _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
        rank = int(np.count_nonzero(singular > self.rank_tolerance * max(1.0, singular[0])))
        if rank == self.n:
            return x1
        basis = vt[:rank]
        c2 = np.subtract(q, self.middle, out=self.c2)
        c2 *= self.grad_scale
        return self.level2.solve(self.p2, c2, lb, ub, basis, basis @ np.clip(x1, lb, ub))


class FloorProjectedGradient:
    """qdot = J'(JJ')^-1 (v - J qdot0) + qdot0, qdot0 = -k0 h (q - mid) / (1 + dt k0 h)."""

    def __init__(self, model: RobotModel, spec: MethodSpec, dt: float, rows: int) -> None:
        h, self.middle = _om_a(model)
        damping = 1.0 + spec.k0 * dt * h if spec.order == 2 else 1.0
        self.coefficient = -spec.k0 * h / damping
        self.damping2 = spec.damping**2
        self.rhs = np.empty((rows, 2))
        self.lb = self.ub = None

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s."""
        qdot0 = self.coefficient * (q - self.middle)
        gram = jacobian @ jacobian.T
        if self.damping2:
            gram.flat[:: gram.shape[0] + 1] += self.damping2
        rhs = self.rhs
        rhs[:, 0] = v
        rhs[:, 1] = jacobian @ qdot0
        y = np.linalg.solve(gram, rhs)
        qdot = (y[:, 0] - y[:, 1]) @ jacobian
        qdot += qdot0
        return qdot


FloorResolver = FloorWeightedQP | FloorHierarchicalQP | FloorProjectedGradient


class Floor:
    """The floor step for one configuration: kinematics, task, QP, native solve."""

    def __init__(self, case: Case, resolver_name: str, solver: str) -> None:
        model, spec, dt = case.model, case.specs[resolver_name], case.dt
        task_spec = case.scenario.task_spec
        self.kinematics: Callable[[Array], tuple[Array, Array, Array]] = (
            PinocchioKinematics(model) if isinstance(model, PinocchioArm)
            else ClosedFormKinematics(model)
        )
        if task_spec["type"] == "pose":
            if task_spec["orientation_error"] != "log" or task_spec["orientation_weight"] != 1.0:
                raise ValueError("the floor implements the log error with orientation_weight 1")
            self.task: Callable[..., tuple[Array, Array]] = FloorPoseTask(
                case.targets, task_spec["gain"], task_spec["orientation_gain"]
            )
            rows = 6
        elif task_spec["type"] == "position":
            self.task = FloorPositionTask(case.targets, task_spec["axes"], task_spec["gain"])
            rows = len(task_spec["axes"])
        else:
            raise ValueError(f"the floor has no task of type {task_spec['type']!r}")
        if spec.objective != "om_a" or spec.posture_gain:
            raise ValueError("the floor implements OM A without posture term")
        reference, task = make_clikqp(case, resolver_name, solver)
        if task.weight != 1.0:
            raise ValueError("the floor implements a task weight of 1")
        self.natives: list[NativeSolver] = []
        if resolver_name == "weighted_qp":
            self.natives = [NATIVE_SOLVERS[solver]()]
            assert isinstance(reference, WeightedQP)
            self.resolver: FloorResolver = FloorWeightedQP(
                model, spec, dt, reference.regularization, self.natives[0]
            )
        elif resolver_name == "hierarchical_qp":
            self.natives = [NATIVE_SOLVERS[solver](), NATIVE_SOLVERS[solver]()]
            assert isinstance(reference, HierarchicalQP)
            self.resolver = FloorHierarchicalQP(
                model, spec, dt, reference.level_regularization, reference.rank_tolerance,
                *self.natives,
            )
        else:
            self.resolver = FloorProjectedGradient(model, spec, dt, rows)

    def step(self, q: Array, k: int) -> Array:
        """Return qdot (n,) rad/s at q, step k."""
        p, rotation, jacobian = self.kinematics(q)
        jacobian, v = self.task(p, rotation, jacobian, k)
        return self.resolver.velocity(q, jacobian, v)


class FloorStepper:
    """The floor's step, plus (untimed) statistics of the active bounds along the run."""

    label = "floor"

    def __init__(self, case: Case, resolver_name: str, solver: str) -> None:
        self.floor = Floor(case, resolver_name, solver)
        self.q0 = case.scenario.q0
        self.dt = case.dt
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
        if resolver.lb is None:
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


def breakdown_floor(case: Case, resolver_name: str, solver: str, warmup: int, steps: int
                    ) -> dict[str, float]:
    """Return the median us of the floor's kinematics, task + QP build and native solve."""
    floor = Floor(case, resolver_name, solver)
    watch = Stopwatch()
    for native in floor.natives:
        native.solve = watch.wrap(native.solve)  # type: ignore[method-assign]
    q = case.scenario.q0.copy()
    dt = case.dt
    clock = time.perf_counter_ns
    kin, build, solve = np.empty(steps), np.empty(steps), np.empty(steps)
    with gc_paused():
        for k in range(warmup):
            q += dt * floor.step(q, k)
        q = case.scenario.q0.copy()  # rewind: the timed steps are the run from t = 0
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
    result = {"floor_kin_us": float(np.median(kin)) / 1e3,
              "floor_build_us": float(np.median(build)) / 1e3}
    result["floor_solve_us"] = float(np.median(solve)) / 1e3 if floor.natives else float("nan")
    return result


@dataclass(frozen=True)
class Agreement:
    """Worst relative qdot differences (inf-norm / max(1, |qdot|)) over the checked steps."""

    clikqp_vs_floor: float
    clikqp_vs_exact: float  # exact: the floor's QP solved by daqp (active set); NaN for PG
    floor_vs_exact: float

    @property
    def ok(self) -> bool:
        """Return whether the floor and clikqp computed the same qdot."""
        return bool(self.clikqp_vs_floor <= CHECK_TOLERANCE)

    def verdict(self) -> str:
        """Return which side a disagreement comes from, judged against the exact solution."""
        clikqp, floor = self.clikqp_vs_exact, self.floor_vs_exact
        if not np.isfinite(clikqp):
            return "the floor does NOT measure the same problem"
        if clikqp > 10.0 * floor:
            return "clikqp's solution is the inaccurate one (the floor solves the same QP)"
        if floor > 10.0 * clikqp:
            return "the floor's solution is the inaccurate one"
        if min(clikqp, floor) > CHECK_TOLERANCE:
            return ("both are off the exact solution by similar amounts: the solver's accuracy "
                    "at these settings, not a different problem")
        return "the floor does NOT measure the same problem"


def check_agreement(case: Case, resolver_name: str, solver: str, steps: int) -> Agreement:
    """Return how far clikqp's, the floor's and the exact qdot are apart, lockstep at the same q.

    All three see the same q_k at every step (clikqp's trajectory), so any difference is the
    problem or the solver's accuracy, not drift.
    """
    resolver, _ = make_clikqp(case, resolver_name, solver)
    floor = Floor(case, resolver_name, solver)
    exact = Floor(case, resolver_name, "daqp") if resolver_name != "projected_gradient" else None
    config = Configuration(case.model, case.scenario.q0)
    q = case.scenario.q0.copy()
    dt = case.dt
    worst = np.zeros(3)
    for k in range(steps):
        config.update(q)
        qdot = np.array(resolver.velocity(config, k * dt, dt))
        qdot_floor = np.array(floor.step(q, k))
        qdot_exact = np.array(exact.step(q, k)) if exact is not None else qdot_floor
        scale = max(1.0, float(np.max(np.abs(qdot))))
        for i, (a, b) in enumerate(((qdot, qdot_floor), (qdot, qdot_exact),
                                    (qdot_floor, qdot_exact))):
            worst[i] = max(worst[i], float(np.max(np.abs(a - b))) / scale)
        q += dt * qdot
    if exact is None:
        return Agreement(float(worst[0]), float("nan"), float("nan"))
    return Agreement(*map(float, worst))


# ----------------------------------------------------------------------------------------------
# pink
# ----------------------------------------------------------------------------------------------


def pink_version() -> str | None:
    """Return pink's version if it imports, else None."""
    try:
        import pink
    except ImportError:
        return None
    return str(getattr(pink, "__version__", "?"))


PINK_POSTURE_COST = 1e-3  # [cost]/rad, target: the middle of the joint ranges


class PinkStepper:
    """pink's step on the Panda case.

    One step: configuration.update(q), frame_task.set_target(pose at t + dt), solve_ik with
    FrameTask (position and orientation cost 1, gain 1) + PostureTask (cost 1e-3, target the
    joint-range middle), ConfigurationLimit (gain 1, as clikqp's position bounds) and
    VelocityLimit, then q += v dt.  Solver settings: clikqp's SOLVER_SETTINGS[solver].
    """

    label = "pink"

    def __init__(self, case: Case, solver: str) -> None:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        arm = case.model
        if not isinstance(arm, PinocchioArm):
            raise TypeError("pink needs a Pinocchio model")
        model = pin.Model(arm.model)  # pink attaches attributes to its model: give it a copy
        self.solve_ik = pink.solve_ik
        self.configuration = pink.Configuration(model, model.createData(), case.scenario.q0)
        self.frame_task = FrameTask(arm.end_frame, position_cost=1.0, orientation_cost=1.0)
        posture_task = PostureTask(cost=PINK_POSTURE_COST)
        posture_task.set_target(arm.middle)
        self.tasks = [self.frame_task, posture_task]
        self.limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]
        self.solver = solver
        self.settings = dict(SOLVER_SETTINGS[solver])
        self.targets, self.dt = case.targets, case.dt
        self.frame_id = model.getFrameId(arm.end_frame)
        self.q0 = case.scenario.q0
        self.error: str | None = None
        self.rewind()

    def rewind(self) -> None:
        """Go back to q0 and clear the tracking error."""
        self.q = self.q0.copy()
        self.max_error = 0.0

    def step(self, k: int) -> None:
        """Run step k: track the target pose of step k + 1."""
        if self.error is not None:
            return
        targets = self.targets
        try:
            self.configuration.update(self.q)
            self.frame_task.set_target(pin.SE3(targets.rotation[k + 1], targets.position[k + 1]))
            v = self.solve_ik(self.configuration, self.tasks, self.dt, solver=self.solver,
                              limits=self.limits, **self.settings)
            self.q += self.dt * v
        except Exception as exc:  # pink's failure is reported, the other steppers go on
            self.error = f"{type(exc).__name__}: {exc}"

    def after(self, k: int) -> None:
        """Record the position error at step k (the configuration was updated at q_k)."""
        if self.error is None:
            placement = self.configuration.data.oMf[self.frame_id]
            error = float(np.linalg.norm(placement.translation - self.targets.position[k]))
            self.max_error = max(self.max_error, error)


# ----------------------------------------------------------------------------------------------
# Reporting
# ----------------------------------------------------------------------------------------------


def machine_lines() -> list[str]:
    """Return the machine, interpreter and package versions, one item per line."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    versions = []
    for dist in VERSIONED:
        try:
            versions.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{dist} (not installed)")
    try:
        commit = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, check=False, timeout=10,
        ).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return [
        f"CPU: {cpu}; {os.cpu_count()} logical cores, {usable} usable",
        f"OS: {platform.platform()}",
        f"Python {platform.python_version()} ({platform.python_implementation()})",
        "Versions: " + ", ".join(versions),
        f"clikqp tree: {REPO} at commit {commit} (plus any uncommitted edits)",
        f"clikqp step kernels: {kernels.describe()}",
    ]


def fmt(value: float | None, digits: int | None = 1) -> str:
    """Return a number for a table cell ('-' for None or NaN); digits None: scientific."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.0e}" if digits is None else f"{value:.{digits}f}"


def print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """Print a left-aligned first two columns, right-aligned others, plain-text table."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            str(c).ljust(w) if i < 2 else str(c).rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )
    print(line(header))
    print("  ".join("-" * w for w in widths))
    for row in rows:
        print(line(row))


def json_ready(record: dict[str, Any]) -> dict[str, Any]:
    """Return the record with numpy scalars as Python numbers and NaN as null."""
    ready: dict[str, Any] = {}
    for key, value in record.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not np.isfinite(value):
            value = None
        ready[key] = value
    return ready


def warn_loudly(message: str) -> None:
    """Print a warning that cannot be missed."""
    bar = "!" * 100
    print(f"\n{bar}\n!!! WARNING: {message}\n{bar}\n", flush=True)


# ----------------------------------------------------------------------------------------------
# Main
# ----------------------------------------------------------------------------------------------


def run_configuration(case: Case, resolver_name: str, solver: str, args: argparse.Namespace,
                      with_pink: bool) -> dict[str, Any]:
    """Return the record of one robot, resolver and solver (pink alongside if `with_pink`)."""
    record: dict[str, Any] = {"robot": case.robot, "resolver": resolver_name, "solver": solver}
    label = f"  {resolver_name:<18} {solver:<8}"
    try:
        agreement = check_agreement(case, resolver_name, solver, args.check_steps)
    except (ClikqpError, FloorSolveError, ValueError) as exc:
        record["error"] = f"{type(exc).__name__}: {exc}"
        print(f"{label} FAILED: {record['error']}", flush=True)
        return floor_only(case, resolver_name, solver, args, record)
    record.update(
        check_max_diff=agreement.clikqp_vs_floor, check_ok=agreement.ok,
        check_clikqp_vs_exact=agreement.clikqp_vs_exact,
        check_floor_vs_exact=agreement.floor_vs_exact,
    )
    if not agreement.ok:
        warn_loudly(
            f"{case.robot} {resolver_name} {solver}: floor and clikqp qdot differ by "
            f"{agreement.clikqp_vs_floor:.3g} (> {CHECK_TOLERANCE:g}) within the first "
            f"{args.check_steps} steps; against the exact (daqp) solution of the same QP: "
            f"clikqp {agreement.clikqp_vs_exact:.3g}, floor {agreement.floor_vs_exact:.3g}: "
            + agreement.verdict()
        )
    clikqp = ClikqpStepper(case, resolver_name, solver)
    floor = FloorStepper(case, resolver_name, solver)
    steppers: list[Stepper] = [clikqp, floor]
    pink = PinkStepper(case, solver) if with_pink else None
    if pink is not None:
        steppers.append(pink)
    try:
        times = time_interleaved(steppers, args.warmup, args.steps, args.block)
        parts = breakdown_clikqp(case, resolver_name, solver, args.warmup, args.steps)
        floor_parts = breakdown_floor(case, resolver_name, solver, args.warmup, args.steps)
    except (ClikqpError, FloorSolveError, ValueError) as exc:
        record["error"] = f"during the timed run: {type(exc).__name__}: {exc}"
        print(f"{label} FAILED {record['error']}", flush=True)
        return record
    record["floor_inexact_solves"] = sum(n.inexact for n in floor.floor.natives)
    step, step_p95 = median_p95(times[0])
    floor_us, floor_p95 = median_p95(times[1])
    record.update(
        step_us=step, step_p95_us=step_p95, floor_us=floor_us, floor_p95_us=floor_p95,
        ratio_to_floor=step / floor_us,
        final_q_drift=float(np.max(np.abs(clikqp.q - floor.q))),
        active_share=floor.active_share, active_set_changes=floor.active_changes,
    )
    line = f"{label} clikqp {step:7.1f} us  floor {floor_us:6.1f} us  ratio {step / floor_us:5.2f}"
    if record["floor_inexact_solves"]:
        line += f"  (floor: {record['floor_inexact_solves']} almost-solved steps kept)"
    if pink is not None and pink.error is None:
        pink_us, pink_p95 = median_p95(times[2])
        record.update(pink_us=pink_us, pink_p95_us=pink_p95, speedup_vs_pink=pink_us / step,
                      pink_max_position_error_m=pink.max_error)
        line += f"  pink {pink_us:6.1f} us (max position error {pink.max_error * 1e6:.1f} um)"
    elif pink is not None:
        record["pink_error"] = pink.error
        line += f"  pink FAILED: {pink.error}"
    record.update(parts)
    record.update(floor_parts)
    print(line, flush=True)
    return record


def floor_only(case: Case, resolver_name: str, solver: str, args: argparse.Namespace,
               record: dict[str, Any]) -> dict[str, Any]:
    """Add the floor's time alone to the record of a configuration clikqp failed on."""
    try:
        floor = FloorStepper(case, resolver_name, solver)
        floor_times = time_interleaved([floor], args.warmup, args.steps)[0]
    except FloorSolveError as exc:
        record["floor_error"] = f"{type(exc).__name__}: {exc}"
        print(f"{'':30} floor FAILED too: {record['floor_error']}", flush=True)
        return record
    record["floor_us"], record["floor_p95_us"] = median_p95(floor_times)
    record["floor_inexact_solves"] = inexact = sum(n.inexact for n in floor.floor.natives)
    note = f" ({inexact} almost-solved steps kept)" if inexact else ""
    print(f"{'':30} floor alone {record['floor_us']:6.1f} us{note}", flush=True)
    return record


def print_robot(case: Case, records: Sequence[dict[str, Any]]) -> None:
    """Print the timing table and the breakdown table of one robot."""
    done = [r for r in records if "step_us" in r]
    has_pink = any("pink_us" in r for r in done)
    print(f"\n{case.robot}: clikqp, floor and pink steps interleaved in one loop")
    header = ["resolver", "solver", "clikqp med", "p95", "floor med", "p95", "ratio"]
    if has_pink:
        header += ["pink med", "vs pink"]
    header += ["active %", "AS changes", "q drift", "check", "clikqp err", "floor err"]
    rows = []
    for r in done:
        row = [r["resolver"], r["solver"], fmt(r["step_us"]), fmt(r["step_p95_us"]),
               fmt(r["floor_us"]), fmt(r["floor_p95_us"]), fmt(r["ratio_to_floor"], 2) + "x"]
        if has_pink:
            row += [fmt(r.get("pink_us")),
                    fmt(r.get("speedup_vs_pink"), 2) + "x" if "speedup_vs_pink" in r else "-"]
        row += [fmt(100.0 * r["active_share"]), str(r["active_set_changes"]),
                f"{r['final_q_drift']:.1e}",
                f"{'ok' if r['check_ok'] else 'MISMATCH'} {r['check_max_diff']:.0e}",
                fmt(r["check_clikqp_vs_exact"], None), fmt(r["check_floor_vs_exact"], None)]
        rows.append(row)
    print("times in us per step (median, p95); ratio = clikqp / floor; active % = timed steps "
          "with a bound active (floor's qdot), AS changes = active-set changes; q drift = "
          "|q_clikqp - q_floor| at the end; check = clikqp vs floor qdot over the first steps, "
          "clikqp/floor err = vs the exact (daqp) solution of the same QP")
    print_table(header, rows)
    print("\nbreakdown of clikqp's step (medians of an instrumented run, us; shims add ~0.2 us "
          "per wrapped call)")
    header = ["resolver", "solver", "kin", "task", "traj", "calls", "bounds", "basis",
              "assembly", "solve", "call", "integ", "sum", "instr.", "| floor kin", "build",
              "solve"]
    rows = []
    for r in done:
        total = float(np.nansum(
            [r["kin_us"], r["task_us"], r["assembly_us"], r["solve_us"], r["integ_us"]]
        ))
        rows.append([
            r["resolver"], r["solver"], fmt(r["kin_us"]), fmt(r["task_us"]), fmt(r["traj_us"]),
            fmt(r["traj_calls"], 0), fmt(r["bounds_us"]), fmt(r["basis_us"]),
            fmt(r["assembly_us"]), fmt(r["solve_us"]), fmt(r["call_us"]), fmt(r["integ_us"]),
            fmt(total), fmt(r["total_us"]), fmt(r["floor_kin_us"]), fmt(r["floor_build_us"]),
            fmt(r["floor_solve_us"]),
        ])
    print_table(header, rows)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the command-line options."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="timed steps per configuration")
    parser.add_argument("--warmup", type=int, default=500,
                        help="untimed steps first (>= 1); then back to q0 for the timed run")
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument("--robots", nargs="+", choices=tuple(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
    parser.add_argument("--resolvers", nargs="+", choices=RESOLVERS, default=list(RESOLVERS))
    parser.add_argument("--block", type=int, default=100,
                        help="steps each runner takes in a row before the next one's turn "
                             "(1: interleave every step)")
    parser.add_argument("--check-steps", type=int, default=20,
                        help="lockstep steps comparing the floor's qdot with clikqp's")
    args = parser.parse_args(argv)
    if args.steps < 10 or args.warmup < 1:
        parser.error("need --steps >= 10 and --warmup >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    args = parse_args(argv)
    print("clikqp step benchmark")
    for line in machine_lines():
        print(line)
    installed = available_solvers()
    solvers = [s for s in args.solvers if s in installed]
    skipped = [s for s in args.solvers if s not in installed]
    if skipped:
        print(f"solvers not installed, skipped: {', '.join(skipped)}")
    version = pink_version()
    print(f"pink: {version if version else 'not importable, comparison skipped'}")
    print(f"per configuration: {args.warmup} untimed warm-up steps, then back to q0 and "
          f"{args.steps} timed steps from t = 0, t advancing by dt along the scenario's "
          "(periodic) trajectory; GC paused while timing")
    count = max(args.warmup, args.steps) + 2
    records: list[dict[str, Any]] = []
    for robot in args.robots:
        case = load_case(robot, count)
        print(f"\n{case.describe()}", flush=True)
        robot_records = []
        for resolver_name in args.resolvers:
            for solver in ([NUMPY] if resolver_name == "projected_gradient" else solvers):
                with_pink = bool(version) and robot == "panda" and solver in PINK_SOLVERS
                robot_records.append(
                    run_configuration(case, resolver_name, solver, args, with_pink)
                )
        print_robot(case, robot_records)
        records += robot_records
    if "panda" in args.robots and version:
        print(
            f"\npink {version}: solve_ik(FrameTask(panda_hand_tcp, position_cost=1, "
            f"orientation_cost=1, gain=1) + PostureTask(cost={PINK_POSTURE_COST:g}, target = "
            "joint-range middle), limits=[ConfigurationLimit(gain=1), VelocityLimit]); target "
            "= the same trajectory at t + dt; one step = configuration.update(q) + set_target + "
            "solve_ik (qpsolvers, clikqp's solver settings) + q += v dt.  pink's limits are "
            "4n = 28 inequality rows, clikqp's are n = 7 box bounds.  'vs pink' = pink / clikqp "
            "on the same solver (pink's problem is one weighted QP, like weighted_qp)."
        )
    if "panda" in args.robots:
        full_run()
    failures = [r for r in records if "error" in r or not r.get("check_ok", True)]
    for r in records:
        if "error" in r:
            floor = (f"; floor alone {r['floor_us']:.1f} us" if "floor_us" in r
                     else f"; floor failed too: {r['floor_error']}" if "floor_error" in r
                     else "")
            print(f"clikqp failed: {r['robot']} {r['resolver']} {r['solver']}: {r['error']}"
                  + floor)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        for record in records:
            record["kernels"] = "compiled" if kernels.COMPILED else "reference"
        args.json.write_text(json.dumps([json_ready(r) for r in records], indent=2) + "\n")
        print(f"\nwrote {len(records)} records to {args.json}")
    if failures:
        warn_loudly(f"{len(failures)} configuration(s) failed or mismatched the floor: "
                    + ", ".join(f"{r['robot']}/{r['resolver']}/{r['solver']}" for r in failures))
    return 0


FULL_RUN_REPEATS = 5


def full_run() -> None:
    """Print the wall time of the Panda scenario's WQP row, 4000 steps, through run_method:
    one untimed run first (first-call costs), then the median and range of FULL_RUN_REPEATS."""
    scenario = load_scenario(SCENARIOS["panda"])
    spec = next(s for s in scenario.methods if s.name == WQP_METHOD)
    run_method(scenario, spec, "daqp")
    walls = []
    for _ in range(FULL_RUN_REPEATS):
        gc.collect()
        start = time.perf_counter()
        run, metrics = run_method(scenario, spec, "daqp")
        walls.append(time.perf_counter() - start)
    print(
        f"\nfull tracking run: panda '{WQP_METHOD}' daqp, {run.step_time.size} steps "
        f"(run_method: build + simulate + metrics, GC on), {FULL_RUN_REPEATS} runs after one "
        f"untimed: median {float(np.median(walls)):.3f} s wall (range {min(walls):.3f} to "
        f"{max(walls):.3f} s); last run: steps alone {run.step_time.sum():.3f} s, median step "
        f"{metrics['step_time_median_us']:.1f} us, p95 {metrics['step_time_p95_us']:.1f} us, "
        f"max position error {metrics['max_error_m'] * 1e3:.3f} mm"
    )


if __name__ == "__main__":
    sys.exit(main())
