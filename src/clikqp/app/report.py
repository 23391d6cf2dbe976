"""Text tables of metrics records, one row per method (and solver), and results files on disk."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from clikqp.errors import ClikqpError, OutputError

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
# Shown when some record has a value: criteria that not every scenario has.
OPTIONAL_COLUMNS = (
    ("min manip", "min_manipulability", "{:.3g}"),
    ("min dist mm", "min_distance_m", "{:+.4g}mm"),
    ("collisions", "collision_steps", "{}"),
)


NAME_KEYS = ("scenario", "method", "solver")


def _cell(record: dict, key: str, fmt: str) -> str:
    value = record.get(key)
    if fmt == "status":
        error = record.get("error") or {}
        where = f" at step {error['step']}" if error.get("step") is not None else ""
        return f"failed: {error.get('type', '?')}{where}" if value == "failed" else "ok"
    if record.get("status") == "failed" and key not in NAME_KEYS:
        return "-"
    if fmt == "mm":
        return "-" if value is None else f"{1e3 * value:.4f}"
    if fmt.endswith("mm"):
        return "-" if value is None else fmt[:-2].format(1e3 * value)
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
    columns[-2:-2] = [column for column in OPTIONAL_COLUMNS
                      if any(r.get(column[1]) is not None for r in records)]
    if with_scenario:
        columns.insert(0, ("scenario", "scenario", "{}"))
    if any(r.get("status") == "failed" for r in records):
        columns.append(("status", "status", "status"))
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


# ----------------------------------------------------------------------------------------------
# Results on disk: written atomically, kept up to date while a command runs
# ----------------------------------------------------------------------------------------------

# Version 1 was a bare list of records; version 2 wraps it (see README, "metrics.json").
RESULTS_SCHEMA_VERSION = 2


def describe_os_error(exc: OSError) -> str:
    """Return the cause of an OS error in words ('Permission denied'), without the errno."""
    return exc.strerror or str(exc) or type(exc).__name__


@contextmanager
def atomic_path(path: Path, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to `path`; on success rename it onto `path` (os.replace).

    A reader, an interrupt or a crash sees the old file or the new one, never half of one.
    `keep_suffix` ends the temporary name with `path`'s suffix, for writers that read the
    format from it (Pillow, ffmpeg).
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    if keep_suffix:
        tmp = tmp.with_name(f"{tmp.name}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {describe_os_error(exc)}", path) from exc
    finally:
        with suppress(OSError):
            tmp.unlink()


def write_text_atomic(path: Path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically, flushed to disk; raise OutputError naming it."""
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())


def prepare_output_dir(out: Path) -> Path:
    """Create the folder `out` and check that a file can be written in it; raise OutputError."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise OutputError(f"output folder {out}: exists and is not a folder", out) from exc
    except OSError as exc:
        reason = describe_os_error(exc)
        raise OutputError(f"cannot create the output folder {out}: {reason}", out) from exc
    if not out.is_dir():
        raise OutputError(f"output folder {out}: exists and is not a folder", out)
    try:
        handle, probe = tempfile.mkstemp(dir=out, prefix=".clikqp-write-test-")
        os.close(handle)
        os.unlink(probe)
    except OSError as exc:
        reason = describe_os_error(exc)
        raise OutputError(f"output folder {out} is not writable: {reason}", out) from exc
    return out


def plain_value(value: Any) -> Any:
    """Return `value` as plain JSON data: numpy values as Python ones, every non-finite float
    as None (JSON has no NaN or inf)."""
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy arrays and scalars
        value = value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): plain_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain_value(v) for v in value]
    return value


def _csv_value(value: object) -> object:
    if isinstance(value, dict):
        return json.dumps(value)
    if isinstance(value, list):
        return ";".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in value)
    return value


def records_csv(records: Sequence[dict]) -> str:
    """Return records as CSV: every key any record has, lists joined by ';', tables as JSON."""
    keys = list(dict.fromkeys(key for record in records for key in record))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=keys, restval="", lineterminator="\n")
    writer.writeheader()
    for record in records:
        writer.writerow({k: _csv_value(v) for k, v in record.items()})
    return buffer.getvalue()


class ResultsFile:
    """A command's results file, rewritten atomically each time a record is added.

    Used as a context manager: leaving it normally marks the file complete; an interrupt
    (KeyboardInterrupt) marks it "interrupted", any other exception "stopped", both partial.
    """

    def __init__(self, path: Path, command: str, planned: int, csv_path: Path | None = None):
        self.path, self.command, self.planned, self.csv_path = path, command, planned, csv_path
        self.records: list[dict] = []
        self.status = "running"
        self.saved: int | None = None  # records in the file on disk (None: never written)

    def document(self) -> dict[str, Any]:
        """Return what the file holds now (schema: README, "metrics.json")."""
        failed = sum(1 for r in self.records if r.get("status") == "failed")
        return {
            "schema_version": RESULTS_SCHEMA_VERSION,
            "command": self.command,
            "complete": self.status == "finished",
            "status": self.status,
            "planned": self.planned,
            "finished": len(self.records),
            "failed": failed,
            "records": self.records,
        }

    def write(self) -> None:
        """Write the file (and the CSV, if any) as it stands; raise OutputError naming it."""
        # default=str: a value of an unforeseen type must not cost the records before it.
        text = json.dumps(plain_value(self.document()), indent=2, allow_nan=False, default=str)
        write_text_atomic(self.path, text + "\n")
        self.saved = len(self.records)
        if self.csv_path is not None:
            write_text_atomic(self.csv_path, records_csv(self.records))

    def add(self, record: dict) -> None:
        """Append one finished record and write the file at once."""
        self.records.append(record)
        self.write()

    def summary(self) -> str:
        """Return e.g. '2 of 4 results kept in out/x/metrics.json (marked partial)'."""
        if self.saved is None:
            return f"no results written to {self.path}"
        state = "complete" if self.status == "finished" else "marked partial"
        return f"{self.saved} of {self.planned} results kept in {self.path} ({state})"

    def __enter__(self) -> ResultsFile:
        self.write()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: object, tb: object) -> None:
        if kind is None:
            self.status = "finished"
            self.write()
            return
        self.status = "interrupted" if issubclass(kind, KeyboardInterrupt) else "stopped"
        # The file may be what failed: the error that is already on its way is the one to show.
        with suppress(ClikqpError):
            self.write()


def read_results(path: Path) -> tuple[list[dict], bool]:
    """Return (records, complete) of a results file of either schema (version 1: a list)."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if isinstance(data, list):
        return data, True
    return list(data["records"]), bool(data["complete"])
