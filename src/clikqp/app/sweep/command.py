"""`clikqp sweep SPEC`: check the spec, run what is missing, summarise, plot."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from clikqp.app.plots import slug
from clikqp.app.progress import progress_bar
from clikqp.app.report import prepare_output_dir
from clikqp.errors import UsageError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the `sweep` subcommand's parser to `sub`; return it."""
    sweep = sub.add_parser(
        "sweep", help="many random arms, starts and curves: statistics of every method"
    )
    sweep.add_argument("spec", help="sweep spec TOML file, e.g. tasks/sweep_paper_planar3.toml")
    sweep.add_argument("--runs", type=int, help="number of runs (default: the spec's `runs`)")
    sweep.add_argument("--workers", type=int,
                       help="local worker processes (default: every core; 1 runs in process)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster of this scheduler (e.g. tcp://host:8786)")
    sweep.add_argument("--out", help="output folder (default out/<sweep name>)")
    sweep.add_argument("--resume", action="store_true",
                       help="finish the sweep in --out: skip the rows on disk")
    sweep.add_argument("--recompute-damaged", action="store_true",
                       help="with --resume (implied): move damaged chunk files to "
                            "OUT/damaged/ and run their runs again")
    sweep.add_argument("--no-plots", action="store_true", help="skip the box plots")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    return sweep


def sweep_command(args: argparse.Namespace, say: Callable[[str], None]) -> None:
    """Run `clikqp sweep` with parsed arguments; `say` prints a line on stdout."""
    from clikqp.app.sweep.store import RunStore, require_pyarrow

    require_pyarrow()
    from clikqp.app.sweep.limits import check_run_count
    from clikqp.app.sweep.plots import box_plots
    from clikqp.app.sweep.runner import check_scheduler, plan, run_sweep
    from clikqp.app.sweep.spec import load_spec
    from clikqp.app.sweep.summary import Columns, groups, summarize
    from clikqp.app.sweep.tables import write_summary

    for option in ("runs", "workers"):
        value = getattr(args, option)
        if value is not None and value < 1:
            raise UsageError(f"--{option}: must be at least 1 (got {value})")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    spec = load_spec(args.spec)
    runs = args.runs or spec.runs
    check_run_count(spec, runs, flag=args.runs is not None, workers=args.workers)
    out = prepare_output_dir(Path(args.out) if args.out else Path("out") / slug(spec.name, "sweep"))
    store = RunStore(out)
    resume = args.resume or args.recompute_damaged
    todo = len(plan(spec, runs, store.keys())) if resume else runs
    on_disk = runs - todo
    try:
        with progress_bar(todo, args.quiet, f"{on_disk} on disk" if on_disk else None) as update:
            outcome = run_sweep(spec, out, runs, args.workers, args.scheduler, resume,
                                progress=update, recompute_damaged=args.recompute_damaged)
    except KeyboardInterrupt:
        say(f"interrupted: {len(store.parts())} chunks kept in {store.folder}; "
            "--resume finishes the sweep")
        raise
    say(f"{outcome.ran} runs in {outcome.seconds:.1f} s on {outcome.workers} "
        f"({outcome.skipped} already on disk, {outcome.rows} rows written)")
    table = store.read()
    rows = [row for row in table.to_pylist() if row["run"] < runs]
    columns = Columns.from_rows(rows)
    summary = summarize(columns, spec)
    written = write_summary(summary, spec, out)
    if not args.no_plots:
        written += box_plots(columns, groups(columns, spec), out / "plots")
    failed = sum(1 for row in rows if row.get("status") != "ok")
    if failed:
        say(f"{failed} of {len(rows)} rows failed (their `error` column says why)")
    for verdict in summary.verdicts:
        say(f"{verdict.arm}: {verdict.claim}: {verdict.verdict} ({verdict.detail})")
    say(f"wrote {written[0]}, {written[2]}" + (f" and {len(written) - 3} plots"
                                               if len(written) > 3 else ""))
