"""A metrics record (what `clikqp run` writes) as one flat table row of scalars and strings.

Whatever keys a record has flow through, none is listed here: a number, string, boolean or
None stays as it is (a non-finite number becomes None); a list becomes its JSON text under
the same key plus `<key>_count`, and when every entry is a number also `<key>_min`,
`<key>_max`, `<key>_first` and `<key>_last` (so `drift_deg_first` is the first period's
drift, `violation_deg_max` the worst joint's); a table (dict) becomes its JSON text.
"""

from __future__ import annotations

import json
from typing import Any

from clikqp.app.report import plain_value


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def flatten(record: dict[str, Any], reduce: bool = True) -> dict[str, Any]:
    """Return the record as a flat row: scalars kept, lists and tables as JSON (see module);
    without `reduce`, a list is its JSON text alone."""
    row: dict[str, Any] = {}
    for key, value in plain_value(record).items():
        if isinstance(value, list):
            row[key] = json.dumps(value, default=str)
            if not reduce:
                continue
            row[f"{key}_count"] = len(value)
            if value and all(_is_number(v) for v in value):
                row[f"{key}_min"], row[f"{key}_max"] = float(min(value)), float(max(value))
                row[f"{key}_first"], row[f"{key}_last"] = float(value[0]), float(value[-1])
        elif isinstance(value, dict):
            row[key] = json.dumps(value, default=str)
        else:
            row[key] = value
    return row
