"""The tracking loop: explicit Euler integration of a resolver's joint velocity, or, for an
acceleration-level resolver, the zero-order hold of its joint acceleration on (q, qdot); the
stepper of the resolver's level (clikqp.steppers) takes each step."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError, StartOutsideLimitsError, StepError
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import (
    MAX_JOINT_STEP,
    Resolver,
    joint_motion_error,
    nested_resolvers,
)
from clikqp.steppers import stepper_for
from clikqp.tracking import Tracking, as_trackings

__all__ = ["RunResult", "simulate"]

# A run stores every sample: past this many steps it would not fit in memory.
MAX_STEPS = 10**8
# Default refusal threshold of simulate's memory estimate (bytes): 2 GiB.
MAX_MEMORY_BYTES = 2 * 1024**3
# Floats per sample beyond the n joint angles: t, position (3), rotation (9), step time, the
# two error norms and the desired-trajectory block (18) a run keeps, plus the temporaries of
# evaluating the errors after the loop (about 30: the curve's coefficient rows and products).
SAMPLE_FLOATS = 64
# A duration within this many steps of a whole number of steps counts as whole (4.0 / 0.001
# is 3999.9999999999995 in floating point).
STEP_TOLERANCE = 1e-6
# Auto progress: time the first PROGRESS_PROBE steps; show a bar when the run's estimate
# exceeds PROGRESS_AFTER_S and stderr is a terminal.
PROGRESS_PROBE = 200
PROGRESS_AFTER_S = 3.0
PROGRESS_REFRESH_S = 0.5  # s between redraws of the bar


@dataclass
class RunResult:
    """Time series of one run; arrays have one row per sample k = 0..N (N steps)."""

    t: np.ndarray  # (N+1,) s
    q: np.ndarray  # (N+1, n) rad
    position: np.ndarray  # (N+1, 3) m, end-frame position
    desired_position: np.ndarray  # (N+1, 3) m, the primary tracking's trajectory
    position_error: np.ndarray  # (N+1,) m, on the primary task's axes (NaN if it has none)
    orientation_error: np.ndarray  # (N+1,) rad (NaN if the task has no orientation)
    step_time: np.ndarray  # (N,) s, wall time of each full step
    lower: np.ndarray  # (nv,) rad
    upper: np.ndarray  # (nv,) rad
    joint_names: tuple[str, ...]
    dt: float
    period: float | None
    events: list[dict] = field(default_factory=list)
    # (N+1, nv) continuous joints' angles unwrapped; None when q itself is the joint positions.
    unwrapped: np.ndarray | None = None
    # The model and the primary task's frame and Jacobian rows, for criteria of the run
    # evaluated afterwards (min_manipulability); None/() when unknown.
    model: RobotModel | None = None
    frame: str | None = None
    task_rows: tuple[str, ...] = ()
    # "velocity" or "acceleration": the level the resolver worked at.
    resolution: str = "velocity"
    # (N+1, nv) rad/s, the integrated joint velocity of an acceleration-level run (None at
    # the velocity level, whose velocity is held over each step: the q differences).
    joint_velocity: np.ndarray | None = None

    @property
    def joint_positions(self) -> np.ndarray:
        """The joint positions q, shape (N+1, nv) in rad; continuous joints' angles unwrapped."""
        return self.q if self.unwrapped is None else self.unwrapped


def check_start(model: RobotModel, q0: np.ndarray, where: str = "") -> None:
    """Raise StartOutsideLimitsError if q0 (n,) rad lies outside the model's joint limits."""
    positions = model.joint_positions(q0)
    outside = (positions < model.lower) | (positions > model.upper)
    if outside.any():
        idx = [int(i) for i in outside.nonzero()[0]]
        raise StartOutsideLimitsError(
            [model.joint_names[i] for i in idx], positions[idx].tolist(),
            model.lower[idx].tolist(), model.upper[idx].tolist(), where=where,
        )


