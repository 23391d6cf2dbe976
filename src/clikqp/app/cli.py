"""Command line: `clikqp run FILE` reproduces a scenario, `clikqp bench FILES` compares,
`clikqp sweep SPEC` gives statistics over random cases.

Whatever goes wrong ends in one line `clikqp: error: ...` on stderr and the exit code of
the README's table ("Failures, bad input and fallbacks"), never in a traceback; every
result that finished is on disk before that line is printed.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import re
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn, TextIO

from clikqp import __version__, kernels
from clikqp.app.bench import Job, bench_figures, run_jobs, validate_jobs
from clikqp.app.methods import method_solvers, uses_qp_solver
from clikqp.app.plots import (
    has_accelerations,
    plot_joint_accelerations,
    plot_joint_comparison,
    plot_method_joints,
    plot_tracking,
    slug,
    unique_slugs,
)
from clikqp.app.progress import progress_bar
from clikqp.app.report import ResultsFile, describe_os_error, format_table, prepare_output_dir
from clikqp.app.scenario import MethodSpec, Scenario, load_scenario
from clikqp.app.sweep.command import add_parser as add_sweep_parser
from clikqp.app.sweep.command import sweep_command
from clikqp.errors import (
    EXIT_BROKEN_PIPE,
    EXIT_INTERNAL_ERROR,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    ClikqpError,
    FailedRunsError,
    OutputError,
    SolverNotAvailableError,
    UsageError,
)
from clikqp.qp import SOLVERS, available_solvers
from clikqp.simulation import RunResult


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as an interrupt: finished results are kept, the file marked partial."""


class _Console:
    """stdout that a closed pipe or a full disk cannot stop: the command goes on writing its
    files, and the exit code says what happened to stdout."""

    def __init__(self, stream: TextIO | None) -> None:
        self.stream = stream
        self.error: OSError | None = None

    def print(self, text: str = "") -> None:
        if self.error is not None:
            return
        try:
            if self.stream is None:  # Python starts with sys.stdout = None when fd 1 is closed
                raise OSError(errno.EBADF, "it is closed")
            self.stream.write(text + "\n")
            self.stream.flush()
        except OSError as exc:
            self.error = exc
            self._discard()

    def _discard(self) -> None:
        # Python flushes stdout again at exit; pointing fd 1 at /dev/null keeps that quiet.
        with contextlib.suppress(OSError, AttributeError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.stream.fileno())  # type: ignore[union-attr]
            os.close(devnull)


class _Session:
    """What one command has shown and written so far, for its closing line."""

    def __init__(self) -> None:
        self.console = _Console(sys.stdout)
        self.results: ResultsFile | None = None

    def kept(self) -> str:
        return f"; {self.results.summary()}" if self.results is not None else ""


def _select(scenario: Scenario, names: Sequence[str] | None) -> list[MethodSpec]:
    if not names:
        return list(scenario.methods)
    return [m for m in scenario.methods if m.name in names]


def _check_names(names: Sequence[str] | None, scenarios: Sequence[Scenario]) -> None:
    """Raise UsageError for a --methods name that no scenario lists, naming the known ones."""
    known = list(dict.fromkeys(m.name for s in scenarios for m in s.methods))
    unknown = [name for name in dict.fromkeys(names or ()) if name not in known]
    if unknown:
        files = ", ".join(str(s.path) for s in scenarios)
        raise UsageError(f"--methods: unknown method(s) {unknown}; the methods of {files}: {known}")


def _finish(session: _Session, records: list[dict], what: str) -> None:
    """Say on stdout which records failed, then raise FailedRunsError with the first failure's
    message and exit code (the internal-error code for an exception clikqp did not type)."""
    failed = [r for r in records if r.get("status") == "failed"]
    if not failed:
        return
    names = ", ".join(f"'{r['method']}' [{r['solver']}]" for r in failed)
    session.console.print(f"{len(failed)} of {len(records)} {what} failed ({names})"
                          + session.kept())
    first = failed[0]["error"]
    if first["exit_code"] is None:
        raise FailedRunsError(_internal(first["type"], first["message"]), failed, len(records),
                              EXIT_INTERNAL_ERROR)
    raise FailedRunsError(first["message"], failed, len(records), first["exit_code"])


def _internal(kind: str, message: str) -> str:
    return (f"internal error: {kind}: {message} (a bug in clikqp; set CLIKQP_TRACEBACK=1 to "
            "see where)")


def _run_batch(
    session: _Session, jobs: list[Job], results: ResultsFile, header: str,
    with_scenario: bool = False, **options: Any,
) -> list[dict]:
    """Run the jobs into `results`, then print the table of what finished, even when an
    interrupt or an unwritable file stopped the batch."""
    session.results = results
    try:
        with results:
            run_jobs(jobs, results, **options)
    finally:
        if results.records:
            session.console.print(header)
            session.console.print(format_table(results.records, with_scenario=with_scenario))
    return results.records


