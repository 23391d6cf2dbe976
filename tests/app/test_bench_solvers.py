"""`clikqp bench` compares every installed solver by default; a missing one is said loudly."""

from __future__ import annotations

import clikqp.app.cli as cli
from clikqp.app.report import read_results
from clikqp.qp import SOLVERS, available_solvers
from tests.app.cli_helpers import method, run_main, with_methods, write

# Two rows of the 50-step paper scenario: the projected gradient (numpy) and a bounded QP, in
# a file whose own `solvers` list names daqp alone (it serves `clikqp run`).
ROWS = [method("OM A", "projected_gradient", 'objective = "om_a"'),
        method("WQP OM A + bounds", "weighted_qp",
               'objective = "om_a"\norder = 2\nlimits = ["position", "velocity"]')]


def scenario(tmp_path):
    text = with_methods(ROWS)
    assert 'solvers = ["daqp"]' in text  # the paper file's own list
    return write(tmp_path, text)


def bench(tmp_path, capsys, *options):
    path = scenario(tmp_path)
    out = tmp_path / "bench"
    code, stdout, stderr = run_main(
        ["bench", str(path), "--no-plots", "--quiet", "--out", str(out), *options], capsys)
    records, complete = read_results(out / "results.json")
    assert complete
    return code, stdout, stderr, records


def test_bench_without_solvers_runs_each_qp_method_on_every_installed_solver(tmp_path, capsys):
    code, stdout, stderr, records = bench(tmp_path, capsys)
    assert code == 0, stderr
    installed = available_solvers()
    assert set(installed) == set(SOLVERS)  # this environment has them all: nothing to say
    assert "not installed" not in stdout and stderr == ""
    qp = [r["solver"] for r in records if r["method"] == "WQP OM A + bounds"]
    assert qp == installed  # in registry order, not the file's ["daqp"]
    assert [r["solver"] for r in records if r["method"] == "OM A"] == ["numpy"]
    assert all(r["status"] == "ok" for r in records)


def test_bench_solvers_still_picks_and_run_still_uses_the_files_list(tmp_path, capsys):
    code, _, stderr, records = bench(tmp_path, capsys, "--solvers", "quadprog")
    assert code == 0, stderr
    assert [r["solver"] for r in records if r["method"] == "WQP OM A + bounds"] == ["quadprog"]
    out = tmp_path / "run"
    code, _, stderr = run_main(["run", str(scenario(tmp_path)), "--no-plots", "--out",
                                str(out), "--methods", "WQP OM A + bounds"], capsys)
    assert code == 0, stderr
    records, _ = read_results(out / "metrics.json")
    assert [r["solver"] for r in records] == ["daqp"]


def test_a_registered_solver_that_is_not_installed_is_reported_not_skipped_silently(
    tmp_path, capsys, monkeypatch
):
    installed = [name for name in available_solvers() if name != "piqp"]
    monkeypatch.setattr(cli, "available_solvers", lambda: list(installed))
    code, stdout, stderr, records = bench(tmp_path, capsys)
    assert code == 0, stderr
    warning = ("QP solvers not installed, not compared: piqp (package piqp); install them to "
               "compare them too")
    assert f"WARNING: {warning}" in stdout
    assert stderr.startswith("clikqp: warning: UserWarning: " + warning), stderr
    assert [r["solver"] for r in records if r["method"] == "WQP OM A + bounds"] == installed
