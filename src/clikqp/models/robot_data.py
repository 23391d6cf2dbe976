"""Locate the URDF files shipped by the installed ``example-robot-data`` distribution.

Version 6 of example-robot-data has no Python loader: its files sit under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots/...``. They are found here
through the distribution's file record (:mod:`importlib.metadata`), never from the network
or a hard-coded absolute path.
"""

from __future__ import annotations

import importlib.metadata
from functools import lru_cache
from pathlib import Path

from clikqp.errors import ModelInputError

DISTRIBUTION = "example-robot-data"

#: Directory of the robot descriptions inside the distribution's data tree.
_DATA_MARKER = ("share", "example-robot-data")

#: Short robot name -> URDF path relative to the data directory (which holds ``robots/``).
EXAMPLE_ROBOTS: dict[str, str] = {
    "panda": "robots/panda_description/urdf/panda.urdf",
    "xarm7": "robots/xarm_description/urdf/xarm7.urdf",
    "kinova": "robots/kinova_description/robots/kinova.urdf",
    "ur3": "robots/ur_description/urdf/ur3_robot.urdf",
    "ur5": "robots/ur_description/urdf/ur5_robot.urdf",
    "ur10": "robots/ur_description/urdf/ur10_robot.urdf",
    "z1": "robots/z1_description/urdf/z1.urdf",
    "baxter": "robots/baxter_description/urdf/baxter.urdf",
    "tiago": "robots/tiago_description/robots/tiago_no_hand.urdf",
    "talos": "robots/talos_data/robots/talos_reduced.urdf",
    "talos_arm": "robots/talos_data/robots/talos_left_arm.urdf",
    "g1": "robots/g1_description/urdf/g1_29dof_rev_1_0.urdf",
}


def list_example_robots() -> list[str]:
    """Return the sorted short names whose URDF the installed example-robot-data ships."""
    files = _data_files()
    return sorted(name for name, rel in EXAMPLE_ROBOTS.items() if rel in files)


def example_robot_urdf(name: str) -> Path:
    """Return the absolute path of the URDF file of the example robot called ``name``.

    Args:
        name: a short name of :func:`list_example_robots` (e.g. "panda").

    Returns:
        The URDF's absolute path.
    """
    if name not in EXAMPLE_ROBOTS:
        raise ModelInputError(
            f"unknown example robot {name!r}; known robots: {', '.join(sorted(EXAMPLE_ROBOTS))}"
        )
    files = _data_files()
    rel = EXAMPLE_ROBOTS[name]
    if rel not in files:
        raise ModelInputError(
            f"example robot {name!r}: the installed {DISTRIBUTION} {_version()} does not ship "
            f"{rel}; robots available: {', '.join(list_example_robots()) or 'none'}"
        )
    path = files[rel].resolve()
    if not path.is_file():
        raise ModelInputError(f"example robot {name!r}: {path} is recorded but missing on disk")
    return path


def example_robot_package_dir() -> Path:
    """Return the directory holding the ``*_description`` packages, for ``package://`` URIs."""
    files = _data_files()
    if not files:
        raise ModelInputError(f"the installed {DISTRIBUTION} {_version()} records no files")
    rel, path = next(iter(files.items()))
    root = path
    for _ in Path(rel).parts:
        root = root.parent
    return (root / "robots").resolve()


@lru_cache(maxsize=1)
def _data_files() -> dict[str, Path]:
    """Map each recorded file path relative to the data directory to its absolute path."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelInputError(
            f"the Python distribution {DISTRIBUTION!r} is not installed; "
            f"install it with `pip install {DISTRIBUTION}`"
        ) from exc
    recorded = dist.files
    if recorded is None:
        raise ModelInputError(
            f"the installed {DISTRIBUTION} {dist.version} has no file record (RECORD); "
            "reinstall it with pip"
        )
    found: dict[str, Path] = {}
    n = len(_DATA_MARKER)
    for entry in recorded:
        parts = entry.parts
        for i in range(len(parts) - n):
            if parts[i : i + n] == _DATA_MARKER:
                found["/".join(parts[i + n :])] = Path(str(dist.locate_file(entry)))
                break
    return found


def _version() -> str:
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return "(not installed)"
