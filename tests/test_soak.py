"""Soak: every method of the paper's two scenario files tracks its closed curve for 100 periods.

Each run is the shipped scenario with two changes: the duration is 100 periods (200 s for the
planar arm, 400 s for the spatial arm) and the step is dt = 1e-2 s instead of 1e-3 s, to keep
the file within about a minute (20 000 and 40 000 steps per method). With the files' task gain
K = 100 1/s that gives K dt = 1: the Euler-integrated CLIK error dynamics e+ = (1 - K dt) e are
still stable (|1 - K dt| < 2 is the limit), and the tracking lag stays below a millimetre.
The acceleration-level rows run at dt = 5e-3 s (ACCELERATION_DT: 40 000 and 80 000 steps).

What is asserted, per method, and why it holds over a long run:

- every sample of q and of the task error is finite (no NaN creeps in, whatever the method);
- methods with hard position bounds never leave the joint ranges, and methods with hard
  velocity bounds never exceed them (to solver tolerance); the paper's objectives (OM A,
  OM B) keep the projected gradient inside the ranges too, for 100 periods, not just two;
- methods with an objective (OM A, OM B, posture) or with hard bounds converge to a periodic
  joint orbit: the objective is strictly convex and is descended in the null space at rate
  k0 (or the bounds pin the joints that would drift), so q(kT) - q((k-1)T) contracts
  geometrically. After SETTLE_PERIODS periods the drift per period is at round-off (measured
  <= 4e-8 deg, most <= 1e-10 deg); DRIFT_BOUND_DEG = 1e-6 deg leaves a margin of 25 and is
  still eight orders of magnitude below the first period's drift (5 to 136 deg);
- those methods also keep tracking: the task error after the first period stays below
  TRACKING_BOUND_M = 2 mm (measured <= 0.54 mm; the first period includes the transient of
  the self-motion). "QP free + bounds" is the exception: its bounds stop the joints that free
  motion would need, so it cannot follow the whole curve (measured up to 0.34 m).
- free motion (the pseudoinverse alone, no objective, no bounds) is not cyclic: on the planar
  arm its drift per period never settles (measured 28 to 230 deg per period up to the 100th),
  which is asserted as the paper's claim; on the spatial arm it decays slowly (about 1e-4 deg
  at the 100th period) without the joints staying in range, and only finiteness is asserted.

The runs go to a pool of two worker processes (the machine's two cores), longest first, and
each test reads its own result; a selected subset (`-k`) runs only the selected methods.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import MethodSpec, Scenario, load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"
FILES = ("paper_planar3.toml", "paper_spatial4.toml")
PERIODS = 100
DT = 1e-2  # s
# The acceleration-level rows soak at 5 ms: at 10 ms their K_D dt = K_N dt = 2 puts the
# discrete error dynamics on the unit circle (a pole at -1) and K_N dt > 1 is refused; at 5 ms
# K dt = 0.5 (poles 0.70 and 0.18) and K_N dt = 1.
ACCELERATION_DT = 5e-3  # s
SETTLE_PERIODS = 10
DRIFT_BOUND_DEG = 1e-6
TRACKING_BOUND_M = 2e-3
BOUND_TOLERANCE = 1e-9  # rad (positions) and rad/s (velocities)


def soak_scenario(file_name: str, dt: float = DT) -> Scenario:
    """Return the shipped scenario, made to run PERIODS periods with step dt."""
    scenario = load_scenario(TASKS / file_name)
    period = scenario.trajectory.period
    assert period is not None and round(period / dt) * dt == pytest.approx(period)
    scenario = replace(scenario, dt=dt, duration=PERIODS * period)
    return scenario


@dataclass
class Soak:
    """What one long run leaves behind for the assertions (small enough to pickle)."""

    spec: MethodSpec
    period: float  # s
    finite: bool
    q_periods: np.ndarray  # (PERIODS + 1, n) rad, q at t = kT
    q_min: np.ndarray  # (n,) rad
    q_max: np.ndarray  # (n,) rad
    lower: np.ndarray  # (n,) rad
    upper: np.ndarray  # (n,) rad
    velocity_excess: float  # rad/s, max over steps and joints of |qdot| - bound (if bounded)
    error_after_first_period: float  # m
    steps: int
    dt: float  # s

    @property
    def drift_deg(self) -> np.ndarray:
        """Return ||q(kT) - q((k-1)T)|| in degrees, k = 1..PERIODS."""
        return np.rad2deg(np.linalg.norm(np.diff(self.q_periods, axis=0), axis=1))


def soak(file_name: str, method: str) -> Soak:
    """Run one method of one file for PERIODS periods (in a worker process)."""
    scenario = soak_scenario(file_name)
    spec = next(m for m in scenario.methods if m.name == method)
    if spec.resolution == "acceleration":
        scenario = replace(scenario, dt=ACCELERATION_DT)
    dt = scenario.dt
    run, _ = run_method(scenario, spec, method_solvers(scenario, spec)[0])
    per_period = round(scenario.trajectory.period / dt)
    qdot = np.diff(run.q, axis=0) / dt
    bound = spec.velocity_limit_scale * scenario.model.velocity_limit
    excess = float(np.max(np.abs(qdot) - bound)) if "velocity" in spec.limits else -np.inf
    return Soak(
        spec=spec,
        period=float(scenario.trajectory.period),
        finite=bool(np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.position_error))),
        q_periods=run.q[::per_period].copy(),
        q_min=run.q.min(axis=0),
        q_max=run.q.max(axis=0),
        lower=run.lower,
        upper=run.upper,
        velocity_excess=excess,
        error_after_first_period=float(np.max(run.position_error[per_period:])),
        steps=run.step_time.size,
        dt=dt,
    )


CASES = [(f, m.name) for f in FILES for m in load_scenario(TASKS / f).methods]
CASE_IDS = [f"{f.removesuffix('.toml')}-{m}" for f, m in CASES]



@pytest.fixture(scope="module")
def soaks(request: pytest.FixtureRequest) -> Iterator[dict[tuple[str, str], Future[Soak]]]:
    """Start the selected soak runs in two worker processes; map case -> its future."""
    selected = [
        item.callspec.params["case"] for item in request.session.items
        if item.module is request.module and hasattr(item, "callspec")
        and "case" in item.callspec.params
    ]
    cases = list(dict.fromkeys(selected)) or CASES
    # Longest first: the spatial arm has twice the steps, and QPs cost more than numpy.
    cases.sort(key=lambda c: (c[0] != FILES[1], load_cost(c[1])))
    workers = max(1, min(2, os.cpu_count() or 1, len(cases)))
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    futures = {case: pool.submit(soak, *case) for case in cases}
    yield futures
    pool.shutdown(wait=True, cancel_futures=True)


def load_cost(method: str) -> int:
    return 0 if method.startswith(("HQP", "acc ")) else 1 if "QP" in method else 2


def has_objective(spec: MethodSpec) -> bool:
    return bool(spec.objectives) or spec.posture_gain > 0.0


def keeps_joint_ranges(spec: MethodSpec) -> bool:
    """Return True for a joint-limit objective (OM A, OM B) or the posture: strictly convex.

    Manipulability alone is not one: it may take a joint past its limit (case B: q2 by 31 deg)
    and need not settle on a periodic orbit.
    """
    return any(o.kind in ("om_a", "om_b") for o in spec.objectives) or spec.posture_gain > 0.0


# Kept in the file to show the singular crossing (4.4 mm near t = 4 s) that adding
# manipulability removes (the row "manipulability + OM B p=2").
SINGULAR_CROSSING = {("paper_spatial4.toml", "OM B p=2")}


# Rows kept in the files for the comparison they show (docs/constrained_methods.md), whose
# long runs at dt = 1e-2 s measurably break one of the rules above: strict xfails.
KNOWN_FAILURES = {
    ("paper_planar3.toml", "SNS free + bounds"):
        "task-only SNS settles slowly: drift 5.5e-5 deg at period 10, round-off from period 30",
    ("paper_spatial4.toml", "SNS free + bounds"):
        "task-only SNS, held at scale 0 in a corner, ends on an orbit drifting 0.05 deg/period",
    ("paper_planar3.toml", "WLN"):
        "WLN leaves case A's joint range; at dt = 1e-2 s a 206 deg step trips the guard at 4.55 s",
}
SOAK_PARAMS = [
    pytest.param(case, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[case]))
    if case in KNOWN_FAILURES else case for case in CASES
]


@pytest.mark.slow
@pytest.mark.parametrize("case", SOAK_PARAMS, ids=CASE_IDS)
def test_a_hundred_periods_stay_finite_within_bounds_and_settle(case, soaks):
    result = soaks[case].result()
    spec = result.spec
    assert result.steps == round(PERIODS * result.period / result.dt)
    assert result.finite, "NaN or inf in q or in the task error"

    if "position" in spec.limits or keeps_joint_ranges(spec):
        below = np.max(result.lower - result.q_min)
        above = np.max(result.q_max - result.upper)
        assert max(below, above) <= BOUND_TOLERANCE, np.rad2deg([below, above])
    if "velocity" in spec.limits:
        assert result.velocity_excess <= BOUND_TOLERANCE, result.velocity_excess

    drift = result.drift_deg
    assert drift.shape == (PERIODS,)
    if keeps_joint_ranges(spec) or spec.limits:
        settled = drift[SETTLE_PERIODS:]
        assert np.max(settled) < DRIFT_BOUND_DEG, (np.argmax(settled) + SETTLE_PERIODS, settled)
    if keeps_joint_ranges(spec) and case not in SINGULAR_CROSSING:
        assert result.error_after_first_period < TRACKING_BOUND_M
    if not has_objective(spec) and not spec.limits and case[0] == "paper_planar3.toml":
        # The paper: free motion does not repeat. Over 100 periods it never starts to.
        assert np.min(drift[-10:]) > 1.0, drift[-10:]



# ----------------------------------------------------------------------------------------------
# Case A for many periods at the paper's dt = 1 ms, in one process: memory stays flat
# ----------------------------------------------------------------------------------------------

# CLIKQP_SOAK_PERIODS=1000 runs the 1000 periods (2000 s, 2e6 steps, about a minute);
# CI runs 50 (100 000 steps, a few seconds).
LONG_PERIODS = int(os.environ.get("CLIKQP_SOAK_PERIODS", "50"))
CHUNK_PERIODS = 5  # periods per simulate call: 10 000 steps, 5.4 MB of arrays
WARM_UP_CHUNKS = 2  # the allocator's and the solver's own caches settle within these
# Measured: 0.02 MiB of growth over 1000 periods (RSS 164.3 MiB at the start and the end).
# A leak of 10 bytes per step adds 0.1 MiB per chunk: past this bound within CI's 10 chunks
# (keeping each chunk's q alive through a view did: 0.23 MiB per chunk).
RSS_GROWTH_BOUND = 2**20  # bytes


def resident_bytes() -> int:
    """Return this process's resident set size (bytes) from /proc/self/statm."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs Linux /proc")
