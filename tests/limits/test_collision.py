"""Collision limit: distance gradients against finite differences, the damper bound after a QP
step, and runs that stop at the safety distance where the same run without the limit does not."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from clikqp.collision.bodies import (
    CapsuleArmGeometry,
    CollisionGeometry,
    PinocchioGeometry,
    distance_metrics,
    make_collision_geometry,
)
from clikqp.collision.shapes import Box, Capsule, Sphere
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.resolvers.base import Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.position import PositionTask
from tests.helpers import paper_planar_arm, paper_spatial_arm, random_configuration

PANDA_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


@lru_cache(maxsize=1)
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


def _planar_geometry() -> CapsuleArmGeometry:
    obstacles = [Sphere([0.3, 0.5, 0.0], 0.1), Capsule([-0.6, -0.2, -0.1], [-0.5, 0.3, 0.1], 0.05),
                 Box([0.5, -0.4, 0.0], [0.1, 0.15, 0.2])]
    return CapsuleArmGeometry(paper_planar_arm(), obstacles, link_radius=0.03)


def _spatial_geometry() -> CapsuleArmGeometry:
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    obstacles = [Sphere([0.3, 0.1, 0.4], 0.08), Capsule([0.0, 0.4, 0.0], [0.3, 0.3, 0.5], 0.04),
                 Box([-0.3, 0.0, 0.3], [0.05, 0.2, 0.1], rotation)]
    return CapsuleArmGeometry(paper_spatial_arm(), obstacles, link_radius=0.03)


def _panda_geometry() -> CollisionGeometry:
    obstacles = [Sphere([0.45, 0.1, 0.45], 0.08), Box([0.3, -0.3, 0.3], [0.05, 0.05, 0.2])]
    return make_collision_geometry(panda(), obstacles)


def _xarm7_geometry() -> CollisionGeometry:
    """The xArm7's URDF meshes (as convex hulls), its SRDF, one sphere."""
    return make_collision_geometry(PinocchioArm.from_example_robot("xarm7"),
                                   [Sphere([0.4, 0.0, 0.4], 0.05)])


def _pair_distance(geometry: CollisionGeometry, config: Configuration, q: np.ndarray,
                   pair: int) -> float:
    config.update(q)
    return float(geometry.update(config)[pair])


@pytest.mark.parametrize("build, step, tol, configurations", [
    (_planar_geometry, 1e-6, 1e-6, 30),
    (_spatial_geometry, 1e-6, 1e-6, 30),
    (_panda_geometry, 1e-5, 2e-4, 6),
    (_xarm7_geometry, 1e-5, 2e-4, 3),
])
def test_rows_match_finite_differences_of_pair_distances(build, step, tol, configurations) -> None:
    """Each row's G is -dd/dq: central differences of the pair's distance over q."""
    geometry = build()
    model = geometry.model
    limit = CollisionLimit(geometry, safety_distance=0.0, influence_distance=10.0, gain=1.0)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(configurations):
        q = random_configuration(model, rng)
        config = Configuration(model, q)
        rows = limit.inequalities(config, 1e-3)
        assert rows is not None
        G, h = rows[0].copy(), rows[1].copy()
        distances = geometry.update(config).copy()
        assert G.shape == (geometry.size, model.nv)  # d_i = 10 m: every pair has a row
        np.testing.assert_allclose(h, distances / 10.0)  # xi (d - 0) / (10 - 0)
        probe = Configuration(model, q)
        for pair in range(geometry.size):
            if distances[pair] <= 1e-3:  # penetration or contact: gradient not defined there
                continue
            numeric = np.array([
                (_pair_distance(geometry, probe, q + step * e, pair)
                 - _pair_distance(geometry, probe, q - step * e, pair)) / (2 * step)
                for e in np.eye(model.nv)
            ])
            np.testing.assert_allclose(-G[pair], numeric, atol=tol, err_msg=str(pair))
            checked += 1
    assert checked >= configurations * 2


def test_only_pairs_within_influence_distance_give_rows() -> None:
    geometry = _planar_geometry()
    config = Configuration(geometry.model, np.deg2rad([30.0, 40.0, -50.0]))
    distances = geometry.update(config).copy()
    d_i = float(np.sort(distances)[2]) + 1e-9  # exactly the three closest pairs count
    limit = CollisionLimit(geometry, safety_distance=0.0, influence_distance=d_i, gain=0.5)
    rows = limit.inequalities(config, 1e-3)
    assert rows is not None and rows[0].shape == (3, 3)
    np.testing.assert_allclose(np.sort(rows[1]), np.sort(distances)[:3] * 0.5 / d_i)
    far = CollisionLimit(geometry, safety_distance=0.0, influence_distance=1e-6, gain=0.5)
    assert far.inequalities(config, 1e-3) is None


