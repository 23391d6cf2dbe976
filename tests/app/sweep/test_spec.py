"""Sweep specs: the shipped ones load and hold the paper's methods; fields are checked."""

from dataclasses import replace

import pytest

from clikqp.app.scenario import load_scenario
from clikqp.app.sweep.draw import probe_scenario
from clikqp.app.sweep.spec import Range, load_spec
from clikqp.errors import ScenarioError
from tests.app.sweep.specs import TASKS, TINY, tiny_spec, write_spec

PAPER_METHODS = ["free", "OM A", "OM B p=2", "OM B p=4", "OM B p=6", "QP free + bounds",
                 "WQP OM A + bounds", "HQP OM A + bounds", "PG repeatable",
                 "WQP repeatable + bounds"]


@pytest.mark.parametrize("case", ["planar3", "spatial4"])
def test_the_paper_sweeps_run_the_paper_files_methods_on_their_arm(case):
    spec = load_spec(TASKS / f"sweep_paper_{case}.toml")
    paper = load_scenario(TASKS / f"paper_{case}.toml")
    # Case B's file has no OM B p=4; its sweep adds case A's row.
    rows = paper.methods + load_scenario(TASKS / "paper_planar3.toml").methods
    assert spec.runs == 1000 and spec.solvers == ("daqp",)
    assert [m for m, _, _ in spec.jobs] == PAPER_METHODS
    swept = probe_scenario(spec, 0)
    k0 = swept.raw["defaults"]["k0"]  # drawn in [gains] k0
    assert spec.k0 is not None and spec.k0.low <= k0 <= spec.k0.high
    for method in swept.methods:
        same = next(m for m in rows if m.name == method.name)
        # Every field as the paper's file defines the row, but the gain the sweep draws.
        gains = {"k0": same.k0, "objectives": tuple(
            replace(o, k0=p.k0) for o, p in zip(method.objectives, same.objectives, strict=True))}
        assert replace(method, **gains) == same
        assert all(o.k0 == k0 for o in method.objectives)
    assert swept.model.link_lengths.tolist() == paper.model.link_lengths.tolist() \
        if case == "planar3" else swept.model.nv == 4
    assert (swept.model.lower == paper.model.lower).all()
    assert swept.task_spec["axes"] == paper.task_spec["axes"]


@pytest.mark.parametrize("path", sorted(TASKS.glob("sweep_*.toml")), ids=lambda p: p.name)
def test_every_shipped_sweep_spec_loads(path):
    spec = load_spec(path)
    assert spec.jobs and spec.runs >= 100


def test_the_panda_sweep_loads_with_both_urdf_arms():
    spec = load_spec(TASKS / "sweep_panda.toml")
    assert [arm.name for arm in spec.arms] == ["panda_pose", "xarm7_pose"]
    assert probe_scenario(spec, 1).model.nv == 7


def test_ranges_and_fixed_values(tmp_path):
    spec = tiny_spec(tmp_path, TINY.replace("[curve]", "[gains]\ntask = [50, 150]\nk0 = 200\n\n"
                                            "[curve]"))
    assert spec.task_gain == Range(50.0, 150.0) and spec.k0 == Range(200.0, 200.0)
    assert spec.semi_axis == Range(0.05, 0.15)
    assert spec.arms[1].limit.low == pytest.approx(90 * 3.141592653589793 / 180)


def test_a_relative_arm_file_is_found_beside_the_spec(tmp_path):
    (tmp_path / "arm.toml").write_text((TASKS / "paper_planar3.toml").read_text())
    spec = tiny_spec(tmp_path, TINY.replace(str(TASKS / "paper_planar3.toml"), "arm.toml"))
    assert spec.arms[0].path == str(tmp_path / "arm.toml")


def test_an_error_in_a_method_names_the_spec_and_the_field(tmp_path):
    path = write_spec(tmp_path, TINY.replace("p = 6", "p = 6\nk1 = 3"))
    with pytest.raises(ScenarioError, match=r"tiny.toml: field 'methods\[1\].k1': unknown"):
        load_spec(path)


def test_the_fingerprint_follows_the_spec_and_its_arm_files(tmp_path):
    first = tiny_spec(tmp_path).fingerprint
    assert tiny_spec(tmp_path).fingerprint == first
    assert tiny_spec(tmp_path, TINY.replace("seed = 7", "seed = 70")).fingerprint != first
    (tmp_path / "arm.toml").write_text((TASKS / "paper_planar3.toml").read_text()
                                       .replace("gain = 100.0", "gain = 90.0"))
    moved = TINY.replace(str(TASKS / "paper_planar3.toml"), "arm.toml")
    assert tiny_spec(tmp_path, moved).fingerprint != first
