"""Helpers of the command-line tests: scenario texts, running `clikqp` in process or not."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clikqp.app.cli import main

ROOT = Path(__file__).resolve().parents[2]
PLANAR_TEXT = (ROOT / "tasks" / "paper_planar3.toml").read_text()
# The same scenario over 50 steps, so that every command is quick.
BASE = PLANAR_TEXT.replace("duration = 4.0", "duration = 0.05")
assert BASE != PLANAR_TEXT
PREAMBLE = BASE[: BASE.index("[[methods]]")]


def edited(old: str, new: str, text: str = BASE) -> str:
    """Return `text` with its first `old` replaced by `new` (which must be there)."""
    assert old in text, old
    return text.replace(old, new, 1)


def with_methods(rows: list[str], text: str = PREAMBLE) -> str:
    """Return a scenario whose [[methods]] are `rows` (each the body of one table)."""
    return text + "".join(f"\n[[methods]]\n{row}\n" for row in rows)


def method(name: str, resolver: str, extra: str = "") -> str:
    """Return the body of a [[methods]] table."""
    return f'name = "{name}"\nresolver = "{resolver}"\n{extra}'


def write(tmp_path: Path, text: str | bytes, name: str = "scenario.toml") -> Path:
    """Write a scenario file into tmp_path and return its path."""
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Return (exit code, stdout, stderr) of `clikqp ARGV` run in process."""
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def error_line(err: str) -> str:
    """Assert that stderr is one line `clikqp: error: ...` (no traceback); return it."""
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("clikqp: error: "), err
    return lines[0]


def clikqp_command(*args: str) -> list[str]:
    """Return the argv of the installed `clikqp` script (or `python -m clikqp.app.cli`)."""
    script = Path(sys.executable).with_name("clikqp")
    head = [str(script)] if script.exists() else [sys.executable, "-m", "clikqp.app.cli"]
    return [*head, *args]


def run_clikqp(*args: str, **options: object) -> subprocess.CompletedProcess[str]:
    """Run `clikqp ARGS` in a subprocess (stderr captured as text) and wait for it."""
    return subprocess.run(clikqp_command(*args), stderr=subprocess.PIPE, text=True,
                          timeout=120, check=False, **options)  # type: ignore[call-overload]
