"""A sweep at its edges: sizes refused up front, damaged files recomputed exactly, Dask
scheduler addresses checked before connecting."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest

from clikqp.app.sweep import limits
from clikqp.app.sweep.limits import check_run_count, memory_limit_bytes
from clikqp.app.sweep.runner import check_scheduler, run_sweep, scheduler_schemes
from clikqp.app.sweep.store import RunStore
from clikqp.app.sweep.summary import MEDIANS
from clikqp.errors import DamagedFileError, SizeLimitError, UsageError
from tests.app.sweep.specs import timeless, tiny_spec


def test_the_memory_limit_is_half_of_the_physical_memory():
    with open("/proc/meminfo") as handle:
        total_kib = int(next(line for line in handle if line.startswith("MemTotal")).split()[1])
    assert abs(memory_limit_bytes() - total_kib * 1024 // 2) < 8 * 1024**2  # meminfo rounds


def test_runs_and_bootstrap_are_refused_just_past_their_limits(tmp_path, monkeypatch):
    spec = tiny_spec(tmp_path)
    jobs = len(spec.jobs)
    monkeypatch.setattr(limits, "memory_limit_bytes", lambda: 1000 * jobs * limits.ROW_BYTES)
    check_run_count(spec, 1000, flag=True)  # exactly at the limit
    with pytest.raises(SizeLimitError) as info:
        check_run_count(spec, 1001, flag=True)
    assert info.value.where == "--runs" and info.value.value == 1001
    assert f"1001 runs x {jobs} jobs = {1001 * jobs} rows" in str(info.value)
    assert "at most 1000 runs fit" in str(info.value)
    with pytest.raises(SizeLimitError, match=r"field 'runs'"):
        check_run_count(spec, 1001, flag=False)
    rows = 10 * jobs
    most = limits.MAX_RESAMPLED_VALUES // (rows * len(MEDIANS))
    spec.summary = type(spec.summary)(bootstrap=most)
    check_run_count(spec, 10, flag=False)
    spec.summary = type(spec.summary)(bootstrap=most + 1)
    with pytest.raises(SizeLimitError, match=rf"at most {most} resamples for 10 runs"):
        check_run_count(spec, 10, flag=False)


def test_workers_beyond_the_memory_are_refused(tmp_path, monkeypatch):
    spec = tiny_spec(tmp_path)
    monkeypatch.setattr(limits, "memory_limit_bytes", lambda: 4 * limits.WORKER_BYTES)
    check_run_count(spec, 2, flag=True, workers=4)
    with pytest.raises(SizeLimitError, match=r"^--workers: 5 is too large: 5 processes"):
        check_run_count(spec, 2, flag=True, workers=5)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "localhost:8786",
                                     "tls://[::1]:8786", "ws://host.example:1"])
def test_a_well_formed_scheduler_address_is_accepted(address):
    assert check_scheduler(address) == address


def test_the_accepted_schemes_are_dasks_but_inproc():
    from distributed.comm.registry import backends

    assert set(scheduler_schemes()) == set(backends) - {"inproc"}
    assert "tcp" in scheduler_schemes()
    with pytest.raises(UsageError, match="schemes: " + ", ".join(scheduler_schemes())):
        check_scheduler("udp://host:1")


def _run(spec, out, **options):
    return run_sweep(spec, out, 4, workers=1, **options)


def test_recompute_damaged_reruns_exactly_the_damaged_chunks_runs(tmp_path):
    spec = tiny_spec(tmp_path)
    reference, out = tmp_path / "reference", tmp_path / "out"
    _run(spec, reference)
    _run(spec, out)
    parts = RunStore(out).parts()
    assert len(parts) == 2  # chunks of 2 runs
    for part in parts:  # each chunk records the spec it is of
        assert pq.read_schema(part).metadata[b"clikqp.fingerprint"] == spec.fingerprint.encode()
    lost = {row["run"] for row in pq.read_table(parts[1]).to_pylist()}
    parts[1].write_bytes(parts[1].read_bytes()[:100])
    with pytest.raises(DamagedFileError) as info:
        _run(spec, out, resume=True)
    assert info.value.paths == [str(parts[1])]
    outcome = _run(spec, out, recompute_damaged=True)
    assert outcome.ran == len(lost) == 2 and outcome.skipped == 2
    assert (out / "damaged" / parts[1].name).is_file()
    assert timeless(RunStore(out).read().to_pylist()) == timeless(
        RunStore(reference).read().to_pylist())


def test_more_workers_than_runs_to_do_start_one_process_per_run(tmp_path):
    from clikqp.app.sweep.runner import executor

    spec = tiny_spec(tmp_path)
    results, described = executor(spec, [(0, frozenset())], 8, None)
    assert described == "1 process (in process)"
    rows = list(results)
    assert len(rows) == 1 and {row["run"] for row in rows[0]} == {0}
