"""Registries: the names scenario files use for tasks, objectives, limits and resolvers.

Each entry declares its name, how to build it and the parameters it reads from a scenario
file, so the scenario reader validates every field from the declarations and `methods.py`
builds from them; neither lists the kinds itself. `clikqp.app.catalog` holds one registration
block per entry.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from clikqp.errors import ModelInputError

KINDS = ("number", "integer", "boolean", "string")


@dataclass(frozen=True)
class Parameter:
    """A field of a scenario table that an entry reads, with its default and valid range.

    `angle` fields are scaled by the file's angle unit (deg or rad); `choices` restricts a
    string or integer field; `minimum`/`maximum` bound a number (`exclusive_minimum` makes
    the minimum itself invalid).
    """

    name: str
    default: Any
    kind: str = "number"
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    angle: bool = False
    choices: tuple[Any, ...] = ()
    summary: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"parameter {self.name!r}: kind must be one of {KINDS}")

    def check(self, value: Any) -> str | None:
        """Return why `value` is not valid for this parameter, or None if it is."""
        if self.choices and value not in self.choices:
            return f"expected one of {list(self.choices)}"
        if self.kind != "number":
            return None
        if self.minimum is not None and (
            value < self.minimum or (self.exclusive_minimum and value == self.minimum)
        ):
            return f"must be {'>' if self.exclusive_minimum else '>='} {self.minimum:g}"
        if self.maximum is not None and value > self.maximum:
            return f"must be <= {self.maximum:g}"
        return None


@dataclass(frozen=True)
class Entry:
    """A registered kind: its scenario name, its builder and the parameters it reads."""

    name: str
    build: Callable[..., Any]
    parameters: tuple[Parameter, ...] = ()
    summary: str = ""
    # What the kind can take, for the readers that must know (a resolver's "qp_solver",
    # "limits", "objectives", "levels"), so that no reader lists kinds by name. What it needs
    # of the robot: "masses" (a centre of mass), "floating_base" (a free-flyer root); a
    # task's "regulariser": its rows pull qdot to 0, with no error to follow.
    capabilities: frozenset[str] = frozenset()
    # The fields a file gives to use the entry on a robot at a configuration, where its
    # parameters' defaults are not enough (a frame name, a box around the start):
    # example(config) -> {field: value}, config a clikqp Configuration. The contract tests
    # (tests/app/test_catalog_contracts.py) build every entry from it.
    example: Callable[[Any], dict[str, Any]] | None = None

    def can(self, capability: str) -> bool:
        """Return True if the entry declares `capability`."""
        return capability in self.capabilities


class Registry:
    """Named entries of one kind (task, objective, limit, resolver), in registration order."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def register(
        self,
        name: str,
        build: Callable[..., Any],
        parameters: tuple[Parameter, ...] = (),
        summary: str = "",
        capabilities: tuple[str, ...] = (),
        example: Callable[[Any], dict[str, Any]] | None = None,
    ) -> Entry:
        """Add an entry and return it; a name registered twice is a programming error."""
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        entry = Entry(name, build, tuple(parameters), summary, frozenset(capabilities),
                      example)
        self._entries[name] = entry
        return entry

    def names(self) -> tuple[str, ...]:
        """Return the registered names, in registration order."""
        return tuple(self._entries)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._entries

    def __iter__(self) -> Iterator[Entry]:
        return iter(self._entries.values())

    def entry(self, name: str) -> Entry:
        """Return the entry of `name`, or raise ModelInputError listing the known names."""
        try:
            return self._entries[name]
        except KeyError:
            raise ModelInputError(
                f"unknown {self.kind} {name!r}; known: {', '.join(self._entries)}"
            ) from None

    def parameters(self) -> dict[str, Parameter]:
        """Return every parameter of every entry by name (entries may share a parameter)."""
        found: dict[str, Parameter] = {}
        for entry in self._entries.values():
            for parameter in entry.parameters:
                found.setdefault(parameter.name, parameter)
        return found
