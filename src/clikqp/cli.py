"""Command line: `clikqp run FILE` reproduces a scenario, `clikqp bench FILES` compares."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from clikqp import kernels
from clikqp.errors import ClikqpError
from clikqp.methods import method_solvers, run_method
from clikqp.plots import (
    plot_joint_comparison,
    plot_method_joints,
    plot_tracking,
    slug,
)
from clikqp.report import format_table
from clikqp.scenario import load_scenario
from clikqp.simulation import RunResult


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("out") / scenario.name
    out.mkdir(parents=True, exist_ok=True)
    records, runs = [], {}
    methods = [m for m in scenario.methods if not args.methods or m.name in args.methods]
    unknown = set(args.methods or ()) - {m.name for m in scenario.methods}
    if unknown:
        raise ClikqpError(f"unknown method(s) {sorted(unknown)}; the file lists "
                          f"{[m.name for m in scenario.methods]}")
    for spec in methods:
        solver = method_solvers(scenario, spec)[0]
        run, metrics = run_method(scenario, spec, solver)
        metrics = {"scenario": scenario.name, **metrics}
        records.append(metrics)
        runs[spec.name] = run
    print(f"{scenario.name}: {scenario.description}")
    print(format_table(records))
    (out / "metrics.json").write_text(json.dumps(records, indent=2) + "\n")
    figures = _figures(runs, out, args.format) if not args.no_plots else []
    print(f"\nwrote {out / 'metrics.json'}" + (f" and {len(figures)} figures" if figures else ""))
    return 0


def _figures(runs: dict[str, RunResult], out: Path, fmt: str) -> list[Path]:
    figures = [plot_method_joints(run, name, out / f"joints_{slug(name)}.{fmt}")
               for name, run in runs.items()]
    figures.append(plot_joint_comparison(runs, out / f"joints_compared.{fmt}"))
    figures.append(plot_tracking(runs, out / f"tracking.{fmt}"))
    return figures


def _bench(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from clikqp.bench import run_bench, write_results

    scenarios = [load_scenario(path) for path in args.scenarios]
    jobs = []
    for scenario in scenarios:
        for spec in scenario.methods:
            if args.methods and spec.name not in args.methods:
                continue
            solvers = method_solvers(scenario, spec)
            if args.solvers and spec.resolver != "projected_gradient":
                solvers = tuple(args.solvers)
            jobs += [(scenario, spec, solver) for solver in solvers]
    with tqdm(total=len(jobs), unit="run", file=sys.stderr, disable=args.quiet) as bar:
        records = run_bench(jobs, progress=bar.update)
    print(f"step kernels: {kernels.describe()}")
    print(format_table(records, with_scenario=True))
    out = Path(args.out) if args.out else Path("out") / "bench"
    written = write_results(records, out, args.format, plot=not args.no_plots)
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the `clikqp` command."""
    parser = argparse.ArgumentParser(prog="clikqp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run every method of a scenario file, print metrics, plot")
    run.add_argument("scenario", help="scenario TOML file, e.g. tasks/paper_planar3.toml")
    run.add_argument("--out", help="output folder (default out/<scenario name>)")
    run.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    run.add_argument("--methods", nargs="+", help="only these method names")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.set_defaults(handler=_run)
    bench = sub.add_parser("bench", help="compare methods and solvers on scenario files")
    bench.add_argument("scenarios", nargs="+", help="scenario TOML files")
    bench.add_argument("--solvers", nargs="+", help="QP solvers (qpsolvers names) for QP methods")
    bench.add_argument("--methods", nargs="+", help="only these method names")
    bench.add_argument("--out", help="output folder (default out/bench)")
    bench.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    bench.add_argument("--no-plots", action="store_true", help="skip the figures")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(handler=_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code (0 on success)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args))
    except ClikqpError as exc:
        print(f"clikqp: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("clikqp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
