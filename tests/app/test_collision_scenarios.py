"""The obstacle scenarios: the collision rows keep every pair at the safety distance, and the
same methods without them penetrate (so the obstacle really is in the way)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from clikqp.app.methods import hard_limits, objective_terms, posture_terms
from clikqp.app.scenario import FieldReader, Scenario, load_scenario
from clikqp.app.scenario.collision import (
    CollisionSpec,
    check_collision_methods,
    read_collision,
    rpy_matrix,
)
from clikqp.collision.bodies import distance_metrics
from clikqp.errors import ScenarioError
from clikqp.metrics import compute_metrics
from clikqp.models.planar import PlanarArm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate

TASKS = Path(__file__).resolve().parents[2] / "tasks"


def _load(name: str) -> tuple[Scenario, CollisionSpec, dict[str, bool]]:
    scenario = load_scenario(TASKS / name)
    assert scenario.collision is not None
    wants = {m.name: "collision" in m.limits for m in scenario.methods}
    return scenario, scenario.collision, wants


def _run(scenario: Scenario, spec: CollisionSpec, index: int, collision: bool) -> dict[str, Any]:
    method = scenario.methods[index]
    tasks, trackings = scenario.make_tasks()
    objectives = objective_terms(scenario, method)
    limits = [limit for limit in hard_limits(scenario, method) if limit.name != "collision"]
    limits += [spec.limit(scenario.model)] if collision else []
    resolver = WeightedQP(tasks, objectives + posture_terms(scenario, method, objectives), limits)
    run = simulate(scenario.model, resolver, scenario.q0, trackings, scenario.duration,
                   scenario.dt)
    metrics = compute_metrics(run)
    metrics.update(distance_metrics(spec.geometry(scenario.model), run.q))
    return metrics


@pytest.mark.parametrize("name, max_error_with_limit", [
    ("paper_planar3_obstacle.toml", 2e-3),  # the arm goes round: 0.05 and 1.3 mm
    ("panda_obstacle.toml", 0.05),  # one redundant DoF: the TCP gives way, up to 37 mm
])
def test_obstacle_scenarios(name: str, max_error_with_limit: float) -> None:
    """With the rows: no penetration (d >= d_s), joints in range; without: penetration."""
    scenario, spec, wants = _load(name)
    assert spec.safety_distance == 0.01
    methods = [m.name for m in scenario.methods]
    for i, method in enumerate(methods):
        if not wants[method]:
            continue
        free = _run(scenario, spec, methods.index(method.replace(" + collision", "")), False)
        safe = _run(scenario, spec, i, True)
        assert free["min_distance_m"] < -0.04 and free["collision_steps"] > 500
        assert safe["min_distance_m"] >= spec.safety_distance - 1e-4
        assert safe["collision_steps"] == 0
        assert max(safe["violation_deg"]) == 0.0 and safe["min_margin"] > 0.0
        assert safe["max_error_m"] < max_error_with_limit
        assert free["max_error_m"] < 1e-4  # the obstacle is what costs the tracking


def _read(data: dict[str, Any], model: Any = None) -> CollisionSpec | None:
    planar = PlanarArm([0.5, 0.4, 0.3], [-3.0] * 3, [3.0] * 3)
    return read_collision(FieldReader(Path("x.toml"), data, "", 1.0), model or planar)


@pytest.mark.parametrize("data, field", [
    ({"obstacles": [{"type": "cube"}]}, "obstacles[0].type"),
    ({"obstacles": [{"type": "sphere", "center": [0, 0], "radius": 0.1}]},
     "obstacles[0].center"),
    ({"obstacles": [{"type": "sphere", "center": [1, 1, 0], "radius": -1}]},
     "obstacles[0].radius"),
    ({"obstacles": [{"type": "box", "center": [1, 1, 0], "half_extents": [0.1, 0, 0.1]}]},
     "obstacles[0].half_extents"),
    ({"obstacles": [{"type": "sphere", "center": [1, 1, 0], "radius": 0.1, "size": 2}]},
     "obstacles[0].size"),
    ({"obstacles": [{"type": "sphere", "name": "a", "center": [1, 1, 0], "radius": 0.1}] * 2},
     "obstacles"),
    ({"collision": {"safety_distance": 0.1, "influence_distance": 0.05}},
     "collision.influence_distance"),
    ({"collision": {"gain": 0}}, "collision.gain"),
    ({"collision": {"srdf": "panda.srdf"}}, "collision.srdf"),
    ({"collision": {"self_collision": "yes"}}, "collision.self_collision"),
    ({"collision": {"self_collision": False}}, "collision.self_collision"),
    ({"collision": {"radius": 0.1}}, "collision.radius"),
])
def test_bad_collision_fields_name_the_field(data: dict[str, Any], field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        _read(data)
    assert info.value.field == field


def test_urdf_collision_fields() -> None:
    from clikqp.collision.bodies import example_robot_collision_files
    from clikqp.models.pinocchio_arm import PinocchioArm

    panda = PinocchioArm.from_example_robot("panda")
    for data, field in (({"collision": {"link_radius": 0.1}}, "collision.link_radius"),
                        ({"collision": {"srdf": "missing.srdf"}}, "collision.srdf")):
        with pytest.raises(ScenarioError) as info:
            _read(data, panda)
        assert info.value.field == field
    urdf, srdf, _ = example_robot_collision_files("panda")
    assert srdf is not None
    given = _read({"collision": {"urdf": str(urdf), "srdf": str(srdf)}}, panda)
    default = _read({"collision": {}}, panda)
    assert given is not None and default is not None
    assert given.geometry(panda).pair_names == default.geometry(panda).pair_names
    assert default.geometry(panda).size == 28  # the SRDF leaves 28 capsule pairs of 9 links


def test_collision_fields_defaults_and_method_check() -> None:
    assert _read({}) is None
    spec = _read({"obstacles": [{"type": "box", "center": [1, 1, 0], "half_extents": [0.1] * 3,
                                 "rpy": [0.1, 0.2, 0.3]}]})
    assert spec is not None and spec.obstacles[0].name == "box0"
    assert (spec.safety_distance, spec.influence_distance, spec.gain) == (0.01, 0.05, 0.5)
    method = type("M", (), {"limits": ("position", "collision")})()
    with pytest.raises(ScenarioError, match="needs"):
        check_collision_methods(FieldReader(Path("x.toml"), {}, "", 1.0), None, [method])


def test_rpy_matrix_matches_pinocchio() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        np.testing.assert_allclose(rpy_matrix(rpy), pin.rpy.rpyToMatrix(rpy), atol=1e-12)
