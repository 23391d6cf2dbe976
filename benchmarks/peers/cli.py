"""Options, the interleaved timing of every contender, and the table.

Every contender runs the same steps on the same sampled targets. First one untimed run each
(its joint path gives the tracking error, and it warms everything up), then `--repeats`
timed runs from q0: in each, the contenders take turns every `--block` steps (the order
reversed every other turn), placo's turns run in its subprocess between the others' turns.
A contender's time is the median over its blocks of (block time / steps), its figure the
median of the repeats.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from benchmarks.peers.placo_runner import PlacoProcess, default_placo_python, placo_missing
from benchmarks.peers.problem import PeerProblem, geometry_free_urdf, load_problem
from benchmarks.peers.runners import (
    CompiledRunner,
    FastPathRunner,
    MinkPeer,
    PinkPeer,
    PublicRunner,
    mink_version,
)
from benchmarks.step.pink_runner import pink_version
from benchmarks.step.report import machine_lines
from benchmarks.step.timing import gc_paused
from clikqp import kernels

CONTENDERS = ("compiled", "compiled_feed", "public", "public_daqp", "fast", "pink", "mink",
              "placo")
#: The contender the public step is compared with: clikqp's fastest documented path.
FASTEST = "clikqp FrozenStack (feed)"


def parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description="clikqp's steps against pink, mink and placo "
                                     "on the Panda problem (interleaved, same run).")
    parser.add_argument("--steps", type=int, default=2000, help="steps per run (dt = 1 ms)")
    parser.add_argument("--block", type=int, default=100, help="steps per turn")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs (median taken)")
    parser.add_argument("--contenders", nargs="+", choices=CONTENDERS, default=list(CONTENDERS))
    parser.add_argument("--placo-python", type=Path, default=None,
                        help="placo's interpreter (default: $PLACO_PYTHON, else "
                        "placo-venv/bin/python beside the repository)")
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.block < 1 or args.repeats < 1:
        parser.error("--steps, --block and --repeats must be positive")
    return args


def build(names: list[str], problem: PeerProblem, folder: Path, placo_python: Path
          ) -> tuple[list[Any], dict[str, str]]:
    """Return the contenders that can run, and why each of the others cannot."""
    urdf = geometry_free_urdf(folder)
    runners: list[Any] = []
    skipped: dict[str, str] = {}
    for name in names:
        if name in ("compiled", "compiled_feed") and not kernels.COMPILED:
            skipped[name] = kernels.describe()
        elif name == "compiled":
            runners.append(CompiledRunner(problem, feed=False))
        elif name == "compiled_feed":
            runners.append(CompiledRunner(problem, feed=True))
        elif name == "public":
            runners.append(PublicRunner(problem))
        elif name == "public_daqp":
            runners.append(PublicRunner(problem, solver="daqp"))
        elif name == "fast":
            runners.append(FastPathRunner(problem))
        elif name == "pink" and pink_version() is None:
            skipped[name] = "pink is not installed (pip install pin-pink)"
        elif name == "pink":
            runners.append(PinkPeer(problem))
        elif name == "mink" and mink_version() is None:
            skipped[name] = "mink or mujoco is not installed (pip install mink mujoco)"
        elif name == "mink":
            runners.append(MinkPeer(problem, urdf))
        elif name == "placo":
            reason = placo_missing(placo_python)
            try:
                if reason is None:
                    runners.append(PlacoProcess(problem, urdf, placo_python, folder))
            except RuntimeError as exc:
                reason = str(exc)
            if reason:
                skipped[name] = reason
    return runners, skipped


def time_interleaved(runners: list[Any], steps: int, block: int, repeats: int
                     ) -> dict[str, list[float]]:
    """Return each contender's median per-step time (us) of each repeat."""
    figures: dict[str, list[float]] = {runner.label: [] for runner in runners}
    for _ in range(repeats):
        for runner in runners:
            runner.rewind()
        per_step: dict[str, list[float]] = {runner.label: [] for runner in runners}
        with gc_paused():
            for turn, start in enumerate(range(0, steps, block)):
                count = min(block, steps - start)
                for runner in (runners if turn % 2 == 0 else runners[::-1]):
                    per_step[runner.label].append(runner.run_block(start, count) / count / 1e3)
        for label, values in per_step.items():
            figures[label].append(statistics.median(values))
    return figures


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the table (and write --json); return the exit code."""
    args = parse(argv)
    problem = load_problem(args.steps)
    placo_python = args.placo_python or default_placo_python()
    with tempfile.TemporaryDirectory(prefix="clikqp-peers-") as folder:
        runners, skipped = build(args.contenders, problem, Path(folder), placo_python)
        try:
            errors = {runner.label: problem.tracking_errors(runner.track(args.steps))
                      for runner in runners}
            began = datetime.now(timezone.utc)
            clock = time.perf_counter()
            figures = time_interleaved(runners, args.steps, args.block, args.repeats)
            elapsed = time.perf_counter() - clock
        finally:
            for runner in runners:
                if isinstance(runner, PlacoProcess):
                    runner.close()
    records = report(args, problem, runners, skipped, errors, figures, began, elapsed)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(records, indent=2) + "\n")
    return 0


def report(args: argparse.Namespace, problem: PeerProblem, runners: list[Any],
           skipped: dict[str, str], errors: dict[str, dict[str, float]],
           figures: dict[str, list[float]], began: datetime, elapsed: float
           ) -> list[dict[str, Any]]:
    """Print the header, the table and the notes; return one record per contender."""
    for line in machine_lines():
        print(line)
    print(f"Problem: {problem.case.describe()}; {args.steps} steps, the same sampled targets "
          "for every contender.")
    print(f"Timing: {args.repeats} repeats of the {args.steps} steps from q0, contenders "
          f"interleaved every {args.block} steps in one run (placo's blocks in its own "
          f"process between the others'), started {began:%Y-%m-%d %H:%M:%S} UTC, "
          f"{elapsed:.1f} s in all. Per-step time: median over blocks, then median (min-max) "
          "of the repeats. Shared machine: absolute times move with the load, the ratios "
          "less.")
    placo_us = statistics.median(figures["placo"]) if "placo" in figures else None
    fastest_us = statistics.median(figures[FASTEST]) if FASTEST in figures else None
    header = (f"{'contender':<32} {'step us':>9} {'range':>15} {'vs placo':>9} "
              f"{'vs feed':>8} {'pos max mm':>11} {'pos rms mm':>11} {'rot max deg':>12}")
    print()
    print(header)
    print("-" * len(header))
    records = []
    for runner in runners:
        values = figures[runner.label]
        median = statistics.median(values)
        ratio = f"{median / placo_us:.2f}x" if placo_us else "-"
        to_fastest = f"{median / fastest_us:.2f}x" if fastest_us else "-"
        error = errors[runner.label]
        print(f"{runner.label:<32} {median:9.2f} {min(values):7.2f}-{max(values):<7.2f} "
              f"{ratio:>9} {to_fastest:>8} {error['position_max_mm']:11.4f} "
              f"{error['position_rms_mm']:11.4f} {error['orientation_max_deg']:12.4f}")
        records.append({"contender": runner.label, "step_us": median, "repeats_us": values,
                        "ratio_to_placo": median / placo_us if placo_us else None,
                        "ratio_to_fastest": median / fastest_us if fastest_us else None,
                        **error,
                        "steps": args.steps, "block": args.block, "what": runner.note})
    print()
    print(f"- vs feed: the step's time over {FASTEST}'s (clikqp's fastest documented path).")
    for runner in runners:
        print(f"- {runner.label}: {runner.note}")
    print("- clikqp: pose task K = 100/s with the target's twist as feed-forward (target at "
          "t), OM A (k0 = 50, order 2), position (gain 1) + velocity box, daqp where a QP "
          "solver is used; the peers: their frame task at gain 1 (the error of the target at "
          "t + dt closed in one step), a posture task of cost 1e-3.")
    for name, reason in skipped.items():
        print(f"- skipped {name}: {reason}")
    return records
