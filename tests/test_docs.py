"""The API reference leaves no public name out: every name of every module of
``clikqp.PUBLIC_MODULES`` is autodoc'd on some page of ``docs/`` (the build itself,
``sphinx-build -W``, runs in ``.ci/run``)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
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


def undocumented_arguments(obj: object) -> list[str]:
    """Return the parameters of a public class or function that its docstring's ``Args:``
    section does not name (a class: its docstring and its ``__init__``'s together)."""
    if inspect.isclass(obj):
        if "__init__" not in obj.__dict__ or dataclasses.is_dataclass(obj):
            return []  # a dataclass documents its fields as attributes
        function, doc = obj.__init__, (obj.__doc__ or "") + (obj.__init__.__doc__ or "")
    elif callable(obj):
        function, doc = obj, obj.__doc__ or ""
    else:
        return []
    names = [p for p in inspect.signature(function).parameters if p not in ("self", "cls")]
    section = doc.partition("Args:")[2].partition("Returns:")[0] if "Args:" in doc else ""
    return [n for n in names if not re.search(rf"^\s+{n}( \(.*\))?:", section, re.M)]


# Public callables whose docstrings do not give Args yet (a known gap, to shrink: the test
# fails when one of them gets its Args, so that it leaves this list).
ARGS_NOT_YET: set[str] = set()


def test_public_docstrings_name_every_argument():
    missing, done = {}, []
    for module in clikqp.PUBLIC_MODULES:
        mod = importlib.import_module(module)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) and issubclass(obj, Exception):
                continue
            gaps = undocumented_arguments(obj)
            key = f"{module}.{name}"
            if gaps and key not in ARGS_NOT_YET:
                missing[key] = gaps
            if not gaps and key in ARGS_NOT_YET:
                done.append(key)
    assert not missing, f"public docstrings without these Args: {missing}"
    assert not done, f"documented now, remove from ARGS_NOT_YET: {done}"


def test_the_args_check_sees_a_missing_argument():
    def documented(a: int, b: int) -> None:
        """Do.

        Args:
            a: one.
            b (int): two.
        """

    def half(a: int, b: int) -> None:
        """Do.

        Args:
            a: one.
        """

    assert undocumented_arguments(documented) == []
    assert undocumented_arguments(half) == ["b"]


def test_the_paths_the_pages_name_exist():
    root = DOCS.parent
    pages = [root / "README.md", *(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)]
    missing = []
    for page in pages:
        for path in re.findall(r"`((?:tests|src|benchmarks|docs|tasks|examples)/[\w./-]*)`",
                               page.read_text(encoding="utf-8")):
            generated = path.startswith("docs/_build")  # made by the build, not kept
            if not (root / path).exists() and "<" not in path and not generated:
                missing.append(f"{page.relative_to(root)}: {path}")
    assert not missing, missing
