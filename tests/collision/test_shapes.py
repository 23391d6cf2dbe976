"""Closed-form capsule distances against coal, dense sampling and finite differences."""

from __future__ import annotations

import coal
import numpy as np
import pytest

from clikqp.collision.shapes import Box, Capsule, Obstacle, Sphere, segment_segment
from clikqp.errors import ModelInputError

RNG_SEED = 20261215


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _random_obstacles(rng: np.random.Generator) -> list[Obstacle]:
    return [
        Sphere(rng.normal(size=3) * 0.3, rng.uniform(0.05, 0.3)),
        Capsule(rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3, rng.uniform(0.05, 0.2)),
        Box(rng.normal(size=3) * 0.3, rng.uniform(0.05, 0.3, 3), _random_rotation(rng)),
    ]


def _coal_distance(obstacle: Obstacle, a: np.ndarray, b: np.ndarray, radius: float) -> float:
    capsule, rotation, center = Capsule(a, b, radius).coal_geometry()
    shape, shape_rotation, shape_center = obstacle.coal_geometry()
    return coal.distance(
        capsule, coal.Transform3s(rotation, center), shape,
        coal.Transform3s(shape_rotation, shape_center), coal.DistanceRequest(),
        coal.DistanceResult(),
    )


def _sampled_core_distance(obstacle: Obstacle, a: np.ndarray, b: np.ndarray) -> float:
    """Return the core segment's distance to the obstacle by dense sampling (>= the exact one)."""
    s = np.linspace(0.0, 1.0, 4001)[:, None]
    points = a + s * (b - a)
    if isinstance(obstacle, Sphere):
        return float(np.min(np.linalg.norm(points - obstacle.center, axis=1)) - obstacle.radius)
    if isinstance(obstacle, Capsule):  # each sample's exact projection on the other axis
        v = obstacle.end - obstacle.start
        t = np.clip((points - obstacle.start) @ v / (v @ v), 0.0, 1.0)[:, None]
        gaps = np.linalg.norm(points - (obstacle.start + t * v), axis=1)
        return float(gaps.min() - obstacle.radius)
    assert isinstance(obstacle, Box)
    local = (points - obstacle.center) @ obstacle.rotation
    outside = np.maximum(np.abs(local) - obstacle.half_extents, 0.0)
    return float(np.min(np.linalg.norm(outside, axis=1)))


def _random_cases(seed: int, spread: float):
    """Yield (a, b, radius, obstacle, contact) for 400 random capsules x 3 shapes."""
    rng = np.random.default_rng(seed)
    for _ in range(400):
        a, b = rng.normal(size=3) * spread, rng.normal(size=3) * spread
        radius = rng.uniform(0.01, 0.1)
        for obstacle in _random_obstacles(rng):
            contact = obstacle.capsule_contact(a, b, radius)
            np.testing.assert_allclose(
                contact.point1 - contact.point2, contact.distance * contact.normal, atol=1e-12
            )
            assert np.linalg.norm(contact.normal) == pytest.approx(1.0)
            yield a, b, radius, obstacle, contact


def test_separated_distances_match_coal_and_sampling() -> None:
    checked = 0
    for a, b, radius, obstacle, contact in _random_cases(RNG_SEED, 0.5):
        if contact.distance <= 0.0:
            continue
        checked += 1
        assert contact.distance == pytest.approx(_coal_distance(obstacle, a, b, radius), abs=1e-9)
        sampled = _sampled_core_distance(obstacle, a, b) - radius
        assert contact.distance <= sampled + 1e-12
        assert sampled - contact.distance < 2e-3  # the grid's resolution
    assert checked > 600


def test_penetration_sign_matches_coal() -> None:
    """Overlap is negative; spheres and capsules give coal's exact depth, boxes a bound."""
    overlapping = 0
    for a, b, radius, obstacle, contact in _random_cases(RNG_SEED + 1, 0.15):
        reference = _coal_distance(obstacle, a, b, radius)
        assert np.sign(contact.distance) == np.sign(reference)
        if contact.distance < 0.0:
            overlapping += 1
            if isinstance(obstacle, Box):
                # minus the deepest core point's depth: never deeper than coal's EPA depth
                assert reference - 1e-9 <= contact.distance
            else:
                assert contact.distance == pytest.approx(reference, abs=1e-9)
    assert overlapping > 300


def test_normal_is_the_gradient_of_the_distance_under_translation() -> None:
    """Translating the capsule by h e_i changes d by h n_i (the normal is dd/dx).

    Everywhere but inside a box, whose push-out direction is the nearest face's normal.
    """
    rng = np.random.default_rng(RNG_SEED + 2)
    h = 1e-7
    for _ in range(200):
        a, b = rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5
        for obstacle in _random_obstacles(rng):
            contact = obstacle.capsule_contact(a, b, 0.03)
            if isinstance(obstacle, Box) and contact.distance < -0.03:
                continue
            numeric = np.array([
                (obstacle.capsule_contact(a + h * e, b + h * e, 0.03).distance
                 - obstacle.capsule_contact(a - h * e, b - h * e, 0.03).distance) / (2 * h)
                for e in np.eye(3)
            ])
            np.testing.assert_allclose(numeric, contact.normal, atol=1e-5)


def test_segment_segment_parallel_and_degenerate() -> None:
    a, b = np.zeros(3), np.array([1.0, 0.0, 0.0])
    p, q = segment_segment(a, b, np.array([0.5, 1.0, 0.0]), np.array([2.0, 1.0, 0.0]))
    assert np.linalg.norm(p - q) == pytest.approx(1.0)
    p, q = segment_segment(a, a, np.array([0.0, 2.0, 0.0]), np.array([0.0, 2.0, 0.0]))
    np.testing.assert_allclose(q - p, [0.0, 2.0, 0.0])


@pytest.mark.parametrize("build, message", [
    (lambda: Sphere([0, 0], 0.1), "sphere center"),
    (lambda: Sphere([0, 0, 0], -0.1), "sphere radius"),
    (lambda: Capsule([0, 0, 0], [0, 0, np.nan], 0.1), "capsule end"),
    (lambda: Box([0, 0, 0], [0.1, 0.0, 0.1]), "half_extents"),
    (lambda: Box([0, 0, 0], [0.1, 0.1, 0.1], np.ones((3, 3))), "rotation"),
])
def test_bad_shapes_raise_naming_the_argument(build, message) -> None:
    with pytest.raises(ModelInputError, match=message):
        build()
