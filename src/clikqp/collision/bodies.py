"""Collision geometry of a robot and its world: checked pairs, signed distances, gradients.

A :class:`CollisionGeometry` holds the pairs chosen once at construction (robot body
against obstacle, robot body against robot body minus the adjacent and SRDF-disabled ones).
:meth:`CollisionGeometry.update` computes every pair's signed distance at a configuration
(m, negative = penetration) into `distances`; :meth:`CollisionGeometry.gradient` then gives
a pair's distance gradient dd/dq (nv,) from the configuration's cached frame Jacobians.

* :class:`CapsuleArmGeometry`: planar and DH arms, one capsule per link (from the origin
  of frame "link<i>" to the next frame's origin) and the closed forms of
  :mod:`clikqp.collision.shapes`.
* :class:`PinocchioGeometry`: URDF arms, the robot's collision geometry through Pinocchio
  and coal, with the obstacles added as coal shapes fixed to the world.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.collision.shapes import Contact, Obstacle, capsule_capsule, rotation_from_z
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHTableArm

Pair = tuple[str, str]

#: Convergence tolerance (m) of coal's GJK and EPA for the URDF arms' distances.
GJK_TOLERANCE = 1e-9

#: A sphere this close (m) to a cylinder's axis end, of the same radius, caps it.
CAP_TOLERANCE = 1e-4


class CollisionGeometry(ABC):
    """Pairs of bodies whose signed distance (m) is checked, and their distance gradients.

    `pair_names[k]` names pair k's two bodies; `distances[k]` is its signed distance at the
    configuration of the last :meth:`update`. `moving_pairs` lists the pairs whose distance
    the joints can change (a pair of two fixed bodies is not checked at all).
    """

    pair_names: tuple[Pair, ...]
    distances: np.ndarray
    model: RobotModel

    @property
    def size(self) -> int:
        """Return the number of checked pairs."""
        return len(self.pair_names)

    @abstractmethod
    def update(self, config: Configuration) -> np.ndarray:
        """Compute every pair's signed distance (m) at the configuration; return `distances`."""

    @abstractmethod
    def gradient(self, pair: int, config: Configuration, out: np.ndarray) -> None:
        """Overwrite out (nv,) with pair's distance gradient dd/dq (m/rad) after update(config)."""

    @abstractmethod
    def witness(self, pair: int) -> tuple[np.ndarray, np.ndarray]:
        """Return pair's nearest points (p1, p2), (3,) m each, after the last update."""

    def min_distance(self, config: Configuration) -> float:
        """Return the smallest signed distance (m) over all pairs at config (inf: no pair)."""
        if not self.size:
            return math.inf
        return float(self.update(config).min())

    def distance_series(self, q_samples: np.ndarray) -> np.ndarray:
        """Return the smallest signed distance (N,) m at each joint vector of q_samples (N, nq)."""
        samples = np.asarray(q_samples, dtype=float)
        if samples.ndim != 2 or samples.shape[1] != self.model.nq:
            raise ModelInputError(
                f"q_samples must have shape (N, {self.model.nq}), got {samples.shape}"
            )
        config = Configuration(self.model, samples[0])
        out = np.empty(len(samples))
        for k, q in enumerate(samples):
            config.update(q)
            out[k] = self.min_distance(config)
        return out


def distance_metrics(geometry: CollisionGeometry | None, q_samples: np.ndarray) -> dict:
    """Return {"min_distance_m": float | None, "collision_steps": int | None} of a run.

    q_samples (N + 1, nq) rad are the run's samples, the start first; collision_steps counts
    the steps k = 1..N that end with a negative distance. Both are None without geometry.
    """
    if geometry is None or not geometry.size:
        return {"min_distance_m": None, "collision_steps": None}
    series = geometry.distance_series(q_samples)
    return {
        "min_distance_m": float(series.min()),
        "collision_steps": int(np.count_nonzero(series[1:] < 0.0)),
    }


def point_gradient(
    normal: np.ndarray, point: np.ndarray, config: Configuration, frame: str, out: np.ndarray
) -> None:
    """Add n^T J_p (nv,) to out: J_p the Jacobian of a point (3,) m rigidly fixed to frame.

    J_p = J_lin + [J_ang] x (p - o) column by column, so n^T J_p = [n; r x n]^T J (one
    product with the frame's (6, nv) Jacobian).
    """
    jacobian = config.frame_jacobian(frame)
    nx, ny, nz = normal.tolist()
    rx, ry, rz = (point - config.frame_position(frame)).tolist()
    weights = np.array((nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx))
    out += weights @ jacobian


