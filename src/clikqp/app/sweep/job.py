"""One run of a sweep: draw it, read it as a scenario, run every method x solver, one row each.

`run_task(spec, index)` is the task a local process or a Dask worker runs: it gets the spec
and the run index only, builds everything itself and never raises (an error becomes the
row's `status` "failed", `error` and `error_type`, with the drawn parameters).
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Collection
from pathlib import Path
from typing import Any

from clikqp.app.methods import method_solvers, run_method
from clikqp.app.scenario import MethodSpec, parse_scenario
from clikqp.app.sweep.draw import arm_of, draw_run
from clikqp.app.sweep.records import flatten
from clikqp.app.sweep.spec import SweepSpec

Key = tuple[int, str, str]  # (run, method, solver): what identifies a row


def _method_columns(spec: MethodSpec) -> dict[str, Any]:
    """Return what the summary needs to know of a method: its first objective, p, k_p."""
    first = spec.objectives[0] if spec.objectives else None
    return {"objective": spec.objective,
            "objective_p": None if first is None else first.params.get("p"),
            "posture_gain": spec.posture_gain}


def _failure(exc: BaseException) -> dict[str, Any]:
    if os.environ.get("CLIKQP_TRACEBACK"):
        traceback.print_exc()
    return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
            "error_type": type(exc).__name__}


def run_task(
    spec: SweepSpec, index: int, skip: Collection[tuple[str, str]] = ()
) -> list[dict[str, Any]]:
    """Return the rows of run `index`: one per (method, solver) not in `skip`, in the
    spec's order; a run that cannot be drawn or read gives a failed row per job."""
    base: dict[str, Any] = {"run": index, "arm": arm_of(spec, index).name}
    try:
        draw = draw_run(spec, index)
        scenario = parse_scenario(draw.document, Path(spec.path))
    except Exception as exc:  # a row per job, never a lost run
        params = getattr(exc, "params", {})
        failure = _failure(exc)
        return [{**base, "method": method, "resolver": resolver, "solver": solver,
                 **failure, **flatten(params, reduce=False)}
                for method, resolver, solver in spec.jobs if (method, solver) not in skip]
    params = flatten(draw.params, reduce=False)
    rows = []
    for method in scenario.methods:
        for solver in method_solvers(scenario, method):
            if (method.name, solver) in skip:
                continue
            row = {**base, "method": method.name, "resolver": method.resolver,
                   "solver": solver, **_method_columns(method)}
            try:
                _, record = run_method(scenario, method, solver)
            except Exception as exc:  # recorded, the run's other methods go on
                row.update({**_failure(exc), **params})
            else:
                row.update({"status": "ok", "error": None, "error_type": None, **params})
                row.update({k: v for k, v in flatten(record).items() if k not in row})
            rows.append(row)
    return rows
