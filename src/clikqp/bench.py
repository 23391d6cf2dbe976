"""The comparison behind `clikqp bench`: every scenario x method x solver, one record each."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from pathlib import Path

from clikqp.methods import run_method
from clikqp.plots import plot_metric_bars, plot_solver_times
from clikqp.scenario import MethodSpec, Scenario

Job = tuple[Scenario, MethodSpec, str]


def run_bench(jobs: Sequence[Job], progress: Callable[[int], object] | None = None) -> list[dict]:
    """Return one metrics record per (scenario, method, solver) job, in order."""
    records = []
    for scenario, spec, solver in jobs:
        _, metrics = run_method(scenario, spec, solver)
        records.append({"scenario": scenario.name, **metrics})
        if progress is not None:
            progress(1)
    return records


def write_results(records: Sequence[dict], out: Path, fmt: str, plot: bool = True) -> list[Path]:
    """Write results.json, results.csv (lists joined by ';') and figures; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "results.json"
    json_path.write_text(json.dumps(list(records), indent=2) + "\n")
    csv_path = out / "results.csv"
    keys = list(records[0]) if records else []
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        for record in records:
            writer.writerow({k: _csv_value(record[k]) for k in keys})
    written = [json_path, csv_path]
    if plot and records:
        # Methods compared with one solver each (the first listed): solvers get their own map.
        first: dict[tuple[str, str], dict] = {}
        for r in records:
            first.setdefault((r["scenario"], r["method"]), r)
        written.append(plot_metric_bars(
            list(first.values()),
            [("max_error_m", "max tracking error (m)"),
             ("min_margin", "smallest margin to a limit (range fraction)"),
             ("path_length_deg", "joint path length (deg)"),
             ("step_time_median_us", "median step time (us)")],
            "clikqp bench: methods and solvers compared",
            out / f"comparison.{fmt}",
        ))
        if any(r["solver"] != "numpy" for r in records):
            written.append(plot_solver_times(records, out / f"solver_times.{fmt}"))
    return written


def _csv_value(value: object) -> object:
    if isinstance(value, list):
        return ";".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in value)
    return value
