"""The same sweep in process, on a process pool and on a Dask LocalCluster gives the same
rows; --resume finishes an interrupted sweep without recomputing what is on disk; a failing
run is a row with its error."""

import pytest

from clikqp.app.sweep import job, runner
from clikqp.app.sweep.runner import StopAfterChunks, run_sweep
from clikqp.app.sweep.store import RunStore
from tests.app.sweep.specs import TINY, timeless, tiny_spec


def _rows(out):
    return RunStore(out).read().to_pylist()


def test_in_process_pool_and_dask_give_identical_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = tiny_spec(tmp_path)
    serial = run_sweep(spec, tmp_path / "serial", runs=4, workers=1)
    pool = run_sweep(spec, tmp_path / "pool", runs=4, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = run_sweep(spec, tmp_path / "dask", runs=4, scheduler=cluster.scheduler_address)
    assert (serial.ran, pool.ran, dask.ran) == (4, 4, 4)
    expected = timeless(_rows(tmp_path / "serial"))
    assert len(expected) == 4 * len(spec.jobs) == 12
    assert all(row["status"] == "ok" for row in expected)
    assert timeless(_rows(tmp_path / "pool")) == expected
    assert timeless(_rows(tmp_path / "dask")) == expected


def test_resume_after_an_interrupt_runs_only_what_is_missing(tmp_path, monkeypatch):
    spec = tiny_spec(tmp_path)  # chunks of 2 runs
    out = tmp_path / "out"
    calls: list[int] = []

    def counted(spec_, index, skip=()):
        calls.append(index)
        return job.run_task(spec_, index, skip)

    monkeypatch.setattr(runner, "run_task", counted)
    with pytest.raises(StopAfterChunks):
        run_sweep(spec, out, runs=6, workers=1, stop_after_chunks=2)
    store = RunStore(out)
    kept = {part.name: part.stat().st_mtime_ns for part in store.parts()}
    assert len(kept) == 2 and sorted(calls) == [0, 1, 2, 3]
    with pytest.raises(Exception, match="--resume"):
        run_sweep(spec, out, runs=6, workers=1)  # rows on disk: resume or another --out
    calls.clear()
    outcome = run_sweep(spec, out, runs=6, workers=1, resume=True)
    assert sorted(calls) == [4, 5] and (outcome.skipped, outcome.ran) == (4, 2)
    assert {p.name: p.stat().st_mtime_ns for p in store.parts()[:2]} == kept
    rows = _rows(out)
    keys = [(r["run"], r["method"], r["solver"]) for r in rows]
    assert len(keys) == len(set(keys)) == 6 * 3
    calls.clear()
    assert run_sweep(spec, out, runs=6, workers=1, resume=True).ran == 0 and calls == []
    fresh = tmp_path / "fresh"
    run_sweep(spec, fresh, runs=6, workers=1)
    assert timeless(rows) == timeless(_rows(fresh))


def test_a_row_missing_from_a_run_is_run_alone(tmp_path):
    spec = tiny_spec(tmp_path)
    out = tmp_path / "out"
    store = RunStore(out)
    store.open(spec.fingerprint, spec.path, resume=False)
    store.write_chunk([r for r in job.run_task(spec, 0) if r["method"] != "OM A"])
    run_sweep(spec, out, runs=1, workers=1, resume=True)
    assert sorted(r["method"] for r in _rows(out)) == sorted(m for m, _, _ in spec.jobs)


def test_resume_refuses_the_rows_of_another_spec(tmp_path):
    spec = tiny_spec(tmp_path)
    out = tmp_path / "out"
    run_sweep(spec, out, runs=1, workers=1)
    other = tiny_spec(tmp_path, TINY.replace("seed = 7", "seed = 9"))
    with pytest.raises(Exception, match="another spec"):
        run_sweep(other, out, runs=2, workers=1, resume=True)


def test_a_failing_method_and_an_undrawable_run_are_rows_with_their_error(tmp_path, monkeypatch):
    spec = tiny_spec(tmp_path)
    real = job.run_method

    def failing(scenario, method, solver, fast=True):
        if method.name == "OM B p=6" and scenario.name.endswith("run 1"):
            raise RuntimeError("solver exploded")
        return real(scenario, method, solver, fast)

    monkeypatch.setattr(job, "run_method", failing)
    rows = job.run_task(spec, 1)
    bad = [r for r in rows if r["status"] == "failed"]
    assert len(bad) == 1 and bad[0]["method"] == "OM B p=6"
    assert bad[0]["error"] == "RuntimeError: solver exploded"
    assert bad[0]["draw_q0_deg"] and bad[0].get("max_error_m") is None
    assert all(r["max_error_m"] is not None for r in rows if r["status"] == "ok")

    unreachable = tiny_spec(tmp_path, TINY.replace("semi_axis = [0.05, 0.15]",
                                                   "semi_axis = [5.0, 6.0]"))
    out = tmp_path / "out"
    run_sweep(unreachable, out, runs=2, workers=1)
    rows = _rows(out)
    assert len(rows) == 2 * 3 and all(r["error_type"] == "DrawError" for r in rows)
    assert all(r["draw_redraws"] == 19 for r in rows)
