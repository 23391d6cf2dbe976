"""simulate's preamble and the drift metric: whole steps, exact periods, memory, progress,
and the projected gradient's joint-motion guard."""

from __future__ import annotations

import io
import tracemalloc

import numpy as np
import pytest

from clikqp import simulation
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.metrics import compute_metrics, drift_per_period
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.simulation import MAX_JOINT_STEP, RunResult, run_memory_bytes, simulate, step_count
from clikqp.trajectories import ClosedCurve
from tests.helpers import following, paper_planar_arm

START = np.deg2rad([180.0, -90.0, -90.0])
ELLIPSE = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


def case_a(curve: ClosedCurve = ELLIPSE, **resolver_options: float):
    """Return (arm, resolver, task) of case A's free motion on `curve`."""
    task = following(curve, axes=("x", "y"), gain=100.0)
    return paper_planar_arm(), ProjectedGradient([task], **resolver_options), task


# ----------------------------------------------------------------------------------------------
# Durations: whole numbers of steps, or a ModelInputError naming the nearest valid ones
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("duration", "dt", "steps"),
    [(4.0, 0.001, 4000), (0.3, 0.1, 3), (2000.0, 1e-3, 2_000_000), (1e-3, 1e-3, 1)],
)
def test_a_whole_number_of_steps_is_accepted_despite_floating_noise(duration, dt, steps):
    # 4.0 / 0.001 = 3999.9999999999995 and 2000 / 1e-3 = 1999999.9999999998 in floating point
    assert step_count(duration, dt) == steps


@pytest.mark.parametrize(
    ("duration", "dt", "nearest"),
    [(4.0005, 0.001, ("4 s", "4.001 s")), (0.0105, 0.01, ("0.01 s", "0.02 s")),
     (0.0001, 0.001, ("0.001 s", "0.002 s"))],
)
def test_a_duration_that_is_not_whole_steps_is_refused_with_the_nearest_valid_ones(
    duration, dt, nearest
):
    arm, resolver, task = case_a()
    with pytest.raises(ModelInputError) as info:
        simulate(arm, resolver, START, task.tracking, duration, dt)
    message = str(info.value)
    assert f"duration = {duration:g} s" in message and f"dt = {dt:g} s" in message
    assert all(f"duration = {nearest[0]}" in message or value in message for value in nearest)


def test_a_period_shorter_than_one_step_is_refused():
    arm, resolver, task = case_a(ClosedCurve(1e-4, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]]))
    with pytest.raises(ModelInputError, match=r"period = 0.0001 s is shorter than one step"):
        simulate(arm, resolver, START, task.tracking, 0.01, 1e-3)


# ----------------------------------------------------------------------------------------------
# Drift per period at the exact period, whole number of steps or not
# ----------------------------------------------------------------------------------------------


def linear_run(period: float, dt: float, steps: int, slope: np.ndarray) -> RunResult:
    """A hand-made run moving at constant joint velocity `slope` (rad/s)."""
    t = np.arange(steps + 1) * dt
    q = np.outer(t, slope)
    n = slope.size
    return RunResult(
        t=t, q=q, position=np.zeros((steps + 1, 3)), desired_position=np.zeros((steps + 1, 3)),
        position_error=np.zeros(steps + 1), orientation_error=np.zeros(steps + 1),
        step_time=np.ones(steps), lower=np.full(n, -1e9), upper=np.full(n, 1e9),
        joint_names=tuple(f"q{i + 1}" for i in range(n)), dt=dt, period=period,
    )


@pytest.mark.parametrize(("period", "dt", "steps"), [(2.0, 0.003, 1334), (2.0, 0.001, 4000),
                                                     (0.7, 0.25, 9)])