def _run(args: argparse.Namespace, session: _Session) -> None:
    view = check_view(args.view, args.animate)
    scenario = load_scenario(args.scenario)
    _check_names(args.methods, [scenario])
    jobs: list[Job] = [
        (scenario, spec, method_solvers(scenario, spec)[0])
        for spec in _select(scenario, args.methods)
    ]
    built = validate_jobs(jobs)
    default = Path("out") / slug(scenario.name, "scenario")
    out = prepare_output_dir(Path(args.out) if args.out else default)
    runs: dict[str, RunResult] = {}
    results = ResultsFile(out / "metrics.json", "run", len(jobs))
    records = _run_batch(
        session, jobs, results, f"{scenario.name}: {scenario.description}",
        keep=lambda job, run: runs.update({job[1].name: run}), built=built,
    )
    figures = _figures(runs, out, args.format) if runs and not args.no_plots else []
    animations: list[Path] = []
    if runs and args.animate:
        from clikqp.app.animation import animate_scenario

        animations = animate_scenario(scenario, runs, out, view, session.console.print,
                                      chosen=bool(args.methods))
    session.console.print(
        f"\nwrote {results.path}" + (f" and {len(figures)} figures" if figures else "")
        + "".join(f"\nwrote {path}" for path in animations)
    )
    _finish(session, records, "methods")


def _figures(runs: dict[str, RunResult], out: Path, fmt: str) -> list[Path]:
    names = unique_slugs(runs, reserved=["compared"])
    figures = [plot_method_joints(run, name, out / f"joints_{names[name]}.{fmt}")
               for name, run in runs.items()]
    figures.append(plot_joint_comparison(runs, out / f"joints_compared.{fmt}"))
    figures.append(plot_tracking(runs, out / f"tracking.{fmt}"))
    if has_accelerations(runs):
        figures.append(plot_joint_accelerations(runs, out / f"accelerations.{fmt}"))
    return figures


def _bench_solvers(args: argparse.Namespace, session: _Session) -> tuple[str, ...]:
    """Return the solvers the QP methods are compared on: --solvers (each must be installed),
    else every installed solver of the registry; the registered ones that are not installed
    are said loudly, on stdout and as a warning, never skipped in silence."""
    installed = available_solvers()
    if args.solvers:
        for solver in args.solvers:
            if solver not in installed:
                raise SolverNotAvailableError(solver, installed, where="--solvers")
        return tuple(dict.fromkeys(args.solvers))
    missing = [info for name, info in SOLVERS.items() if name not in installed]
    if missing:
        names = ", ".join(f"{info.name} (package {info.module})" for info in missing)
        message = (f"QP solvers not installed, not compared: {names}; install them to "
                   f"compare them too (installed: {', '.join(installed) or 'none'})")
        session.console.print(f"WARNING: {message}")
        warnings.warn(message, stacklevel=1)
    return tuple(installed)


def _bench_jobs(args: argparse.Namespace, scenarios: list[Scenario],
                solvers: tuple[str, ...]) -> list[Job]:
    """Return every scenario x method x solver job: QP methods once per compared solver,
    the others once (numpy)."""
    jobs: list[Job] = []
    for scenario in scenarios:
        for spec in _select(scenario, args.methods):
            method = solvers if uses_qp_solver(spec) else method_solvers(scenario, spec)
            jobs += [(scenario, spec, solver) for solver in method]
    return jobs


def _bench(args: argparse.Namespace, session: _Session) -> None:
    scenarios = [load_scenario(path) for path in args.scenarios]
    seen: dict[str, Scenario] = {}
    for scenario in scenarios:
        other = seen.setdefault(scenario.name, scenario)
        if other is not scenario:
            raise UsageError(f"{other.path} and {scenario.path} have the same scenario name "
                             f"'{scenario.name}'; their records could not be told apart")
    _check_names(args.methods, scenarios)
    jobs = _bench_jobs(args, scenarios, _bench_solvers(args, session))
    built = validate_jobs(jobs)
    out = prepare_output_dir(Path(args.out) if args.out else Path("out") / "bench")
    results = ResultsFile(out / "results.json", "bench", len(jobs), out / "results.csv")
    with progress_bar(len(jobs), args.quiet) as update:
        records = _run_batch(session, jobs, results, f"step kernels: {kernels.describe()}",
                             with_scenario=True, progress=update, built=built)
    written = [results.path, out / "results.csv"]
    if not args.no_plots:
        written += bench_figures(records, out, args.format)
    session.console.print("\nwrote " + ", ".join(str(p) for p in written))
    _finish(session, records, "jobs")


def _sweep(args: argparse.Namespace, session: _Session) -> None:
    sweep_command(args, session.console.print)


class _VersionAsked(Exception):
    """`clikqp --version`: print the version and stop, before any subcommand is parsed."""


class _VersionAction(argparse.Action):
    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> NoReturn:
        raise _VersionAsked()