def simulate(
    model: RobotModel,
    resolver: Resolver,
    q0: np.ndarray,
    tracking: Tracking | Sequence[Tracking],
    duration: float,
    dt: float,
    allow_start_outside_limits: bool = False,
    max_memory_bytes: int = MAX_MEMORY_BYTES,
    progress: bool | None = None,
    max_joint_step: float = MAX_JOINT_STEP,
) -> RunResult:
    """Return the time series of following each tracking's trajectory with its task from q0.

    At every step each tracking sets its task's target and feed-forward velocity, then the
    resolver (which holds those tasks and any others) gives qdot. The first tracking is the
    primary: its frame and error are what the run records. A start outside the joint limits
    raises StartOutsideLimitsError unless allowed (then the resolver's objectives or relaxed
    bounds are expected to bring it back). `duration` must be
    a whole number of steps `dt` (to 1e-6 of a step): any other raises ModelInputError naming
    the nearest valid durations, never a silently shortened run. A run whose arrays would take
    more than `max_memory_bytes` (run_memory_bytes; default 2 GiB) raises ModelInputError
    before allocating. `progress` shows a bar on stderr: True always, False never, None
    (default) when stderr is a terminal and the first steps predict more than 3 s.
    Joint-motion guard: a step that would move a joint by more than `max_joint_step` (rad
    or m; default pi, inf turns it off) raises NonFiniteError naming the joint instead of
    leaping, as the undamped projected gradient does near a singularity or towards an
    unreachable target.

    A resolver whose `level` is "acceleration" gives qddot (`acceleration`); the state
    (q, qdot) then advances by the zero-order hold q += dt qdot + dt^2/2 qddot,
    qdot += dt qddot (Configuration.integrate_acceleration), from qdot = the resolver's
    `initial_velocity` at t = 0 (the velocity-level solution: the arm starts already moving
    along the curve). The guard applies to the step's motion dt qdot + dt^2/2 qddot.

    Args:
        model: the robot model.
        resolver: the step's resolver, holding the tasks that the trackings feed.
        q0: the start configuration (nq,) rad.
        tracking: one :class:`~clikqp.tracking.Tracking` or several (the first is the primary).
        duration: the run's length (s), a whole number of steps.
        dt: the step (s, > 0).
        allow_start_outside_limits: accept a start outside the joint limits.
        max_memory_bytes: the largest memory (bytes) the run's arrays may take.
        progress: show a progress bar on stderr (None: on a terminal for long runs).
        max_joint_step: the largest joint motion in one step (rad or m; inf: no guard).

    Returns:
        The run's time series: N + 1 samples for N = duration / dt steps.
    """
    trackings = as_trackings(tracking)
    primary = trackings[0]
    frame = primary.task.frame
    q0 = model.check_configuration(q0)
    if not allow_start_outside_limits:
        check_start(model, q0)
    steps = step_count(duration, dt)
    trajectory = primary.trajectory
    check_period(trajectory.period, dt)
    n = model.nq
    kind = stepper_for(resolver)
    check_memory(steps, n + kind.stored_per_sample(model), max_memory_bytes)
    if not max_joint_step > 0.0:  # also refuses NaN; inf turns the guard off
        raise ModelInputError(
            f"max_joint_step must be > 0 (rad per step, inf for no guard), got {max_joint_step}"
        )
    guard = (max_joint_step / dt) ** 2  # on |qdot|^2, which bounds every qdot_i^2
    config = Configuration(model, q0)
    t = np.arange(steps + 1) * dt
    q = np.empty((steps + 1, n))
    position = np.empty((steps + 1, 3))
    rotation = np.empty((steps + 1, 3, 3))
    step_time = np.empty(steps)
    with _resolver_guards(resolver, max_joint_step):
        resolver.reset()
        stepper = kind(resolver, model, steps)

        def check_motion(qdot: np.ndarray, k: int) -> None:
            _check_joint_motion(model, resolver, qdot, dt, max_joint_step, k)

        stepper.start(config, trackings, dt, check_motion, guard)
        clock = time.perf_counter
        bar = _Progress(steps, progress, clock())
        tick = bar.next_tick
        frame_position = config.frame_position
        frame_rotation = config.frame_rotation
        record, motion, advance = stepper.record, stepper.motion, stepper.advance
        for k in range(steps + 1):
            # Only copies in the loop: the errors are evaluated for all samples after the run.
            q[k] = config.q
            position[k] = frame_position(frame)
            rotation[k] = frame_rotation(frame)
            record(k, config)
            if k == steps:
                break
            start = clock()
            try:
                for item in trackings:
                    item.update(t[k])
                qdot = motion(config, t[k], dt)  # the step's mean velocity
            except StepError as exc:
                raise exc.at(k, float(t[k])) from exc
            if qdot.dot(qdot) > guard:
                check_motion(qdot, k)
            try:
                advance(config, dt)  # leaves the state unchanged if the step is not finite
            except NonFiniteError as exc:
                raise NonFiniteError(
                    f"resolver '{resolver.name}' returned a non-finite {stepper.what} "
                    f"{stepper.returned().tolist()}"
                ).at(k, float(t[k])) from exc
            step_time[k] = clock() - start
            if k == tick:
                tick = bar.tick(k + 1)
        bar.close()
    desired_positions, desired_rotations = primary.desired_many(t)
    position_error, orientation_error = primary.task.error_norms_many(
        (desired_positions, desired_rotations), position, rotation
    )
    desired = desired_positions
    if not np.isfinite(desired).all():
        # A target that turns non-finite after the last solved step would go unnoticed.
        k = int(np.flatnonzero(~np.isfinite(desired).all(axis=1))[0])
        raise NonFiniteError(
            f"the desired trajectory is not finite: {desired[k].tolist()}"
        ).at(k, float(t[k]))
    return RunResult(
        t=t,
        q=q,
        position=position,
        desired_position=desired,
        position_error=position_error,
        orientation_error=orientation_error,
        step_time=step_time,
        lower=model.lower.copy(),
        upper=model.upper.copy(),
        joint_names=model.joint_names,
        dt=dt,
        period=trajectory.period,
        events=[{"step": round(e["time"] / dt), **e} for e in resolver.events],
        unwrapped=None if model.nq == model.nv else model.joint_position_series(q),
        model=model,
        frame=frame,
        task_rows=primary.task.frame_rows,
        resolution=stepper.level,
        joint_velocity=stepper.joint_velocity,
    )