# ----------------------------------------------------------------------------------------
# Planar and DH arms: capsules on the links, closed-form distances.


class CapsuleArmGeometry(CollisionGeometry):
    """A DH-table arm (planar or DH) with a capsule of `link_radius` (m) on every link.

    Link i's core segment runs from the origin of frame "link<i>" to that of the next frame
    ("link<i+1>", or "tool" for the last link). Pairs: every link against every obstacle,
    and with `self_collision` every two links that are not adjacent (links joined only
    through zero-length links count as adjacent: they touch at every configuration).
    """

    def __init__(
        self,
        model: DHTableArm,
        obstacles: Sequence[Obstacle] = (),
        link_radius: float = 0.05,
        self_collision: bool = True,
    ) -> None:
        if not isinstance(model, DHTableArm):
            raise ModelInputError(
                f"model must be a planar or DH arm for capsule links, got {type(model).__name__}"
            )
        if not (isinstance(link_radius, int | float) and math.isfinite(link_radius)
                and link_radius > 0.0):
            raise ModelInputError(f"link_radius must be finite and > 0 (m), got {link_radius!r}")
        self.model = model
        self.obstacles = tuple(_check_obstacles(obstacles))
        self.link_radius = float(link_radius)
        n = model.nq
        self.ends = tuple(
            (f"link{i + 1}", f"link{i + 2}" if i + 1 < n else "tool") for i in range(n)
        )
        lengths = self._link_lengths()
        # Pair k: (link i, link j) with j >= 0, or (link i, obstacle o) stored as j = -1 - o.
        pairs: list[tuple[int, int]] = [
            (i, -1 - o) for i in range(n) for o in range(len(self.obstacles))
        ]
        if self_collision:
            pairs += [
                (i, j) for i in range(n) for j in range(i + 2, n)
                if np.any(lengths[i + 1 : j] > 1e-9)
            ]
        self._pairs = tuple(pairs)
        self.pair_names = tuple(
            (f"link{i + 1}", f"link{j + 1}" if j >= 0 else self.obstacles[-1 - j].name)
            for i, j in pairs
        )
        self.distances = np.full(len(pairs), np.inf)
        self._contacts: list[Contact | None] = [None] * len(pairs)
        self._segments = np.empty((n, 2, 3))

    def _link_lengths(self) -> np.ndarray:
        config = Configuration(self.model, self.model.middle)
        return np.array([
            np.linalg.norm(config.frame_position(b) - config.frame_position(a))
            for a, b in self.ends
        ])

    def update(self, config: Configuration) -> np.ndarray:
        """Compute every pair's signed distance (m) at config; return `distances`."""
        segments = self._segments
        for i, (a, b) in enumerate(self.ends):
            segments[i, 0] = config.frame_position(a)
            segments[i, 1] = config.frame_position(b)
        radius = self.link_radius
        for k, (i, j) in enumerate(self._pairs):
            a, b = segments[i]
            if j >= 0:
                contact = capsule_capsule(a, b, radius, segments[j, 0], segments[j, 1], radius)
            else:
                contact = self.obstacles[-1 - j].capsule_contact(a, b, radius)
            self._contacts[k] = contact
            self.distances[k] = contact.distance
        return self.distances

    def gradient(self, pair: int, config: Configuration, out: np.ndarray) -> None:
        """Overwrite out (nv,) with dd/dq of the pair after update(config).

        A point at s along a link's core segment moves at (1 - s) v_a + s v_b, v_a and v_b
        its end frames' origin velocities (exact even when the far end slides with a
        prismatic joint); d changes at n^T (v_core1 - v_core2).
        """
        contact = self._contacts[pair]
        assert contact is not None, "update(config) first"
        i, j = self._pairs[pair]
        out.fill(0.0)
        self._add_core(i, contact.point1 + self.link_radius * contact.normal, contact.normal,
                       config, out)
        if j >= 0:
            self._add_core(j, contact.point2 - self.link_radius * contact.normal,
                           -contact.normal, config, out)

    def _add_core(
        self, link: int, core: np.ndarray, normal: np.ndarray, config: Configuration,
        out: np.ndarray,
    ) -> None:
        a, b = self._segments[link]
        axis = b - a
        length2 = float(axis @ axis)
        s = 0.0 if length2 <= 1e-24 else min(max(float((core - a) @ axis) / length2, 0.0), 1.0)
        frame_a, frame_b = self.ends[link]
        out += (1.0 - s) * (normal @ config.frame_jacobian(frame_a)[:3])
        if s > 0.0:
            out += s * (normal @ config.frame_jacobian(frame_b)[:3])

    def witness(self, pair: int) -> tuple[np.ndarray, np.ndarray]:
        """Return the pair's nearest surface points (p1, p2) (3,) m after the last update."""
        contact = self._contacts[pair]
        assert contact is not None, "update(config) first"
        return contact.point1, contact.point2


