"""The API reference leaves no public name out: every name of every module of
``clikqp.PUBLIC_MODULES`` is autodoc'd on some page of ``docs/`` (the build itself,
``sphinx-build -W``, runs in ``.ci/run``)."""

from __future__ import annotations

import importlib
import re
import runpy
from pathlib import Path

import clikqp

DOCS = Path(__file__).resolve().parents[1] / "docs"
DIRECTIVE = re.compile(r"^\.\. (automodule|autoclass|autofunction|autodata|autoexception)::"
                       r"\s*(\S+)\s*\n((?:[ \t]+:.*\n)*)", re.M)


def names_in(text: str) -> set[str]:
    """Return the fully qualified names (``module.name``) one page's directives autodoc."""
    names: set[str] = set()
    for kind, target, opts in DIRECTIVE.findall(text):
        if kind != "automodule":
            names.add(target)
            continue
        excluded: set[str] = set()
        for line in opts.splitlines():
            key, _, value = line.strip().partition(": ")
            if key == ":exclude-members":
                excluded |= {v.strip() for v in value.split(",")}
            if key.startswith(":no-members"):
                excluded |= set(importlib.import_module(target).__all__)
        names |= {f"{target}.{n}" for n in importlib.import_module(target).__all__
                  if n not in excluded}
    return names


def documented_names() -> set[str]:
    """Return the names every page of ``docs/`` autodocs."""
    options = runpy.run_path(str(DOCS / "conf.py"))["autodoc_default_options"]
    assert "members" in options, "automodule pages rely on members being on by default"
    pages = [p for p in [*DOCS.rglob("*.md"), *DOCS.rglob("*.rst")] if "_build" not in p.parts]
    return set().union(*(names_in(p.read_text(encoding="utf-8")) for p in pages))


def test_every_public_name_is_on_a_reference_page():
    documented = documented_names()
    missing = [f"{module}.{name}" for module in clikqp.PUBLIC_MODULES
               for name in importlib.import_module(module).__all__
               if f"{module}.{name}" not in documented]
    assert not missing, f"not in the API reference (docs/api/*.md): {missing}"


def test_the_check_sees_a_name_left_out():
    text = (DOCS / "api" / "tasks.md").read_text(encoding="utf-8")
    assert ".. automodule:: clikqp.tasks\n" in text
    assert "clikqp.tasks.PoseTask" in names_in(text)
    edited = text.replace(".. automodule:: clikqp.tasks\n",
                          ".. automodule:: clikqp.tasks\n   :exclude-members: PoseTask\n")
    assert "clikqp.tasks.PoseTask" not in names_in(edited)
    assert "clikqp.tasks.PositionTask" in names_in(edited)
    assert names_in(".. autoclass:: clikqp.tasks.PoseTask\n") == {"clikqp.tasks.PoseTask"}