def test_self_collision_pairs_are_filtered() -> None:
    planar = CapsuleArmGeometry(paper_planar_arm(), (), link_radius=0.02)
    assert planar.pair_names == (("link1", "link3"),)
    spatial = CapsuleArmGeometry(paper_spatial_arm(), (), link_radius=0.02)
    assert spatial.pair_names == (("link1", "link3"), ("link1", "link4"), ("link2", "link4"))
    # link2 has zero length, so link1 and link3 meet at its joint at every configuration
    links = [DHLink(0.0, 0.0), DHLink(0.0, 0.3), DHLink(np.pi / 2, 0.0), DHLink(0.0, 0.3)]
    arm = ModifiedDHArm(links, [-3.0] * 4, [3.0] * 4, tool=(0.3, 0.0, 0.0))
    folded = CapsuleArmGeometry(arm, (), link_radius=0.02)
    assert folded.pair_names == (("link1", "link4"), ("link2", "link4"))
    geometry = _panda_geometry()
    names = {tuple(sorted((a.rsplit("_", 1)[0], b.rsplit("_", 1)[0])))
             for a, b in geometry.pair_names}
    assert ("panda_hand", "panda_link5") not in names  # SRDF: disable_collisions
    assert ("panda_link0", "panda_link1") not in names  # adjacent
    assert ("panda_hand", "panda_link1") in names
    assert ("panda_link0_0", "sphere") not in geometry.pair_names  # both fixed


def test_panda_capped_cylinders_become_capsules() -> None:
    import coal

    geometry = _panda_geometry()
    assert isinstance(geometry, PinocchioGeometry)
    shapes = [type(go.geometry) for go in geometry.geometry_model.geometryObjects]
    assert coal.Capsule in shapes and coal.Cylinder not in shapes
    # the capsule equals the union of the cylinder and its end spheres: compare with them
    loaded = _unmerged_panda_distance()
    config = Configuration(panda(), PANDA_READY)
    merged = geometry.update(config)
    index = geometry.pair_names.index(("panda_link7_0", "sphere"))
    assert merged[index] == pytest.approx(loaded, abs=1e-7)


def _unmerged_panda_distance() -> float:
    """Return link7's first cylinder-and-spheres distance to the sphere, from the raw URDF."""
    import pinocchio as pin

    from clikqp.collision.bodies import example_robot_collision_files

    urdf, _, package_dir = example_robot_collision_files("panda")
    model = panda().model
    raw = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION,
                                package_dirs=[str(package_dir)])
    shape, rotation, center = Sphere([0.45, 0.1, 0.45], 0.08).coal_geometry()
    sphere = raw.addGeometryObject(pin.GeometryObject("sphere", 0, 0, pin.SE3(rotation, center),
                                                      shape))
    for name in ("panda_link7_0", "panda_link7_1", "panda_link7_2"):
        raw.addCollisionPair(pin.CollisionPair(raw.getGeometryId(name), sphere))
    data = pin.GeometryData(raw)
    pin.computeDistances(model, model.createData(), raw, data, PANDA_READY)
    return min(result.min_distance for result in data.distanceResults)


