"""Numbers that make a comparison of runs concrete (the paper compares plots)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from clikqp.collision.bodies import CollisionGeometry, distance_metrics
from clikqp.errors import ModelInputError
from clikqp.objectives.manipulability import manipulability_series
from clikqp.simulation import STEP_TOLERANCE, RunResult

if TYPE_CHECKING:
    from clikqp.limits.base import Limit
    from clikqp.tasks.base import Task

__all__ = ["compute_metrics", "whole_body_metrics"]

METRIC_KEYS = (
    "max_error_m",
    "rms_error_m",
    "max_orientation_error_deg",
    "q_min_deg",
    "q_max_deg",
    "violation_deg",
    "min_margin",
    "drift_deg",
    "path_length_deg",
    "max_step_deg",
    "chatter_count",
    "step_time_median_us",
    "step_time_p95_us",
    "min_manipulability",
    "min_distance_m",
    "collision_steps",
    "min_task_scale",
    "velocity_violation_deg_s",
    "acceleration_violation_deg_s2",
    "max_acceleration_deg_s2",
    "rms_jerk_deg_s3",
)

# A reversal counts as chatter when the joint speed on both sides of it exceeds this (deg/s)
# and the velocity flips sign on consecutive steps twice in a row (a zig-zag), which a
# smooth motion through a turning point never does.
CHATTER_SPEED_DEG_S = 1.0

# Finite differences of recorded positions resolve a velocity to about one ulp of |q| / dt
# (an acceleration to about one ulp / dt^2): what lies within this many ulps of a limit is
# rounding, not a violation.
RESOLUTION_ULPS = 16


def compute_metrics(run: RunResult, collision: CollisionGeometry | None = None) -> dict:
    """Return the metrics dict (keys METRIC_KEYS) of one run; angles in degrees, per joint.

    Joint metrics use the run's joint positions (continuous joints unwrapped); margins count
    the joints with a finite range only (None when none has one); min_manipulability is the
    smallest Yoshikawa measure of the primary task's frame rows (None without them);
    min_distance_m (m, negative = penetration) and collision_steps come from `collision`, the
    robot's and the world's geometry (None without it), whether or not the run avoided it.
    min_task_scale is the smallest task scale s (J qdot = s v) the resolver applied, from its
    "task_scaled" events: 1.0 for a run never scaled, and for every resolver other than sns,
    which never scales the task (a bounded QP gives up task error instead). The velocity,
    acceleration and jerk metrics are those of `motion_metrics`.

    Args:
        run: the result of :func:`~clikqp.simulation.simulate`.
        collision: the geometry whose distances the metrics report; None: no distance metrics.

    Returns:
        A dict from metric name (``max_error_m``, ``drift_deg``, ``min_margin``,
        ``step_time_median_us``, ...) to a float, a per-joint or per-period list, or None.
    """
    q = run.joint_positions
    error = run.position_error
    orientation = run.orientation_error
    q_min, q_max = q.min(axis=0), q.max(axis=0)
    below = np.maximum(run.lower - q_min, 0.0)
    above = np.maximum(q_max - run.upper, 0.0)
    joint_range = run.upper - run.lower
    bounded = np.isfinite(joint_range)  # a margin relative to an infinite range means nothing
    distance = np.minimum(q - run.lower, run.upper - q).min(axis=0)
    margin = distance[bounded] / joint_range[bounded]
    steps = np.diff(q, axis=0)
    return {
        "max_error_m": _nan_to_none(np.max(error)),
        "rms_error_m": _nan_to_none(np.sqrt(np.mean(error**2))),
        "max_orientation_error_deg": _nan_to_none(np.rad2deg(np.max(orientation))),
        "q_min_deg": np.rad2deg(q_min).tolist(),
        "q_max_deg": np.rad2deg(q_max).tolist(),
        "violation_deg": np.rad2deg(np.maximum(below, above)).tolist(),
        "min_margin": float(margin.min()) if margin.size else None,
        "drift_deg": drift_per_period(run),
        "path_length_deg": float(np.rad2deg(np.abs(steps).sum())),
        "max_step_deg": float(np.rad2deg(np.abs(steps).max())) if steps.size else 0.0,
        "chatter_count": chatter_count(steps, run.dt),
        "step_time_median_us": float(np.median(run.step_time) * 1e6),
        "step_time_p95_us": float(np.percentile(run.step_time, 95) * 1e6),
        "min_manipulability": min_manipulability(run),
        **distance_metrics(collision, run.q),
        "min_task_scale": min_task_scale(run.events),
        **motion_metrics(run),
    }


def motion_metrics(run: RunResult) -> dict:
    """Return the run's joint velocity, acceleration and jerk metrics (deg/s, deg/s^2, deg/s^3).

    From the recorded joint positions q_k (continuous joints unwrapped), by finite differences
    over the step dt: velocity v_k = (q_k - q_{k-1}) / dt (backward; the Euler step's qdot at
    the velocity level, the step's mean velocity at the acceleration level), acceleration
    (q_{k+1} - 2 q_k + q_{k-1}) / dt^2 (central second difference; the mean of two steps'
    qddot at the acceleration level) and jerk (q_{k+2} - 3 q_{k+1} + 3 q_k - q_{k-1}) / dt^3
    (third difference). velocity_violation_deg_s and acceleration_violation_deg_s2 are per
    joint, how far the largest |v| or |a| goes beyond the robot's limit (run.model's
    velocity_limit and acceleration_limit): 0 within it, None where the robot declares none
    (inf) or the run has no model. A difference below the rounding of the recorded positions
    (RESOLUTION_ULPS ulps of max |q|, divided by dt or dt^2) counts as within the limit.
    max_acceleration_deg_s2 is the largest |a| over joints and steps, rms_jerk_deg_s3 the
    root mean square of the jerk over joints and steps; None when the run is too short.
    """
    q = run.joint_positions
    dt = run.dt
    n = q.shape[1]
    # One row per joint (reductions along a contiguous row are fast); differences scaled by dt
    # only once reduced to peaks.
    series = np.ascontiguousarray(q.T)
    steps = np.diff(series, axis=1)  # dt v
    turns = np.diff(steps, axis=1)  # dt^2 a
    jolts = np.diff(turns, axis=1).ravel()  # dt^3 jerk (summed by einsum: BLAS threads cost ms)
    ulp = RESOLUTION_ULPS * np.spacing(max(q.max(), -q.min())) if q.size else 0.0
    model = run.model
    acceleration = _peaks(turns, n) / dt**2
    return {
        "velocity_violation_deg_s": _limit_violation(
            _peaks(steps, n) / dt, getattr(model, "velocity_limit", None), ulp / dt
        ),
        "acceleration_violation_deg_s2": _limit_violation(
            acceleration, getattr(model, "acceleration_limit", None), ulp / dt**2
        ),
        "max_acceleration_deg_s2": float(np.rad2deg(acceleration.max())) if turns.size else None,
        "rms_jerk_deg_s3": (
            float(np.rad2deg(np.sqrt(np.einsum("i,i->", jolts, jolts) / jolts.size) / dt**3))
            if jolts.size else None
        ),
    }


def _peaks(series: np.ndarray, n: int) -> np.ndarray:
    """Return max_k |series[:, k]| per joint (n,) of series (n, K), zeros when K = 0."""
    if not series.shape[1]:
        return np.zeros(n)
    return np.maximum(series.max(axis=1), -series.min(axis=1))


def _limit_violation(
    peak: np.ndarray, limit: np.ndarray | None, resolution: float
) -> list[float | None]:
    """Return per joint max(0, peak - limit) in degrees (peak, limit (n,) rad/s or rad/s^2;
    within `resolution` of the limit counts as 0; None where there is no limit)."""
    n = peak.size
    if limit is None or np.shape(limit) != (n,):
        return [None] * n
    excess = peak - limit
    excess = np.rad2deg(np.where(excess > resolution, excess, 0.0))
    return [float(e) if np.isfinite(bound) else None
            for e, bound in zip(excess, limit, strict=True)]


def min_task_scale(events: list[dict]) -> float:
    """Return the smallest "scale" of the run's "task_scaled" events, 1.0 if there is none."""
    scales = [float(e["scale"]) for e in events if e.get("kind") == "task_scaled"]
    return min(scales, default=1.0)


