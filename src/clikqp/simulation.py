"""The tracking loop: explicit Euler integration of a resolver's joint velocity."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError, StartOutsideLimitsError, StepError
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import Resolver
from clikqp.tracking import Tracking, as_trackings

# A run stores every sample: past this many steps it would not fit in memory.
MAX_STEPS = 10**8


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
    lower: np.ndarray  # (n,) rad
    upper: np.ndarray  # (n,) rad
    joint_names: tuple[str, ...]
    dt: float
    period: float | None
    events: list[dict] = field(default_factory=list)


def check_start(model: RobotModel, q0: np.ndarray, where: str = "") -> None:
    """Raise StartOutsideLimitsError if q0 (n,) rad lies outside the model's joint limits."""
    outside = (q0 < model.lower) | (q0 > model.upper)
    if outside.any():
        idx = [int(i) for i in outside.nonzero()[0]]
        raise StartOutsideLimitsError(
            [model.joint_names[i] for i in idx], q0[idx].tolist(),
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
) -> RunResult:
    """Return the time series of following each tracking's trajectory with its task from q0.

    At every step each tracking sets its task's target and feed-forward velocity, then the
    resolver (which holds those tasks and any others) gives qdot. The first tracking is the
    primary: its frame and error are what the run records. A start outside the joint limits
    raises StartOutsideLimitsError unless allowed (then the resolver's objectives or relaxed
    bounds are expected to bring it back).
    """
    trackings = as_trackings(tracking)
    primary = trackings[0]
    frame = primary.task.frame
    q0 = model.check_configuration(q0)
    if not allow_start_outside_limits:
        check_start(model, q0)
    if not (np.isfinite(dt) and dt > 0.0):
        raise ModelInputError(f"time step dt must be positive (s), got {dt}")
    if not (np.isfinite(duration) and duration > 0.0):
        raise ModelInputError(f"duration must be positive (s), got {duration}")
    if duration / dt > MAX_STEPS:
        raise ModelInputError(f"duration / dt = {duration / dt:.3g} steps exceeds {MAX_STEPS:.0e}")
    steps = round(duration / dt)
    config = Configuration(model, q0)
    n = model.nq
    t = np.arange(steps + 1) * dt
    q = np.empty((steps + 1, n))
    position = np.empty((steps + 1, 3))
    rotation = np.empty((steps + 1, 3, 3))
    step_time = np.empty(steps)
    trajectory = primary.trajectory
    resolver.reset()
    clock = time.perf_counter
    frame_position = config.frame_position
    frame_rotation = config.frame_rotation
    for k in range(steps + 1):
        # Only copies in the loop: the errors are evaluated for all samples after the run.
        q[k] = config.q
        position[k] = frame_position(frame)
        rotation[k] = frame_rotation(frame)
        if k == steps:
            break
        start = clock()
        try:
            for item in trackings:
                item.update(t[k])
            qdot = resolver.velocity(config, t[k], dt)
        except StepError as exc:
            raise exc.at(k, float(t[k])) from exc
        try:
            config.integrate(qdot, dt)  # leaves q unchanged if qdot is not finite
        except NonFiniteError as exc:
            raise NonFiniteError(
                f"resolver '{resolver.name}' returned a non-finite velocity {qdot.tolist()}"
            ).at(k, float(t[k])) from exc
        step_time[k] = clock() - start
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
    )
