"""The layout: the library never imports the application; one export list per public module."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import clikqp

LIBRARY_MODULES = sorted(
    info.name
    for info in pkgutil.walk_packages(clikqp.__path__, "clikqp.")
    if not info.name.startswith("clikqp.app") and not info.name.endswith("._compiled")
)


def test_the_library_has_its_packages():
    for package in ("models", "tasks", "objectives", "limits", "resolvers", "qp", "kernels",
                    "collision"):
        assert f"clikqp.{package}" in LIBRARY_MODULES


def test_no_library_module_imports_the_application():
    code = (
        "import importlib, sys\n"
        f"for name in {LIBRARY_MODULES!r}:\n"
        "    importlib.import_module(name)\n"
        "app = sorted(m for m in sys.modules if m.startswith('clikqp.app'))\n"
        "print(app)\n"
        "sys.exit(1 if app else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, f"library modules imported {result.stdout}{result.stderr}"


def test_import_clikqp_loads_neither_pinocchio_nor_the_solvers():
    code = "import sys, clikqp; print(sorted(m for m in ('pinocchio', 'qpsolvers', 'daqp') " \
           "if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.stdout.strip() == "[]", result.stdout + result.stderr


def test_every_public_name_is_the_subpackages_own():
    seen: dict[str, object] = {}
    for module_name in clikqp.PUBLIC_MODULES:
        module = importlib.import_module(module_name)
        assert len(set(module.__all__)) == len(module.__all__), f"{module_name}: a name twice"
        for name in module.__all__:
            value = getattr(module, name)
            assert getattr(clikqp, name) is value, f"clikqp.{name} is not {module_name}.{name}"
            if name in seen:
                assert seen[name] is value, f"{name} is exported by two modules as two objects"
            seen[name] = value
    assert sorted(seen) == clikqp.__all__


def test_an_unknown_name_is_an_attribute_error():
    try:
        clikqp.NoSuchTask  # noqa: B018
    except AttributeError as error:
        assert "NoSuchTask" in str(error)
    else:
        raise AssertionError("clikqp.NoSuchTask did not raise")
