"""Obstacles fixed in the world and closed-form signed distances from capsules to them.

Every distance function compares a *capsule* (a segment a-b of radius r: a robot link of a
planar or DH arm) with a shape and returns a :class:`Contact`: the signed distance d (m,
negative when the two overlap), a point p1 on the capsule, a point p2 on the shape and the
unit normal n pointing from the shape to the capsule, with p1 - p2 = d n. Translating the
capsule at velocity v changes d at the rate n^T v (except for a core segment inside a box,
see :func:`capsule_box`).

Closed forms rather than coal for the planar and DH arms: their links are capsules, and a
capsule's distance to a sphere, a capsule or a box is a small convex problem with an exact
answer (a clamped projection, a 2-variable box-constrained quadratic, a convex piecewise
quadratic in one variable), so no iterative solver and no conversion of every link to a
coal object per step is needed. coal remains the independent reference in the tests, and
:meth:`Obstacle.coal_geometry` gives the same shapes to coal for the URDF arms.
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from clikqp.errors import ModelInputError

# Below this many metres two points are one, and a normal cannot be taken from them.
_COINCIDENT = 1e-12


@dataclass(frozen=True)
class Contact:
    """Signed distance d (m), capsule point p1 (3,), shape point p2 (3,), unit normal n (3,)."""

    distance: float
    point1: np.ndarray
    point2: np.ndarray
    normal: np.ndarray


def _point(value: object, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float) if _numeric(value) else None
    if array is None or array.shape != (3,) or not np.isfinite(array).all():
        raise ModelInputError(f"{name} must be 3 finite numbers (m), got {value!r}")
    return array


def _numeric(value: object) -> bool:
    try:
        return np.asarray(value).dtype.kind in "biuf"
    except (TypeError, ValueError):
        return False


def _radius(value: object, name: str, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise ModelInputError(f"{name} must be a number of metres, got {value!r}")
    radius = float(value)
    if not (math.isfinite(radius) and (radius >= 0.0 if allow_zero else radius > 0.0)):
        relation = ">= 0" if allow_zero else "> 0"
        raise ModelInputError(f"{name} must be finite and {relation} (m), got {value!r}")
    return radius


class Obstacle(ABC):
    """A convex shape fixed in the world."""

    name: str

    @abstractmethod
    def capsule_contact(self, a: np.ndarray, b: np.ndarray, radius: float) -> Contact:
        """Return the contact of the capsule a-b (3,) m of the given radius with this shape."""

    @abstractmethod
    def coal_geometry(self) -> tuple[object, np.ndarray, np.ndarray]:
        """Return (coal shape, rotation (3, 3), translation (3,) m) of this shape in the world."""

    @abstractmethod
    def bounding_radius(self) -> float:
        """Return the radius (m) of a sphere about `center` that holds the shape."""

    center: np.ndarray


class Sphere(Obstacle):
    """A ball of the given centre (3,) m and radius (m).

    Args:
        center: the centre (3,) m.
        radius: the radius (m, > 0).
        name: a label for reports.
    """

    def __init__(self, center: object, radius: object, name: str = "sphere") -> None:
        self.center = _point(center, "sphere center")
        self.radius = _radius(radius, "sphere radius")
        self.name = name

    def capsule_contact(self, a: np.ndarray, b: np.ndarray, radius: float) -> Contact:
        """Return the contact of the capsule a-b of the given radius with the sphere."""
        core = segment_point(a, b, self.center)
        return _ball_contact(core, radius, self.center, self.radius, b - a, b - a)

    def coal_geometry(self) -> tuple[object, np.ndarray, np.ndarray]:
        """Return (coal.Sphere, identity, centre)."""
        import coal

        return coal.Sphere(self.radius), np.eye(3), self.center.copy()

    def bounding_radius(self) -> float:
        """Return the sphere's radius (m)."""
        return self.radius


class Capsule(Obstacle):
    """The points within `radius` (m) of the segment from `start` to `end` (3,) m.

    Args:
        start: one end of the segment (3,) m.
        end: the other end (3,) m.
        radius: the radius (m, > 0).
        name: a label for reports.
    """

    def __init__(self, start: object, end: object, radius: object, name: str = "capsule") -> None:
        self.start = _point(start, "capsule start")
        self.end = _point(end, "capsule end")
        self.radius = _radius(radius, "capsule radius")
        self.center = 0.5 * (self.start + self.end)
        self.name = name

    def capsule_contact(self, a: np.ndarray, b: np.ndarray, radius: float) -> Contact:
        """Return the contact of the capsule a-b of the given radius with this capsule."""
        return capsule_capsule(a, b, radius, self.start, self.end, self.radius)

    def coal_geometry(self) -> tuple[object, np.ndarray, np.ndarray]:
        """Return (coal.Capsule, rotation taking z to the axis, midpoint)."""
        import coal

        axis = self.end - self.start
        length = float(np.linalg.norm(axis))
        rotation = np.eye(3) if length < _COINCIDENT else rotation_from_z(axis / length)
        return coal.Capsule(self.radius, length), rotation, self.center.copy()

    def bounding_radius(self) -> float:
        """Return half the length plus the radius (m)."""
        return 0.5 * float(np.linalg.norm(self.end - self.start)) + self.radius