@contextmanager
def _resolver_guards(resolver: Resolver, max_joint_step: float) -> Iterator[None]:
    """Give the resolvers that guard their own steps (the projected gradient) the run's
    max_joint_step for the run, and their own back after it."""
    guarded = [item for item in nested_resolvers(resolver) if hasattr(item, "max_joint_step")]
    saved = [item.max_joint_step for item in guarded]
    for item in guarded:
        item.max_joint_step = max_joint_step
    try:
        yield
    finally:
        for item, value in zip(guarded, saved, strict=True):
            item.max_joint_step = value


def step_count(duration: float, dt: float) -> int:
    """Return duration / dt (s / s) as an int; raise ModelInputError unless it is whole."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ModelInputError(f"time step dt must be positive (s), got {dt}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ModelInputError(f"duration must be positive (s), got {duration}")
    ratio = duration / dt
    if ratio > MAX_STEPS:
        raise ModelInputError(f"duration / dt = {ratio:.3g} steps exceeds {MAX_STEPS:.0e}")
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > STEP_TOLERANCE:
        below, above = max(math.floor(ratio), 1), max(math.ceil(ratio), 1)
        if above == below:
            above += 1
        raise ModelInputError(
            f"duration = {duration:g} s is not a whole number of steps of dt = {dt:g} s "
            f"({ratio:.6g} steps); use duration = {below * dt:g} s or {above * dt:g} s, or a dt "
            "that divides the duration"
        )
    return steps


def check_period(period: float | None, dt: float) -> None:
    """Raise ModelInputError if the trajectory's period (s) is shorter than one step dt (s)."""
    if period is not None and not period >= dt:
        raise ModelInputError(
            f"the trajectory's period = {period:g} s is shorter than one step dt = {dt:g} s: "
            "the run would not sample the curve; use a dt below the period"
        )


def run_memory_bytes(steps: int, n: int) -> int:
    """Return simulate's estimated peak memory (bytes) for `steps` steps of an n-joint model."""
    return 8 * (steps + 1) * (n + SAMPLE_FLOATS)


def check_memory(steps: int, n: int, max_memory_bytes: float) -> None:
    """Raise ModelInputError if run_memory_bytes(steps, n) exceeds max_memory_bytes."""
    if not max_memory_bytes > 0:
        raise ModelInputError(f"max_memory_bytes must be > 0, got {max_memory_bytes}")
    needed = run_memory_bytes(steps, n)
    if needed > max_memory_bytes:
        raise ModelInputError(
            f"the run would store {steps} steps of {n} joints, about {needed / 2**30:.3g} GiB "
            f"({needed} bytes), above max_memory_bytes = {max_memory_bytes:.0f} "
            f"({max_memory_bytes / 2**30:.3g} GiB); shorten the duration, use a larger dt, "
            "or raise max_memory_bytes"
        )


def _check_joint_motion(
    model: RobotModel, resolver: Resolver, qdot: np.ndarray, dt: float, limit: float, k: int
) -> None:
    """Raise NonFiniteError at step k if some joint would move more than `limit` in dt (s)."""
    error = joint_motion_error(model.joint_names, resolver.name, qdot, dt, limit)
    if error is not None:
        raise error.at(k, k * dt)


def _stderr_is_terminal() -> bool:
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # stderr is None (no console) or closed
        return False


def _bar(steps: int) -> tqdm:
    return tqdm(total=steps, unit="step", file=sys.stderr, leave=False,
                mininterval=PROGRESS_REFRESH_S)


class _Progress:
    """A tqdm bar on stderr for simulate's loop, updated every ~0.5 % of the steps."""

    def __init__(self, steps: int, enabled: bool | None, started: float) -> None:
        self.steps, self.enabled, self.started = steps, enabled, started
        self.stride = max(1, steps // 200)
        self.bar: tqdm | None = None
        if enabled:
            self.bar = _bar(steps)
        # The loop calls tick() once it has done next_tick + 1 steps; -1 never matches.
        if self.bar is not None:
            self.next_tick = min(self.stride, steps) - 1
        elif enabled is None and steps > PROGRESS_PROBE and _stderr_is_terminal():
            self.next_tick = PROGRESS_PROBE - 1
        else:
            self.next_tick = -1

    def tick(self, done: int) -> int:
        """Update the bar after `done` steps; return the next step index to call tick at."""
        if self.bar is None:
            elapsed = time.perf_counter() - self.started
            if elapsed * self.steps / done <= PROGRESS_AFTER_S:
                return -1
            self.bar = _bar(self.steps)
        self.bar.update(done - self.bar.n)
        return min(done + self.stride, self.steps) - 1

    def close(self) -> None:
        """Close the bar, if one was shown."""
        if self.bar is not None:
            self.bar.close()