def test_drift_is_measured_at_the_exact_period(period, dt, steps):
    """At constant velocity v the drift over every period is exactly |v| T. The old sampling at
    round(T / dt) steps gave |v| * 667 * 0.003 = 2.001 |v| for T = 2, dt = 0.003."""
    slope = np.array([0.3, -0.4, 1.2])  # |v| = 1.3 rad/s
    drift = drift_per_period(linear_run(period, dt, steps, slope))
    expected = np.rad2deg(1.3 * period)
    assert len(drift) == int(steps * dt / period + 1e-9)
    np.testing.assert_allclose(drift, expected, rtol=1e-12)


def test_drift_between_samples_follows_the_euler_path():
    """q moves at a different constant velocity in each step: q(T) is the sample before T plus
    that step's velocity times the time from it (0.5 step here)."""
    rng = np.random.default_rng(5)
    run = linear_run(0.5, 0.2, 5, np.zeros(2))
    run.q = np.cumsum(np.vstack([np.zeros(2), rng.normal(size=(5, 2))]), axis=0)
    q_at = [run.q[0], 0.5 * (run.q[2] + run.q[3]), run.q[5]]  # t = 0, 0.5 (2.5 steps), 1.0
    expected = np.rad2deg(np.linalg.norm(np.diff(q_at, axis=0), axis=1))
    np.testing.assert_allclose(drift_per_period(run), expected, rtol=1e-12)


def test_a_real_run_with_a_period_off_the_step_grid_reports_the_exact_drift():
    """Case A with dt = 3 ms (T = 666.67 steps): the drift equals the Euler path at t = 2 s."""
    arm, resolver, task = case_a()
    run = simulate(arm, resolver, START, task.tracking, 4.002, 0.003)
    j = 666  # t_666 = 1.998 s, so t = 2 s lies 2/3 of a step further
    at_two = run.q[j] + (2.0 - run.t[j]) / 0.003 * (run.q[j + 1] - run.q[j])
    drift = compute_metrics(run)["drift_deg"]
    assert len(drift) == 2
    assert drift[0] == pytest.approx(np.rad2deg(np.linalg.norm(at_two - run.q[0])), rel=1e-12)


# ----------------------------------------------------------------------------------------------
# Memory: estimated before allocating, refused past a limit with the numbers
# ----------------------------------------------------------------------------------------------


def test_the_memory_estimate_covers_the_measured_peak_of_a_run():
    arm, resolver, task = case_a()
    simulate(arm, resolver, START, task.tracking, 0.01, 1e-3)  # imports, caches: not counted
    tracemalloc.start()
    try:
        simulate(arm, resolver, START, task.tracking, 5.0, 1e-3)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = run_memory_bytes(5000, arm.nq)
    assert peak <= estimate <= 2.0 * peak, (peak, estimate)


def test_a_run_past_the_memory_limit_is_refused_before_allocating():
    arm, resolver, task = case_a()
    tracemalloc.start()
    try:
        with pytest.raises(ModelInputError) as info:
            simulate(arm, resolver, START, task.tracking, 50_000.0, 1e-3)  # 5e7 steps, ~25 GiB
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    message = str(info.value)
    needed = run_memory_bytes(50_000_000, 3)
    assert f"({needed} bytes)" in message and f"{needed / 2**30:.3g} GiB" in message
    assert "max_memory_bytes = 2147483648" in message
    assert peak < 1e6
    with pytest.raises(ModelInputError, match="max_memory_bytes = 1000 "):
        simulate(arm, resolver, START, task.tracking, 1.0, 1e-3, max_memory_bytes=1000)
    run = simulate(arm, resolver, START, task.tracking, 1.0, 1e-3,
                   max_memory_bytes=run_memory_bytes(1000, 3))
    assert run.q.shape == (1001, 3)


# ----------------------------------------------------------------------------------------------
# Progress bar: on stderr when asked, or automatic for a long run on a terminal
# ----------------------------------------------------------------------------------------------