def min_manipulability(run: RunResult) -> float | None:
    """Return the smallest w = sqrt(det(J J^T)) of the primary task's frame rows over the run."""
    if run.model is None or not run.task_rows:
        return None
    return float(manipulability_series(run.model, run.q, run.frame, run.task_rows).min())


def drift_per_period(run: RunResult) -> list[float]:
    """Return ||q(kT) - q((k-1)T)|| in degrees for each whole period k = 1, 2, ... in the run.

    q(kT) is exact even when the period T is not a whole number of steps: see period_samples.
    """
    if run.period is None:
        return []
    at_periods = period_samples(run)
    return np.rad2deg(np.linalg.norm(np.diff(at_periods, axis=0), axis=1)).tolist()


def period_samples(run: RunResult) -> np.ndarray:
    """Return q (K+1, n) rad at t = kT, k = 0..K, for the K whole periods T of the run.

    When T is a whole number of steps these are the recorded samples. Otherwise q(kT) is
    interpolated linearly between the two samples around kT, which is exact: explicit Euler
    moves q at the constant velocity qdot_k from t_k to t_k + dt, so the integrated path is
    piecewise linear in t.
    """
    if run.period is None:
        raise ModelInputError("the run has no period (its trajectory is not periodic)")
    period, dt = float(run.period), run.dt
    duration = run.t[-1]
    periods = int(np.floor(duration / period + STEP_TOLERANCE * dt / period))
    ratio = period / dt
    per = round(ratio)
    if per >= 1 and abs(ratio - per) <= STEP_TOLERANCE:
        return run.joint_positions[: periods * per + 1 : per]
    times = np.minimum(np.arange(periods + 1) * period, duration)
    return np.column_stack([np.interp(times, run.t, joint) for joint in run.joint_positions.T])


