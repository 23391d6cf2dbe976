"""Run a sweep's runs on a local process pool, in process, or on a Dask cluster; stream chunks.

Every run is `job.run_task(spec, index)`: the same pure function everywhere, sent the spec
and the index only. Rows are written as chunk files every `chunk_runs` finished runs (and
whatever has finished when the sweep stops, an interrupt included): a crash loses at most
the runs of the chunk in flight. Runs whose every (method, solver) row is on disk are not
run again; a run with some rows on disk runs the missing ones only.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clikqp.app.sweep.job import Key, run_task
from clikqp.app.sweep.limits import check_run_count
from clikqp.app.sweep.spec import SweepSpec
from clikqp.app.sweep.store import MissingExtraError, RunStore
from clikqp.errors import UsageError

Task = tuple[int, frozenset[tuple[str, str]]]  # a run index and the rows it already has
Rows = list[dict[str, Any]]
CONNECT_TIMEOUT_S = 10.0  # how long --scheduler waits for its scheduler
# One BLAS/OpenMP thread per pool worker (unless the user set them): a run's matrices are
# tiny, and N workers each running N BLAS threads on N cores only contend for them (a
# 28,000-float dot product took 11 ms instead of microseconds on a loaded 2-core machine).
WORKER_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass
class SweepOutcome:
    """What one call of run_sweep did: runs planned, skipped (on disk), ran, and how long."""

    planned: int
    skipped: int
    ran: int
    rows: int
    chunks: int
    seconds: float
    workers: str


def available_cores() -> int:
    """Return the number of cores this process may run on (its CPU affinity where known)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def plan(spec: SweepSpec, runs: int, done: set[Key]) -> list[Task]:
    """Return the runs 0..runs-1 that miss a row on disk, each with the rows it has."""
    have: dict[int, set[tuple[str, str]]] = defaultdict(set)
    for run, method, solver in done:
        have[run].add((method, solver))
    wanted = {(method, solver) for method, _, solver in spec.jobs}
    return [(i, frozenset(have[i])) for i in range(runs) if not wanted <= have[i]]


def in_process(spec: SweepSpec, tasks: Sequence[Task]) -> Iterator[Rows]:
    """Yield each task's rows, run one after the other in this process."""
    for index, skip in tasks:
        yield run_task(spec, index, skip)


def process_pool(spec: SweepSpec, tasks: Sequence[Task], workers: int) -> Iterator[Rows]:
    """Yield each task's rows as it finishes on a pool of `workers` fresh processes."""
    for name in WORKER_THREADS:  # inherited by the fresh worker processes
        os.environ.setdefault(name, "1")
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        futures = [pool.submit(run_task, spec, index, skip) for index, skip in tasks]
        for future in as_completed(futures):
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _require_distributed() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise MissingExtraError(
            "clikqp sweep --scheduler needs dask's distributed, which is not installed: "
            "pip install 'clikqp[sweep]'"
        ) from exc


def scheduler_schemes() -> tuple[str, ...]:
    """Return the address schemes --scheduler accepts: Dask's communication backends but
    `inproc` (which only reaches a scheduler inside this very process)."""
    _require_distributed()
    from distributed.comm.registry import backends

    return tuple(sorted(name for name in backends if name != "inproc"))


def check_scheduler(address: str) -> str:
    """Return a Dask scheduler address `[scheme://]host:port` (tcp without a scheme) as
    given; raise UsageError naming --scheduler, the value and the accepted schemes unless
    it has a known scheme, a host and a port in 1..65535 (MissingExtraError without dask)."""
    schemes = scheduler_schemes()
    scheme, sep, rest = address.strip().partition("://")
    if not sep:
        scheme, rest = "tcp", address.strip()
    host, colon, port = rest.rpartition(":")
    problem = ""
    if scheme not in schemes:
        problem = f"unknown scheme {scheme!r}"
    elif not colon or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        problem = "expected host:port with a port in 1..65535"
    if problem:
        raise UsageError(
            f"--scheduler: {address!r} is not a Dask scheduler address: {problem}; expected "
            f"[scheme://]host:port, e.g. tcp://127.0.0.1:8786 (schemes: {', '.join(schemes)})"
        )
    return address


def dask_cluster(spec: SweepSpec, tasks: Sequence[Task], address: str) -> Iterator[Rows]:
    """Yield each task's rows as it finishes on the Dask cluster whose scheduler is at
    `address` (the spec is sent once to every worker)."""
    check_scheduler(address)
    from distributed import Client
    from distributed import as_completed as completed

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"--scheduler: cannot connect to {address}: {exc}") from exc
    try:
        shared = client.scatter(spec, broadcast=True)
        futures = [
            client.submit(run_task, shared, index, skip, pure=True,
                          key=f"clikqp-sweep-{spec.fingerprint[:16]}-{index}-{len(skip)}")
            for index, skip in tasks
        ]
        try:
            for future in completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


def executor(
    spec: SweepSpec, tasks: Sequence[Task], workers: int, scheduler: str | None
) -> tuple[Iterator[Rows], str]:
    """Return the iterator of the tasks' rows for the chosen executor, and its description."""
    if scheduler is not None:
        check_scheduler(scheduler)
        return dask_cluster(spec, tasks, scheduler), f"Dask scheduler {scheduler}"
    workers = min(workers, max(1, len(tasks)))  # a process per task at most
    if workers <= 1:
        return in_process(spec, tasks), "1 process (in process)"
    return process_pool(spec, tasks, workers), f"{workers} worker processes"


class StopAfterChunks(KeyboardInterrupt):
    """Raised by run_sweep(stop_after_chunks=k) after k chunks: a simulated interrupt."""


def run_sweep(
    spec: SweepSpec,
    out: Path,
    runs: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int], object] | None = None,
    stop_after_chunks: int | None = None,
    recompute_damaged: bool = False,
) -> SweepOutcome:
    """Run the sweep's missing runs into `out/runs.parquet` and return what was done.

    `workers` defaults to every core (1 runs in process); `scheduler` (a Dask address) takes
    precedence. `progress(1)` is called after each finished run. `recompute_damaged` moves
    damaged chunk files aside and runs their runs again (see :mod:`.store`); sizes past the
    limits of :mod:`.limits` raise SizeLimitError before anything runs.
    """
    runs = spec.runs if runs is None else runs
    check_run_count(spec, runs, flag=False, workers=workers)
    workers = available_cores() if workers is None else workers
    store = RunStore(out)
    store.open(spec.fingerprint, spec.path, resume or recompute_damaged, recompute_damaged)
    tasks = plan(spec, runs, store.keys())
    results, described = executor(spec, tasks, workers, scheduler)
    start = time.perf_counter()
    buffer: Rows = []
    pending = ran = rows = chunks = 0

    def flush() -> None:
        nonlocal buffer, pending, rows, chunks
        store.write_chunk(buffer)
        rows, chunks = rows + len(buffer), chunks + 1
        buffer, pending = [], 0

    try:
        for found in results:
            buffer += found
            pending, ran = pending + 1, ran + 1
            if progress is not None:
                progress(1)
            if pending >= spec.chunk_runs:
                flush()
                if stop_after_chunks is not None and chunks >= stop_after_chunks:
                    raise StopAfterChunks()
    finally:
        close = getattr(results, "close", None)
        if buffer:  # whatever finished is kept, also on an interrupt
            flush()
        if close is not None:
            close()
    return SweepOutcome(runs, runs - len(tasks), ran, rows, chunks,
                        time.perf_counter() - start, described)