def test_progress_true_shows_a_bar_on_stderr_and_changes_nothing(capsys, monkeypatch):
    monkeypatch.setattr(simulation, "PROGRESS_REFRESH_S", 0.0)  # draw every update
    arm, resolver, task = case_a()
    quiet = simulate(arm, resolver, START, task.tracking, 1.0, 1e-3)
    assert capsys.readouterr().err == ""
    shown = simulate(arm, resolver, START, task.tracking, 1.0, 1e-3, progress=True)
    err = capsys.readouterr().err
    assert "1000/1000" in err and "step" in err
    np.testing.assert_array_equal(shown.q, quiet.q)


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(("after_s", "shown"), [(0.0, True), (1e9, False)])
def test_the_automatic_bar_appears_on_a_terminal_when_the_run_is_predicted_long(
    monkeypatch, after_s, shown
):
    terminal = Terminal()
    monkeypatch.setattr(simulation.sys, "stderr", terminal)
    monkeypatch.setattr(simulation, "PROGRESS_AFTER_S", after_s)
    monkeypatch.setattr(simulation, "PROGRESS_REFRESH_S", 0.0)
    arm, resolver, task = case_a()
    simulate(arm, resolver, START, task.tracking, 1.0, 1e-3)
    assert ("1000/1000" in terminal.getvalue()) is shown
    assert simulate(arm, resolver, START, task.tracking, 1.0, 1e-3, progress=False) is not None
    assert ("1000/1000" in terminal.getvalue()) is shown


# ----------------------------------------------------------------------------------------------
# The joint-motion guard
# ----------------------------------------------------------------------------------------------

OUT_OF_REACH = ClosedCurve(2.0, [1.5, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


def test_the_undamped_projected_gradient_stops_instead_of_leaping_to_an_unreachable_target():
    """The curve lies 0.3 to 0.5 m beyond the arm's 1.2 m reach."""
    arm, resolver, task = case_a(OUT_OF_REACH)
    with pytest.raises(NonFiniteError) as info:
        simulate(arm, resolver, START, task.tracking, 1.0, 1e-3)
    message = str(info.value)
    assert "joint-motion guard" in message and "set damping > 0" in message
    assert f"above max_joint_step = {MAX_JOINT_STEP:g};" in message
    joint = int(message.split("joint q")[1][0]) - 1
    k = info.value.step
    assert k is not None and message.startswith(f"step {k}, t={k * 1e-3:g} s: ")
    # Without the guard the same run leaps (measured: 1323 deg in one step) and ends normally.
    run = simulate(arm, resolver, START, task.tracking, 1.0, 1e-3, max_joint_step=np.inf)
    steps = np.abs(np.diff(run.q, axis=0))
    assert steps.max() > np.deg2rad(1000.0)
    assert steps[k, joint] > MAX_JOINT_STEP
    assert np.all(steps[:k] <= MAX_JOINT_STEP)


def test_damping_keeps_the_unreachable_run_under_the_guard():
    arm, resolver, task = case_a(OUT_OF_REACH, damping=0.1)
    run = simulate(arm, resolver, START, task.tracking, 1.0, 1e-3)
    assert np.abs(np.diff(run.q, axis=0)).max() < np.deg2rad(15.0)  # measured 14.1 deg


def test_a_tighter_guard_trips_on_a_step_just_above_it():
    """Case A's free motion moves at most 0.153 deg per step: a guard of 0.15 deg trips."""
    arm, resolver, task = case_a()
    assert np.rad2deg(np.abs(np.diff(simulate(arm, resolver, START, task.tracking, 4.0, 1e-3).q,
                                     axis=0)).max()) == pytest.approx(0.153, abs=1e-3)
    with pytest.raises(NonFiniteError, match=r"max_joint_step = 0\.00261799;"):
        simulate(arm, resolver, START, task.tracking, 4.0, 1e-3, max_joint_step=np.deg2rad(0.15))
    simulate(arm, resolver, START, task.tracking, 4.0, 1e-3, max_joint_step=np.deg2rad(0.154))


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_the_guard_threshold_must_be_positive(value):
    arm, resolver, task = case_a()
    with pytest.raises(ModelInputError, match=r"max_joint_step must be > 0"):
        simulate(arm, resolver, START, task.tracking, 1.0, 1e-3, max_joint_step=value)
