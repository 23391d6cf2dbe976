"""The command line's own inputs: `clikqp sweep` sizes, damaged files under `--resume`,
`--scheduler` addresses, `[summary] compare`, `clikqp run --view` and `--version`.

Each case runs the command in process twice: through `main` (one `clikqp: error:` line on
stderr, its exit code) and through the subcommand's handler, whose typed error is the
case's outcome; both must agree. A case that succeeds returns what it wrote."""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

from clikqp import __version__
from clikqp.app import cli
from clikqp.errors import (
    ClikqpError,
    DamagedFileError,
    OutputError,
    ScenarioError,
    SizeLimitError,
    UsageError,
)
from tests.bad_inputs._common import TASKS, one_error_line
from tests.bad_inputs.cases import Case, captured_streams, register
from tests.bad_inputs.sweep_specs import BASE as SPEC

AREA = "command line"
PLANAR = TASKS / "paper_planar3.toml"
SWEEP = ("--quiet", "--no-plots", "--workers", "1")


def command(argv: Sequence[str]) -> str:
    """Run `clikqp ARGV` through `main`; return its stdout if it exits 0, else raise the
    typed error its subcommand's handler raises, after checking that `main` printed
    exactly that error on one line of stderr, with its exit code."""
    argv = [str(a) for a in argv]
    with captured_streams() as (out, err):
        code = cli.main(argv)
    if code == 0:
        return out.getvalue()
    with captured_streams():
        try:
            args = cli.build_parser().parse_args(argv)
            args.handler(args, cli._Session())
        except ClikqpError as exc:
            line = one_error_line(err.getvalue())
            if line != f"clikqp: error: {exc}" or code != exc.exit_code:
                raise AssertionError(f"main (exit {code}: {line}) differs from the handler "
                                     f"({type(exc).__name__}: {exc})") from exc
            raise
    raise AssertionError(f"main exited {code} ({err.getvalue()}), the handler ran")


def _rows_written(stdout: str) -> str:
    """Return a sweep's '(N already on disk, M rows written)' from its stdout."""
    match = re.search(r"\((\d+) already on disk, (\d+) rows written\)", stdout)
    if match is None:
        raise AssertionError(f"no sweep outcome on stdout: {stdout!r}")
    return match.group(0)


def _spec(workdir: Path, old: str = "", new: str = "") -> Path:
    path = workdir / "sweep.toml"
    path.write_text(SPEC.replace(old, new, 1) if old else SPEC)
    return path


def _sweep(workdir: Path, *extra: object, old: str = "", new: str = "") -> str:
    """Run the base sweep (edited once) with extra flags; return a line saying what ran."""
    argv = ["sweep", _spec(workdir, old, new), "--out", workdir / "out", *SWEEP, *extra]
    return _rows_written(command(argv))


def _damaged(damage: Callable[[Path], None], extra: Sequence[str], workdir: Path) -> str:
    """Run a 2-run sweep, damage its output folder, then resume it with `extra`."""
    command(["sweep", _spec(workdir), "--out", workdir / "out", *SWEEP])
    damage(workdir / "out")
    return command(["sweep", _spec(workdir), "--out", workdir / "out", *SWEEP, *extra])


def _part(out: Path) -> Path:
    return out / "runs.parquet" / "part-00000.parquet"


