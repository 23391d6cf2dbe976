"""`runs.parquet`: a folder of chunk files, each written atomically as runs finish.

`OUT/runs.parquet/part-00012.parquet` holds the rows of the runs of one chunk; a file is
written under a hidden temporary name and renamed, so a reader, an interrupt or a crash sees
whole chunks only. Chunks of one sweep may differ in columns (a metric only some arms have):
reading promotes them to one table (missing columns null, integers widened to floats).
`OUT/sweep.json` records the spec's fingerprint, so `--resume` refuses another spec.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from clikqp.app.report import describe_os_error, write_text_atomic
from clikqp.errors import OutputError, UsageError

try:
    import pyarrow as pa
    import pyarrow.parquet as pq
except ImportError:  # pragma: no cover - the command says which extra to install
    pa = pq = None

PART_PREFIX = "part-"
KEY_COLUMNS = ("run", "method", "solver")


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

    def parts(self) -> list[Path]:
        """Return the chunk files on disk, in the order they were written."""
        if not self.folder.is_dir():
            return []
        return sorted(p for p in self.folder.glob(f"{PART_PREFIX}*.parquet"))

    def open(self, fingerprint: str, spec_path: str, resume: bool) -> None:
        """Create the folders; refuse rows on disk without `resume`, or of another spec."""
        existing = self.parts()
        if existing and not resume:
            raise UsageError(f"{self.folder} already holds {len(existing)} chunks of runs; "
                             "pass --resume to finish that sweep, or another --out")
        if existing and self.manifest.exists():
            recorded = json.loads(self.manifest.read_text(encoding="utf-8"))
            if recorded.get("fingerprint") != fingerprint:
                raise UsageError(
                    f"--resume: {self.out} holds a sweep of another spec "
                    f"({recorded.get('spec')}, fingerprint {recorded.get('fingerprint', '?')[:12]}"
                    f"); {spec_path} has fingerprint {fingerprint[:12]}"
                )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create {self.folder}: {describe_os_error(exc)}",
                              self.folder) from exc
        write_text_atomic(self.manifest, json.dumps(
            {"spec": spec_path, "fingerprint": fingerprint}, indent=2) + "\n")

    def keys(self) -> set[tuple[int, str, str]]:
        """Return the (run, method, solver) of every row on disk."""
        keys: set[tuple[int, str, str]] = set()
        for part in self.parts():
            table = pq.read_table(part, columns=list(KEY_COLUMNS))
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
            pq.write_table(rows_table(rows), tmp)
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
