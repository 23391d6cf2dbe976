"""A sweep's statistics: per arm, method and solver, rates and medians with 95 % intervals,
pairwise comparisons of the paper's objectives and a verdict on each of the paper's claims.

Thresholds are the spec's `[summary]` (defaults in docs/sweep.md): a run *violates a limit*
when a joint goes more than `violation_deg` past it, *fails to track* when its max error
exceeds `tracking_failure_m`, *crosses a singularity* when its smallest manipulability is
below `singular_manipulability` (where recorded), *chatters* when `chatter_count` > 0 and
*penetrates* when `collision_steps` > 0 (where the scenario has collision geometry). Rates
have Wilson score intervals; medians percentile-bootstrap intervals (`bootstrap` resamples,
seeded from the spec's seed). A path *closes* in a period when that period's drift is below
`closed_deg`; a claim about a rate *holds* when the interval's low end is at least
`claim_rate`, *does not hold* when its high end is below it, and is *undecided* otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from clikqp.app.sweep.spec import SummaryOptions, SweepSpec
from clikqp.app.sweep.stats import bootstrap_median, wilson

Test = Callable[[np.ndarray, SummaryOptions], np.ndarray]
RATES: tuple[tuple[str, str, Test], ...] = (
    ("limit_violation", "violation_deg_max", lambda x, o: x > o.violation_deg),
    ("tracking_failure", "max_error_m", lambda x, o: x > o.tracking_failure_m),
    ("singular_crossing", "min_manipulability", lambda x, o: x < o.singular_manipulability),
    ("chatter", "chatter_count", lambda x, o: x > 0),
    ("penetration", "collision_steps", lambda x, o: x > 0),
)
MEDIANS = ("drift_deg_first", "drift_deg_last", "min_margin", "max_error_m",
           "path_length_deg", "max_step_deg", "step_time_median_us")
PAPER_OBJECTIVES = ("om_a", "om_b")


class Columns:
    """A sweep's rows as columns: numbers as float arrays (NaN where missing or None)."""

    def __init__(self, columns: dict[str, list[Any]]) -> None:
        self.raw = columns
        self.size = len(next(iter(columns.values()), []))

    @classmethod
    def from_rows(cls, rows: Sequence[dict[str, Any]]) -> Columns:
        """Return the columns of rows (dicts; a key a row lacks is None there)."""
        names = list(dict.fromkeys(key for row in rows for key in row))
        return cls({name: [row.get(name) for row in rows] for name in names})

    def text(self, name: str) -> np.ndarray:
        """Return a column as an object array (None where missing)."""
        return np.array(self.raw.get(name, [None] * self.size), dtype=object)

    def numbers(self, name: str) -> np.ndarray:
        """Return a column as floats (NaN for None, a missing column is all NaN)."""
        values = self.raw.get(name)
        if values is None:
            return np.full(self.size, np.nan)
        return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


@dataclass(frozen=True)
class Group:
    """The rows of one arm, method and solver."""

    arm: str
    method: str
    solver: str
    mask: np.ndarray
    objective: str
    p: float
    posture_gain: float


def groups(columns: Columns, spec: SweepSpec) -> list[Group]:
    """Return the groups present, arms in the spec's order, methods in the jobs' order."""
    arm, method, solver = (columns.text(k) for k in ("arm", "method", "solver"))
    objective, p, posture = (columns.text("objective"), columns.numbers("objective_p"),
                             columns.numbers("posture_gain"))
    found = []
    for arm_spec in spec.arms:
        for name, _, solver_name in spec.jobs:
            mask = (arm == arm_spec.name) & (method == name) & (solver == solver_name)
            if not mask.any():
                continue
            ok = mask & (columns.text("status") == "ok")
            first = int(np.flatnonzero(ok)[0]) if ok.any() else int(np.flatnonzero(mask)[0])
            found.append(Group(arm_spec.name, name, solver_name, mask,
                               str(objective[first]), float(p[first]),
                               float(np.nan_to_num(posture[first]))))
    return found


def _seed(spec: SweepSpec, *parts: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([spec.seed, *parts])))


def group_row(columns: Columns, group: Group, spec: SweepSpec, number: int) -> dict[str, Any]:
    """Return one summary row: counts, rates with Wilson intervals, medians with bootstrap
    intervals, for the group's successful runs."""
    ok = group.mask & (columns.text("status") == "ok")
    row: dict[str, Any] = {"arm": group.arm, "method": group.method, "solver": group.solver,
                           "runs": int(group.mask.sum()), "failed": int((group.mask & ~ok).sum())}
    options = spec.summary
    for name, column, test in RATES:
        values = columns.numbers(column)[ok]
        present = values[np.isfinite(values)]
        rate, low, high = wilson(float(test(present, options).sum()), present.size)
        row.update({f"{name}_n": present.size, f"{name}_rate": rate, f"{name}_low": low,
                    f"{name}_high": high})
    for m, column in enumerate(MEDIANS):
        median, low, high = bootstrap_median(
            columns.numbers(column)[ok], _seed(spec, number, m), options.bootstrap
        )
        row.update({f"{column}_median": median, f"{column}_low": low, f"{column}_high": high})
    return row


def compared(found: Sequence[Group], options: SummaryOptions) -> list[Group]:
    """Return the groups whose margins are compared pairwise: `[summary] compare`, or else
    the paper's objectives (OM A, OM B) without posture term, in the projected gradient."""
    if options.compare:
        return [g for name in options.compare for g in found if g.method == name]
    return [g for g in found if g.objective in PAPER_OBJECTIVES and g.posture_gain == 0.0
            and g.solver == "numpy"]


