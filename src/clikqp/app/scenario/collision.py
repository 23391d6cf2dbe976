"""Scenario-file fields of collision avoidance: `[[obstacles]]` and `[collision]`.

    [[obstacles]]                       # fixed in the world; lengths in m
    type = "sphere"                     # "sphere": center, radius
    center = [0.4, 0.0, 0.5]            # "capsule": start, end, radius
    radius = 0.05                       # "box": center, half_extents, optional rpy (angles)
    name = "ball"                       # optional; default "<type><index>"

    [collision]                         # every field optional
    safety_distance = 0.01              # d_s (m): the distance every pair keeps
    influence_distance = 0.05           # d_i (m): pairs closer than this get a row
    gain = 0.5                          # xi (m/s): approach speed allowed at d_i
    self_collision = true               # also robot-robot pairs
    link_radius = 0.05                  # planar and DH robots: the capsule of every link (m)
    urdf = "robot_collision.urdf"       # urdf robots: the collision geometry (relative to
    srdf = "robot.srdf"                 #   the file); default: example-robot-data's files

A method asks for the rows with `limits = [..., "collision"]`; the metrics use the same
geometry for every method, with the limit or without.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.collision.bodies import CollisionGeometry, make_collision_geometry
from clikqp.collision.shapes import Box, Capsule, Obstacle, Sphere
from clikqp.errors import ClikqpError, ScenarioError
from clikqp.limits.collision import CollisionLimit
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHTableArm

OBSTACLE_TYPES = ("sphere", "capsule", "box")
COLLISION_FIELDS = ("obstacles", "collision")


@dataclass(frozen=True)
class CollisionSpec:
    """What a scenario says about collisions: obstacles, damper parameters, geometry files."""

    obstacles: tuple[Obstacle, ...]
    safety_distance: float = 0.01
    influence_distance: float = 0.05
    gain: float = 0.5
    self_collision: bool = True
    link_radius: float = 0.05
    urdf: Path | None = None
    srdf: Path | None = None

    def geometry(self, model: RobotModel) -> CollisionGeometry:
        """Return a fresh collision geometry of the model with this spec's obstacles."""
        return make_collision_geometry(
            model, self.obstacles, self.self_collision, self.link_radius, self.urdf, self.srdf
        )

    def limit(self, model: RobotModel) -> CollisionLimit:
        """Return a fresh CollisionLimit (own geometry) with this spec's d_s, d_i and xi."""
        return CollisionLimit(
            self.geometry(model), self.safety_distance, self.influence_distance, self.gain
        )


def read_collision(root: Any, model: RobotModel) -> CollisionSpec | None:
    """Return the CollisionSpec of a scenario's root reader, None if it has neither table.

    `root` is the scenario reader of the file's root table (reader.py's `FieldReader`); every
    error is a ScenarioError naming the file and the field. The geometry is built once here,
    so that a wrong file or robot is reported at load time.
    """
    if not any(root.has(key) for key in COLLISION_FIELDS):
        return None
    entries = root.get("obstacles", list, [], "a list of [[obstacles]] tables")
    obstacles = [_read_obstacle(root, entry, i) for i, entry in enumerate(entries)]
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise root.fail("obstacles", "obstacle names must be unique", names)
    table = root.table_("collision", {})
    safety = table.number("safety_distance", 0.01, nonneg=True)
    influence = table.number("influence_distance", max(0.05, 2.0 * safety), positive=True)
    if influence <= safety:
        raise table.fail(
            "influence_distance", f"must be > safety_distance ({safety} m)", influence
        )
    capsules = isinstance(model, DHTableArm)
    for key, wanted in (("link_radius", True), ("urdf", False), ("srdf", False)):
        if table.has(key) and capsules != wanted:
            robots = "planar and dh" if wanted else "urdf"
            raise table.fail(key, f"only for {robots} robots")
    spec = CollisionSpec(
        obstacles=tuple(obstacles),
        safety_distance=safety,
        influence_distance=influence,
        gain=table.number("gain", 0.5, positive=True),
        self_collision=table.get("self_collision", bool, True),
        link_radius=table.number("link_radius", 0.05, positive=True),
        urdf=_relative_path(root, table, "urdf"),
        srdf=_relative_path(root, table, "srdf"),
    )
    table.check_unknown()
    if not obstacles and not spec.self_collision:
        raise table.fail("self_collision", "false with no [[obstacles]]: nothing to check")
    try:
        spec.geometry(model)
    except ClikqpError as exc:
        raise root.fail("collision", str(exc)) from exc
    return spec


def _read_obstacle(root: Any, entry: object, index: int) -> Obstacle:
    field = f"obstacles[{index}]"
    if not isinstance(entry, dict):
        raise root.fail(field, "expected a table", entry)
    reader = type(root)(root.path, entry, f"{field}.", root.angle_scale)
    kind = reader.choice("type", OBSTACLE_TYPES)
    name = reader.get("name", str, f"{kind}{index}")
    obstacle: Obstacle
    if kind == "sphere":
        obstacle = Sphere(reader.vector("center", 3), reader.number("radius", positive=True),
                          name)
    elif kind == "capsule":
        obstacle = Capsule(reader.vector("start", 3), reader.vector("end", 3),
                           reader.number("radius", positive=True), name)
    else:
        half = reader.vector("half_extents", 3)
        if np.any(half <= 0.0):
            raise reader.fail("half_extents", "must be > 0 (m)", half.tolist())
        rpy = reader.vector("rpy", 3, angles=True, default=[0.0, 0.0, 0.0])
        obstacle = Box(reader.vector("center", 3), half, rpy_matrix(rpy), name)
    reader.check_unknown()
    return obstacle


def _relative_path(root: Any, table: Any, key: str) -> Path | None:
    value = table.get(key, str, None, "a file path")
    if value is None:
        return None
    path = Path(value)
    path = path if path.is_absolute() else Path(root.path).parent / path
    if not path.is_file():
        raise table.fail(key, "file not found", str(path))
    return path


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """Return Rz(yaw) Ry(pitch) Rx(roll) (3, 3) of rpy = (roll, pitch, yaw) rad (URDF's)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def check_collision_methods(
    root: Any, spec: CollisionSpec | None, methods: Sequence[Any]
) -> None:
    """Raise ScenarioError if a method lists the collision limit but the file has no geometry."""
    for i, method in enumerate(methods):
        if "collision" in method.limits and spec is None:
            raise ScenarioError(
                str(root.path), f"methods[{i}].limits",
                "'collision' needs [[obstacles]] or a [collision] table", list(method.limits),
            )
