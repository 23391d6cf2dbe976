"""summary.md: a sweep's summary as Markdown tables, and the CSV files beside it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from clikqp.app.report import records_csv, write_text_atomic
from clikqp.app.sweep.spec import SweepSpec
from clikqp.app.sweep.summary import RATES, Summary

# Columns of the Markdown table: (title, key in the summary row, scale, digits).
MEDIAN_COLUMNS = (
    ("drift p1 (deg)", "drift_deg_first", 1.0, 3),
    ("drift p2 (deg)", "drift_deg_last", 1.0, 3),
    ("min margin", "min_margin", 1.0, 3),
    ("max error (mm)", "max_error_m", 1e3, 3),
    ("path (deg)", "path_length_deg", 1.0, 0),
    ("max step (deg)", "max_step_deg", 1.0, 3),
    ("step (us)", "step_time_median_us", 1.0, 1),
)


def _number(value: float, digits: int) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def _median(row: dict[str, Any], key: str, scale: float, digits: int) -> str:
    median = row[f"{key}_median"]
    if median is None or math.isnan(median):
        return "-"
    low, high = (scale * row[f"{key}_low"], scale * row[f"{key}_high"])
    return f"{_number(scale * median, digits)} [{_number(low, digits)}, {_number(high, digits)}]"


def _rate(row: dict[str, Any], name: str) -> str:
    if row[f"{name}_n"] == 0:
        return "-"
    rate, low, high = (100 * row[f"{name}_{k}"] for k in ("rate", "low", "high"))
    return f"{rate:.1f} [{low:.1f}, {high:.1f}]"


def markdown(summary: Summary, spec: SweepSpec) -> str:
    """Return summary.md: the verdicts, rates (%) and medians per group, the comparisons."""
    o = spec.summary
    lines = [
        f"# Sweep {spec.name}: {summary.runs} runs, seed {spec.seed}", "",
        spec.description, "",
        "## The paper's claims over random cases", "",
        "| arm | claim | verdict | evidence |", "|---|---|---|---|",
    ]
    lines += [f"| {v.arm} | {v.claim} | **{v.verdict}** | {v.detail} |" for v in summary.verdicts]
    lines += [
        "", "## Rates (% of runs, Wilson 95 % interval)", "",
        f"Limit violation: a joint more than {o.violation_deg} deg past a limit; tracking "
        f"failure: max error above {1e3 * o.tracking_failure_m:g} mm; singular crossing: "
        f"manipulability below {o.singular_manipulability:g}; chatter: any zig-zag; "
        "penetration: a step in collision.", "",
        "| arm | method | solver | runs | failed | " + " | ".join(
            name.replace("_", " ") for name, _, _ in RATES) + " |",
        "|---|---|---|---|---|" + "---|" * len(RATES),
    ]
    for row in summary.rows:
        lines.append(f"| {row['arm']} | {row['method']} | {row['solver']} | {row['runs']} | "
                     f"{row['failed']} | " + " | ".join(_rate(row, n) for n, _, _ in RATES)
                     + " |")
    lines += [
        "", f"## Medians (95 % percentile-bootstrap interval, {o.bootstrap} resamples)", "",
        "| arm | method | solver | " + " | ".join(t for t, _, _, _ in MEDIAN_COLUMNS) + " |",
        "|---|---|---|" + "---|" * len(MEDIAN_COLUMNS),
    ]
    for row in summary.rows:
        lines.append(f"| {row['arm']} | {row['method']} | {row['solver']} | " + " | ".join(
            _median(row, key, scale, d) for _, key, scale, d in MEDIAN_COLUMNS) + " |")
    if summary.pairs:
        lines += ["", "## Which objective keeps the larger smallest margin", "",
                  "Fraction of the runs both finished in which the row's method keeps the "
                  "larger smallest margin than the column's (a tie counts one half), Wilson "
                  "95 % interval.", ""]
        for arm in dict.fromkeys(p["arm"] for p in summary.pairs):
            mine = [p for p in summary.pairs if p["arm"] == arm]
            names = list(dict.fromkeys(p["method"] for p in mine))
            cell = {(p["method"], p["against"]): p for p in mine}
            lines += [f"**{arm}**", "", "| | " + " | ".join(names) + " |",
                      "|---|" + "---|" * len(names)]
            for a in names:
                cells = []
                for b in names:
                    p = cell.get((a, b))
                    cells.append("-" if p is None else
                                 f"{p['larger_margin']:.2f} [{p['low']:.2f}, {p['high']:.2f}]")
                lines.append(f"| {a} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_summary(summary: Summary, spec: SweepSpec, out: Path) -> list[Path]:
    """Write summary.csv, pairwise.csv and summary.md into `out`; return their paths."""
    paths = [out / "summary.csv", out / "pairwise.csv", out / "summary.md"]
    write_text_atomic(paths[0], records_csv(summary.rows))
    write_text_atomic(paths[1], records_csv(summary.pairs))
    write_text_atomic(paths[2], markdown(summary, spec))
    return paths
