"""The command line, in process: `clikqp run` and `clikqp bench` on the paper's scenario files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from clikqp.app.cli import main
from clikqp.app.report import RESULTS_SCHEMA_VERSION, read_results

TASKS = Path(__file__).resolve().parents[2] / "tasks"
PLANAR = TASKS / "paper_planar3.toml"
SPATIAL = TASKS / "paper_spatial4.toml"

# A projected-gradient row, a weighted-QP row with hard bounds and a hierarchical-QP row.
RUN_METHODS = ["free", "OM A", "WQP OM A + bounds", "HQP OM A + bounds"]
BENCH_METHODS = ["OM A", "WQP OM A + bounds"]

RECORD_KEYS = {
    "method", "max_error_m", "rms_error_m", "q_min_deg", "q_max_deg", "violation_deg",
    "min_margin", "drift_deg", "path_length_deg", "step_time_median_us", "step_time_p95_us",
}


def table_rows(stdout: str, methods: list[str]) -> dict[str, list[str]]:
    """Return, for each method, the table lines that start with its name and a column gap."""
    lines = stdout.splitlines()
    return {m: [line for line in lines if line.startswith(m + "  ")] for m in methods}


def test_run_prints_one_row_per_method_and_writes_metrics_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(PLANAR), "--out", str(out), "--methods", *RUN_METHODS])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""
    rows = table_rows(captured.out, RUN_METHODS)
    assert all(len(found) == 1 for found in rows.values()), rows
    document = json.loads((out / "metrics.json").read_text())
    assert document["schema_version"] == RESULTS_SCHEMA_VERSION
    assert (document["command"], document["status"], document["complete"]) == (
        "run", "finished", True)
    assert (document["planned"], document["finished"], document["failed"]) == (4, 4, 0)
    records = document["records"]
    assert [r["method"] for r in records] == RUN_METHODS
    assert all(r["status"] == "ok" and r["error"] is None for r in records)
    for record in records:
        assert RECORD_KEYS <= set(record), RECORD_KEYS - set(record)
        assert len(record["q_min_deg"]) == 3 and len(record["violation_deg"]) == 3
        assert record["max_error_m"] < 1e-2
    figures = sorted(p.name for p in out.glob("*.png"))
    assert "tracking.png" in figures and "joints_compared.png" in figures
    assert {"joints_free.png", "joints_om_a.png"} <= set(figures)
    for figure in out.glob("*.png"):
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figure


def test_run_without_plots_writes_metrics_only(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(PLANAR), "--out", str(out), "--no-plots", "--methods", "OM B p=6"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert len(table_rows(captured.out, ["OM B p=6"])["OM B p=6"]) == 1
    records, complete = read_results(out / "metrics.json")
    assert complete and [r["method"] for r in records] == ["OM B p=6"]
    assert list(out.glob("*.png")) == []


def test_run_rejects_a_method_the_file_does_not_list(tmp_path, capsys):
    code = main(["run", str(PLANAR), "--out", str(tmp_path), "--no-plots", "--methods", "nope"])
    err = capsys.readouterr().err
    assert code != 0
    assert err.startswith("clikqp: error: ") and err.count("\n") == 1
    assert "nope" in err


def test_bench_writes_one_record_per_scenario_method_and_solver(tmp_path, capsys):
    solvers = ["daqp", "quadprog"]
    out = tmp_path / "bench"
    code = main([
        "bench", str(PLANAR), str(SPATIAL), "--solvers", *solvers, "--no-plots", "--quiet",
        "--out", str(out), "--methods", *BENCH_METHODS,
    ])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""  # --quiet: no progress bar
    records, complete = read_results(out / "results.json")
    assert complete
    # Projected gradient runs once (numpy); each QP method once per solver.
    expected = {
        (scenario, method, solver)
        for scenario in ("paper_planar3", "paper_spatial4")
        for method, method_solvers in (("OM A", ["numpy"]), ("WQP OM A + bounds", solvers))
        for solver in method_solvers
    }
    assert {(r["scenario"], r["method"], r["solver"]) for r in records} == expected
    assert len(records) == len(expected)
    with (out / "results.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {(r["scenario"], r["method"], r["solver"]) for r in rows} == expected
    for record in records:
        assert RECORD_KEYS <= set(record)
        assert max(record["violation_deg"]) == 0.0
    assert list(out.glob("*.png")) == []