def _run(model: RobotModel, q0: np.ndarray, target: np.ndarray, axes: tuple[str, ...],
         limits: list, steps: int, geometry: CollisionGeometry, dt: float = 1e-3,
         hierarchical: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Return (q samples (steps + 1, n), smallest distance per sample) of a WQP (HQP) run."""
    task = PositionTask(frame=None, axes=axes, gain=20.0)
    task.set_target(target)
    resolver: Resolver = (
        HierarchicalQP([[task]], limits) if hierarchical else WeightedQP([task], limits=limits)
    )
    config = Configuration(model, q0)
    samples = [config.q.copy()]
    for k in range(steps):
        config.integrate(resolver.velocity(config, k * dt, dt), dt)
        samples.append(config.q.copy())
    q = np.array(samples)
    return q, geometry.distance_series(q)


def test_damper_bound_holds_after_each_step() -> None:
    """d(q + qdot dt) >= d_s whenever the step started at or above d_s (second-order slack)."""
    geometry = _planar_geometry()
    model = geometry.model
    rng = np.random.default_rng(3)
    d_s, d_i = 0.02, 0.1
    limit = CollisionLimit(geometry, safety_distance=d_s, influence_distance=d_i, gain=1.0)
    speed = VelocityLimit(np.full(3, 3.0))
    checked = with_rows = 0
    for _ in range(200):
        q = random_configuration(model, rng)
        config = Configuration(model, q)
        if geometry.min_distance(config) < d_s:
            continue
        task = PositionTask(frame=None, axes=("x", "y"), gain=10.0)
        task.set_target(rng.uniform(-1.0, 1.0, 3))
        # |qdot| <= 3 rad/s: a step moves the 1.2 m arm < 1.1 cm, less than d_i - d_s, so no
        # pair jumps from beyond d_i (no row) to below d_s in one step
        dt = 1e-3
        qdot = WeightedQP([task], limits=[limit, speed]).velocity(config, 0.0, dt)
        rows = limit.inequalities(config, dt)
        if rows is not None:
            assert np.all(rows[0] @ qdot <= rows[1] + 1e-9)
            with_rows += 1
        before = geometry.update(config).copy()
        config.integrate(qdot, dt)
        after = geometry.update(config)
        # each pair: d_s <= d after, to second order in the step (d'' qdot^2 dt^2 / 2)
        assert np.all(after[before >= d_s] >= d_s - 1e-5)
        checked += 1
    assert checked > 50 and with_rows > 20


def test_planar_run_stops_at_the_safety_distance() -> None:
    """The tip is sent to the centre of a sphere: with the limit it stops at d_s."""
    model = paper_planar_arm()
    q0 = np.deg2rad([180.0, -90.0, -90.0])  # tip at (-0.2, 0.4)
    obstacle = Sphere([0.1, 0.55, 0.0], 0.08)
    geometry = CapsuleArmGeometry(model, [obstacle], link_radius=0.02, self_collision=False)
    d_s = 0.01
    joints = PositionLimit(model.lower, model.upper)
    limit = CollisionLimit(geometry, safety_distance=d_s, influence_distance=0.06, gain=0.5)
    target = obstacle.center
    _, free = _run(model, q0, target, ("x", "y"), [joints], 1500, geometry)
    _, safe = _run(model, q0, target, ("x", "y"), [joints, limit], 1500, geometry)
    assert free.min() < -0.05  # the tip goes deep into the sphere
    assert safe.min() >= d_s - 1e-6
    assert safe[-1] == pytest.approx(d_s, abs=1e-3)  # it came to rest on the safety distance
    assert free[0] == safe[0] > 0.2


@pytest.mark.parametrize("hierarchical", [False, True])
def test_planar_fold_stops_at_the_safety_distance(hierarchical: bool) -> None:
    """A tip target by the base folds link 3 onto link 1: with the rows they stay d_s apart."""
    model = paper_planar_arm()
    geometry = CapsuleArmGeometry(model, (), link_radius=0.03)  # self-collision: link1-link3
    d_s = 0.01
    joints = PositionLimit(model.lower, model.upper)
    limit = CollisionLimit(geometry, safety_distance=d_s, influence_distance=0.05, gain=0.5)
    q0, target = np.deg2rad([90.0, -90.0, -90.0]), np.array([0.0, 0.05, 0.0])
    _, free = _run(model, q0, target, ("x", "y"), [joints], 1500, geometry,
                   hierarchical=hierarchical)
    _, safe = _run(model, q0, target, ("x", "y"), [joints, limit], 1500, geometry,
                   hierarchical=hierarchical)
    assert free.min() < -0.05
    assert safe.min() >= d_s - 1e-6
    assert safe[-1] == pytest.approx(d_s, abs=1e-4)


@pytest.mark.parametrize("arm", ["planar", "panda"])
def test_a_start_in_penetration_is_pushed_out(arm: str) -> None:
    """Below d_s the bound turns positive: an overlapping pair separates up to d_s."""
    if arm == "planar":
        model: RobotModel = paper_planar_arm()
        q0 = np.deg2rad([180.0, -90.0, -90.0])
        ball = Sphere([-0.48, 0.2, 0.0], 0.03)  # overlaps link 2, from (-0.5, 0) to (-0.5, 0.4)
        geometry = make_collision_geometry(model, [ball], self_collision=False, link_radius=0.02)
        axes: tuple[str, ...] = ("x", "y")
    else:
        model, q0 = panda(), PANDA_READY
        elbow = Configuration(model, q0).frame_position("panda_link4")
        ball = Sphere(elbow + np.array([0.0, 0.0, 0.12]), 0.05)
        geometry = make_collision_geometry(model, [ball], self_collision=False)
        axes = ("x", "y", "z")
    start = Configuration(model, q0)
    assert geometry.min_distance(start) < -0.01
    d_s = 0.01
    limit = CollisionLimit(geometry, safety_distance=d_s, influence_distance=0.02, gain=0.1)
    rows = limit.inequalities(start, 1e-3)
    assert rows is not None and rows[1].min() >= -0.1  # the push-out speed is capped at xi
    target = start.position.copy()  # hold the tip: the redundancy moves the link out
    # bounded joint speeds, as in any method: the row alone may ask for any null-space speed
    speed = VelocityLimit(np.full(model.nv, 3.0))
    _, series = _run(model, q0, target, axes, [limit, speed], 1500, geometry)
    assert np.all(np.diff(series) >= -1e-6)  # never (to 1 um) closer than the step before
    assert series[-1] == pytest.approx(d_s, abs=1e-3)


def test_rate_is_capped_at_one_step() -> None:
    """With xi / (d_i - d_s) > 1 / dt the bound is (d - d_s) / dt: no step past the gap."""
    geometry = _planar_geometry()
    config = Configuration(geometry.model, np.deg2rad([30.0, 40.0, -50.0]))
    limit = CollisionLimit(geometry, safety_distance=0.01, influence_distance=10.0, gain=1e6)
    rows = limit.inequalities(config, 1e-3)
    assert rows is not None
    np.testing.assert_allclose(rows[1], (geometry.update(config) - 0.01) / 1e-3)


def test_panda_folding_into_itself_stops_at_the_safety_distance() -> None:
    """The hand sent to the base column hits link 1 without the limit, stops at d_s with it."""
    model = panda()
    geometry = make_collision_geometry(model)  # self-collision only, SRDF-filtered
    d_s = 0.01
    joints = PositionLimit(model.lower, model.upper)
    limit = CollisionLimit(geometry, safety_distance=d_s, influence_distance=0.05, gain=0.5)
    target = np.array([0.1, 0.0, 0.25])  # beside link 1, reached with the fingers inside it
    _, free = _run(model, PANDA_READY, target, ("x", "y", "z"), [joints], 800, geometry)
    _, safe = _run(model, PANDA_READY, target, ("x", "y", "z"), [joints, limit], 800, geometry)
    assert free.min() < -3e-3
    assert safe.min() >= d_s - 1e-4
    assert safe[-1] == pytest.approx(d_s, abs=2e-3)


def test_distance_metrics_hook() -> None:
    geometry = _planar_geometry()
    model = geometry.model
    inside = np.deg2rad([0.0, 0.0, 0.0])  # the straight arm along x: link3 crosses no obstacle
    q = np.array([model.middle, inside, inside])
    series = geometry.distance_series(q)
    metrics = distance_metrics(geometry, q)
    assert metrics["min_distance_m"] == pytest.approx(series.min())
    assert metrics["collision_steps"] == int(np.count_nonzero(series[1:] < 0.0))
    assert distance_metrics(None, q) == {"min_distance_m": None, "collision_steps": None}


@pytest.mark.parametrize("kwargs, message", [
    ({"safety_distance": -0.1}, "safety_distance"),
    ({"influence_distance": 0.001}, "influence_distance"),
    ({"gain": 0.0}, "gain"),
    ({"gain": float("nan")}, "gain"),
])
def test_bad_parameters_raise_naming_the_argument(kwargs, message) -> None:
    with pytest.raises(ModelInputError, match=message):
        CollisionLimit(_planar_geometry(), **kwargs)


def test_bad_geometry_inputs_raise() -> None:
    with pytest.raises(ModelInputError, match="link_radius"):
        CapsuleArmGeometry(paper_planar_arm(), (), link_radius=0.0)
    with pytest.raises(ModelInputError, match="obstacles"):
        CapsuleArmGeometry(paper_planar_arm(), ["sphere"])  # type: ignore[list-item]
    with pytest.raises(ModelInputError, match="urdf"):
        PinocchioGeometry(panda(), "/nonexistent.urdf")
    with pytest.raises(ModelInputError, match="q_samples"):
        _planar_geometry().distance_series(np.zeros((2, 5)))