def _check_obstacles(obstacles: Sequence[Obstacle]) -> list[Obstacle]:
    checked = list(obstacles)
    for i, obstacle in enumerate(checked):
        if not isinstance(obstacle, Obstacle):
            raise ModelInputError(
                f"obstacles[{i}] must be a Sphere, Capsule or Box, got {type(obstacle).__name__}"
            )
    return checked


# ----------------------------------------------------------------------------------------
# URDF arms: the robot's collision geometry through Pinocchio and coal.


class PinocchioGeometry(CollisionGeometry):
    """A :class:`PinocchioArm`'s URDF collision geometry, obstacles fixed to the world.

    `urdf` is the file with the collision geometry (its links named as the arm's); `srdf`
    lists the self-collision pairs to leave out (MoveIt's `disable_collisions`). A cylinder
    capped by two spheres of its radius at the ends of its axis (how example-robot-data's
    `panda_collision.urdf` draws each link) is a capsule and becomes one coal capsule
    between the sphere centres (within CAP_TOLERANCE of the union): a ninth of the pairs.
    Meshes become their convex hulls, so that every pair has a signed distance (coal's
    distance between two meshes is never negative). Pairs: every moving body against every
    obstacle and, with `self_collision`, every two bodies
    on joints that are neither the same nor parent and child, minus the SRDF's.
    """

    def __init__(
        self,
        arm: RobotModel,
        urdf: str | PathLike[str],
        obstacles: Sequence[Obstacle] = (),
        srdf: str | PathLike[str] | None = None,
        self_collision: bool = True,
        package_dirs: Sequence[str | PathLike[str]] = (),
    ) -> None:
        import pinocchio as pin

        from clikqp.models.pinocchio_arm import PinocchioArm

        if not isinstance(arm, PinocchioArm):
            raise ModelInputError(f"arm must be a PinocchioArm, got {type(arm).__name__}")
        self.model = arm
        model = arm.model
        self.obstacles = tuple(_check_obstacles(obstacles))
        urdf_path = _existing_file(urdf, "urdf")
        dirs = [str(d) for d in package_dirs]
        try:
            loaded = pin.buildGeomFromUrdf(
                model, str(urdf_path), pin.GeometryType.COLLISION, package_dirs=dirs
            )
        except (ValueError, RuntimeError) as exc:
            raise ModelInputError(f"urdf: cannot read collision geometry of {urdf_path}: {exc}") \
                from exc
        geometry = _simplified(loaded)
        robot = list(range(geometry.ngeoms))
        if not robot:
            raise ModelInputError(f"urdf: {urdf_path} has no collision geometry")
        if self_collision:
            parents = model.parents
            for i in robot:
                for j in robot[i + 1 :]:
                    ji = geometry.geometryObjects[i].parentJoint
                    jj = geometry.geometryObjects[j].parentJoint
                    if ji != jj and parents[ji] != jj and parents[jj] != ji:
                        geometry.addCollisionPair(pin.CollisionPair(i, j))
            if srdf is not None:
                srdf_path = _existing_file(srdf, "srdf")
                srdf_pairs(model, srdf_path)
                try:
                    pin.removeCollisionPairs(model, geometry, str(srdf_path))
                except (ValueError, RuntimeError) as exc:
                    raise ModelInputError(f"srdf: cannot read {srdf_path}: {exc}") from exc
        moving = [i for i in robot if geometry.geometryObjects[i].parentJoint != 0]
        for obstacle in self.obstacles:
            shape, rotation, translation = obstacle.coal_geometry()
            index = geometry.addGeometryObject(pin.GeometryObject(
                obstacle.name, 0, 0, pin.SE3(rotation, translation), shape
            ))
            for i in moving:
                geometry.addCollisionPair(pin.CollisionPair(i, index))
        self.geometry_model = geometry
        self.geometry_data = pin.GeometryData(geometry)
        for request in self.geometry_data.distanceRequests:
            # coal's default 1e-6 m leaves GJK pairs (boxes, hulls) 1e-7 m noisy; the rows
            # are derivatives, so the distances are asked to 1e-9 m (the cost is a few more
            # GJK iterations on those pairs only; capsules and spheres are closed forms).
            request.gjk_tolerance = GJK_TOLERANCE
            request.epa_tolerance = GJK_TOLERANCE
        self._data = model.createData()
        objects = geometry.geometryObjects
        pairs = [(int(cp.first), int(cp.second)) for cp in geometry.collisionPairs]
        self.pair_names = tuple((str(objects[a].name), str(objects[b].name)) for a, b in pairs)
        self.frames = tuple(
            (_frame_name(model, objects[a]), _frame_name(model, objects[b])) for a, b in pairs
        )
        # The results live in the GeometryData and are refreshed in place by each call.
        self._results = list(self.geometry_data.distanceResults)
        self.distances = np.full(len(pairs), np.inf)
        self._update_placements = pin.updateGeometryPlacements
        self._compute = pin.computeDistances

    def update(self, config: Configuration) -> np.ndarray:
        """Compute every pair's signed distance (m) at config; return `distances`."""
        model = self.model.model  # type: ignore[attr-defined]
        self._update_placements(model, self._data, self.geometry_model, self.geometry_data,
                                config.q)
        self._compute(self.geometry_model, self.geometry_data)
        self.distances[:] = [result.min_distance for result in self._results]
        return self.distances

    def gradient(self, pair: int, config: Configuration, out: np.ndarray) -> None:
        """Overwrite out (nv,) with dd/dq of the pair after update(config).

        coal's normal points from body 1 to body 2; d grows as body 1 moves against it.
        """
        result = self._results[pair]
        normal = -np.asarray(result.normal)
        frame1, frame2 = self.frames[pair]
        out.fill(0.0)
        if frame1 is not None:
            point_gradient(normal, np.asarray(result.getNearestPoint1()), config, frame1, out)
        if frame2 is not None:
            point_gradient(-normal, np.asarray(result.getNearestPoint2()), config, frame2, out)

    def witness(self, pair: int) -> tuple[np.ndarray, np.ndarray]:
        """Return the pair's nearest points (p1, p2) (3,) m after the last update."""
        result = self._results[pair]
        return np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2())


