"""How big a sweep may be: estimates of its memory and work, checked before anything runs.

A sweep asked for more than the machine can hold or do in reasonable time is refused up
front with a :class:`~clikqp.errors.SizeLimitError` naming the field or flag, the value,
the estimate and the limit, instead of running out of memory or hanging hours later:

* `runs` (or `--runs`): the summary holds every row in memory, about ROW_BYTES each
  (measured: 4.9 kB per row as Python dicts at its peak, plus the columns and the Arrow
  table), so runs x jobs x ROW_BYTES must fit in half of the physical memory;
* `--workers`: each local worker process holds about WORKER_BYTES (measured: 185 MB for a
  planar arm, 195 MB for the Panda), within the same half;
* `[summary] bootstrap`: every median's interval resamples each group's rows `bootstrap`
  times; bootstrap x rows x the medians' count values are drawn (about 80 ns each,
  measured), at most MAX_RESAMPLED_VALUES;
* `[curve] samples` and `max_redraws`: each draw checks `samples` IK targets, each redraw
  again: at most MAX_SAMPLES samples and MAX_IK_TARGETS targets per run;
* `[simulation] periods` (with the longest drawn `period` and `dt`): the longest run's
  stored samples must stay within `simulate`'s memory limit, as a scenario's do.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from clikqp.errors import SizeLimitError

if TYPE_CHECKING:
    from clikqp.app.sweep.spec import SweepSpec

ROW_BYTES = 8 * 1024  # memory per row while the summary is made (measured ~5 kB, see above)
WORKER_BYTES = 200 * 1024**2  # memory per local worker process (measured 185-195 MB)
FALLBACK_MEMORY_BYTES = 8 * 1024**3  # the physical memory assumed where it cannot be read
MAX_RESAMPLED_VALUES = 10**10  # bootstrap values drawn in all: about 15 min at 80 ns each
RESAMPLE_NS = 80.0  # measured time per resampled value (numpy's integers + median)
MAX_SAMPLES = 100_000  # curve samples per draw (the default is 64)
SAMPLE_BYTES = 80  # floats held per curve sample: its phase, target and products (10)
MAX_IK_TARGETS = 10_000_000  # samples x max_redraws: the IK targets one run may check


def memory_limit_bytes() -> int:
    """Return the memory (bytes) a sweep may plan to use: half of the physical memory."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = FALLBACK_MEMORY_BYTES
    return int(total) // 2 if total > 0 else FALLBACK_MEMORY_BYTES // 2


def _bytes(count: float) -> str:
    for power, unit in zip(range(5, 0, -1), ("PiB", "TiB", "GiB", "MiB", "KiB"), strict=True):
        size = 1024**power
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{count:.0f} bytes"


def check_curve(field: str, samples: int, redraws: int) -> None:
    """Raise SizeLimitError if `samples` (per draw) or samples x `redraws` (per run) IK
    targets exceed MAX_SAMPLES or MAX_IK_TARGETS; `field` is the file and field prefix."""
    if samples > MAX_SAMPLES:
        raise SizeLimitError(
            f"{field}samples'", samples,
            f"{samples} IK targets per draw, {_bytes(samples * SAMPLE_BYTES)} of curve samples "
            "and at least as many IK solves", f"{MAX_SAMPLES} samples",
            "a reachability check needs a few dozen (default 64)")
    if samples * redraws > MAX_IK_TARGETS:
        raise SizeLimitError(
            f"{field}max_redraws'", redraws,
            f"up to {redraws} draws of {samples} samples: {samples * redraws:.3g} IK targets "
            "per run", f"{MAX_IK_TARGETS:.0e} targets per run", "draw fewer times")


def check_run_count(spec: SweepSpec, runs: int, flag: bool, workers: int | None = None) -> None:
    """Raise SizeLimitError if `runs` runs (from `--runs` if `flag`, else the spec's field),
    their bootstrap or `workers` local processes exceed the limits of the module."""
    jobs = max(1, len(spec.jobs))
    rows = runs * jobs
    limit = memory_limit_bytes()
    where = "--runs" if flag else f"{spec.path}: field 'runs'"
    needed = rows * ROW_BYTES
    if needed > limit:
        raise SizeLimitError(
            where, runs, f"{runs} runs x {jobs} jobs = {rows} rows of about "
            f"{_bytes(ROW_BYTES)} each in the summary: {_bytes(needed)}",
            f"{_bytes(limit)} (half of this machine's memory)",
            f"at most {limit // (jobs * ROW_BYTES)} runs fit")
    if workers is not None and workers * WORKER_BYTES > limit:
        raise SizeLimitError(
            "--workers", workers, f"{workers} processes of about {_bytes(WORKER_BYTES)} each: "
            f"{_bytes(workers * WORKER_BYTES)}", f"{_bytes(limit)} (half of this machine's "
            f"memory)", f"at most {limit // WORKER_BYTES} workers fit; the cores here: "
            f"{os.cpu_count()}")
    from clikqp.app.sweep.summary import MEDIANS

    bootstrap = spec.summary.bootstrap
    drawn = bootstrap * rows * len(MEDIANS)
    if drawn > MAX_RESAMPLED_VALUES:
        minutes = drawn * RESAMPLE_NS * 1e-9 / 60.0
        raise SizeLimitError(
            f"{spec.path}: field 'summary.bootstrap'", bootstrap,
            f"{bootstrap} resamples of {rows} rows for {len(MEDIANS)} medians draw "
            f"{drawn:.3g} values, about {minutes:.3g} min", f"{MAX_RESAMPLED_VALUES:.0e} values",
            f"at most {MAX_RESAMPLED_VALUES // (rows * len(MEDIANS))} resamples for {runs} runs")


def check_steps(spec: SweepSpec, joints: int) -> None:
    """Raise SizeLimitError if the longest run (the longest drawn period, `periods` of it)
    of a `joints`-joint arm would store more than `simulate` accepts."""
    from clikqp.simulation import MAX_MEMORY_BYTES, MAX_STEPS, run_memory_bytes

    steps = round(spec.periods * spec.period.high / spec.dt)
    needed = run_memory_bytes(steps, joints)
    if steps > MAX_STEPS or needed > MAX_MEMORY_BYTES:
        raise SizeLimitError(
            f"{spec.path}: field 'simulation.periods'", spec.periods,
            f"{spec.periods} periods of up to {spec.period.high:g} s at dt = {spec.dt:g} s: "
            f"{steps:.3g} steps of {joints} joints, {_bytes(needed)} per run",
            f"{MAX_STEPS:.0e} steps and {_bytes(MAX_MEMORY_BYTES)} per run",
            "fewer or shorter periods, or a larger dt")
