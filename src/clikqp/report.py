"""Text tables of metrics records, one row per method (and solver)."""

from __future__ import annotations

from collections.abc import Sequence

COLUMNS = (
    ("method", "method", "{}"),
    ("solver", "solver", "{}"),
    ("max err mm", "max_error_m", "mm"),
    ("rms err mm", "rms_error_m", "mm"),
    ("beyond limits deg", "violation_deg", "violation"),
    ("min margin", "min_margin", "{:+.3f}"),
    ("drift/period deg", "drift_deg", "list"),
    ("path deg", "path_length_deg", "{:.0f}"),
    ("max step deg", "max_step_deg", "{:.3f}"),
    ("chatter", "chatter_count", "{}"),
    ("events", "events", "count"),
    ("median us", "step_time_median_us", "{:.1f}"),
    ("p95 us", "step_time_p95_us", "{:.1f}"),
)


def _cell(record: dict, key: str, fmt: str) -> str:
    value = record.get(key)
    if fmt == "mm":
        return "-" if value is None else f"{1e3 * value:.4f}"
    if fmt == "violation":
        worst = [(v, i) for i, v in enumerate(value or []) if v > 0.0]
        return "none" if not worst else " ".join(f"q{i + 1}:{v:.1f}" for v, i in worst)
    if fmt == "list":
        return " ".join(f"{v:.3g}" for v in value) if value else "-"
    if fmt == "count":
        return str(len(value or []))
    return fmt.format(value) if value is not None else "-"


def _rows(records: Sequence[dict], with_scenario: bool) -> list[list[str]]:
    columns = list(COLUMNS)
    if with_scenario:
        columns.insert(0, ("scenario", "scenario", "{}"))
    rows = [[title for title, _, _ in columns]]
    rows += [[_cell(r, key, fmt) for _, key, fmt in columns] for r in records]
    return rows


def format_table(records: Sequence[dict], with_scenario: bool = False) -> str:
    """Return a fixed-width text table of metrics records, one line per record."""
    rows = _rows(records, with_scenario)
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def format_markdown(records: Sequence[dict], with_scenario: bool = False) -> str:
    """Return the same table as GitHub Markdown."""
    rows = _rows(records, with_scenario)
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    out += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    return "\n".join(out)