class Box(Obstacle):
    """A box of centre (3,) m, half side lengths (3,) m along the columns of `rotation`.

    Args:
        center: the centre (3,) m.
        half_extents: half the side lengths (3,) m, each > 0.
        rotation: the box axes as the columns of a rotation (3, 3); None: the world's.
        name: a label for reports.
    """

    def __init__(
        self,
        center: object,
        half_extents: object,
        rotation: object | None = None,
        name: str = "box",
    ) -> None:
        self.center = _point(center, "box center")
        self.half_extents = _point(half_extents, "box half_extents")
        if np.any(self.half_extents <= 0.0):
            raise ModelInputError(
                f"box half_extents must be > 0 (m), got {self.half_extents.tolist()}"
            )
        self.rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        if self.rotation.shape != (3, 3) or not np.allclose(
            self.rotation.T @ self.rotation, np.eye(3), atol=1e-9
        ) or np.linalg.det(self.rotation) < 0.0:
            raise ModelInputError(
                f"box rotation must be a rotation matrix (3, 3), got {rotation!r}"
            )
        self.name = name

    def capsule_contact(self, a: np.ndarray, b: np.ndarray, radius: float) -> Contact:
        """Return the contact of the capsule a-b of the given radius with the box."""
        return capsule_box(a, b, radius, self)

    def coal_geometry(self) -> tuple[object, np.ndarray, np.ndarray]:
        """Return (coal.Box of the full side lengths, rotation, centre)."""
        import coal

        x, y, z = (2.0 * self.half_extents).tolist()
        return coal.Box(x, y, z), self.rotation.copy(), self.center.copy()

    def bounding_radius(self) -> float:
        """Return the half diagonal (m)."""
        return float(np.linalg.norm(self.half_extents))


def rotation_from_z(axis: np.ndarray) -> np.ndarray:
    """Return a rotation (3, 3) whose third column is the unit vector axis (3,)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(axis, x), axis))


def segment_point(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Return the point (3,) of the segment a-b nearest to p (3,)."""
    u = b - a
    length2 = float(u @ u)
    if length2 <= _COINCIDENT**2:
        return a.copy()
    t = min(max(float((p - a) @ u) / length2, 0.0), 1.0)
    return a + t * u