def _truncate(out: Path) -> None:
    data = _part(out).read_bytes()
    _part(out).write_bytes(data[: len(data) // 2])


def _recomputed(workdir: Path) -> str:
    """--recompute-damaged after a truncated chunk: the chunk kept aside, its runs rerun."""
    stdout = _damaged(_truncate, ["--recompute-damaged"], workdir)
    kept = workdir / "out" / "damaged" / "part-00000.parquet"
    written = _rows_written(stdout)
    if not kept.is_file() or written != "(0 already on disk, 2 rows written)":
        raise AssertionError(f"the damaged chunk was not kept or its runs not rerun: {stdout}")
    return f"the chunk moved to out/damaged/, its 2 runs run again {written}"


def _manifest_rewritten(workdir: Path) -> str:
    """A damaged manifest, the chunks marked with this spec: written again, nothing rerun."""
    stdout = _damaged(lambda out: (out / "sweep.json").write_text("{"),
                      ["--recompute-damaged"], workdir)
    record = json.loads((workdir / "out" / "sweep.json").read_text())
    written = _rows_written(stdout)
    if "fingerprint" not in record or written != "(2 already on disk, 0 rows written)":
        raise AssertionError(f"the manifest was not written again: {record}, {stdout}")
    return f"the manifest moved to out/damaged/ and written again {written}"


def _out_is_a_file(subcommand: str, workdir: Path) -> str:
    target = workdir / "taken"
    target.write_text("a file\n")
    if subcommand == "sweep":
        return _sweep(workdir, "--out", target)
    return command(["run", PLANAR, "--methods", "free", "--no-plots", "--out", target / "sub"])


def sweep_case(label: str, extra: Sequence[object], error: type[ClikqpError] | None,
               fragment: str, old: str = "", new: str = "") -> Case:
    """A case that runs the base sweep spec (edited once, old -> new) with `extra` flags."""
    if old and old not in SPEC:
        raise AssertionError(f"edit target not in the base spec: {old!r}")
    return Case(f"sweep: {label}", AREA, partial(_sweep_in, tuple(extra), old, new), error,
                fragment)


def _sweep_in(extra: tuple[object, ...], old: str, new: str, workdir: Path) -> str:
    return _sweep(workdir, *extra, old=old, new=new)


def damaged_case(label: str, damage: Callable[[Path], None], fragment: str,
                 extra: Sequence[str] = ("--resume",),
                 error: type[ClikqpError] = DamagedFileError) -> Case:
    return Case(f"sweep --resume: {label}", AREA, partial(_damaged, damage, tuple(extra)),
                error, fragment)


def run_case(label: str, extra: Sequence[str], error: type[ClikqpError] | None,
             fragment: str) -> Case:
    """A case that runs `clikqp run paper_planar3.toml --methods free --no-plots EXTRA`."""
    def run(workdir: Path) -> str:
        return command(["run", PLANAR, "--methods", "free", "--no-plots", "--out",
                        workdir / "out", *extra])
    return Case(f"run: {label}", AREA, run, error, fragment)


def _other_spec_chunk(out: Path) -> None:
    """Mark the chunk as another spec's, as a copied-in chunk would be."""
    import pyarrow.parquet as pq

    table = pq.read_table(_part(out))
    table = table.replace_schema_metadata({b"clikqp.fingerprint": b"0123456789abcdef"})
    pq.write_table(table, _part(out))


def _keys_wrong(out: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"run": ["a"], "method": [1], "solver": [2]}), _part(out))


