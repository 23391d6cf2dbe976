"""Command line: the contenders, the repeats of the interleaved run, the table."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import benchmarks.whole_body as package
from benchmarks.step.pink_runner import pink_version
from benchmarks.step.report import machine_lines, warn_loudly
from benchmarks.step.timing import Runner, time_interleaved
from benchmarks.whole_body.problem import (
    COM_GAIN,
    COM_WEIGHT,
    FOOT_GAIN,
    HAND_GAIN,
    PERIOD,
    POSTURE_WEIGHT,
    RADIUS,
    REGULARIZATION,
    load_problem,
)
from benchmarks.whole_body.runners import ClikqpRunner, PinkRunner

Record = dict[str, Any]
PINK_SOLVERS = ("daqp", "proxqp", "osqp")
SHARED_LOAD = 1.5  # load average above which the machine is said to be shared
TARGET_SPEEDUP = 5.0  # issue 18 item 6: the weighted QP at least 5x faster than pink


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the command-line options."""
    parser = argparse.ArgumentParser(description=(package.__doc__ or "").split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="timed steps per repeat")
    parser.add_argument("--warmup", type=int, default=200, help="untimed steps first (>= 1)")
    parser.add_argument("--block", type=int, default=100, help="steps per contender's turn")
    parser.add_argument("--repeats", type=int, default=3,
                        help="interleaved runs; the table gives the median of their medians")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period (s)")
    parser.add_argument("--solver", default="daqp", choices=("daqp", "proxqp"),
                        help="clikqp's QP solver")
    parser.add_argument("--pink-solvers", nargs="+", default=["daqp", "proxqp"],
                        choices=PINK_SOLVERS, help="pink's solvers (through qpsolvers)")
    parser.add_argument("--no-constraints", action="store_true",
                        help="leave out pink with the feet as solve_ik's equality constraints")
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    args = parser.parse_args(argv)
    if args.steps < 10 or args.warmup < 1 or args.block < 1 or args.repeats < 1:
        parser.error("need --steps >= 10, --warmup >= 1, --block >= 1 and --repeats >= 1")
    if not 0.0 < args.dt <= 0.05:
        parser.error("need 0 < --dt <= 0.05 (s)")
    return args


def contenders(args: argparse.Namespace) -> list[Runner]:
    """Return clikqp's weighted and hierarchical QPs and pink's variants on one problem."""
    problem = load_problem(args.dt, max(args.warmup, args.steps) + 2)
    runners: list[Runner] = [ClikqpRunner(problem, "weighted_qp", args.solver),
                             ClikqpRunner(problem, "hierarchical_qp", args.solver)]
    if pink_version() is not None:
        for solver in args.pink_solvers:
            runners.append(PinkRunner(problem, solver))
        if not args.no_constraints:
            runners.append(PinkRunner(problem, args.pink_solvers[0], constraints=True))
    return runners


def measure(runners: list[Runner], args: argparse.Namespace) -> list[Record]:
    """Run the interleaved loop `repeats` times; return one record per contender."""
    medians = np.empty((args.repeats, len(runners)))
    for repeat in range(args.repeats):
        times = time_interleaved(runners, args.warmup, args.steps, args.block)
        medians[repeat] = [float(np.median(ns)) / 1e3 for ns in times]
    records = []
    for i, runner in enumerate(runners):
        errors = runner.errors  # type: ignore[attr-defined]
        record: Record = {
            "contender": runner.label, "step_us": float(np.median(medians[:, i])),
            "repeat_us": medians[:, i].tolist(), "max_hand_error_m": errors.hand,
            "max_foot_slip_m": errors.slip, "max_com_error_m": errors.com,
            "steps": args.steps, "dt": args.dt,
        }
        error = getattr(runner, "error", None)
        if error is not None:
            record["error"] = error
        records.append(record)
    wqp = records[0]["step_us"]
    for record in records[1:]:
        if "error" not in record:
            record["ratio_to_wqp"] = record["step_us"] / wqp
    return records