def segment_segment(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return the nearest points (3,), (3,) of the segments a-b and c-d.

    |(a + s u) - (c + t v)|^2 is a convex quadratic on the square [0, 1]^2: its minimum is
    the unconstrained one when that lies inside, else on one of the four edges, where the
    problem is a clamped projection. Parallel and zero-length segments need no special case.
    """
    u, v, w = b - a, d - c, a - c
    uu, uv, vv, uw, vw = float(u @ u), float(u @ v), float(v @ v), float(u @ w), float(v @ w)
    candidates = []
    det = uu * vv - uv * uv
    if det > 1e-12 * max(uu * vv, _COINCIDENT):
        s, t = (uv * vw - vv * uw) / det, (uu * vw - uv * uw) / det
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            candidates.append((s, t))
    if not candidates:
        for s in (0.0, 1.0):  # edges s fixed: t minimises |w + s u - t v|^2
            candidates.append((s, _clamped_ratio(vw + s * uv, vv)))
        for t in (0.0, 1.0):  # edges t fixed: s minimises |w + s u - t v|^2
            candidates.append((_clamped_ratio(t * uv - uw, uu), t))
    best, best_value = (0.0, 0.0), math.inf
    for s, t in candidates:
        gap = w + s * u - t * v
        value = float(gap @ gap)
        if value < best_value:
            best, best_value = (s, t), value
    return a + best[0] * u, c + best[1] * v


def _clamped_ratio(numerator: float, denominator: float) -> float:
    if denominator <= _COINCIDENT**2:
        return 0.0
    return min(max(numerator / denominator, 0.0), 1.0)


def _any_normal(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return a unit vector normal to both u and v (3,), or to the non-zero one; else e_z."""
    both = np.cross(u, v)
    norm = float(np.linalg.norm(both))
    if norm >= _COINCIDENT**2:
        return both / norm
    for axis in (u, v):
        norm = float(np.linalg.norm(axis))
        if norm >= _COINCIDENT:
            return rotation_from_z(axis / norm)[:, 0]
    return np.array([0.0, 0.0, 1.0])


def _ball_contact(
    core1: np.ndarray, radius1: float, core2: np.ndarray, radius2: float,
    u: np.ndarray, v: np.ndarray,
) -> Contact:
    """Return the contact of two balls about core points; u, v pick a normal if they coincide."""
    gap = core1 - core2
    norm = math.sqrt(float(gap @ gap))
    normal = gap / norm if norm > _COINCIDENT else _any_normal(u, v)
    return Contact(norm - radius1 - radius2, core1 - radius1 * normal,
                   core2 + radius2 * normal, normal)


def capsule_capsule(
    a: np.ndarray, b: np.ndarray, radius1: float, c: np.ndarray, d: np.ndarray, radius2: float
) -> Contact:
    """Return the contact of the capsules a-b (radius1) and c-d (radius2), all in m."""
    core1, core2 = segment_segment(a, b, c, d)
    return _ball_contact(core1, radius1, core2, radius2, b - a, d - c)


def capsule_box(a: np.ndarray, b: np.ndarray, radius: float, box: Box) -> Contact:
    """Return the contact of the capsule a-b (radius, m) with a box.

    Outside the box the core segment's distance is the minimum of the convex piecewise
    quadratic sum_k max(|x_k(t)| - e_k, 0)^2 over t in [0, 1] (x in the box's axes), exact
    on each piece between the breakpoints |x_k(t)| = e_k. A core segment that enters the box
    gets minus the depth of its deepest point (the largest over t of the distance to the
    nearest face, a concave piecewise-linear function whose maximum lies at an end of the
    inside part or where two face distances cross), never deeper than the penetration depth
    (the shortest translation that separates them), and the normal is that face's outward
    normal: the direction that pushes the capsule out, though not the gradient of the depth.
    """
    rotation, e = box.rotation, box.half_extents
    x0 = rotation.T @ (a - box.center)
    u = rotation.T @ (b - a)
    t, squared = _outside_minimum(x0, u, e)
    if squared > _COINCIDENT**2:
        local = x0 + t * u
        surface = np.clip(local, -e, e)
        core = rotation @ local + box.center
        nearest = rotation @ surface + box.center
        gap = core - nearest
        distance = math.sqrt(squared)
        normal = gap / distance
        return Contact(distance - radius, core - radius * normal, nearest, normal)
    t, depth, axis, side = _deepest_point(x0, u, e)
    local = x0 + t * u
    surface = local.copy()
    surface[axis] = side * e[axis]
    normal = side * rotation[:, axis]
    core = rotation @ local + box.center
    return Contact(-depth - radius, core - radius * normal, rotation @ surface + box.center,
                   normal)


def _outside_minimum(x0: np.ndarray, u: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Return (t, f(t)) minimising f(t) = sum_k max(|x0_k + t u_k| - e_k, 0)^2 on [0, 1]."""
    moving = np.abs(u) > 0.0
    crossings = np.concatenate(((e - x0)[moving] / u[moving], (-e - x0)[moving] / u[moving]))
    knots = np.unique(np.concatenate(([0.0, 1.0], crossings[(crossings > 0) & (crossings < 1)])))
    best_t, best_value = 0.0, math.inf
    for t0, t1 in itertools.pairwise(knots):
        middle = x0 + 0.5 * (t0 + t1) * u
        # On this piece, each coordinate is above, below or within its slab throughout.
        offset = np.where(middle > e, x0 - e, np.where(middle < -e, x0 + e, 0.0))
        active = offset != 0.0
        slope2 = float(u[active] @ u[active])
        cross = float(u[active] @ offset[active])
        t = t0 if slope2 <= 0.0 else min(max(-cross / slope2, t0), t1)
        excess = np.maximum(np.abs(x0 + t * u) - e, 0.0)
        value = float(excess @ excess)
        if value < best_value:
            best_t, best_value = t, value
    return best_t, best_value


def _deepest_point(
    x0: np.ndarray, u: np.ndarray, e: np.ndarray
) -> tuple[float, float, int, float]:
    """Return (t, depth, axis, side) of the segment's deepest point in the box [-e, e].

    depth(t) = min over faces (axis k, side s) of e_k - s x_k(t); side is the nearest face's.
    """
    lower, upper = 0.0, 1.0
    for k in range(3):  # the part of [0, 1] inside every slab
        if u[k] != 0.0:
            ends = sorted(((-e[k] - x0[k]) / u[k], (e[k] - x0[k]) / u[k]))
            lower, upper = max(lower, ends[0]), min(upper, ends[1])
    if lower > upper:  # touching within rounding: the two ends met
        lower = upper = 0.5 * (lower + upper)
    # Face distances as lines c + m t: faces (k, +1) then (k, -1).
    intercept = np.concatenate((e - x0, e + x0))
    slope = np.concatenate((-u, u))
    candidates = [lower, upper]
    for i in range(6):
        for j in range(i + 1, 6):
            if slope[i] != slope[j]:
                t = (intercept[j] - intercept[i]) / (slope[i] - slope[j])
                if lower < t < upper:
                    candidates.append(t)
    times = np.array(candidates)
    depths = intercept[None, :] + times[:, None] * slope[None, :]
    nearest = depths.argmin(axis=1)
    best = int(depths[np.arange(times.size), nearest].argmax())
    face = int(nearest[best])
    return float(times[best]), float(depths[best, face]), face % 3, 1.0 if face < 3 else -1.0
