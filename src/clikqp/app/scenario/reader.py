"""Reading a scenario file: the TOML document, checked before any field is read, and the
field reader every table is read through, whose errors name the file and the field.

Nothing here knows what a scenario holds; `parse.py` says which fields there are.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from clikqp.errors import ClikqpError, ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

T = TypeVar("T")

# Limits of what a scenario file may hold, checked before any field is read.
MAX_FILE_BYTES = 1 << 20  # a scenario is a few kB; this keeps /dev/zero or a log file out
MAX_NESTING = 10  # tables and lists inside each other; a scenario needs 4
MAX_INTEGER = sys.float_info.max  # TOML integers are exact; a larger one has no float


def read_document(path: Path) -> dict[str, Any]:
    """Return the TOML document of a scenario file.

    Args:
        path: the file.

    Returns:
        The parsed TOML document (tables as dicts).

    Raises:
        ScenarioError: naming the file and "(file)" or "(syntax)" when the file cannot be
            read, is too large, is not UTF-8 or is not valid TOML.
    """
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ScenarioError(str(path), "(file)", f"cannot be read: {reason}") from exc
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(
            str(path), "(file)", f"larger than {MAX_FILE_BYTES} bytes; expected a scenario file"
        )
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ScenarioError(
            str(path), "(file)", f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at line {line}, "
            f"offset {exc.start}; expected a UTF-8 TOML file",
        ) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "(syntax)", f"not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise ScenarioError(
            str(path), "(syntax)",
            f"lists or tables nested too deeply to read; at most {MAX_NESTING} levels expected",
        ) from exc
    except ValueError as exc:  # an integer longer than Python converts (4300 digits)
        reason = str(exc).split(":")[0]
        raise ScenarioError(
            str(path), "(syntax)",
            f"a number cannot be read ({reason}); expected a magnitude of at most "
            f"{MAX_INTEGER:.4g}",
        ) from exc


def check_document(data: dict[str, Any], path: Path) -> None:
    """Raise ScenarioError for nesting deeper than MAX_NESTING or an integer too large for a
    float, naming the field."""
    stack: list[tuple[object, str, int]] = [(data, "", 0)]
    while stack:  # iterative: a deep document must not exhaust the call stack here
        value, name, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ScenarioError(
                str(path), name, f"nested {depth} levels deep; at most {MAX_NESTING} expected"
            )
        if isinstance(value, dict):
            items = [(v, f"{name}.{k}" if name else str(k), depth + 1) for k, v in value.items()]
            stack += reversed(items)  # popped in file order: the first bad field is named
        elif isinstance(value, list):
            stack += reversed([(v, f"{name}[{i}]", depth + 1) for i, v in enumerate(value)])
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INTEGER:
            # str() of an int past 4300 digits raises: count its digits from its bits.
            digits = int(value.bit_length() * 0.30103) + 1
            raise ScenarioError(
                str(path), name,
                f"integer too large for a float: expected a magnitude of at most "
                f"{MAX_INTEGER:.4g} (got an integer of about {digits} digits)",
            )


def naming(path: Path, field: str, build: Callable[[], T]) -> T:
    """Return `build()`; a library error (a ClikqpError other than ScenarioError) becomes a
    ScenarioError naming the file and `field`."""
    try:
        return build()
    except ScenarioError:
        raise
    except ClikqpError as exc:
        raise ScenarioError(str(path), field, str(exc)) from exc


def did_you_mean(key: str, known: Iterable[str]) -> str:
    """Return "; did you mean 'x'?" for the known name closest to `key` (difflib), or ""."""
    close = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


class FieldReader:
    """Typed access to one TOML table, raising ScenarioError with the full field path.

    Args:
        path: the scenario file (named by every error).
        table: the TOML table read.
        prefix: the table's field path with a trailing dot ("" for the root table).
        angle_scale: radians per unit of the file's angles.
        owner: what the table belongs to, said with an unknown field (e.g. "method 'OM A'").
    """

    def __init__(
        self, path: Path, table: dict[str, Any], prefix: str, angle_scale: float, owner: str = ""
    ):
        self.path, self.table, self.prefix, self.angle_scale = path, table, prefix, angle_scale
        self.owner = owner
        self.used: set[str] = set()

    def field(self, key: str) -> str:
        """Return the full field path of `key` in this table."""
        return f"{self.prefix}{key}"

    def fail(self, key: str, message: str, value: object = None) -> ScenarioError:
        """Return the ScenarioError naming the file and the field `key`."""
        return ScenarioError(str(self.path), self.field(key), message, value)

    def has(self, key: str) -> bool:
        """Return True if the table holds `key`."""
        return key in self.table

    def get(
        self, key: str, kind: type | tuple[type, ...], default: Any = ..., what: str = ""
    ) -> Any:
        """Return the value of `key` checked to be of `kind` (`default` if absent; missing
        raises unless a default is given)."""
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise self.fail(key, f"missing; expected {what or kind_name(kind)}")
            return default
        value = self.table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            raise self.fail(key, f"expected {what or kind_name(kind)}", value)
        return value

    def number(
        self, key: str, default: Any = ..., positive: bool = False, nonneg: bool = False
    ) -> Any:
        """Return a finite number (float), > 0 if `positive`, >= 0 if `nonneg`."""
        value = self.get(key, float, default, "a number")
        if value is None:
            return value
        if not np.isfinite(value):
            raise self.fail(key, "must be finite", value)
        if positive and value <= 0.0:
            raise self.fail(key, "must be > 0", value)
        if nonneg and value < 0.0:
            raise self.fail(key, "must be >= 0", value)
        return float(value)

    def choice(self, key: str, options: tuple[str, ...], default: Any = ...) -> str:
        """Return a string that is one of `options`."""
        value = self.get(key, str, default, f"one of {list(options)}")
        if value not in options:
            raise self.fail(key, f"expected one of {list(options)}{did_you_mean(value, options)}",
                            value)
        return value

    def vector(
        self,
        key: str,
        size: int | None = None,
        angles: bool = False,
        default: Any = ...,
        infinite: bool = False,
    ) -> Any:
        """Return a list of numbers as an array, scaled to radians if `angles`; `infinite`
        allows +-inf (joint limits of unbounded joints), never NaN."""
        value = self.get(key, list, default, "a list of numbers")
        if value is None:
            return value
        if not value:
            raise self.fail(key, "must not be empty", value)
        if not all(is_number(v) for v in value):
            raise self.fail(key, "expected a list of numbers", value)
        array = np.array(value, dtype=float)
        if np.isnan(array).any() or (not infinite and not np.all(np.isfinite(array))):
            raise self.fail(key, "must be numbers, +-inf allowed" if infinite
                            else "must be finite numbers", value)
        if size is not None and array.size != size:
            raise self.fail(key, f"expected {size} numbers, got {array.size}", value)
        return array * self.angle_scale if angles else array

    def table_(self, key: str, default: Any = ...) -> FieldReader:
        """Return a reader of the sub-table `key` (an empty one if absent and defaulted)."""
        value = self.get(key, dict, default, "a table")
        return FieldReader(self.path, value or {}, f"{self.field(key)}.", self.angle_scale)

    def check_unknown(self, allowed: Iterable[str] | None = None) -> None:
        """Raise ScenarioError for the first field not read (or not in `allowed`), with the
        closest known name ("did you mean") and the table's owner."""
        known = set(self.used if allowed is None else allowed)
        for key in self.table:
            if key not in known:
                raise self.unknown(key, known)

    def unknown(self, key: str, known: Iterable[str], what: str = "field") -> ScenarioError:
        """Return the error of an unknown field `key`, suggesting the closest of `known`."""
        owner = f" of {self.owner}" if self.owner else ""
        return self.fail(key, f"unknown {what}{owner}{did_you_mean(key, known)}")


def is_number(value: object) -> bool:
    """Return True for an int or float that is not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def kind_name(kind: type | tuple[type, ...]) -> str:
    """Return how an error names a TOML kind ("a number", "a table", ...)."""
    names = {str: "a string", float: "a number", int: "an integer", list: "a list",
             dict: "a table", bool: "true or false"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)
