"""Figures a person would rather look at than read: joints against limits, methods side by side."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from clikqp.app.report import atomic_path, describe_os_error
from clikqp.errors import OutputError
from clikqp.simulation import RunResult

LIMIT_STYLE: dict[str, Any] = {"color": "#c0392b", "linestyle": "--", "linewidth": 1.0}


# Longer names are cut: a file name has at most 255 bytes on common file systems.
SLUG_LENGTH = 80


def slug(name: str, empty: str = "method") -> str:
    """Return a file-name-safe version of a name: lower-case letters, digits and '_' only (no
    path separator, no '..'), at most SLUG_LENGTH characters, `empty` if nothing is left."""
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower()[:SLUG_LENGTH] or empty


def unique_slugs(names: Iterable[str], reserved: Iterable[str] = ()) -> dict[str, str]:
    """Return a distinct slug per name (a clash gets _2, _3, ...), none of them in `reserved`."""
    used = set(reserved)
    slugs = {}
    for name in names:
        base = candidate = slug(name)
        count = 1
        while candidate in used:
            count += 1
            candidate = f"{base}_{count}"
        used.add(candidate)
        slugs[name] = candidate
    return slugs


def _mark_periods(ax: plt.Axes, run: RunResult) -> None:
    if run.period:
        for k in range(1, int(run.t[-1] / run.period + 1e-9)):
            ax.axvline(k * run.period, color="0.7", linewidth=0.8, zorder=0)


def _joint_axes(n: int, title: str) -> tuple[plt.Figure, np.ndarray]:
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.8), sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _draw_limits(ax: plt.Axes, run: RunResult, joint: int) -> None:
    lo, hi = np.rad2deg(run.lower[joint]), np.rad2deg(run.upper[joint])
    ax.axhline(lo, **LIMIT_STYLE)
    ax.axhline(hi, **LIMIT_STYLE)
    q = np.rad2deg(run.joint_positions[:, joint])
    ax.fill_between(run.t, q, lo, where=q < lo, color="#e74c3c", alpha=0.3, linewidth=0)
    ax.fill_between(run.t, q, hi, where=q > hi, color="#e74c3c", alpha=0.3, linewidth=0)


def plot_method_joints(run: RunResult, method: str, path: Path) -> Path:
    """Write one method's joints over time with their limits (the paper's Fig. 2 / 4)."""
    n = run.joint_positions.shape[1]
    fig, axes = _joint_axes(n, f"{method}: joint variables (dashed: limits, red: beyond them)")
    for j, ax in enumerate(axes):
        ax.plot(run.t, np.rad2deg(run.joint_positions[:, j]), color="#2c3e50", linewidth=1.4)
        _draw_limits(ax, run, j)
        _mark_periods(ax, run)
        ax.set_ylabel(f"{run.joint_names[j]} (deg)")
        _pad_to_limits(ax, run, j)
    axes[-1].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_joint_comparison(runs: dict[str, RunResult], path: Path) -> Path:
    """Write each joint compared across methods (the paper's Fig. 3 / 5)."""
    first = next(iter(runs.values()))
    n = first.joint_positions.shape[1]
    fig, axes = _joint_axes(n, "Each joint across methods (dashed: limits)")
    for j, ax in enumerate(axes):
        for name, run in runs.items():
            ax.plot(run.t, np.rad2deg(run.joint_positions[:, j]), linewidth=1.2, label=name)
        ax.axhline(np.rad2deg(first.lower[j]), **LIMIT_STYLE)
        ax.axhline(np.rad2deg(first.upper[j]), **LIMIT_STYLE)
        _mark_periods(ax, first)
        ax.set_ylabel(f"{first.joint_names[j]} (deg)")
        _pad_to_limits(ax, first, j, runs.values())
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1].set_xlabel("t (s)")
    return save_figure(fig, path)