def chatter_count(steps: np.ndarray, dt: float) -> int:
    """Return how many (step, joint) pairs zig-zag: the velocity flips sign twice running
    with a speed above CHATTER_SPEED_DEG_S on each side."""
    if steps.shape[0] < 3:
        return 0
    speed = np.rad2deg(steps) / dt
    fast = np.abs(speed) > CHATTER_SPEED_DEG_S
    flip = (np.sign(speed[1:]) * np.sign(speed[:-1]) < 0) & fast[1:] & fast[:-1]
    return int(np.sum(flip[1:] & flip[:-1]))


def _nan_to_none(value: float) -> float | None:
    value = float(value)
    return None if np.isnan(value) else value


def whole_body_metrics(
    run: RunResult, tasks: Sequence[Task], limits: Sequence[Limit] = (), stride: int = 1
) -> dict:
    """Return the whole-body metrics of a run whose stack held `tasks` (m).

    For each held frame (:class:`clikqp.tasks.HeldFrameTask`) ``<frame>_slip_m``, the
    largest distance of its origin from where it was held, and ``<frame>_slip_per_step_m``,
    its largest motion in one step; for a centre-of-mass task ``com_error_m``, the largest
    distance of the centre of mass from its target on the task's axes; for a model with a
    floating root joint ``base_drift_m``, the root's displacement over each whole period
    (empty without a period); for a support polygon among `limits`
    (:class:`clikqp.limits.ComPolygonLimit`) ``com_support_margin_m``, the smallest signed
    distance of the centre of mass inside it (negative: it left the polygon).
    `stride` evaluates every stride-th sample only (1: all).
    Empty for a run without such tasks or base. Evaluated after the run, from its q.

    Args:
        run: the run (its model and q series).
        tasks: the tasks of the run's stack (held frames and centre-of-mass tasks count).
        limits: the run's limits (support polygons count).
        stride: evaluate every stride-th sample (1: all).

    Returns:
        The metrics dict described above (m).
    """
    from clikqp.configuration import Configuration
    from clikqp.limits.com_polygon import ComPolygonLimit
    from clikqp.tasks.com import ComTask
    from clikqp.tasks.held_frame import HeldFrameTask

    model = run.model
    if model is None:
        return {}
    held = [t for t in tasks if isinstance(t, HeldFrameTask) and t.frame is not None]
    coms = [t for t in tasks if isinstance(t, ComTask)]
    polygons = [limit for limit in limits if isinstance(limit, ComPolygonLimit)]
    root = model.root_joint
    if not (held or coms or root or polygons):
        return {}
    samples = run.q[::stride]
    frames = [t.frame for t in held] + ([root] if root else [])
    positions: dict[str, list[np.ndarray]] = {str(f): [] for f in frames}
    com_errors: list[float] = []
    support: list[float] = []
    for q in samples:
        config = Configuration(model, q)
        for frame in positions:
            positions[frame].append(config.frame_position(frame).copy())
        for com in coms:
            com_errors.append(float(np.linalg.norm(com.compute_error(config))))
        for polygon in polygons:
            support.append(polygon.support_margin(config) + polygon.margin)
    metrics: dict = {}
    for task in held:
        path = np.array(positions[str(task.frame)])
        metrics[f"{task.frame}_slip_m"] = float(
            np.linalg.norm(path - task.target_position, axis=1).max())
        metrics[f"{task.frame}_slip_per_step_m"] = (
            float(np.linalg.norm(np.diff(path, axis=0), axis=1).max()) if len(path) > 1 else 0.0
        )
    if coms:
        metrics["com_error_m"] = max(com_errors)
    if polygons:
        metrics["com_support_margin_m"] = min(support)
    if root:
        base = np.array(positions[root])
        per = None if run.period is None else round(run.period / (run.dt * stride))
        metrics["base_drift_m"] = (
            [] if not per else np.linalg.norm(np.diff(base[::per], axis=0), axis=1).tolist()
        )
    return metrics
