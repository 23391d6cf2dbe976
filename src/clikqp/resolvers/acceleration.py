"""Acceleration-level resolution: a velocity-level resolver solving for the step's qddot.

The acceleration-level step is, for a weighted QP,

    min_qddot  sum_t w_t/2 ||J_t qddot - a_t||^2 + lambda/2 ||qddot - qddot_N||^2
    s.t.       qddot_min <= qddot <= qddot_max            (the viable box of the limits)

with a_t the tasks' CLIK accelerations (`Task.compute_acceleration`) and the damped
self-motion qddot_N = K_N (qdot_0 - qdot), qdot_0 the objectives' descent velocity (the
velocity level's null-space velocity; 0 without objectives, so the self-motion is damped
instead of left to drift). In the variable delta = dt qddot (the step's velocity change,
qdot_{k+1} - qdot_k) it is exactly a velocity-level problem: every cost and bound above,
multiplied by dt (costs by dt^2), becomes

    task rows          J delta = dt a                      (`AccelerationRows`)
    objective term     lambda/2 ||delta - dt qddot_N||^2   (`SelfMotion`, gradient -dt qddot_N)
    box                dt qddot_min <= delta <= dt qddot_max   (`ViableBox`)

so `AccelerationResolution` hands that stack to the same velocity-level resolver (weighted
QP, hierarchical QP, projected gradient, SNS) and returns qddot = delta / dt. The projected
gradient gives qddot = J# a + (I - J# J) qddot_N, SNS saturates the same box and scales the
task acceleration (J qddot = s a), the hierarchical QP keeps its priorities.

Limits: position, velocity and acceleration limits become one box on qddot, the viable
bounds of `clikqp.limits.viability` (one-step position and velocity, acceleration limit,
and the braking condition: after the step the joint can still stop inside its range, exact
for the zero-order hold the simulation integrates). A state from which no admissible
acceleration keeps a joint viable gets the hardest braking for it and a "nonviable_state"
event naming the joints. The position limit's `gain` (the share of the distance one
velocity-level step may cover) has no role here: its limits and margin do. Collision
rows are velocity-level (their damper bounds the velocity, not the acceleration) and are
refused, as is any other limit; so are resolvers that declare `supports_acceleration =
False` (weighted least norm: its weights depend on the direction of the velocity, not of its
change).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.acceleration import AccelerationLimit
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.limits.viability import ViableBounds
from clikqp.objectives.base import Objective
from clikqp.resolvers.base import ObjectiveCost, ObjectiveTerm, Resolver, check_dt
from clikqp.tasks.base import Task

# Builds a velocity-level resolver from (tasks, objective terms, limits).
VelocityBuilder = Callable[[Sequence[Task], Sequence[ObjectiveTerm], Sequence[Limit]], Resolver]


class _Step:
    """The step length dt (s) the rows and terms of the transformed stack are scaled by."""

    __slots__ = ("dt",)

    def __init__(self) -> None:
        self.dt = np.nan


class _Scale:
    """out = factor * x (n,) in one compiled call (kernels.affine with a zero offset), the
    factor's vector rebuilt when the factor or the size changes."""

    __slots__ = ("factor", "slope", "zeros")

    def __init__(self) -> None:
        self.factor = np.nan
        self.slope = self.zeros = np.empty(0)

    def write(self, out: np.ndarray, factor: float, x: np.ndarray) -> None:
        """Write factor * x into out (both (n,), float64, distinct)."""
        if factor != self.factor or self.slope.shape[0] != out.shape[0]:
            self.slope = np.full(out.shape[0], factor)
            self.zeros = np.zeros(out.shape[0])
            self.factor = factor
        kernels.affine(out, self.slope, x, self.zeros)