def srdf_pairs(model: Any, path: Path) -> list[Pair]:
    """Return the (link1, link2) pairs an SRDF file's `disable_collisions` elements name.

    Args:
        model: the Pinocchio model the pairs are removed from (its bodies are the links).
        path: the SRDF file.

    Returns:
        The pairs, in the file's order.

    Raises:
        ModelInputError: naming the file, if it is not XML, if an element lacks `link1` or
            `link2`, or if a pair names a link the model does not have (Pinocchio would
            skip that pair without a word), with the pair, the link and the model's links.
    """
    import xml.etree.ElementTree as ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as exc:
        raise ModelInputError(f"srdf: {path} is not an SRDF (XML) file: {exc}") from exc
    links = [str(f.name) for f in model.frames if model.existBodyName(str(f.name))]
    pairs = []
    for k, element in enumerate(root.iter("disable_collisions")):
        pair = (element.get("link1"), element.get("link2"))
        if pair[0] is None or pair[1] is None:
            raise ModelInputError(f"srdf: {path}: disable_collisions element {k} lacks "
                                  f"link1 or link2 (got {dict(element.attrib)})")
        for link in pair:
            if not model.existBodyName(link):
                raise ModelInputError(
                    f"srdf: {path}: disable_collisions pair ({pair[0]}, {pair[1]}) names "
                    f"link {link!r}, which model {str(model.name)!r} does not have; its "
                    f"links: {', '.join(links)}"
                )
        pairs.append((pair[0], pair[1]))
    return pairs


def _existing_file(path: str | PathLike[str], name: str) -> Path:
    file = Path(path)
    if not file.is_file():
        raise ModelInputError(f"{name}: file not found: {file}")
    return file


def _frame_name(model: Any, geometry_object: Any) -> str | None:
    """Return the name of the frame carrying a geometry object, None for the fixed world."""
    if geometry_object.parentJoint == 0:
        return None
    return str(model.frames[geometry_object.parentFrame].name)


