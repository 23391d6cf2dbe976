"""A bad-input case, the registry of all cases, and how a case is run and judged."""

from __future__ import annotations

import contextlib
import importlib
import io
import pkgutil
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from clikqp.errors import ClikqpError


@dataclass(frozen=True)
class Case:
    """One bad input and what the user must get.

    `run(workdir)` tries the input in an empty directory: it raises the error the user gets,
    or returns a one-line description of the documented, finite result it gave (and asserts
    that result itself). `error` is the exact ClikqpError class expected, or None for a
    result; `fragment` must appear in the error's message (or the result's description).
    `gap` marks a known gap, the case failing today: why, and the fix (run as a strict xfail).
    """

    label: str
    area: str
    run: Callable[[Path], str]
    error: type[ClikqpError] | None
    fragment: str = ""
    gap: str | None = None


_REGISTRY: dict[str, Case] = {}
# Areas in the order of the document; an area not listed comes after these, by module name.
AREA_MODULES = ("scenario_files", "library_api", "numerics", "solvers")


def register(*cases: Case) -> None:
    """Add cases to the registry; labels must be unique across every module."""
    for case in cases:
        if case.label in _REGISTRY:
            raise ValueError(f"bad-input case label registered twice: {case.label!r}")
        _REGISTRY[case.label] = case


def all_cases() -> list[Case]:
    """Import every area module of this package (not `cases`, not `_private` helpers) and
    return all registered cases in order."""
    package = importlib.import_module(__package__ or "tests.bad_inputs")
    names = [
        m.name for m in pkgutil.iter_modules(package.__path__)
        if m.name != "cases" and not m.name.startswith("_")
    ]
    ordered = [n for n in AREA_MODULES if n in names] + sorted(set(names) - set(AREA_MODULES))
    for name in ordered:
        importlib.import_module(f"{package.__name__}.{name}")
    return list(_REGISTRY.values())


@dataclass
class Outcome:
    """What the user got: the exception raised (or None) and the message or result line."""

    raised: BaseException | None
    message: str

    @property
    def kind(self) -> str:
        """Return the exception's class name (marked untyped if not a ClikqpError) or 'result'."""
        if self.raised is None:
            return "result"
        name = type(self.raised).__name__
        return name if isinstance(self.raised, ClikqpError) else f"{name} (untyped: a traceback)"

    @property
    def exit_code(self) -> int:
        """Return the exit code the command line gives for this outcome."""
        if self.raised is None:
            return 0
        return self.raised.exit_code if isinstance(self.raised, ClikqpError) else 1


def observe(case: Case, workdir: Path) -> Outcome:
    """Run a case in `workdir`; return what happened, with `workdir` removed from messages."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            result = case.run(workdir)
        except Exception as exc:  # anything: the document shows untyped errors as gaps
            return Outcome(exc, _strip(str(exc), workdir))
    return Outcome(None, _strip(result, workdir))


def verdict(case: Case, outcome: Outcome) -> str | None:
    """Return why the outcome is not what the case requires, or None if it is."""
    if case.error is None:
        if outcome.raised is not None:
            return f"expected a result, got {outcome.kind}: {outcome.message}"
    elif type(outcome.raised) is not case.error:
        return f"expected {case.error.__name__}, got {outcome.kind}: {outcome.message}"
    if case.fragment not in outcome.message:
        return f"message lacks {case.fragment!r}: {outcome.message}"
    return None


def _strip(message: str, workdir: Path) -> str:
    return message.replace(f"{workdir}/", "").replace(str(workdir), "")


@contextlib.contextmanager
def captured_streams() -> Iterator[tuple[io.StringIO, io.StringIO]]:
    """Capture sys.stdout and sys.stderr (for the command line run in process)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        yield out, err
