"""Batches of runs behind `clikqp run` and `clikqp bench`: every scenario x method x solver.

Every job is built before any runs; a job that fails while running is recorded with its error
and the others go on; each record can be written to disk as soon as it exists.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable, Sequence
from contextlib import suppress
from pathlib import Path
from typing import Any

from clikqp.app.methods import BuiltJob, build_job, run_method
from clikqp.app.plots import plot_metric_bars, plot_solver_times
from clikqp.app.report import ResultsFile
from clikqp.app.scenario import MethodSpec, Scenario
from clikqp.errors import ClikqpError, StepError
from clikqp.simulation import (
    MAX_MEMORY_BYTES,
    RunResult,
    check_memory,
    check_period,
    step_count,
)

Job = tuple[Scenario, MethodSpec, str]


def validate_jobs(jobs: Sequence[Job]) -> list[BuiltJob]:
    """Check every job before any runs: build it once (raise ScenarioError naming the file,
    the field and, for the resolver, the method row and the solver), then make simulate's
    own checks of the run (whole steps, period, memory), which raise the ModelInputError the
    run itself would.

    Returns:
        The built jobs, in order, for `run_jobs` to run (each is built only here).
    """
    built = []
    for scenario, spec, solver in jobs:
        built.append(build_job(scenario, spec, solver))
        steps = step_count(scenario.duration, scenario.dt)
        check_period(scenario.trajectory.period, scenario.dt)
        check_memory(steps, scenario.model.nq, MAX_MEMORY_BYTES)
    return built


def job_names(job: Job) -> dict[str, Any]:
    """Return the naming keys of a job's record: scenario, method, resolver, solver."""
    scenario, spec, solver = job
    return {"scenario": scenario.name, "method": spec.name, "resolver": spec.resolver,
            "solver": solver}


def failure_record(job: Job, exc: Exception) -> dict[str, Any]:
    """Return the record of a job that raised `exc`: its names, status "failed" and the error."""
    where = (exc.step, exc.time) if isinstance(exc, StepError) else (None, None)
    error = {
        "type": type(exc).__name__,
        "exit_code": exc.exit_code if isinstance(exc, ClikqpError) else None,
        "message": str(exc),
        "step": where[0],
        "time": where[1],
    }
    return {**job_names(job), "status": "failed", "error": error}


def run_jobs(
    jobs: Sequence[Job],
    results: ResultsFile | None = None,
    progress: Callable[[int], object] | None = None,
    keep: Callable[[Job, RunResult], object] | None = None,
    built: Sequence[BuiltJob] | None = None,
) -> list[dict]:
    """Run the jobs in order and return one record each; a job that raises is recorded with
    its error (status "failed") and the next one runs. Each record goes to `results` at once,
    each successful run to `keep`. `built` (from validate_jobs) gives each job's objects,
    else each is built as it runs."""
    records = []
    prepared: Sequence[BuiltJob | None] = [None] * len(jobs) if built is None else built
    if len(prepared) != len(jobs):
        raise ValueError(f"{len(prepared)} built jobs for {len(jobs)} jobs")
    for job, ready in zip(jobs, prepared, strict=True):
        scenario, spec, solver = job
        try:
            run, metrics = run_method(scenario, spec, solver, job=ready)
        except Exception as exc:  # recorded, not raised: the other jobs' results must survive
            if os.environ.get("CLIKQP_TRACEBACK"):
                traceback.print_exc()
            record = failure_record(job, exc)
        else:
            record = {"scenario": scenario.name, **metrics, "status": "ok", "error": None}
            if keep is not None:
                keep(job, run)
        records.append(record)
        if results is not None:
            results.add(record)
        if progress is not None:
            with suppress(OSError):  # a progress bar on a full or closed stderr stops nothing
                progress(1)
    return records


def run_bench(jobs: Sequence[Job], progress: Callable[[int], object] | None = None) -> list[dict]:
    """Return one record per (scenario, method, solver) job, in order (failures recorded)."""
    return run_jobs(jobs, progress=progress)


def bench_figures(records: Sequence[dict], out: Path, fmt: str) -> list[Path]:
    """Write the comparison figures of the successful records; return their paths."""
    done = [r for r in records if r.get("status", "ok") == "ok"]
    if not done:
        return []
    # Methods compared with one solver each (the first listed): solvers get their own map.
    first: dict[tuple[str, str], dict] = {}
    for r in done:
        first.setdefault((r["scenario"], r["method"]), r)
    written = [plot_metric_bars(
        list(first.values()),
        [("max_error_m", "max tracking error (m)"),
         ("min_margin", "smallest margin to a limit (range fraction)"),
         ("path_length_deg", "joint path length (deg)"),
         ("step_time_median_us", "median step time (us)")],
        "clikqp bench: methods and solvers compared",
        out / f"comparison.{fmt}",
    )]
    if any(r["solver"] != "numpy" for r in done):
        written.append(plot_solver_times(done, out / f"solver_times.{fmt}"))
    return written