def joint_accelerations(run: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """Return the sample times (N-1,) s and joint accelerations (N-1, nv) rad/s^2 of a run.

    Central second differences of the recorded joint positions, as the run's metrics take them.
    """
    q = run.joint_positions
    return run.t[1:-1], (q[2:] - 2.0 * q[1:-1] + q[:-2]) / run.dt**2


def has_accelerations(runs: dict[str, RunResult]) -> bool:
    """Return True if a run resolved accelerations or its robot declares acceleration limits."""
    return any(
        run.resolution == "acceleration"
        or np.isfinite(getattr(run.model, "acceleration_limit", np.inf)).any()
        for run in runs.values()
    )


def plot_joint_accelerations(runs: dict[str, RunResult], path: Path) -> Path:
    """Write the peak joint acceleration of every method and the acceleration-level rows' series.

    Left: each method's largest |qddot_j| / limit_j over the run (log axis; 1 is the limit; in
    deg/s^2 where the robot declares none). Right: each joint's acceleration over time for the
    acceleration-level rows, with the limits dashed.
    """
    first = next(iter(runs.values()))
    n = first.joint_positions.shape[1]
    limits = np.asarray(getattr(first.model, "acceleration_limit", np.full(n, np.inf)))
    relative = bool(np.isfinite(limits).all())
    series = {name: joint_accelerations(run) for name, run in runs.items()}
    shown = [name for name, run in runs.items() if run.resolution == "acceleration"]
    fig = plt.figure(figsize=(13, max(4.5, 1.6 * n + 1.0)))
    grid = fig.add_gridspec(n, 2, width_ratios=(1.0, 1.4), wspace=0.35, left=0.2, right=0.97)
    bars = fig.add_subplot(grid[:, 0])
    names = list(runs)
    peaks = np.array([np.abs(series[name][1]).max(initial=0.0, axis=0) for name in names])
    values = (peaks / limits).max(axis=1) if relative else np.rad2deg(peaks.max(axis=1))
    # A peak within 1e-6 of the limit is the limit (the second difference's rounding).
    colors = ["#c0392b" if relative and v > 1.0 + 1e-6 else "#2c3e50" for v in values]
    values = np.maximum(values, 1e-6)
    low, high = values.min() / 2.0, max(values.max(), 1.0 if relative else values.max()) * 2.0
    rows = np.arange(len(names))
    bars.hlines(rows, low, values, color=colors, linewidth=2.0)
    bars.scatter(values, rows, color=colors, zorder=3)
    bars.set_xlim(low, high)
    bars.set_yticks(range(len(names)), names, fontsize=8)
    bars.invert_yaxis()
    bars.set_xscale("log")
    if relative:
        bars.axvline(1.0, **LIMIT_STYLE)
        bars.set_xlabel("peak |qddot| / acceleration limit (red: beyond)")
    else:
        bars.set_xlabel("peak |qddot| (deg/s^2)")
    bars.set_title("Peak joint acceleration")
    for j in range(n):
        ax = fig.add_subplot(grid[j, 1])
        for name in shown:
            times, accelerations = series[name]
            ax.plot(times, np.rad2deg(accelerations[:, j]), linewidth=1.0, label=name)
        if np.isfinite(limits[j]):
            ax.axhline(-np.rad2deg(limits[j]), **LIMIT_STYLE)
            ax.axhline(np.rad2deg(limits[j]), **LIMIT_STYLE)
        _mark_periods(ax, first)
        ax.set_ylabel(f"{first.joint_names[j]}\n(deg/s^2)", fontsize=8)
        if j == 0:
            ax.set_title("Acceleration-level rows" if shown else "No acceleration-level row")
            if shown:
                ax.legend(fontsize=7, frameon=False, loc="upper right")
        if j < n - 1:
            ax.tick_params(labelbottom=False)
    ax.set_xlabel("t (s)")
    return save_figure(fig, path, tight=False)  # the grid sets its margins: no tight_layout


def plot_tracking(runs: dict[str, RunResult], path: Path) -> Path:
    """Write the task-space path (desired and actual) and the tracking error over time."""
    fig, (path_ax, error_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
    first = next(iter(runs.values()))
    axes_used = np.flatnonzero(np.ptp(first.desired_position, axis=0) > 1e-9)
    a, b = [*axes_used.tolist(), 0, 1][:2] if axes_used.size >= 2 else (0, 1)
    labels = "xyz"
    path_ax.plot(first.desired_position[:, a], first.desired_position[:, b], color="k",
                 linewidth=3, alpha=0.25, label="desired")
    for name, run in runs.items():
        path_ax.plot(run.position[:, a], run.position[:, b], linewidth=1.0, label=name)
        error_ax.semilogy(run.t, np.maximum(run.position_error, 1e-12), linewidth=1.0, label=name)
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel(f"{labels[a]} (m)")
    path_ax.set_ylabel(f"{labels[b]} (m)")
    path_ax.set_title("End-frame path")
    # The start is often exact (error 0): scale the axis to the errors after it.
    later = np.concatenate([run.position_error[1:] for run in runs.values()])
    later = later[np.isfinite(later) & (later > 0)]
    if later.size:
        error_ax.set_ylim(bottom=max(0.3 * later.min(), 1e-10))
    error_ax.set_xlabel("t (s)")
    error_ax.set_ylabel("position error (m)")
    error_ax.set_title("Tracking error")
    _mark_periods(error_ax, first)
    error_ax.legend(fontsize=8, frameon=False)
    return save_figure(fig, path)


def plot_metric_bars(
    records: Sequence[dict], keys: Sequence[tuple[str, str]], title: str, path: Path
) -> Path:
    """Write horizontal bar charts of metrics, one panel per (key, label), one bar per record."""
    labels = [
        f"{r['scenario']}: {r['method']}" + (f" [{r['solver']}]" if r["solver"] != "numpy" else "")
        for r in records
    ]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 0.32 * len(labels) + 1.6),
                             sharey=True, squeeze=False)
    y = np.arange(len(labels))
    for ax, (key, label) in zip(axes[0], keys, strict=True):
        values = [_scalar(r[key]) for r in records]
        colors = ["#c0392b" if key == "min_margin" and v < 0 else "#2980b9" for v in values]
        ax.barh(y, values, color=colors)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        if key in ("max_error_m", "step_time_median_us") and min(values) > 0:
            ax.set_xscale("log")
    axes[0, 0].set_yticks(y, labels, fontsize=8)
    axes[0, 0].invert_yaxis()
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_solver_times(records: Sequence[dict], path: Path) -> Path:
    """Write a heat map of median step time (us): scenario/method rows, solver columns."""
    qp_records = [r for r in records if r["solver"] != "numpy"]
    rows = list(dict.fromkeys((r["scenario"], r["method"]) for r in qp_records))
    solvers = list(dict.fromkeys(r["solver"] for r in qp_records))
    times = np.full((len(rows), len(solvers)), np.nan)
    for r in qp_records:
        times[rows.index((r["scenario"], r["method"])), solvers.index(r["solver"])] = (
            r["step_time_median_us"]
        )
    fig, ax = plt.subplots(figsize=(1.3 * len(solvers) + 4.5, 0.36 * len(rows) + 1.8))
    image = ax.imshow(np.log10(times), cmap="viridis_r", aspect="auto")
    middle = np.nanmedian(np.log10(times))
    for (i, j), value in np.ndenumerate(times):
        if np.isfinite(value):
            shade = "black" if np.log10(value) < middle else "white"
            ax.text(j, i, f"{value:.0f}", ha="center", va="center", fontsize=8, color=shade)
    ax.set_xticks(range(len(solvers)), solvers)
    ax.set_yticks(range(len(rows)), [f"{s}: {m}" for s, m in rows], fontsize=8)
    ax.set_title("median time per step (us) by QP solver; every solver gives the same motion")
    fig.colorbar(image, ax=ax, label="log10(us)")
    return save_figure(fig, path)