register(
    sweep_case("--runs 10**9 (rows beyond half the memory)", ["--runs", 10**9], SizeLimitError,
               "--runs: 1000000000 is too large"),
    sweep_case("runs = 10**12 in the spec", [], SizeLimitError, "field 'runs'",
               "runs = 2", "runs = 1000000000000"),
    sweep_case("[summary] bootstrap = 10**9", [], SizeLimitError, "field 'summary.bootstrap'",
               "[defaults]", "[summary]\nbootstrap = 1000000000\n\n[defaults]"),
    sweep_case("[curve] samples = 10**9", [], SizeLimitError, "field 'curve.samples'",
               "[curve]", "[curve]\nsamples = 1000000000"),
    sweep_case("[curve] max_redraws = 10**8", [], SizeLimitError, "field 'curve.max_redraws'",
               "[curve]", "[curve]\nmax_redraws = 100000000"),
    sweep_case("[simulation] periods = 10**7", [], SizeLimitError,
               "field 'simulation.periods'", "[defaults]",
               "[simulation]\nperiods = 10000000\n\n[defaults]"),
    sweep_case("seed = 10**30 (beyond a 64-bit integer)", [], ScenarioError,
               "field 'seed': must be at most 9223372036854775807", "seed = 1",
               "seed = 1000000000000000000000000000000"),
    sweep_case("[simulation] dt = 1e-300", [], SizeLimitError, "at dt = 1e-300 s: 4e+299 steps",
               "[defaults]", "[simulation]\ndt = 1e-300\n\n[defaults]"),
    sweep_case("[curve] period up to 1e300 s", [], SizeLimitError,
               "periods of up to 1e+300 s", "period = 0.2", "period = [0.2, 1e300]"),
    sweep_case("--workers 100000", ["--workers", 100000], SizeLimitError,
               "--workers: 100000 is too large"),
    sweep_case("--runs 0", ["--runs", 0], UsageError, "--runs: must be at least 1"),
    sweep_case("--runs 1e3 (not an integer)", ["--runs", "1e3"], UsageError,
               "argument --runs: invalid int value"),
    sweep_case("--workers -2", ["--workers", -2], UsageError, "--workers: must be at least 1"),
    sweep_case("an unknown method in [summary] compare", [], ScenarioError,
               "field 'summary.compare': unknown method(s) ['OM C']", "[defaults]",
               '[summary]\ncompare = ["OM B p=6", "OM C"]\n\n[defaults]'),
    sweep_case("--scheduler http://localhost:8786 (wrong scheme)",
               ["--scheduler", "http://localhost:8786"], UsageError, "unknown scheme 'http'"),
    sweep_case("--scheduler tcp//x (malformed)", ["--scheduler", "tcp//x"], UsageError,
               "--scheduler: 'tcp//x' is not a Dask scheduler address"),
    sweep_case("--scheduler tcp://host:notaport", ["--scheduler", "tcp://host:notaport"],
               UsageError, "a port in 1..65535"),
    sweep_case("--scheduler tcp://host:99999 (port out of range)",
               ["--scheduler", "tcp://host:99999"], UsageError, "a port in 1..65535"),
    sweep_case("--scheduler '' (empty)", ["--scheduler", ""], UsageError,
               "--scheduler: '' is not a Dask scheduler address"),
    sweep_case("--scheduler inproc://x:1 (this process only)", ["--scheduler", "inproc://x:1"],
               UsageError, "unknown scheme 'inproc'"),
    Case("sweep: --out is an existing file", AREA, partial(_out_is_a_file, "sweep"),
         OutputError, "output folder taken: exists and is not a folder"),
    damaged_case("a truncated chunk file", _truncate, "part-00000.parquet (unreadable"),
    damaged_case("an empty chunk file", lambda out: _part(out).write_bytes(b""),
                 "Parquet file size is 0 bytes"),
    damaged_case("a chunk file of garbage", lambda out: _part(out).write_text("garbage\n"),
                 "--recompute-damaged to move them to out/damaged"),
    damaged_case("a chunk that is a folder",
                 lambda out: (out / "runs.parquet" / "part-00001.parquet").mkdir(),
                 "part-00001.parquet (not a file)"),
    damaged_case("a chunk with key columns of the wrong types", _keys_wrong,
                 "key columns of the wrong types"),
    damaged_case("a corrupt manifest", lambda out: (out / "sweep.json").write_text("{"),
                 "sweep.json (not the sweep's manifest"),
    damaged_case("a manifest that is a JSON list", lambda out: (out / "sweep.json")
                 .write_text("[1, 2]"), "sweep.json (not the sweep's manifest: no fingerprint"),
    damaged_case("a missing manifest", lambda out: (out / "sweep.json").unlink(),
                 "sweep.json (missing"),
    damaged_case("a chunk of another spec", _other_spec_chunk, "holds rows of another spec",
                 error=UsageError),
    Case("sweep --recompute-damaged: a truncated chunk", AREA, _recomputed, None,
         "the chunk moved to out/damaged/, its 2 runs run again"),
    Case("sweep --recompute-damaged: a corrupt manifest", AREA, _manifest_rewritten, None,
         "the manifest moved to out/damaged/ and written again"),
    run_case("--view nan nan", ["--animate", "--view", "nan", "nan"], UsageError,
             "--view: ELEV must be a finite angle in [-90, 90] deg (got nan)"),
    run_case("--view inf 0", ["--animate", "--view", "inf", "0"], UsageError, "(got inf)"),
    run_case("--view 0 inf", ["--animate", "--view", "0", "inf"], UsageError,
             "--view: AZIM must be a finite angle"),
    run_case("--view 100 0 (elevation past the pole)", ["--animate", "--view", "100", "0"],
             UsageError, "in [-90, 90] deg (got 100)"),
    run_case("--view 30 400", ["--animate", "--view", "30", "400"], UsageError,
             "in [-360, 360] deg (got 400)"),
    run_case("--view without --animate", ["--view", "30", "30"], UsageError,
             "only used with --animate"),
    run_case("--format jpg", ["--format", "jpg"], UsageError, "invalid choice: 'jpg'"),
    Case("run: --out under a file", AREA, partial(_out_is_a_file, "run"), OutputError,
         "cannot create the output folder taken/sub: Not a directory"),
    Case("--version", AREA, lambda workdir: command(["--version"]).strip(), None,
         f"clikqp {__version__}"),
)