#: The accepted --view angles (deg): elevation from below to above, azimuth a turn each way.
VIEW_RANGES = {"ELEV": (-90.0, 90.0), "AZIM": (-360.0, 360.0)}


def check_view(view: Sequence[float] | None, animate: bool) -> tuple[float, float] | None:
    """Return --view's (elevation, azimuth) deg; raise UsageError naming the flag and the
    value unless both are finite and in VIEW_RANGES, and --animate is given."""
    if view is None:
        return None
    if not animate:
        raise UsageError(f"--view {view[0]:g} {view[1]:g}: only used with --animate")
    for value, (name, (low, high)) in zip(view, VIEW_RANGES.items(), strict=True):
        if not (math.isfinite(value) and low <= value <= high):
            raise UsageError(f"--view: {name} must be a finite angle in [{low:g}, {high:g}] "
                             f"deg (got {value:g})")
    return float(view[0]), float(view[1])


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors end like every other error: one line, code 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the `clikqp` command."""
    parser = _Parser(prog="clikqp", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run every method of a scenario file, print metrics, plot")
    run.add_argument("scenario", help="scenario TOML file, e.g. tasks/paper_planar3.toml")
    run.add_argument("--out", help="output folder (default out/<scenario name>)")
    run.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    run.add_argument("--methods", nargs="+", help="only these method names")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.add_argument("--animate", action="store_true",
                     help="also write animation.gif (.mp4 with ffmpeg; replay.html for URDF arms)")
    run.add_argument("--view", nargs=2, type=float, metavar=("ELEV", "AZIM"),
                     help="3-D view of the animation (deg; default: chosen from the motion)")
    run.set_defaults(handler=_run)
    bench = sub.add_parser("bench", help="compare methods and solvers on scenario files")
    bench.add_argument("scenarios", nargs="+", help="scenario TOML files")
    bench.add_argument("--solvers", nargs="+",
                       help="QP solvers (qpsolvers names) for QP methods (default: every "
                            "installed solver; the file's 'solvers' serve 'clikqp run')")
    bench.add_argument("--methods", nargs="+", help="only these method names")
    bench.add_argument("--out", help="output folder (default out/bench)")
    bench.add_argument("--format", default="png", choices=("png", "svg", "pdf"))
    bench.add_argument("--no-plots", action="store_true", help="skip the figures")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(handler=_bench)
    add_sweep_parser(sub).set_defaults(handler=_sweep)
    return parser


def _one_line_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int,
    file: TextIO | None = None, line: str | None = None,
) -> None:
    text = " ".join(str(message).split())
    if sys.stderr is None:
        return
    with contextlib.suppress(OSError, ValueError):
        print(f"clikqp: warning: {category.__name__}: {text} ({Path(filename).name}:{lineno})",
              file=sys.stderr)


def _raise_terminated(signum: int, frame: object) -> NoReturn:
    raise Terminated()


@contextlib.contextmanager
def _signals() -> Iterator[None]:
    """Handle SIGTERM as an interrupt while a command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stdout_outcome(console: _Console) -> tuple[int, str]:
    if isinstance(console.error, BrokenPipeError):
        return EXIT_BROKEN_PIPE, "stdout was closed early (broken pipe)"
    assert console.error is not None
    return OutputError.exit_code, f"cannot write to stdout: {describe_os_error(console.error)}"


def _execute(argv: Sequence[str] | None, session: _Session) -> tuple[int, str]:
    """Run one command; return its exit code and closing error line ('' on success)."""
    try:
        args = build_parser().parse_args(argv)
        args.handler(args, session)
    except _VersionAsked:
        session.console.print(f"clikqp {__version__}")
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        return ((EXIT_TERMINATED, "terminated (SIGTERM)") if terminated
                else (EXIT_INTERRUPTED, "interrupted (SIGINT)"))
    except ClikqpError as exc:
        kept = session.kept() if not isinstance(exc, FailedRunsError) else ""
        return exc.exit_code, f"{exc}{kept}"
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return OutputError.exit_code, f"{where}{describe_os_error(exc)}"
    except Exception as exc:  # the boundary: a bug must still end in one line
        if os.environ.get("CLIKQP_TRACEBACK"):
            traceback.print_exc()
        return EXIT_INTERNAL_ERROR, _internal(type(exc).__name__, str(exc))
    if session.console.error is not None:
        return _stdout_outcome(session.console)
    return 0, ""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code (0 on success)."""
    with contextlib.suppress(AttributeError, ValueError):
        sys.stdout.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
    session = _Session()
    with _signals(), warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        code, message = _execute(argv, session)
        if code == EXIT_INTERRUPTED or code == EXIT_TERMINATED:
            message += session.kept()
    if message and sys.stderr is not None:  # print(file=None) would go to stdout
        with contextlib.suppress(OSError, ValueError):
            line = re.sub(r"\s*\n\s*", " ", message.strip())
            print(f"clikqp: error: {line}", file=sys.stderr, flush=True)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
