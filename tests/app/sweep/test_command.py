"""`clikqp sweep` end to end, in process: files, verdicts, resume, one-line errors."""

import csv
import signal
import subprocess
import sys
import time

from clikqp.app.cli import main
from clikqp.app.sweep import runner, store
from clikqp.app.sweep.store import RunStore
from tests.app.sweep.specs import ROOT, write_spec
from tests.bad_inputs.cases import captured_streams


def _sweep(*args):
    with captured_streams() as (out, err):
        code = main(["sweep", *map(str, args), "--quiet"])
    return code, out.getvalue(), err.getvalue()


def test_a_sweep_writes_its_rows_summary_and_plots(tmp_path):
    path = write_spec(tmp_path)
    out = tmp_path / "out"
    code, stdout, stderr = _sweep(path, "--runs", 4, "--workers", 1, "--out", out)
    assert (code, stderr) == (0, "")
    assert "4 runs in" in stdout and "1 process" in stdout
    assert "paper_planar3: OM B p = 6 keeps the joints farthest from their limits:" in stdout
    with (out / "summary.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["arm"], r["method"], r["runs"]) for r in rows][:3] == [
        ("paper_planar3", "OM A", "2"), ("paper_planar3", "OM B p=6", "2"),
        ("paper_planar3", "WQP repeatable + bounds", "2")]
    text = (out / "summary.md").read_text()
    assert "## The paper's claims over random cases" in text and "| OM B p=6 | 0." in text
    assert (out / "pairwise.csv").exists()
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert "paper_planar3_min_margin.png" in plots and len(plots) == 14
    assert len(list((out / "runs.parquet").glob("part-*.parquet"))) == 2  # chunks of 2 runs

    code, _, stderr = _sweep(path, "--runs", 4, "--out", out)
    assert code == 2 and stderr.startswith("clikqp: error: ") and "--resume" in stderr
    code, stdout, _ = _sweep(path, "--runs", 5, "--workers", 1, "--out", out, "--resume",
                             "--no-plots")
    assert code == 0 and "1 runs in" in stdout and "(4 already on disk, 3 rows written)" in stdout


def test_without_pyarrow_the_command_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "pa", None)
    code, _, stderr = _sweep(write_spec(tmp_path), "--out", tmp_path / "out")
    assert code == 2
    assert stderr == ("clikqp: error: clikqp sweep needs pyarrow, which is not installed: "
                      "pip install 'clikqp[sweep]'\n")


def test_bad_counts_and_an_unreachable_scheduler_are_one_line_errors(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 1.0)
    path = write_spec(tmp_path)
    code, _, stderr = _sweep(path, "--runs", 0, "--out", tmp_path / "a")
    assert code == 2 and stderr == "clikqp: error: --runs: must be at least 1 (got 0)\n"
    code, _, stderr = _sweep(path, "--runs", 1, "--out", tmp_path / "b", "--scheduler",
                             "tcp://127.0.0.1:9")
    assert code == 2 and "--scheduler: cannot connect to tcp://127.0.0.1:9" in stderr
    assert stderr.count("\n") == 1


def test_ctrl_c_keeps_the_finished_runs_and_resume_finishes_the_rest(tmp_path):
    path = write_spec(tmp_path)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "clikqp.app.cli", "sweep", str(path), "--runs", "20",
               "--workers", "1", "--out", str(out), "--quiet", "--no-plots"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    deadline = time.monotonic() + 60
    while not list((out / "runs.parquet").glob("part-*.parquet")):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert stderr.splitlines()[-1] == "clikqp: error: interrupted (SIGINT)"
    assert "--resume finishes the sweep" in stdout
    kept = RunStore(out).keys()
    assert 0 < len(kept) < 20 * 3 and len(kept) % 3 == 0  # whole runs only
    code, stdout, _ = _sweep(path, "--runs", 20, "--workers", 1, "--out", out, "--resume",
                             "--no-plots")
    assert code == 0 and f"({len(kept) // 3} already on disk" in stdout
    rows = RunStore(out).read().to_pylist()
    assert len({(r["run"], r["method"], r["solver"]) for r in rows}) == len(rows) == 60
