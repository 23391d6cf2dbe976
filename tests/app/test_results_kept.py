"""Nothing finished is lost: interrupts, failing methods and jobs, unwritable files and stdout.

SIGINT, SIGTERM, a closed or full stdout run `clikqp` in a subprocess; the rest run
`clikqp.app.cli.main` in process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from clikqp.app import bench, cli, report
from clikqp.app.report import RESULTS_SCHEMA_VERSION, ResultsFile, read_results
from clikqp.errors import EXIT_INTERNAL_ERROR, NonFiniteError
from tests.app.cli_helpers import (
    BASE,
    PREAMBLE,
    clikqp_command,
    edited,
    error_line,
    method,
    run_clikqp,
    run_main,
    with_methods,
    write,
)

DOCUMENT_KEYS = ["schema_version", "command", "complete", "status", "planned", "finished",
                 "failed", "records"]
FAILED_RECORD_KEYS = ["scenario", "method", "resolver", "solver", "status", "error"]
ERROR_KEYS = ["type", "exit_code", "message", "step", "time"]

QP_A = method("QP A", "weighted_qp", 'objective = "om_a"\nlimits = ["position", "velocity"]')
QP_B = method("QP B", "weighted_qp", 'limits = ["position"]')
QP_D = method("QP D", "hierarchical_qp", 'objective = "om_a"\nlimits = ["velocity"]')
# From q = 0 the arm is stretched out: its Jacobian is singular, and the undamped projected
# gradient cannot take a step (NonFiniteError at step 0); the QPs are regularised and run.
SINGULAR = edited("q = [180, -90, -90]", "q = [0, 0, 0]", PREAMBLE)
FOUR_WITH_A_FAILING_THIRD = with_methods(
    [QP_A, QP_B, method("PG undamped", "projected_gradient"), QP_D], SINGULAR)


def document(path: Path) -> dict:
    return json.loads(path.read_text())


def assert_partial_with_two(path: Path, status: str, planned: int = 4) -> list[dict]:
    """Assert the file is valid JSON marked partial with two finished records; return them."""
    data = document(path)
    assert list(data) == DOCUMENT_KEYS
    assert data["schema_version"] == RESULTS_SCHEMA_VERSION
    assert (data["complete"], data["status"], data["planned"], data["finished"]) == (
        False, status, planned, 2)
    assert len(data["records"]) == 2
    assert all(r["status"] == "ok" and r["error"] is None for r in data["records"])
    assert all(r["max_error_m"] < 1e-3 for r in data["records"])
    return data["records"]


def no_temporary_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


# ----------------------------------------------------------------------------------------------
# A failing method or job is recorded and the others go on
# ----------------------------------------------------------------------------------------------


def test_a_failing_third_method_is_recorded_and_the_fourth_still_runs(tmp_path, capsys):
    scenario, out = write(tmp_path, FOUR_WITH_A_FAILING_THIRD), tmp_path / "out"
    code, stdout, err = run_main(["run", str(scenario), "--out", str(out)], capsys)
    line = error_line(err)
    data = document(out / "metrics.json")
    failed = data["records"][2]
    # The command ends as the failing method did in the library, and says the rest on stdout.
    assert code == NonFiniteError.exit_code == failed["error"]["exit_code"] == 8
    assert line == f"clikqp: error: {failed['error']['message']}"
    assert line.startswith("clikqp: error: step 0, t=0 s: ")
    assert (f"1 of 4 methods failed ('PG undamped' [numpy]); 4 of 4 results kept in "
            f"{out / 'metrics.json'} (complete)") in stdout
    assert (data["complete"], data["status"], data["finished"], data["failed"]) == (
        True, "finished", 4, 1)
    ok = [r["method"] for r in data["records"] if r["status"] == "ok"]
    assert ok == ["QP A", "QP B", "QP D"]
    assert list(failed) == FAILED_RECORD_KEYS and list(failed["error"]) == ERROR_KEYS
    assert failed["error"]["type"] == "NonFiniteError" and failed["error"]["exit_code"] == 8
    assert (failed["error"]["step"], failed["error"]["time"]) == (0, 0.0)
    assert "failed: NonFiniteError at step 0" in stdout  # the table's status column
    figures = sorted(p.name for p in out.glob("*.png"))
    assert figures == ["accelerations.png", "joints_compared.png", "joints_qp_a.png",
                       "joints_qp_b.png", "joints_qp_d.png", "tracking.png"]


def test_failing_bench_jobs_are_recorded_with_their_error_and_the_others_go_on(tmp_path,
                                                                                capsys):
    good, bad = write(tmp_path, BASE, "good.toml"), write(
        tmp_path, edited('"paper_planar3"', '"singular"', FOUR_WITH_A_FAILING_THIRD), "bad.toml")
    out = tmp_path / "bench"
    code, stdout, err = run_main(
        ["bench", str(bad), str(good), "--methods", "PG undamped", "QP A", "OM A", "--solvers",
         "daqp", "quadprog", "--quiet", "--no-plots", "--out", str(out)], capsys)
    assert code == 8 and error_line(err).startswith("clikqp: error: step 0, t=0 s: ")
    assert "1 of 4 jobs failed ('PG undamped' [numpy]); 4 of 4 results kept in" in stdout
    records, complete = read_results(out / "results.json")
    assert complete
    assert [(r["scenario"], r["method"], r["solver"], r["status"]) for r in records] == [
        ("singular", "QP A", "daqp", "ok"), ("singular", "QP A", "quadprog", "ok"),
        ("singular", "PG undamped", "numpy", "failed"), ("paper_planar3", "OM A", "numpy", "ok")]
    assert "failed: NonFiniteError at step 0" in stdout
    csv_lines = (out / "results.csv").read_text().splitlines()
    header = csv_lines[0].split(",")
    assert "status" in header and "error" in header and len(csv_lines) == 1 + len(records)
    assert "NonFiniteError" in csv_lines[3]


def test_a_results_file_that_cannot_be_written_after_two_methods_keeps_those_two(
    tmp_path, capsys, monkeypatch
):
    """The disk fills up after two methods: the file keeps them, stdout shows all three."""
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B, QP_D, QP_A.replace(
        '"QP A"', '"QP E"')])), tmp_path / "out"
    replace, calls = os.replace, []

    def full_after_three(src: str, dst: str) -> None:
        calls.append(dst)
        if len(calls) > 3:  # the empty file, then one write per method
            raise OSError(28, "No space left on device")
        replace(src, dst)

    monkeypatch.setattr(report.os, "replace", full_after_three)
    code, stdout, err = run_main(["run", str(scenario), "--no-plots", "--out", str(out)], capsys)
    line = error_line(err)
    assert code == 10
    assert line == (f"clikqp: error: cannot write {out / 'metrics.json'}: No space left on "
                    f"device; 2 of 4 results kept in {out / 'metrics.json'} (marked partial)")
    assert_partial_with_two(out / "metrics.json", "running")
    assert [m for m in ("QP A", "QP B", "QP D", "QP E") if f"\n{m}  " in stdout] == [
        "QP A", "QP B", "QP D"]
    assert no_temporary_files(out)


@pytest.mark.parametrize(
    ("command", "options", "file"),
    [("run", [], "metrics.json"), ("bench", ["--quiet", "--solvers", "daqp"], "results.json")],
)
def test_an_interrupt_during_the_third_method_keeps_the_first_two(
    command, options, file, tmp_path, capsys, monkeypatch
):
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B, QP_D, QP_B.replace(
        '"QP B"', '"QP E"')])), tmp_path / "out"
    run_method, calls = bench.run_method, []

    def interrupted_third(*args: object, **kwargs: object) -> object:
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return run_method(*args, **kwargs)

    monkeypatch.setattr(bench, "run_method", interrupted_third)
    code, stdout, err = run_main([command, str(scenario), "--out", str(out), *options], capsys)
    assert code == 130 and len(calls) == 3
    assert error_line(err) == (f"clikqp: error: interrupted (SIGINT); 2 of 4 results kept in "
                               f"{out / file} (marked partial)")
    assert_partial_with_two(out / file, "interrupted")
    assert "QP A  " in stdout and "QP B  " in stdout and not list(out.glob("*.png"))
    if command == "bench":
        assert len((out / "results.csv").read_text().splitlines()) == 3


def test_a_bug_after_the_runs_is_one_internal_error_line_and_the_results_stay(
    tmp_path, capsys, monkeypatch
):
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B])), tmp_path / "out"

    def broken_table(*args: object, **kwargs: object) -> str:
        raise TypeError("unsupported format string\npassed to NoneType")

    monkeypatch.setattr(cli, "format_table", broken_table)
    code, _, err = run_main(["run", str(scenario), "--no-plots", "--out", str(out)], capsys)
    assert code == EXIT_INTERNAL_ERROR == 70
    assert error_line(err) == (
        "clikqp: error: internal error: TypeError: unsupported format string passed to "
        "NoneType (a bug in clikqp; set CLIKQP_TRACEBACK=1 to see where)")
    records, complete = read_results(out / "metrics.json")
    assert complete and [r["method"] for r in records] == ["QP A", "QP B"]


def test_a_warning_during_a_run_is_one_line(tmp_path, capsys, monkeypatch):
    scenario = write(tmp_path, with_methods([QP_A]))
    run_method = bench.run_method

    def warning_run(*args: object, **kwargs: object) -> object:
        warnings.warn("overflow encountered\nin matmul", RuntimeWarning, stacklevel=1)
        return run_method(*args, **kwargs)

    monkeypatch.setattr(bench, "run_method", warning_run)
    code, _, err = run_main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "o")],
                            capsys)
    assert code == 0
    assert err.splitlines() == [
        "clikqp: warning: RuntimeWarning: overflow encountered in matmul (test_results_kept.py:"
        f"{warning_run.__code__.co_firstlineno + 1})"]


def test_methods_whose_names_share_a_file_name_get_their_own_figures(tmp_path, capsys):
    rows = [QP_A, QP_A.replace('"QP A"', '"qp-a"'), QP_A.replace('"QP A"', '"compared"')]
    scenario, out = write(tmp_path, with_methods(rows)), tmp_path / "out"
    code, _, err = run_main(["run", str(scenario), "--format", "svg", "--out", str(out)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.glob("*.svg")) == [
        "accelerations.svg", "joints_compared.svg", "joints_compared_2.svg", "joints_qp_a.svg",
        "joints_qp_a_2.svg", "tracking.svg"]
    titles = {p.name: p.read_text() for p in out.glob("joints_*_*.svg")}
    assert "qp-a: joint variables" in titles["joints_qp_a_2.svg"]
    assert no_temporary_files(out)


def test_the_results_document_has_the_documented_keys_and_reads_the_old_list(tmp_path):
    results = ResultsFile(tmp_path / "r.json", "bench", 3, tmp_path / "r.csv")
    with pytest.raises(RuntimeError), results:
        results.add({"scenario": "s", "method": "m", "status": "ok", "error": None,
                     "max_error_m": float("nan"), "q_min_deg": np.array([1.0, np.inf]),
                     "events": [{"step": np.int64(3), "at": Path("x")}]})
        raise RuntimeError("stop")
    data = document(tmp_path / "r.json")
    assert list(data) == DOCUMENT_KEYS
    assert (data["status"], data["complete"], data["finished"]) == ("stopped", False, 1)
    assert data["records"][0]["max_error_m"] is None  # NaN is not JSON
    assert data["records"][0]["q_min_deg"] == [1.0, None]
    assert data["records"][0]["events"] == [{"step": 3, "at": "x"}]
    old = tmp_path / "old.json"
    old.write_text(json.dumps([{"method": "m"}]))
    assert read_results(old) == ([{"method": "m"}], True)
    assert read_results(tmp_path / "r.json") == (data["records"], False)


# ----------------------------------------------------------------------------------------------
# Signals and stdout, in a subprocess
# ----------------------------------------------------------------------------------------------

# The third method is slow (seconds): the signal comes while it runs, after two quick ones.
SLOW_THIRD = with_methods([
    method("free", "projected_gradient"),
    method("OM A", "projected_gradient", 'objective = "om_a"'),
    method("slow HQP", "hierarchical_qp",
           'objective = "om_a"\norder = 2\nposture_gain = 100.0\nsolver = "clarabel"\n'
           'limits = ["position", "velocity"]'),
    method("WQP", "weighted_qp", 'objective = "om_a"'),
], edited("duration = 0.05", "duration = 12.0", PREAMBLE))


def _signal_after_two(tmp_path: Path, signum: int) -> tuple[subprocess.Popen[str], Path]:
    scenario, out = write(tmp_path, SLOW_THIRD), tmp_path / "out"
    process = subprocess.Popen(
        clikqp_command("run", str(scenario), "--no-plots", "--out", str(out)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # A child started from a non-interactive shell may inherit SIGINT ignored.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if document(out / "metrics.json")["finished"] >= 2:
                break
        except (OSError, ValueError):
            pass  # not written yet
        time.sleep(0.01)
    process.send_signal(signum)
    process.wait(timeout=60)
    return process, out


@pytest.mark.parametrize(
    ("signum", "code", "said"),
    [(signal.SIGINT, 130, "interrupted (SIGINT)"), (signal.SIGTERM, 143, "terminated (SIGTERM)")],
    ids=["SIGINT", "SIGTERM"],
)
def test_a_signal_after_two_methods_leaves_them_on_disk_marked_partial(tmp_path, signum, code,
                                                                       said):
    process, out = _signal_after_two(tmp_path, signum)
    stdout, stderr = process.communicate()
    assert process.returncode == code, stderr
    assert error_line(stderr) == (f"clikqp: error: {said}; 2 of 4 results kept in "
                                  f"{out / 'metrics.json'} (marked partial)")
    records = assert_partial_with_two(out / "metrics.json", "interrupted")
    assert [r["method"] for r in records] == ["free", "OM A"]
    assert "free  " in stdout and "slow HQP" not in stdout
    assert no_temporary_files(out)


def test_stdout_closed_early_exits_141_and_every_result_is_written(tmp_path):
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B])), tmp_path / "out"
    read_end, write_end = os.pipe()
    os.close(read_end)  # as `| head -0`: the reader has gone before the first line
    try:
        done = run_clikqp("run", str(scenario), "--out", str(out), stdout=write_end)
    finally:
        os.close(write_end)
    assert done.returncode == 141
    assert error_line(done.stderr) == "clikqp: error: stdout was closed early (broken pipe)"
    records, complete = read_results(out / "metrics.json")
    assert complete and len(records) == 2
    # the figures come after the table: 2 methods, compared, tracking, accelerations
    assert len(list(out.glob("*.png"))) == 5


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_stdout_exits_10_and_every_result_is_written(tmp_path):
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B])), tmp_path / "out"
    with open("/dev/full", "w") as full:
        done = run_clikqp("bench", str(scenario), "--quiet", "--no-plots", "--solvers", "daqp",
                          "--out", str(out), stdout=full)
    assert done.returncode == 10
    assert error_line(done.stderr) == (
        "clikqp: error: cannot write to stdout: No space left on device")
    records, complete = read_results(out / "results.json")
    assert complete and len(records) == 2 and (out / "results.csv").is_file()


def test_a_closed_stdout_exits_10_and_every_result_is_written(tmp_path):
    scenario, out = write(tmp_path, with_methods([QP_A])), tmp_path / "out"
    done = run_clikqp("run", str(scenario), "--no-plots", "--out", str(out),
                      preexec_fn=lambda: os.close(1))
    assert done.returncode == 10
    assert error_line(done.stderr) == "clikqp: error: cannot write to stdout: it is closed"
    assert read_results(out / "metrics.json")[1]


def test_a_name_stdout_cannot_encode_is_escaped_not_a_traceback(tmp_path):
    scenario = write(tmp_path, edited('"paper_planar3"', '"café"', with_methods([QP_A])))
    done = run_clikqp("run", str(scenario), "--no-plots", "--out", str(tmp_path / "o"),
                      stdout=subprocess.PIPE, env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("caf\\xe9: ")


@pytest.mark.parametrize("stderr", ["full", "closed"])
def test_a_progress_bar_on_a_full_or_closed_stderr_stops_nothing(stderr, tmp_path):
    scenario, out = write(tmp_path, with_methods([QP_A, QP_B])), tmp_path / "out"
    command = clikqp_command("bench", str(scenario), "--no-plots", "--solvers", "daqp",
                             "--out", str(out))
    if stderr == "full":
        with open("/dev/full", "w") as full:
            done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=full, timeout=120,
                                  check=False)
    else:
        done = subprocess.run(command, stdout=subprocess.DEVNULL, timeout=120, check=False,
                              preexec_fn=lambda: os.close(2))
    assert done.returncode == 0
    records, complete = read_results(out / "results.json")
    assert complete and [r["status"] for r in records] == ["ok", "ok"]
