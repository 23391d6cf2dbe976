"""Runs are drawn from (seed, run index) alone; curves pass through the start and are
reachable; arms from files of either angle unit give the same robot."""

import numpy as np
import pytest

from clikqp.app.scenario import parse_scenario
from clikqp.app.sweep.draw import DrawError, draw_run, draw_start, generator, robot_table
from clikqp.app.sweep.reach import follows_curve
from clikqp.configuration import Configuration
from tests.app.sweep.specs import TASKS, TINY, tiny_spec


def test_a_run_depends_on_the_seed_and_its_index_only(tmp_path):
    spec = tiny_spec(tmp_path)
    later = [draw_run(spec, i) for i in (5, 3, 4)]  # any order, any process
    fresh = tiny_spec(tmp_path)
    for i, draw in zip((5, 3, 4), later, strict=True):
        again = draw_run(fresh, i)
        assert again.document == draw.document and again.params == draw.params
    assert draw_run(spec, 3).document != draw_run(spec, 5).document
    other = tiny_spec(tmp_path, TINY.replace("seed = 7", "seed = 8"))
    assert draw_run(other, 3).document["start"] != draw_run(spec, 3).document["start"]


def test_the_generator_is_pcg64_of_the_seed_sequence_of_seed_and_index():
    expected = np.random.Generator(np.random.PCG64(np.random.SeedSequence([7, 12]))).uniform()
    assert generator(7, 12).uniform() == expected


def test_arms_take_turns_and_random_planar_arms_are_drawn(tmp_path):
    spec = tiny_spec(tmp_path)
    documents = [draw_run(spec, i).document for i in range(6)]
    assert [d["robot"]["type"] for d in documents] == ["planar"] * 6
    assert all(d["robot"]["link_lengths"] == [0.5, 0.4, 0.3] for d in documents[0::2])
    sizes = {len(d["robot"]["link_lengths"]) for d in documents[1::2]}
    assert sizes <= {3, 4, 5}
    assert len({tuple(d["robot"]["link_lengths"]) for d in documents[1::2]}) == 3


def test_the_curve_starts_at_the_tip_and_every_sample_is_reachable(tmp_path):
    spec = tiny_spec(tmp_path)
    for i in range(4):
        draw = draw_run(spec, i)
        scenario = parse_scenario(draw.document, tmp_path / "x.toml")
        start = Configuration(scenario.model, scenario.q0)
        assert np.allclose(scenario.trajectory.sample(0.0).position, start.position, atol=1e-12)
        period = scenario.trajectory.period
        assert scenario.duration == pytest.approx(2 * period)
        times = np.linspace(0.0, period, 33)[1:]
        targets = np.array([scenario.trajectory.sample(t).position for t in times])
        rows = np.array([0, 1])
        assert follows_curve(scenario.model, scenario.q0, "tool", rows, targets[:, rows], 1e-4)


def test_an_unreachable_curve_is_refused_by_the_ik_check(tmp_path):
    scenario = parse_scenario(draw_run(tiny_spec(tmp_path), 0).document, tmp_path / "x.toml")
    far = np.array([[3.0, 0.0]])  # the arm reaches 1.2 m
    assert not follows_curve(scenario.model, scenario.q0, "tool", np.array([0, 1]), far, 1e-4)


def test_no_reachable_curve_is_a_draw_error_with_the_drawn_parameters(tmp_path):
    text = TINY.replace("semi_axis = [0.05, 0.15]", "semi_axis = [2.0, 3.0]").replace(
        "[curve]", "[curve]\nmax_redraws = 3")
    spec = tiny_spec(tmp_path, text)
    with pytest.raises(DrawError, match="no reachable curve in 3 draws") as caught:
        draw_run(spec, 0)
    assert caught.value.params["draw_redraws"] == 2
    assert len(caught.value.params["draw_q0_deg"]) == 3


def test_starts_are_uniform_within_the_limits_less_the_margin(tmp_path):
    spec = tiny_spec(tmp_path)
    model = parse_scenario(draw_run(spec, 0).document, tmp_path / "x.toml").model
    rng = np.random.default_rng(0)
    q = np.array([draw_start(model, 0.1, rng) for _ in range(2000)])
    span = model.upper - model.lower
    assert np.all(q >= model.lower + 0.1 * span) and np.all(q <= model.upper - 0.1 * span)
    # Uniform: the mean is the middle, the spread (0.8 span) / sqrt(12).
    assert np.allclose(q.mean(axis=0), model.middle, atol=0.03 * span)
    assert np.allclose(q.std(axis=0), 0.8 * span / np.sqrt(12), rtol=0.05)


def test_a_robot_in_radians_reads_the_same_in_a_spec_in_degrees(tmp_path):
    text = (TASKS / "paper_spatial4.toml").read_text()
    radians = text.replace('angles = "deg"', 'angles = "rad"')
    for key in ("lower", "upper", "velocity_limit"):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"{key} = "))
        values = [float(v) for v in line.split("[")[1].split("]")[0].split(",")]
        radians = radians.replace(line, f"{key} = {np.deg2rad(values).tolist()}")
    radians = radians.replace("alpha = -90", f"alpha = {np.deg2rad(-90.0)}")
    start = np.deg2rad([90, -90, -90, 45]).tolist()
    radians = radians.replace("q = [90, -90, -90, 45]", f"q = {start}")
    (tmp_path / "rad.toml").write_text(radians)
    deg_spec = tiny_spec(tmp_path, TINY.replace(str(TASKS / "paper_planar3.toml"),
                                                str(TASKS / "paper_spatial4.toml")))
    rad_spec = tiny_spec(tmp_path, TINY.replace(str(TASKS / "paper_planar3.toml"),
                                                str(tmp_path / "rad.toml")))
    rng = np.random.default_rng(0)
    from_deg = robot_table(deg_spec.arms[0], deg_spec, rng)
    from_rad = robot_table(rad_spec.arms[0], rad_spec, rng)
    for key in ("lower", "upper", "velocity_limit"):
        assert np.allclose(from_deg[key], from_rad[key])
    assert from_rad["links"][1]["alpha"] == pytest.approx(-90.0)
