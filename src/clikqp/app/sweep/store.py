"""`runs.parquet`: a folder of chunk files, each written atomically as runs finish.

`OUT/runs.parquet/part-00012.parquet` holds the rows of the runs of one chunk; a file is
written under a hidden temporary name and renamed, so a reader, an interrupt or a crash sees
whole chunks only. Chunks of one sweep may differ in columns (a metric only some arms have):
reading promotes them to one table (missing columns null, integers widened to floats).
`OUT/sweep.json` records the spec's fingerprint, and so does every chunk's schema metadata
(`clikqp.fingerprint`), so `--resume` refuses another spec's rows.

`--resume` first reads every chunk's key columns and the manifest back: a file that is
truncated, empty, not Parquet (or not JSON), or lacks the key columns is *damaged*, and the
command stops naming each one and why. `--recompute-damaged` then moves the damaged files
into `OUT/damaged/` (nothing is deleted) and runs again exactly the runs whose rows are no
longer on disk; a damaged or missing manifest is written again when the readable chunks
carry this spec's fingerprint.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from clikqp.app.report import describe_os_error, write_text_atomic
from clikqp.errors import DamagedFileError, OutputError, UsageError

try:
    import pyarrow as pa
    import pyarrow.parquet as pq
except ImportError:  # pragma: no cover - the command says which extra to install
    pa = pq = None

PART_PREFIX = "part-"
KEY_COLUMNS = ("run", "method", "solver")
FINGERPRINT_KEY = b"clikqp.fingerprint"
DAMAGED_FOLDER = "damaged"


class MissingExtraError(UsageError):
    """An optional dependency of a command is not installed: names the pip extra."""


def require_pyarrow() -> None:
    """Raise MissingExtraError unless pyarrow is installed."""
    if pa is None:
        raise MissingExtraError(
            "clikqp sweep needs pyarrow, which is not installed: pip install 'clikqp[sweep]'"
        )


def rows_table(rows: Sequence[dict[str, Any]]) -> pa.Table:
    """Return rows as a table with every column any row has (null where a row lacks it)."""
    names = list(dict.fromkeys(key for row in rows for key in row))
    return pa.table({name: [row.get(name) for row in rows] for name in names})


class RunStore:
    """The chunk files of one sweep's rows in `out/runs.parquet/`, and its manifest."""

    def __init__(self, out: Path) -> None:
        require_pyarrow()
        self.out = out
        self.folder = out / "runs.parquet"
        self.manifest = out / "sweep.json"
        self.fingerprint: str | None = None  # the spec's, once opened: marks each chunk

    def parts(self) -> list[Path]:
        """Return the chunk files on disk, in the order they were written."""
        if not self.folder.is_dir():
            return []
        return sorted(p for p in self.folder.glob(f"{PART_PREFIX}*.parquet"))

    def open(self, fingerprint: str, spec_path: str, resume: bool,
             recompute_damaged: bool = False) -> None:
        """Create the folders; refuse rows on disk without `resume`, or of another spec;
        with `resume`, refuse damaged files (DamagedFileError) unless `recompute_damaged`,
        which moves them to `out/damaged/` (their runs are then missing, so run again)."""
        existing = self.parts()
        if existing and not resume:
            raise UsageError(f"{self.folder} already holds {len(existing)} chunks of runs; "
                             "pass --resume to finish that sweep, or another --out")
        self.fingerprint = fingerprint
        if existing:
            self._check_resumable(existing, fingerprint, spec_path, recompute_damaged)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create {self.folder}: {describe_os_error(exc)}",
                              self.folder) from exc
        write_text_atomic(self.manifest, json.dumps(
            {"spec": spec_path, "fingerprint": fingerprint}, indent=2) + "\n")

    def _check_resumable(self, parts: list[Path], fingerprint: str, spec_path: str,
                         recompute: bool) -> None:
        recorded, problem = self._read_manifest()
        if recorded is not None and recorded.get("fingerprint") != fingerprint:
            raise UsageError(
                f"--resume: {self.out} holds a sweep of another spec ({recorded.get('spec')}, "
                f"fingerprint {str(recorded.get('fingerprint', '?'))[:12]}); {spec_path} has "
                f"fingerprint {fingerprint[:12]}"
            )
        damaged: list[tuple[Path, str]] = []
        marks = set()
        for part in parts:
            reason, mark = inspect_chunk(part)
            if reason:
                damaged.append((part, reason))
            elif mark is not None:
                marks.add(mark)
                if mark != fingerprint:
                    raise UsageError(f"--resume: {part} holds rows of another spec "
                                     f"(fingerprint {mark[:12]}); {spec_path} has fingerprint "
                                     f"{fingerprint[:12]}: move it away or use another --out")
        if problem:
            damaged.append((self.manifest, problem))
        if not damaged:
            return
        listed = "; ".join(f"{path} ({reason})" for path, reason in damaged)
        if not recompute:
            raise DamagedFileError(
                f"--resume: {len(damaged)} damaged file(s) in {self.out}: {listed}; pass "
                f"--recompute-damaged to move them to {self.out / DAMAGED_FOLDER} and run "
                "the runs they held again (a manifest is written again), or remove them",
                [str(p) for p, _ in damaged])
        if problem and fingerprint not in marks:
            raise DamagedFileError(
                f"--recompute-damaged: {self.manifest} is damaged ({problem}) and no readable "
                f"chunk in {self.folder} records its spec, so the rows cannot be told to be "
                f"of {spec_path}: remove {self.out} (or use another --out) to start again",
                [str(self.manifest)])
        for path, _ in damaged:
            self._set_aside(path)

    def _read_manifest(self) -> tuple[dict[str, Any] | None, str]:
        """Return (the manifest's record or None, why it is damaged or '')."""
        if not self.manifest.exists():
            return None, "missing: the sweep's manifest"
        try:
            record = json.loads(self.manifest.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            return None, f"not the sweep's manifest: {exc}"
        if not isinstance(record, dict) or not isinstance(record.get("fingerprint"), str):
            return None, "not the sweep's manifest: no fingerprint"
        return record, ""

    def _set_aside(self, path: Path) -> None:
        """Move a damaged file into out/damaged/ (a new name if one is there already)."""
        target_dir = self.out / DAMAGED_FOLDER
        target = target_dir / path.name
        number = 1
        while target.exists():
            target, number = target_dir / f"{path.name}.{number}", number + 1
        try:
            target_dir.mkdir(exist_ok=True)
            os.replace(path, target)
        except OSError as exc:
            raise OutputError(f"cannot move {path} to {target}: {describe_os_error(exc)}",
                              path) from exc

    def keys(self) -> set[tuple[int, str, str]]:
        """Return the (run, method, solver) of every row on disk (damaged chunks skipped:
        `open` refuses them)."""
        keys: set[tuple[int, str, str]] = set()
        for part in self.parts():
            table = _key_table(part)
            if isinstance(table, str):
                continue
            columns = [table.column(name).to_pylist() for name in KEY_COLUMNS]
            keys.update(zip(*columns, strict=True))
        return keys

    def write_chunk(self, rows: Sequence[dict[str, Any]]) -> Path:
        """Write the rows as the next chunk file, atomically; return its path."""
        parts = self.parts()
        number = int(parts[-1].stem[len(PART_PREFIX):]) + 1 if parts else 0
        path = self.folder / f"{PART_PREFIX}{number:05d}.parquet"
        tmp = self.folder / f".{path.name}.{os.getpid()}.tmp"
        try:
            table = rows_table(rows)
            if self.fingerprint is not None:
                table = table.replace_schema_metadata({FINGERPRINT_KEY: self.fingerprint.encode()})
            pq.write_table(table, tmp)
            os.replace(tmp, path)
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {describe_os_error(exc)}", path) from exc
        finally:
            tmp.unlink(missing_ok=True)
        return path

    def read(self) -> pa.Table:
        """Return every row on disk as one table (chunk schemas promoted to one)."""
        tables = [pq.read_table(part) for part in self.parts()]
        if not tables:
            return pa.table({name: [] for name in KEY_COLUMNS})
        return pa.concat_tables(tables, promote_options="permissive")


def _key_table(part: Path) -> pa.Table | str:
    """Return a chunk's key columns, or why they cannot be read."""
    if not part.is_file():
        return "not a file"
    try:
        table = pq.read_table(part, columns=list(KEY_COLUMNS))
    except (pa.ArrowException, OSError) as exc:
        text = re.sub(r"^Could not open Parquet input source '[^']*': ", "", str(exc))
        return f"unreadable: {' '.join(text.split())}"
    types = [table.schema.field(name).type for name in KEY_COLUMNS]
    if not (pa.types.is_integer(types[0]) and all(pa.types.is_string(t) for t in types[1:])):
        return f"key columns of the wrong types ({', '.join(map(str, types))})"
    if any(table.column(name).null_count for name in KEY_COLUMNS):
        return "key columns with nulls"
    return table


def inspect_chunk(part: Path) -> tuple[str, str | None]:
    """Return (why a chunk is damaged or '', the spec fingerprint it records or None)."""
    table = _key_table(part)
    if isinstance(table, str):
        return table, None
    metadata = pq.read_schema(part).metadata or {}
    mark = metadata.get(FINGERPRINT_KEY)
    return "", None if mark is None else mark.decode(errors="replace")