def test_case_a_for_many_periods_keeps_memory_flat_and_the_orbit_closed():
    """The weighted QP with OM A and hard bounds (daqp, one solver object kept alive across
    steps) on case A, LONG_PERIODS periods at dt = 1 ms, run as simulate calls of
    CHUNK_PERIODS periods each continuing from the last q: the curve has period T = 2 s, so a
    chunk that starts at t = 0 sees the same targets as the continuous run at t = kT. After
    each chunk the resident memory is read; past the warm-up it may not grow."""
    scenario = load_scenario(TASKS / "paper_planar3.toml")
    spec = next(m for m in scenario.methods if m.name == "WQP OM A + bounds")
    period = scenario.trajectory.period
    assert period is not None and scenario.dt == 1e-3
    scenario = replace(scenario, duration=CHUNK_PERIODS * period)
    chunks = max(LONG_PERIODS // CHUNK_PERIODS, WARM_UP_CHUNKS + 2)
    q_periods, rss = [scenario.q0[None].copy()], []
    lower, upper = scenario.model.lower, scenario.model.upper
    for _ in range(chunks):
        run, _ = run_method(scenario, spec, method_solvers(scenario, spec)[0])
        assert np.all(np.isfinite(run.q))
        assert np.all(run.q >= lower - BOUND_TOLERANCE) and np.all(run.q <= upper + BOUND_TOLERANCE)
        per = round(period / scenario.dt)
        q_periods.append(run.q[per::per].copy())  # a view would keep the chunk's q alive
        scenario = replace(scenario, q0=run.q[-1].copy())
        del run
        rss.append(resident_bytes())
    drift = np.rad2deg(np.linalg.norm(np.diff(np.vstack(q_periods), axis=0), axis=1))
    assert drift.shape == (chunks * CHUNK_PERIODS,)
    # The paper's method with OM A repeats from the second period on (README: 0.004 deg).
    assert np.max(drift[SETTLE_PERIODS:]) < DRIFT_BOUND_DEG, drift[SETTLE_PERIODS:].max()
    settled = np.array(rss[WARM_UP_CHUNKS - 1:])
    growth = int(settled.max() - settled[0])
    print(f"\nsoak: {chunks * CHUNK_PERIODS} periods, RSS start {rss[0] / 2**20:.1f} MiB, "
          f"after warm-up {settled[0] / 2**20:.1f} MiB, end {rss[-1] / 2**20:.1f} MiB, "
          f"max growth {growth / 2**20:.2f} MiB")
    assert growth < RSS_GROWTH_BOUND, [round(r / 2**20, 1) for r in rss]