class AccelerationRows(Task):
    """A task's acceleration rows J qddot = a as velocity-level rows J delta = dt a."""

    def __init__(self, task: Task, step: _Step) -> None:
        # No Task.__init__: gains, weight and costs are the wrapped task's own.
        self.task = task
        self.dim = task.dim
        self.frame = task.frame
        self.frame_rows = task.frame_rows
        self.row_scale = task.row_scale
        self._step = step
        self._rhs = np.empty(task.dim)
        self._scale = _Scale()

    @property
    def weight(self) -> float:  # type: ignore[override]
        """Return the wrapped task's weight (0 disables both)."""
        return self.task.weight

    @property
    def gain(self) -> np.ndarray:  # type: ignore[override]
        """Return the wrapped task's velocity gain K (1/s)."""
        return self.task.gain

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and dt a (m,) rad/s or m/s, rows scaled like the task's."""
        jacobian, acceleration = self.task.compute_acceleration(config)
        self._scale.write(self._rhs, self._step.dt, acceleration)
        return jacobian, self._rhs

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return the wrapped task's error (m,)."""
        return self.task.compute_error(config)

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the wrapped task's target to its current value, at rest."""
        self.task.set_target_from_configuration(config)


class SelfMotion(Objective):
    """The damped self-motion as an objective whose gradient is -dt qddot_N (nv,).

    With gain 1 a weighted QP adds lambda (-dt qddot_N)^T delta to lambda/2 ||delta||^2,
    i.e. lambda/2 ||delta - dt qddot_N||^2; the projected gradient and SNS take
    -gradient = dt qddot_N as their null-space step. qddot_N = K_N (qdot_0 - qdot) rad/s^2.
    """

    name = "damped_self_motion"
    has_hessian = False

    def __init__(self, objectives: Sequence[ObjectiveTerm], gain: float, step: _Step) -> None:
        self.terms = tuple(objectives)
        self.gain = float(gain)
        self._step = step
        self._descent: ObjectiveCost | None = None
        self._qdot0 = np.empty(0)
        self._gradient = np.empty(0)
        self._rate = np.empty(0)  # dt K_N (nv,)
        self._offset = np.empty(0)  # dt K_N qdot_0 (nv,)
        self._zero = np.empty(0)

    def descent_velocity(self, config: Configuration) -> np.ndarray:
        """Return qdot_0 (nv,) rad/s, the objectives' (damped, for order 2) descent velocity."""
        if self._descent is None or self._descent.size != config.nv:
            self._descent = ObjectiveCost(self.terms, config.nv, scale=1.0, diagonal=1.0)
            self._qdot0, self._gradient = np.empty(config.nv), np.empty(config.nv)
            self._rate, self._offset = np.full(config.nv, np.nan), np.empty(config.nv)
            self._zero = np.zeros(config.nv)
        if self.terms:
            self._descent.write_minimiser(config, self._step.dt, self._qdot0)
        else:
            self._qdot0.fill(0.0)
        return self._qdot0

    def compute_gradient(self, config: Configuration) -> np.ndarray:
        """Return -dt K_N (qdot_0 - qdot) (nv,), rad/s."""
        qdot0 = self.descent_velocity(config)
        rate = self._step.dt * self.gain
        if self._rate[0] != rate:
            self._rate.fill(rate)
        # Two compiled calls: offset = rate qdot_0, gradient = rate qdot - offset.
        kernels.affine(self._offset, self._rate, qdot0, self._zero)
        kernels.affine(self._gradient, self._rate, config.velocity, self._offset)
        return self._gradient

    def compute_value(self, config: Configuration) -> float:
        """Return 0: the term is a cost on the step's velocity change, not a criterion of q."""
        return 0.0