def _scalar(value: object) -> float:
    if isinstance(value, list):
        return float(max(value)) if value else 0.0
    return float("nan") if value is None else float(value)  # type: ignore[arg-type]


def _pad_to_limits(
    ax: plt.Axes, run: RunResult, joint: int, runs: Iterable[RunResult] | None = None
) -> None:
    """Keep both limits in view unless the range is far wider than the motion."""
    all_runs = list(runs) if runs is not None else [run]
    q = np.concatenate([np.rad2deg(r.joint_positions[:, joint]) for r in all_runs])
    lo, hi = np.rad2deg(run.lower[joint]), np.rad2deg(run.upper[joint])
    span = max(q.max() - q.min(), 1.0)
    bottom = lo if q.min() - lo < 2 * span else q.min() - 0.2 * span
    top = hi if hi - q.max() < 2 * span else q.max() + 0.2 * span
    ax.set_ylim(min(bottom, q.min()) - 0.05 * span, max(top, q.max()) + 0.05 * span)


def save_figure(fig: plt.Figure, path: Path, tight: bool = True) -> Path:
    """Write the figure atomically to path (format from its suffix), close it, return path."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = describe_os_error(exc)
        raise OutputError(f"cannot create the folder of {path}: {reason}", path) from exc
    if tight:  # leave room for a figure title above the axes
        fig.tight_layout(rect=(0, 0, 1, 0.97))
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
