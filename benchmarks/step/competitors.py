"""The runners timed beside clikqp and the floor (pink today), registered by their modules.

A competitor is a label (its record keys are ``{label}_us``, ``{label}_p95_us``,
``speedup_vs_{label}``, ``{label}_max_position_error_m`` or ``{label}_error``), a test of which
configurations it runs on, and a constructor of its runner.  The modules in ``EXTENSIONS`` are
imported before the options are parsed: they register their competitors and may add cases to
``problem.CASES``.  A new comparison (say the Panda with a collision limit against pink's
``SelfCollisionBarrier``) is one new module and one entry in ``EXTENSIONS``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from benchmarks.step.problem import Case
from benchmarks.step.timing import Runner

EXTENSIONS = ("benchmarks.step.pink_runner", "benchmarks.step.velocity_wqp",
              "benchmarks.step.public_runner")


class CompetitorRunner(Runner, Protocol):
    """A runner that reports its own failure (`error`) and its tracking error (`max_error`, m)."""

    error: str | None
    max_error: float


@dataclass(frozen=True)
class Competitor:
    """A runner timed beside clikqp: `applies(case, resolver, solver)`, `build(case, solver)`."""

    label: str
    applies: Callable[[Case, str, str], bool]
    build: Callable[[Case, str], CompetitorRunner]
    note: Callable[[list[str]], str | None] = lambda robots: None  # printed after the tables


COMPETITORS: list[Competitor] = []


def register(competitor: Competitor) -> None:
    """Add a competitor (called by its module at import)."""
    COMPETITORS.append(competitor)


def load_competitors() -> list[Competitor]:
    """Import the extension modules (once); return the competitors they registered."""
    for module in EXTENSIONS:
        importlib.import_module(module)
    return COMPETITORS


def competitors_for(case: Case, resolver: str, solver: str) -> list[Competitor]:
    """Return the competitors that run on this configuration."""
    return [c for c in load_competitors() if c.applies(case, resolver, solver)]