class ViableBox(Limit):
    """dt [qddot_min, qddot_max]: the viable acceleration box as a box on delta (rad/s).

    Each of lower, upper (rad), velocity_limit (rad/s), acceleration_limit (rad/s^2) is
    (nv,) or None (no such limit: infinite).
    """

    name = "viable_acceleration"

    def __init__(
        self,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
        velocity_limit: np.ndarray | None = None,
        acceleration_limit: np.ndarray | None = None,
    ) -> None:
        self._given = (lower, upper, velocity_limit, acceleration_limit)
        self.nv = -1
        self.reported = False
        size = _joint_count(self._given)
        if size >= 0:
            self.check_model(size)

    def check_model(self, nv: int) -> None:
        """Size the box for nv joints, or raise ModelInputError if a limit has another size."""
        if nv == self.nv:
            return
        sizes = {int(np.size(value)) for value in self._given if value is not None}
        if sizes and sizes != {nv}:
            raise ModelInputError(
                f"the acceleration level's limits were built for {sorted(sizes)} joints, the "
                f"model has {nv}"
            )
        fills = (-np.inf, np.inf, np.inf, np.inf)
        self._viable = ViableBounds(*(
            np.full(nv, fill) if value is None else np.array(value, dtype=float)
            for value, fill in zip(self._given, fills, strict=True)
        ))
        self.nv = nv
        self.bounds = np.empty((2, nv))  # the last step's [qddot_min; qddot_max], rad/s^2
        self.nonviable = np.zeros(nv, dtype=bool)  # joints whose box was empty at that step
        self.reported = False  # whether one was
        self._dt_array = np.full((2, nv), np.nan)

    def write(self, config: Configuration, dt: float, bounds: np.ndarray) -> None:
        """Set bounds (2, nv) to dt [qddot_min; qddot_max] (rad/s) at the configuration."""
        if config.nv != self.nv:
            self.check_model(config.nv)
        self.nonviable = self._viable.write(
            config.joint_positions, config.velocity, dt, self.bounds
        )
        self.reported = self._viable.reported
        if self._dt_array[0, 0] != dt:
            self._dt_array.fill(dt)
        np.multiply(self.bounds, self._dt_array, bounds)


def acceleration_box(limits: Sequence[Limit]) -> ViableBox | None:
    """Return the viable box of position, velocity and acceleration limits (None if none).

    Raise ModelInputError naming any other limit (collision rows are velocity-level).
    """
    if not limits:
        return None
    fields: dict[str, np.ndarray] = {}
    for limit in limits:
        if isinstance(limit, PositionLimit):
            fields["lower"], fields["upper"] = limit.lower, limit.upper
        elif isinstance(limit, VelocityLimit):
            fields["velocity_limit"] = limit.bound
        elif isinstance(limit, AccelerationLimit):
            fields["acceleration_limit"] = limit.acceleration_limit
        else:
            name = getattr(limit, "name", type(limit).__name__)
            raise ModelInputError(
                f"resolution at the acceleration level takes position, velocity and "
                f"acceleration limits only; {name} is a velocity-level limit (collision rows "
                "bound the velocity, not the acceleration): use resolution = 'velocity'"
            )
    return ViableBox(**fields)