def _simplified(loaded: Any) -> Any:
    """Return a GeometryModel with capped cylinders as capsules and meshes as convex hulls."""
    import coal
    import pinocchio as pin

    objects = list(loaded.geometryObjects)
    caps = {i: _end_caps(objects, i) for i, go in enumerate(objects)
            if isinstance(go.geometry, coal.Cylinder)}
    dropped = {j for found in caps.values() if found for j in found}
    out = pin.GeometryModel()
    for i, go in enumerate(objects):
        if i in dropped:
            continue
        shape, placement = go.geometry, go.placement
        found = caps.get(i)
        if found:
            # The capsule runs between the two sphere centres: the caps are exact, and the
            # cylinder between them is off by the file's rounding at most (1.57 for pi/2).
            start, end = (objects[j].placement.translation for j in found)
            axis = end - start
            length = float(np.linalg.norm(axis))
            shape = coal.Capsule(shape.radius, length)
            placement = pin.SE3(rotation_from_z(axis / length), 0.5 * (start + end))
        elif isinstance(shape, coal.BVHModelBase):
            # qhull's hull ("Qt": triangulated facets); buildConvexRepresentation would keep
            # the mesh's own triangles, which GJK's hill climbing misreads on a concave mesh
            shape.buildConvexHull(True, "Qt")
            shape = shape.convex
        out.addGeometryObject(pin.GeometryObject(
            str(go.name), int(go.parentJoint), int(go.parentFrame), placement, shape
        ))
    return out


def _end_caps(objects: list, index: int) -> tuple[int, int] | None:
    """Return the indices of two spheres capping cylinder `index` at its axis ends, if any."""
    import coal

    cylinder = objects[index]
    radius, half = cylinder.geometry.radius, cylinder.geometry.halfLength
    placement = cylinder.placement
    ends = [placement.act(np.array([0.0, 0.0, side * half])) for side in (-1.0, 1.0)]
    found = []
    for end in ends:
        match = next((
            j for j, go in enumerate(objects)
            if isinstance(go.geometry, coal.Sphere) and go.parentFrame == cylinder.parentFrame
            and abs(go.geometry.radius - radius) <= 1e-9
            and np.linalg.norm(go.placement.translation - end) <= CAP_TOLERANCE
            and j not in found
        ), None)
        if match is None:
            return None
        found.append(match)
    return found[0], found[1]


def example_robot_collision_files(name: str) -> tuple[Path, Path | None, Path]:
    """Return (collision URDF, SRDF or None, package dir) of an example-robot-data robot.

    The collision URDF is `<urdf stem>_collision.urdf` beside the robot's URDF where
    example-robot-data ships one (the Panda's primitives), else the URDF itself; the SRDF
    is `../srdf/<urdf stem>.srdf` where it exists.
    """
    from clikqp.models.robot_data import example_robot_package_dir, example_robot_urdf

    urdf = example_robot_urdf(name)
    primitives = urdf.with_name(f"{urdf.stem}_collision.urdf")
    srdf = urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf"
    # URIs read package://example-robot-data/robots/...: the root is two levels up.
    package_dir = example_robot_package_dir().parent.parent
    return (primitives if primitives.is_file() else urdf,
            srdf if srdf.is_file() else None, package_dir)


def make_collision_geometry(
    model: RobotModel,
    obstacles: Sequence[Obstacle] = (),
    self_collision: bool = True,
    link_radius: float = 0.05,
    urdf: str | PathLike[str] | None = None,
    srdf: str | PathLike[str] | None = None,
    package_dirs: Sequence[str | PathLike[str]] = (),
) -> CollisionGeometry:
    """Return the collision geometry of a model: capsule links (planar, DH) or its URDF's.

    For a URDF arm without `urdf`, the model's name must be an example-robot-data robot,
    whose collision URDF and SRDF are then used (see :func:`example_robot_collision_files`).

    Args:
        model: the robot model.
        obstacles: the obstacles fixed in the world.
        self_collision: check the robot's own pairs (URDF arms: those the SRDF allows).
        link_radius: the capsules' radius (m) on planar and DH links.
        urdf: a URDF with collision geometry; None: the example robot's.
        srdf: the SRDF filtering the self pairs; None: the example robot's, or none (every
            pair) for a given URDF.
        package_dirs: folders where the URDF's ``package://`` meshes are looked up.

    Returns:
        The collision geometry, for :class:`~clikqp.limits.CollisionLimit` and the metrics.
    """
    if isinstance(model, DHTableArm):
        return CapsuleArmGeometry(model, obstacles, link_radius, self_collision)
    if urdf is None:
        from clikqp.models.robot_data import EXAMPLE_ROBOTS

        if model.name not in EXAMPLE_ROBOTS:
            raise ModelInputError(
                f"urdf: model {model.name!r} is not an example-robot-data robot; give the "
                "URDF file with its collision geometry"
            )
        urdf, default_srdf, package_dir = example_robot_collision_files(model.name)
        srdf = default_srdf if srdf is None else srdf
        package_dirs = (*package_dirs, package_dir)
    return PinocchioGeometry(model, urdf, obstacles, srdf, self_collision, package_dirs)
