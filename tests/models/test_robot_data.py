"""Finding the URDF files shipped by the installed example-robot-data distribution."""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterator
from pathlib import Path

import pytest

from clikqp.errors import ModelInputError
from clikqp.models import robot_data
from clikqp.models.robot_data import (
    EXAMPLE_ROBOTS,
    example_robot_package_dir,
    example_robot_urdf,
    list_example_robots,
)


@pytest.fixture
def fresh_file_record() -> Iterator[None]:
    """Forget the cached file record before and after a test that fakes the distribution."""
    robot_data._data_files.cache_clear()
    yield
    robot_data._data_files.cache_clear()


def test_panda_and_xarm7_urdfs_are_found_in_the_installed_distribution() -> None:
    install_root = Path(
        str(importlib.metadata.distribution("example-robot-data").locate_file(""))
    ).resolve()
    for name, file_name in [("panda", "panda.urdf"), ("xarm7", "xarm7.urdf")]:
        path = example_robot_urdf(name)
        assert path.is_file()
        assert path.name == file_name
        assert path.is_relative_to(install_root)
        assert "<robot" in path.read_text()


def test_every_listed_robot_resolves_to_an_existing_urdf() -> None:
    names = list_example_robots()
    assert {"panda", "xarm7", "ur5", "kinova", "baxter"} <= set(names)
    assert names == sorted(names)
    assert set(names) <= set(EXAMPLE_ROBOTS)
    for name in names:
        assert example_robot_urdf(name).suffix == ".urdf"


def test_package_dir_holds_the_description_packages_for_package_uris() -> None:
    package_dir = example_robot_package_dir()
    assert (package_dir / "panda_description").is_dir()
    assert example_robot_urdf("panda").is_relative_to(package_dir)


def test_unknown_robot_name_lists_the_known_names() -> None:
    with pytest.raises(ModelInputError, match="unknown example robot 'r2d2'") as info:
        example_robot_urdf("r2d2")
    assert "panda" in str(info.value) and "xarm7" in str(info.value)


def test_missing_distribution_is_a_model_input_error(
    monkeypatch: pytest.MonkeyPatch, fresh_file_record: None
) -> None:
    def not_installed(name: str) -> importlib.metadata.Distribution:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(robot_data.importlib.metadata, "distribution", not_installed)
    with pytest.raises(ModelInputError, match="pip install example-robot-data"):
        example_robot_urdf("panda")
    with pytest.raises(ModelInputError, match="not installed"):
        list_example_robots()