class AccelerationResolution(Resolver):
    """Solve each step for qddot with a velocity-level resolver of the transformed stack.

    `build(tasks, objectives, limits)` returns a velocity-level resolver; it is called once
    for the transformed stack (the rows, the damped self-motion, the viable box). `initial`
    (default: `build` of the original stack) gives the first velocity, `initial_velocity`.
    `self_motion_gain` K_N (1/s): the null-space velocity's rate toward qdot_0; default the
    largest K_D of the tasks (2 K: the tasks' own damping). K_N dt must be <= 1.

    Args:
        build: ``(tasks, objectives, limits) -> Resolver``, a velocity-level resolver factory.
        tasks: the tasks, asked for J qddot = xddot_d + K_D (xdot_d - J qdot) + K_P e - Jdot qdot.
        objectives: the objective terms giving the self-motion's target velocity qdot_0.
        limits: position, velocity and acceleration limits (the viable box) and others.
        self_motion_gain: K_N (1/s) of the damped self-motion; None: the tasks' largest K_D.
        initial: the resolver of the velocity at t = 0; None: ``build`` of the original stack.
    """

    level = "acceleration"

    def __init__(
        self,
        build: VelocityBuilder,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        limits: Sequence[Limit] = (),
        self_motion_gain: float | None = None,
        initial: Resolver | None = None,
    ) -> None:
        if not callable(build) or isinstance(build, type):
            raise ModelInputError(
                f"AccelerationResolution: build must be a function (tasks, objectives, limits) "
                f"-> velocity-level resolver, e.g. lambda tasks, objectives, limits: "
                f"WeightedQP(tasks, objectives, limits), got {build!r}"
            )
        for task in tasks:
            problem = task.acceleration_problem() if isinstance(task, Task) else None
            if problem:
                raise ModelInputError(f"resolution at the acceleration level: {problem}")
        self.box = acceleration_box(limits)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.self_motion_gain = _self_motion_gain(self_motion_gain, self.tasks)
        self._step = _Step()
        self.rows = tuple(AccelerationRows(task, self._step) for task in self.tasks)
        self.self_motion = ObjectiveTerm(
            SelfMotion(self.objectives, self.self_motion_gain, self._step), 1.0
        )
        self.inner = build(self.rows, [self.self_motion], [] if self.box is None else [self.box])
        self.initial = build(self.tasks, self.objectives, limits) if initial is None else initial
        for resolver in (self.inner, self.initial):
            core = getattr(resolver, "primary", resolver)  # a FallbackResolver's own
            if not getattr(core, "supports_acceleration", True):
                raise ModelInputError(
                    f"the {core.name} resolver has no acceleration level (its weights follow "
                    "the joint velocity's direction); use projected_gradient, weighted_qp, "
                    "hierarchical_qp or sns"
                )
        self.name = self.inner.name
        self.events: list[dict] = []
        self._dt = np.nan
        self._qddot: np.ndarray = np.empty(0)
        self._scale = _Scale()

    def initial_velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the first joint velocity (nv,) rad/s: the velocity-level solution at t."""
        qdot = self.initial.velocity(config, t, dt)
        self._collect(self.initial)
        return qdot

    def acceleration(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qddot (nv,) rad/s^2 for the step of length dt (s) from (q, qdot).

        The array is the resolver's own, overwritten by the next call.
        """
        if dt != self._dt:
            self._dt = self._step.dt = check_dt(dt)
            if self.self_motion_gain * dt > 1.0:
                raise ModelInputError(
                    f"self_motion_gain K_N = {self.self_motion_gain:g} 1/s times dt = {dt:g} s "
                    "is above 1: the damped self-motion would overshoot; lower K_N or dt"
                )
        delta = self.inner.velocity(config, t, dt)
        if self._qddot.shape != delta.shape:
            self._qddot = np.empty(delta.shape)
        self._scale.write(self._qddot, 1.0 / dt, delta)
        if self.inner.events:
            self._collect(self.inner)
        if self.box is not None and self.box.reported:
            self.events.append({
                "time": t, "kind": "nonviable_state",
                "joints": [config.model.joint_names[i] for i in np.flatnonzero(
                    self.box.nonviable)],
            })
        return self._qddot

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the velocity at the end of the step, qdot + dt qddot (nv,) rad/s."""
        return config.velocity + dt * self.acceleration(config, t, dt)

    def _collect(self, resolver: Resolver) -> None:
        """Move the events a wrapped resolver recorded into this resolver's list."""
        if resolver.events:
            self.events.extend(resolver.events)
            resolver.events.clear()

    def reset(self) -> None:
        """Forget both wrapped resolvers' state and the events of the last run."""
        self.inner.reset()
        self.initial.reset()
        self.events.clear()


def _joint_count(values: Sequence[np.ndarray | None]) -> int:
    """Return the size of the first array given (-1 if none is)."""
    return next((int(np.size(value)) for value in values if value is not None), -1)


def _self_motion_gain(gain: float | None, tasks: Sequence[Task]) -> float:
    """Return K_N (1/s): `gain` checked, or the largest K_D of the tasks."""
    if gain is None:
        gains = [float(np.max(task.kd)) for task in tasks if isinstance(task, Task)]
        if not gains:
            raise ModelInputError(
                "resolution at the acceleration level without tasks needs a self_motion_gain"
            )
        return max(gains)
    if isinstance(gain, bool) or not isinstance(gain, int | float | np.floating) or not (
        np.isfinite(gain) and gain > 0.0
    ):
        raise ModelInputError(f"self_motion_gain K_N must be a number > 0 (1/s), got {gain!r}")
    return float(gain)
