"""The catalog: scenario names map to classes through one registration block each."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clikqp.app.catalog import LIMITS, OBJECTIVES, RESOLVERS, TASKS
from clikqp.app.methods import build_resolver, hard_limits, objective_terms
from clikqp.app.registry import Parameter, Registry
from clikqp.app.scenario import load_scenario
from clikqp.errors import ModelInputError, ScenarioError
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective

ROOT = Path(__file__).resolve().parents[2]
PLANAR = (ROOT / "tasks" / "paper_planar3.toml").read_text()


def write(tmp_path, text):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_every_kind_a_shipped_scenario_uses_is_registered():
    assert {"position", "orientation", "pose"} <= set(TASKS.names())
    assert {"om_a", "om_b"} <= set(OBJECTIVES.names())
    assert {"position", "velocity"} <= set(LIMITS.names())
    assert set(RESOLVERS.names()) >= {"projected_gradient", "weighted_qp", "hierarchical_qp"}


def test_an_unknown_name_lists_the_known_ones_and_a_twice_registered_name_is_refused():
    with pytest.raises(ModelInputError, match="om_a"):
        OBJECTIVES.entry("om_z")
    registry = Registry("thing")
    registry.register("a", lambda: None)
    with pytest.raises(ValueError, match="twice"):
        registry.register("a", lambda: None)


def test_a_parameter_checks_its_range():
    gain = Parameter("g", 1.0, minimum=0.0, exclusive_minimum=True, maximum=1.0)
    assert gain.check(0.5) is None
    assert gain.check(0.0) == "must be > 0"
    assert gain.check(1.5) == "must be <= 1"
    assert Parameter("k", "a", kind="string", choices=("a", "b")).check("c") is not None


def test_a_new_limit_is_usable_from_a_scenario_file_with_one_registration(tmp_path):
    LIMITS.register(
        "slow", lambda scenario, p: VelocityLimit(np.full(scenario.model.nv, p["slow_speed"])),
        (Parameter("slow_speed", 0.5, minimum=0.0, exclusive_minimum=True, angle=True),),
    )
    try:
        text = PLANAR.replace('name = "QP free + bounds"',
                              'name = "QP free + bounds"\nslow_speed = 10.0', 1)
        text = text.replace('limits = ["position", "velocity"]', 'limits = ["position", "slow"]')
        scenario = load_scenario(write(tmp_path, text))
        spec = next(m for m in scenario.methods if m.name == "QP free + bounds")
        velocity = [limit for limit in hard_limits(scenario, spec)
                    if isinstance(limit, VelocityLimit)]
        np.testing.assert_allclose(velocity[0].bound, np.deg2rad(10.0))  # the file says deg
        with pytest.raises(ScenarioError) as info:
            load_scenario(write(tmp_path, text.replace("slow_speed = 10.0", "slow_speed = -1")))
        assert info.value.field.endswith("slow_speed")
    finally:
        LIMITS._entries.pop("slow")


def test_a_method_lists_several_objectives_each_with_its_gain(tmp_path):
    text = PLANAR.replace(
        'objective = "om_b"\np = 2',
        'objectives = [{type = "om_b", p = 2, k0 = 250.0}, {type = "om_a", k0 = 100.0, order = 2}]',
        1,
    )
    assert text != PLANAR
    scenario = load_scenario(write(tmp_path, text))
    spec = next(m for m in scenario.methods if m.name == "OM B p=2")
    terms = objective_terms(scenario, spec)
    assert [type(t.objective) for t in terms] == [PNormObjective, LiegeoisObjective]
    assert [(t.gain, t.order) for t in terms] == [(250.0, spec.order), (100.0, 2)]
    assert terms[0].objective.p == 2.0
    tasks, _ = scenario.make_tasks()
    built = build_resolver(scenario, spec, "numpy", tasks).objectives
    assert [(type(t.objective), t.gain, t.order) for t in built] == [
        (type(t.objective), t.gain, t.order) for t in terms
    ]


@pytest.mark.parametrize(("new", "field"), [
    ('objectives = [{type = "om_c", k0 = 1.0}]', "methods[2].objectives[0].type"),
    ('objectives = [{type = "om_b", p = 1, k0 = 1.0}]', "methods[2].objectives[0].p"),
    ('objectives = [{type = "om_b", k0 = -1.0}]', "methods[2].objectives[0].k0"),
    ('objectives = [{type = "om_a", k0 = 1.0, gain = 3}]', "methods[2].objectives[0].gain"),
    ('objectives = [3]', "methods[2].objectives[0]"),
])
def test_a_malformed_objective_list_names_the_field(tmp_path, new, field):
    text = PLANAR.replace('objective = "om_b"\np = 2', new, 1)
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    assert info.value.field == field, str(info.value)
