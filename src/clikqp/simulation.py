"""The tracking loop: explicit Euler integration of a resolver's joint velocity."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError, StartOutsideLimitsError, StepError
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import Resolver
from clikqp.tasks.base import Task

# A run stores every sample: past this many steps it would not fit in memory.
MAX_STEPS = 10**8


@dataclass
class RunResult:
    """Time series of one run; arrays have one row per sample k = 0..N (N steps)."""

    t: np.ndarray  # (N+1,) s
    q: np.ndarray  # (N+1, n) rad
    position: np.ndarray  # (N+1, 3) m, end-frame position
    desired_position: np.ndarray  # (N+1, 3) m, the primary task's trajectory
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
    primary: Task,
    duration: float,
    dt: float,
    allow_start_outside_limits: bool = False,
) -> RunResult:
    """Return the time series of tracking `primary` (and the resolver's other tasks) from q0.

    A start outside the joint limits raises StartOutsideLimitsError unless allowed (then the
    resolver's objectives or relaxed bounds are expected to bring it back).
    """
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
    trajectory = getattr(primary, "trajectory", None)
    resolver.reset()
    clock = time.perf_counter
    qk = config.q  # integrated in place: Configuration.update then skips the copy
    for k in range(steps + 1):
        # Only copies in the loop: the errors are evaluated for all samples after the run.
        q[k] = config.q
        position[k] = config.position
        rotation[k] = config.rotation
        if k == steps:
            break
        start = clock()
        try:
            qdot = resolver.velocity(config, t[k], dt)
        except StepError as exc:
            raise exc.at(k, float(t[k])) from exc
        if not kernels.euler_step(qk, qdot, dt):  # q += qdot dt unless qdot is not finite
            raise NonFiniteError(
                f"resolver '{resolver.name}' returned a non-finite velocity {qdot.tolist()}"
            ).at(k, float(t[k]))
        config.update(qk)
        step_time[k] = clock() - start
    position_error, orientation_error = primary.error_norms_many(t, position, rotation)
    desired = (
        trajectory.evaluate_many(t)[0] if trajectory is not None
        else np.full((steps + 1, 3), np.nan)
    )
    if trajectory is not None and not np.isfinite(desired).all():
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
        period=getattr(trajectory, "period", None),
        events=[{"step": round(e["time"] / dt), **e} for e in resolver.events],
    )