def _by_run(columns: Columns, group: Group, column: str) -> dict[int, float]:
    ok = group.mask & (columns.text("status") == "ok")
    values, runs = columns.numbers(column), columns.numbers("run")
    return {int(r): float(v) for r, v in zip(runs[ok], values[ok], strict=True)
            if np.isfinite(v)}


def pairwise(columns: Columns, found: Sequence[Group], options: SummaryOptions) -> list[dict]:
    """Return, per arm and ordered pair (A, B) of compared groups, the fraction of the runs
    both finished in which A keeps the larger smallest margin (a tie counts one half) and
    its Wilson interval."""
    rows = []
    chosen = compared(found, options)
    for a in chosen:
        margins_a = _by_run(columns, a, "min_margin")
        for b in chosen:
            if b is a or b.arm != a.arm:
                continue
            margins_b = _by_run(columns, b, "min_margin")
            common = sorted(set(margins_a) & set(margins_b))
            ties = sum(margins_a[r] == margins_b[r] for r in common)
            wins = sum(margins_a[r] > margins_b[r] for r in common) + 0.5 * ties
            rate, low, high = wilson(wins, len(common))
            rows.append({"arm": a.arm, "method": a.method, "against": b.method,
                         "runs": len(common), "ties": ties, "larger_margin": rate, "low": low,
                         "high": high})
    return rows


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper, on one arm: "holds", "does not hold" or "undecided", and why."""

    arm: str
    claim: str
    verdict: str
    detail: str


def _rate_verdict(rates: Sequence[tuple[str, float, float, float, int]], level: float) -> str:
    if not rates:
        return "undecided"
    if all(low >= level for _, _, low, _, _ in rates):
        return "holds"
    if any(high < level for _, _, _, high, _ in rates):
        return "does not hold"
    return "undecided"


def _percent(rate: float, low: float, high: float) -> str:
    if math.isnan(rate):
        return "-"
    return f"{100 * rate:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def _closing(columns: Columns, groups_: Sequence[Group], column: str,
             options: SummaryOptions) -> list[tuple[str, float, float, float, int]]:
    """Return (method, rate, low, high, n): how often the period's drift is below closed_deg."""
    rates = []
    count = columns.numbers("drift_deg_count")
    for g in groups_:
        ok = g.mask & (columns.text("status") == "ok")
        if column == "drift_deg_last":
            ok &= count >= 2  # a second period exists
        values = columns.numbers(column)[ok]
        values = values[np.isfinite(values)]
        rate, low, high = wilson(float((values < options.closed_deg).sum()), values.size)
        rates.append((g.method, rate, low, high, values.size))
    return rates


def verdicts(
    columns: Columns, found: Sequence[Group], pairs: Sequence[dict], spec: SweepSpec
) -> list[Verdict]:
    """Return a verdict per arm on each of the paper's three claims (see the module)."""
    options, result = spec.summary, []
    for arm in dict.fromkeys(g.arm for g in found):
        mine = [g for g in found if g.arm == arm]
        chosen = compared(mine, options)  # the paper's objectives
        best = [g for g in chosen if g.objective == "om_b" and g.p == 6.0]
        claim = "OM B p = 6 keeps the joints farthest from their limits"
        if best:
            duels = [p for p in pairs if p["arm"] == arm and p["method"] == best[0].method]
            ahead = all(p["low"] > 0.5 for p in duels)
            behind = [p for p in duels if p["high"] < 0.5]
            word = "holds" if duels and ahead else "does not hold" if behind else "undecided"
            detail = "; ".join(f"larger margin than {p['against']} in "
                               f"{_percent(p['larger_margin'], p['low'], p['high'])} of "
                               f"{p['runs']} runs ({p['ties']} ties)" for p in duels)
            result.append(Verdict(arm, claim, word, f"{best[0].method}: {detail}"))
        rates = _closing(columns, chosen, "drift_deg_last", options)
        result.append(Verdict(
            arm, "the second period repeats the first", _rate_verdict(rates, options.claim_rate),
            f"period-2 drift below {options.closed_deg} deg: " + "; ".join(
                f"{m} {_percent(r, lo, hi)} of {n}" for m, r, lo, hi, n in rates),
        ))
        repeatable = [g for g in mine if g.posture_gain > 0.0]
        rates = _closing(columns, repeatable, "drift_deg_first", options)
        result.append(Verdict(
            arm, "the repeatable method closes the joint path from the first period",
            _rate_verdict(rates, options.claim_rate),
            f"period-1 drift below {options.closed_deg} deg: " + "; ".join(
                f"{m} {_percent(r, lo, hi)} of {n}" for m, r, lo, hi, n in rates),
        ))
    return result


@dataclass
class Summary:
    """A sweep's summary: one row per group, the pairwise comparisons and the verdicts."""

    rows: list[dict[str, Any]]
    pairs: list[dict[str, Any]]
    verdicts: list[Verdict]
    runs: int


def summarize(columns: Columns, spec: SweepSpec) -> Summary:
    """Return the summary of a sweep's rows (see the module for every threshold)."""
    found = groups(columns, spec)
    rows = [group_row(columns, g, spec, i) for i, g in enumerate(found)]
    pairs = pairwise(columns, found, spec.summary)
    runs = len(set(columns.numbers("run").tolist())) if columns.size else 0
    return Summary(rows, pairs, verdicts(columns, found, pairs, spec), runs)
