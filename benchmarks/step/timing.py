"""Timing: paused GC, stopwatches and shims for breakdowns, and the interleaved timing loop."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Protocol

import numpy as np

Array = np.ndarray


@contextmanager
def gc_paused() -> Iterator[None]:
    """Collect once, then keep the garbage collector off for a timed loop."""
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


class Stopwatch:
    """Accumulates the time (ns) and number of calls of the functions it wraps."""

    def __init__(self) -> None:
        self.ns = 0
        self.calls = 0

    def wrap(self, function: Callable[..., Any]) -> Callable[..., Any]:
        """Return `function` with its wall time added to this stopwatch on every call."""
        clock = time.perf_counter_ns

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                self.ns += clock() - start
                self.calls += 1

        return timed

    def take(self) -> tuple[int, int]:
        """Return (ns, calls) since the last take and reset both."""
        ns, calls = self.ns, self.calls
        self.ns = self.calls = 0
        return ns, calls


@contextmanager
def shim(owner: Any, name: str, watch: Stopwatch) -> Iterator[None]:
    """Replace owner.name by a timed wrapper for the duration of the block."""
    original = getattr(owner, name)
    own = name in getattr(owner, "__dict__", {})
    setattr(owner, name, watch.wrap(original))
    try:
        yield
    finally:
        if own:
            setattr(owner, name, original)
        else:
            delattr(owner, name)


def median_p95(ns: Array) -> tuple[float, float]:
    """Return (median, p95) of per-step times in ns, in microseconds."""
    return float(np.median(ns)) / 1e3, float(np.percentile(ns, 95)) / 1e3


class Runner(Protocol):
    """One way of running the control step, holding its own state q."""

    label: str

    def step(self, k: int) -> None:
        """Run the full step k (timed)."""
        ...

    def after(self, k: int) -> None:
        """Bookkeeping after timed step k, outside the timed window."""
        ...

    def rewind(self) -> None:
        """Go back to the start q0 (t = 0); solver objects and warm starts stay alive."""
        ...


def time_interleaved(
    runners: Sequence[Runner], warmup: int, steps: int, block: int = 1
) -> list[Array]:
    """Return the per-step ns of each runner over the timed steps, steps run interleaved.

    The warm-up runs the first `warmup` steps of the trajectory untimed; then every runner
    rewinds to q0 and the timed run covers steps 0 .. steps - 1 from t = 0, the run that
    simulate() does (start transient included), with solver objects already set up.  The
    runners take turns every `block` steps (the order alternates between turns), so that
    clikqp, the floor and pink see the same machine conditions even when the load on the
    machine changes; a block of consecutive steps is what a control loop runs, with its data
    warm in the caches (block = 1 interleaves every single step).
    """
    clock = time.perf_counter_ns
    times = np.empty((len(runners), steps), dtype=np.int64)
    forward = list(enumerate(runners))
    backward = forward[::-1]
    with gc_paused():
        for k in range(warmup):
            for runner in runners:
                runner.step(k)
        for runner in runners:
            runner.rewind()
        for turn, first in enumerate(range(0, steps, block)):
            ks = range(first, min(first + block, steps))
            for i, runner in forward if turn % 2 == 0 else backward:
                for k in ks:
                    start = clock()
                    runner.step(k)
                    times[i, k] = clock() - start
                    runner.after(k)  # untimed, before the runner's next step
    return list(times)