def print_table(records: list[Record]) -> None:
    """Print one row per contender: time, the ratio to clikqp's WQP, the errors."""
    print("| contender | us/step | repeats (us) | / clikqp WQP | hand error (mm) | "
          "foot slip (mm) | CoM error (mm) |")
    print("|---|---|---|---|---|---|---|")
    for r in records:
        if "error" in r:
            print(f"| {r['contender']} | FAILED: {r['error'][:60]} | | | | | |")
            continue
        ratio = f"{r['ratio_to_wqp']:.2f}x" if "ratio_to_wqp" in r else "1"
        repeats = " ".join(f"{v:.0f}" for v in r["repeat_us"])
        print(f"| {r['contender']} | {r['step_us']:.1f} | {repeats} | {ratio} | "
              f"{1e3 * r['max_hand_error_m']:.4f} | {1e3 * r['max_foot_slip_m']:.5f} | "
              f"{1e3 * r['max_com_error_m']:.4f} |", flush=True)


def load_line() -> str:
    """Return the load average, saying the machine is shared when it is above SHARED_LOAD."""
    load = os.getloadavg()
    text = f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    if load[0] > SHARED_LOAD:
        text += (f": the machine is SHARED (1-minute load > {SHARED_LOAD}); absolute times "
                 "move with the load, the interleaved ratios are the figures to compare")
    return text


def verdict(records: list[Record]) -> str | None:
    """Return the line on pink (daqp, feet as costs) against clikqp's WQP and the 5x target."""
    pink = next((r for r in records if r["contender"] == "pink daqp" and "error" not in r),
                None)
    if pink is None:
        return None
    speedup = pink["ratio_to_wqp"]
    met = "met" if speedup >= TARGET_SPEEDUP else "NOT met"
    return (f"pink daqp / clikqp WQP = {speedup:.2f}x (issue 18's target {TARGET_SPEEDUP:g}x: "
            f"{met})")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    args = parse_args(argv)
    print("clikqp whole-body benchmark: the Unitree G1 against pink")
    for line in machine_lines():
        print(line)
    print(load_line())
    version = pink_version()
    if version is None:
        warn_loudly("pink is not importable (pip install pin-pink): clikqp alone")
    print(f"G1 (example-robot-data, free flyer: nq = 36, nv = 35), dt = {args.dt:g} s; both "
          f"feet held (clikqp WQP: HeldFrameTask weight 1e3, K = {FOOT_GAIN:g}/s; HQP: the top "
          f"level, then CoM, hand, posture; pink: FrameTask cost sqrt(1e3), gain K dt), CoM "
          f"x-y at its start (weight {COM_WEIGHT:g}, K = {COM_GAIN:g}/s), right hand on a "
          f"{100 * RADIUS:g} cm circle in y-z, period {PERIOD:g} s (clikqp: K = "
          f"{HAND_GAIN:g}/s with the circle's velocity as feed-forward; pink: gain 1 towards "
          f"the sample at t + dt), posture weight {POSTURE_WEIGHT:g} (base free), joint "
          f"position (gain 1) and velocity limits, regularization / damping "
          f"{REGULARIZATION:g}; clikqp's solver {args.solver}, pink {version} through "
          f"qpsolvers with the benchmark's solver settings")
    print(f"per repeat: {args.warmup} untimed steps, back to q0, {args.steps} timed steps, "
          f"every contender in turn every {args.block} steps; GC paused; the median of "
          f"{args.repeats} repeats of each contender's median step. Errors: the largest over "
          "the last repeat (hand: |p(q_k+1) - p*(t_k+1)|; slip: a foot's distance from its "
          "start; CoM: x-y distance from its start)")
    runners = contenders(args)
    records = measure(runners, args)
    print()
    print_table(records)
    summary = verdict(records)
    if summary:
        print(f"\n{summary}")
    print(load_line())
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(records, indent=2) + "\n")
        print(f"wrote {len(records)} records to {args.json}")
    return 0
