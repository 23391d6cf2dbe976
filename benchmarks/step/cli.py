"""Command line: options, the loop over robots, resolvers and solvers, the full tracking run."""

from __future__ import annotations

import argparse
import gc
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import benchmarks.step as package
from benchmarks.step.competitors import load_competitors
from benchmarks.step.configuration import run_configuration
from benchmarks.step.floor import NATIVE_SOLVERS
from benchmarks.step.pink_runner import pink_version
from benchmarks.step.problem import (
    CASES,
    NUMPY,
    WQP_METHOD,
    Case,
    load_case,
    resolver_names,
)
from benchmarks.step.report import (
    json_ready,
    machine_lines,
    print_acceleration_ratios,
    print_breakdown,
    print_timing,
    settings_mismatches,
    warn_loudly,
)
from clikqp import kernels
from clikqp.app.methods import run_method, uses_qp_solver
from clikqp.app.scenario import load_scenario
from clikqp.qp import available_solvers

FULL_RUN_REPEATS = 5
Record = dict[str, Any]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the command-line options."""
    parser = argparse.ArgumentParser(description=(package.__doc__ or "").split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="timed steps per configuration")
    parser.add_argument("--warmup", type=int, default=500,
                        help="untimed steps first (>= 1); then back to q0 for the timed run")
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument("--robots", nargs="+", choices=tuple(CASES), default=list(CASES))
    parser.add_argument("--solvers", nargs="+", choices=tuple(NATIVE_SOLVERS),
                        default=list(NATIVE_SOLVERS))
    parser.add_argument("--resolvers", nargs="+", choices=resolver_names(),
                        default=list(resolver_names()))
    parser.add_argument("--block", type=int, default=100,
                        help="steps each runner takes in a row before the next one's turn "
                             "(1: interleave every step)")
    parser.add_argument("--check-steps", type=int, default=20,
                        help="lockstep steps comparing the floor's qdot with clikqp's")
    args = parser.parse_args(argv)
    if args.steps < 10 or args.warmup < 1:
        parser.error("need --steps >= 10 and --warmup >= 1")
    return args


def print_header(args: argparse.Namespace) -> list[str]:
    """Print the machine and the run's settings; return the installed solvers asked for."""
    print("clikqp step benchmark")
    for line in machine_lines():
        print(line)
    mismatches = settings_mismatches()
    for mismatch in mismatches:
        warn_loudly(f"solver settings differ from clikqp's: {mismatch}")
    if not mismatches:
        print("solver settings of the floor and of pink: the same as clikqp's")
    installed = available_solvers()
    skipped = [s for s in args.solvers if s not in installed]
    if skipped:
        print(f"solvers not installed, skipped: {', '.join(skipped)}")
    version = pink_version()
    print(f"pink: {version if version else 'not importable, comparison skipped'}")
    print(f"per configuration: {args.warmup} untimed warm-up steps, then back to q0 and "
          f"{args.steps} timed steps from t = 0, t advancing by dt along the scenario's "
          "(periodic) trajectory; GC paused while timing")
    return [s for s in args.solvers if s in installed]


def run_robot(case: Case, solvers: Sequence[str], args: argparse.Namespace) -> list[Record]:
    """Run every resolver and solver of one robot; print its tables; return its records."""
    print(f"\n{case.describe()}", flush=True)
    records = []
    for resolver in (r for r in args.resolvers if r in case.specs):
        for solver in solvers if uses_qp_solver(case.specs[resolver]) else [NUMPY]:
            records.append(run_configuration(case, resolver, solver, args))
    done = [r for r in records if "step_us" in r]
    print_timing(case.robot, done, [c.label for c in load_competitors()])
    print_breakdown(done)
    print_acceleration_ratios(case.robot, done)
    return records


def full_run() -> None:
    """Print the wall time of the Panda scenario's WQP row, 4000 steps, through run_method:
    one untimed run first (first-call costs), then the median and range of FULL_RUN_REPEATS."""
    scenario = load_scenario(CASES["panda"].scenario)
    spec = next(s for s in scenario.methods if s.name == WQP_METHOD)
    run_method(scenario, spec, "daqp")
    walls = []
    for _ in range(FULL_RUN_REPEATS):
        gc.collect()
        start = time.perf_counter()
        run, metrics = run_method(scenario, spec, "daqp")
        walls.append(time.perf_counter() - start)
    print(
        f"\nfull tracking run: panda '{WQP_METHOD}' daqp, {run.step_time.size} steps "
        f"(run_method: build + simulate + metrics, GC on), {FULL_RUN_REPEATS} runs after one "
        f"untimed: median {float(np.median(walls)):.3f} s wall (range {min(walls):.3f} to "
        f"{max(walls):.3f} s); last run: steps alone {run.step_time.sum():.3f} s, median step "
        f"{metrics['step_time_median_us']:.1f} us, p95 {metrics['step_time_p95_us']:.1f} us, "
        f"max position error {metrics['max_error_m'] * 1e3:.3f} mm"
    )


def finish(records: list[Record], json_path: Path | None) -> None:
    """Print the failures, write the JSON records."""
    for r in (r for r in records if "error" in r):
        floor = (f"; floor alone {r['floor_us']:.1f} us" if "floor_us" in r
                 else f"; floor failed too: {r['floor_error']}" if "floor_error" in r else "")
        print(f"clikqp failed: {r['robot']} {r['resolver']} {r['solver']}: {r['error']}" + floor)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        for record in records:
            record["kernels"] = "compiled" if kernels.COMPILED else "reference"
        json_path.write_text(json.dumps([json_ready(r) for r in records], indent=2) + "\n")
        print(f"\nwrote {len(records)} records to {json_path}")
    failures = [r for r in records if "error" in r or not r.get("check_ok", True)]
    if failures:
        warn_loudly(f"{len(failures)} configuration(s) failed or mismatched the floor: "
                    + ", ".join(f"{r['robot']}/{r['resolver']}/{r['solver']}" for r in failures))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; return the exit status."""
    competitors = load_competitors()  # before the options: extensions may add robots
    args = parse_args(argv)
    solvers = print_header(args)
    count = max(args.warmup, args.steps) + 2
    records: list[Record] = []
    for robot in args.robots:
        records += run_robot(load_case(robot, count), solvers, args)
    for competitor in competitors:
        note = competitor.note(args.robots)
        if note:
            print(f"\n{note}")
    if "panda" in args.robots:
        full_run()
    finish(records, args.json)
    return 0
