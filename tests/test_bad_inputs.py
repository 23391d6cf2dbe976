"""Bad input never ends in a traceback: a typed error with its exit code, or a documented result.

Every case of the registry in `tests/bad_inputs/` (one module per area: scenario files, the
library API, numerics, QP solvers, ...) runs here as one parametrised test; a known gap is a
strict xfail whose reason names the fix. `python docs/make_bad_inputs.py` runs the same
registry and writes `docs/bad_inputs.md`; this module writes nothing. Besides the registry:
scenario-file errors found while running name the file and field, a Hypothesis fuzz mutates
the shipped scenario files (each mutation loads or raises ScenarioError), and the
FallbackResolver's policies are checked step by step.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clikqp.app.scenario import load_scenario, parse_scenario
from clikqp.configuration import Configuration
from clikqp.errors import (
    ClikqpError,
    InfeasibleQPError,
    ModelInputError,
    NonFiniteError,
    ScenarioError,
    SolverFailureError,
    SolverNotAvailableError,
    StartOutsideLimitsError,
)
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.qp import available_solvers
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate
from tests.bad_inputs._common import (
    BASE,
    ROOT,
    START,
    TASKS,
    edited,
    ellipse_task,
    planar_arm,
    run_library,
)
from tests.bad_inputs.cases import Case, Outcome, all_cases, observe, verdict
from tests.bad_inputs.solvers import failing_from, raise_failure

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CASES = all_cases()


def _param(case: Case) -> Any:
    marks = [pytest.mark.xfail(strict=True, reason=case.gap)] if case.gap else []
    return pytest.param(case, id=f"{case.area}: {case.label}", marks=marks)


@pytest.mark.parametrize("case", [_param(case) for case in CASES])
def test_a_bad_input_gives_its_typed_error_or_its_documented_result(case: Case, tmp_path):
    outcome = observe(case, tmp_path)
    problem = verdict(case, outcome)
    assert problem is None, problem


def test_the_registry_has_at_least_150_distinct_cases_in_every_area():
    labels = [case.label for case in CASES]
    assert len(set(labels)) == len(labels) >= 150
    assert {"scenario file", "library API", "numerics", "QP solvers"} <= {c.area for c in CASES}


def test_a_case_label_registered_twice_is_refused():
    from tests.bad_inputs.cases import register

    with pytest.raises(ValueError, match="registered twice"):
        register(CASES[0])


def test_the_verdict_catches_a_wrong_type_a_missing_fragment_and_an_unexpected_result():
    expects = Case("x", "test", lambda _: "ok", ModelInputError, "named")
    assert verdict(expects, Outcome(ModelInputError("named"), "named")) is None
    assert "expected ModelInputError" in verdict(expects, Outcome(ValueError("named"), "named"))
    assert "expected ModelInputError" in verdict(expects, Outcome(None, "named"))
    assert "lacks 'named'" in verdict(expects, Outcome(ModelInputError("other"), "other"))
    result = Case("y", "test", lambda _: "ok", None, "ok")
    assert verdict(result, Outcome(None, "ok")) is None
    assert "expected a result" in verdict(result, Outcome(ModelInputError("ok"), "ok"))
    assert Outcome(ValueError("v"), "v").kind == "ValueError (untyped: a traceback)"
    assert Outcome(ValueError("v"), "v").exit_code == 1
    assert Outcome(ModelInputError("v"), "v").exit_code == 3


def test_the_generator_renders_each_case_with_its_status(tmp_path):
    spec = importlib.util.spec_from_file_location("make_bad_inputs",
                                                  ROOT / "docs" / "make_bad_inputs.py")
    assert spec is not None and spec.loader is not None
    generator = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generator)
    cases = [
        Case("a | b", "area 1", lambda _: "fine", None, "fine"),
        Case("typed", "area 1", lambda _: "x", ModelInputError, "q"),
        Case("gap", "area 2", lambda _: "x", ModelInputError, gap="fix it in x.py"),
    ]
    outcomes = [Outcome(None, "fine"), Outcome(ModelInputError("bad q"), "bad q"),
                Outcome(ValueError("boom"), "boom")]
    text = generator.render(list(zip(cases, outcomes, strict=True)))
    assert "| a \\| b | result | 0 | fine | as required |" in text
    assert "| typed | ModelInputError | 3 | bad q | as required |" in text
    assert "| gap | ValueError (untyped: a traceback) | 1 | boom | known gap 1 |" in text
    assert "1. gap: fix it in x.py" in text
    assert text.index("## area 1") < text.index("## area 2")
    assert "3 cases" in text


# ----------------------------------------------------------------------------------------------
# Scenario-file errors found while running still name the file and the field
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "field"),
    [(("q = [180, -90, -90]", "q = [180, -170, -90]"), "start.q"),
     (('name = "QP free + bounds"', 'name = "QP free + bounds"\nsolver = "nope"'),
      "methods[5].solver")],
    ids=["start outside limits", "unknown solver"],
)
def test_errors_in_a_file_found_while_running_still_name_the_file_and_field(
    edit, field, tmp_path
):
    path = tmp_path / "bad.toml"
    path.write_text(edited((edit,)))
    with pytest.raises(ClikqpError) as info:
        run_library(path)
    assert str(path) in str(info.value) and field in str(info.value)


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("lower = [-360, -160, -160]", "lower = [-360, 170, -160]", "robot.lower"),
        ("velocity_limit = [180, 180, 180]", "velocity_limit = [0, 180, 180]",
         "robot.velocity_limit"),
        ("cos = [[-0.2, 0.0, 0.0]]", "cos = [[nan, 0.0, 0.0]]", "trajectory.cos"),
    ],
)
def test_a_model_level_error_names_the_exact_field(old, new, field, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field.startswith(field)


def test_an_unknown_solver_lists_the_installed_ones(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace('solvers = ["daqp"]', 'solvers = ["nope"]'))
    with pytest.raises(ClikqpError) as info:
        run_library(path)
    assert "nope" in str(info.value)
    assert all(solver in str(info.value) for solver in available_solvers())


# ----------------------------------------------------------------------------------------------
# Fuzz: any mutation of a shipped scenario loads or raises ScenarioError
# ----------------------------------------------------------------------------------------------

SHIPPED = sorted(p for p in TASKS.glob("*.toml") if not p.name.startswith("sweep_"))

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
    st.text(max_size=8), st.sampled_from([float("nan"), float("inf"), -1.0, 0.0, 1e300]),
)
_values = st.recursive(
    _scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.text(max_size=6), inner, max_size=3
    ), max_leaves=6,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path in a parsed TOML document (list indices included)."""
    found = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        path = (*prefix, key)
        found.append(path)
        if isinstance(value, dict | list):
            found += _paths(value, path)
    return found


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        data = data[key]
    return data


@st.composite
def mutated_documents(draw: st.DrawFn) -> tuple[Path, dict[str, Any]]:
    path = draw(st.sampled_from(SHIPPED))
    data = tomllib.loads(path.read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        target = draw(st.sampled_from(paths))
        parent, key = _parent(data, target), target[-1]
        action = draw(st.sampled_from(["delete", "retype", "add"]))
        if action == "delete":
            del parent[key]
        elif action == "retype":
            parent[key] = draw(_values.filter(lambda v, old=parent[key]: type(v) is not type(old)))
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(_values)
        else:
            parent.append(draw(_values))
    return path, data


@settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(mutated_documents())
def test_a_mutated_scenario_document_loads_or_raises_a_scenario_error(document):
    path, data = document
    try:
        parse_scenario(data, path)
    except ScenarioError as exc:
        assert str(path) in str(exc) and exc.field
    except (StartOutsideLimitsError, SolverNotAvailableError) as exc:
        # A mutated unit or limit can put the start outside; both errors name file and field.
        assert str(path) in str(exc) and "field '" in str(exc)


@given(source=st.sampled_from(SHIPPED), data=st.data())
def test_a_truncated_or_line_deleted_scenario_file_loads_or_raises_a_scenario_error(
    source, data, tmp_path_factory
):
    lines = source.read_text().splitlines(keepends=True)
    if data.draw(st.booleans()):
        del lines[data.draw(st.integers(0, len(lines) - 1))]
        text = "".join(lines)
    else:
        text = "".join(lines)[: data.draw(st.integers(0, sum(map(len, lines))))]
    path = tmp_path_factory.mktemp("fuzz") / source.name
    path.write_text(text)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert str(path) in str(exc)
    except (StartOutsideLimitsError, SolverNotAvailableError) as exc:
        # Deleting `angles = "deg"` puts the start outside; both errors name file and field.
        assert str(path) in str(exc) and "field '" in str(exc)


# ----------------------------------------------------------------------------------------------
# FallbackResolver: a failed step falls back to another solver or holds, and is recorded
# ----------------------------------------------------------------------------------------------


class Scripted(Resolver):
    """A resolver that fails (raises `error`, or returns NaN) at chosen times, else moves."""

    def __init__(self, fail_at: set[float], error: Exception | None, name: str = "scripted"):
        self.fail_at, self.error, self.name = fail_at, error, name
        self.resets = 0
        self.calls: list[float] = []

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        self.calls.append(t)
        if any(abs(t - f) < 1e-9 for f in self.fail_at):
            if self.error is None:
                return np.full(config.nq, np.nan)
            raise self.error
        return np.full(config.nq, 0.1 if self.name == "scripted" else 0.2)

    def reset(self) -> None:
        self.resets += 1


def _fallback_run(resolver: Resolver):
    arm, task = planar_arm(), ellipse_task()
    return simulate(arm, resolver, START, task.tracking, duration=0.05, dt=0.01)


def test_a_failed_step_is_solved_by_the_fallback_and_recorded():
    primary = Scripted({0.02}, SolverFailureError("QP solver daqp failed (status 7)"))
    fallback = Scripted(set(), None, name="other")
    resolver = FallbackResolver(primary, fallback)
    run = _fallback_run(resolver)
    steps = np.diff(run.q, axis=0) / 0.01
    np.testing.assert_allclose(steps[:, 0], [0.1, 0.1, 0.2, 0.1, 0.1])
    assert resolver.events == [{
        "time": 0.02, "kind": "fallback_solver", "error": "QP solver daqp failed (status 7)",
        "error_type": "SolverFailureError",
    }]
    assert fallback.calls == [0.02]


def test_hold_mode_keeps_the_position_on_an_infeasible_step_and_records_it():
    primary = Scripted({0.01, 0.03}, InfeasibleQPError("joint velocity bounds conflict"))
    resolver = FallbackResolver(primary, mode="hold")
    run = _fallback_run(resolver)
    steps = np.diff(run.q, axis=0) / 0.01
    np.testing.assert_allclose(steps[:, 0], [0.1, 0.0, 0.1, 0.0, 0.1])
    assert [(e["time"], e["kind"], e["error_type"]) for e in resolver.events] == [
        (0.01, "hold", "InfeasibleQPError"), (0.03, "hold", "InfeasibleQPError")
    ]


def test_a_non_finite_primary_velocity_counts_as_a_solver_failure():
    resolver = FallbackResolver(Scripted({0.0}, None), mode="hold")
    run = _fallback_run(resolver)
    assert np.all(np.isfinite(run.q))
    assert resolver.events[0]["error_type"] == "SolverFailureError"
    assert "non-finite" in resolver.events[0]["error"]


def test_when_the_fallback_fails_too_hold_mode_holds_and_the_other_mode_raises():
    failure = SolverFailureError("primary failed")
    holding = FallbackResolver(
        Scripted({0.02}, failure), Scripted({0.02}, InfeasibleQPError("fallback failed")),
        mode="hold",
    )
    _fallback_run(holding)
    assert holding.events == [{
        "time": 0.02, "kind": "hold", "error": "primary failed",
        "error_type": "SolverFailureError", "fallback_error": "fallback failed",
        "fallback_error_type": "InfeasibleQPError",
    }]
    raising = FallbackResolver(
        Scripted({0.02}, SolverFailureError("primary failed")),
        Scripted({0.02}, InfeasibleQPError("fallback failed")),
    )
    with pytest.raises(InfeasibleQPError, match=r"^step 2, t=0.02 s: fallback failed$"):
        _fallback_run(raising)


def test_errors_that_are_not_solver_failures_are_not_hidden():
    resolver = FallbackResolver(
        Scripted({0.01}, NonFiniteError("singular task Jacobian")), mode="hold"
    )
    with pytest.raises(NonFiniteError, match="step 1"):
        _fallback_run(resolver)
    assert resolver.events == []


def test_reset_resets_both_resolvers_and_starts_a_new_event_list():
    primary, fallback = Scripted({0.0}, SolverFailureError("x")), Scripted(set(), None, "other")
    resolver = FallbackResolver(primary, fallback)
    _fallback_run(resolver)  # simulate resets first
    first_run_events = resolver.events
    assert len(first_run_events) == 1
    resolver.reset()
    assert resolver.events == [] and len(first_run_events) == 1
    assert primary.resets >= 2 and fallback.resets == 2


def test_the_fallback_resolver_rejects_an_unknown_mode_or_a_missing_fallback():
    with pytest.raises(ModelInputError, match="mode"):
        FallbackResolver(Scripted(set(), None), mode="retry")
    with pytest.raises(ModelInputError, match="needs a fallback"):
        FallbackResolver(Scripted(set(), None), None, mode="fallback_solver")


def test_a_daqp_run_with_every_solve_failing_matches_the_quadprog_run(monkeypatch):
    arm, task = planar_arm(), ellipse_task()
    objective = [ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)]
    limits = [VelocityLimit([3.0] * 3)]
    primary = WeightedQP([task], objective, limits, solver="daqp")
    monkeypatch.setattr(primary.backend, "solve", failing_from(0, raise_failure, None))
    fallback = WeightedQP([task], objective, limits, solver="quadprog")
    resolver = FallbackResolver(primary, fallback)
    run = simulate(arm, resolver, START, task.tracking, duration=0.2, dt=0.01)
    reference = simulate(arm, WeightedQP([task], objective, limits, solver="quadprog"), START,
                         task.tracking, duration=0.2, dt=0.01)
    np.testing.assert_allclose(run.q, reference.q, atol=1e-9)
    assert len(resolver.events) == 20
    assert {e["kind"] for e in resolver.events} == {"fallback_solver"}


def test_the_wrapped_resolvers_own_events_are_not_lost_behind_the_wrapper():
    arm = planar_arm(np.deg2rad([180.0] * 3).tolist())
    task = ellipse_task()
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    q0 = np.deg2rad([180.0, -165.0, -90.0])

    def run_with(resolver: Resolver):
        return simulate(arm, resolver, q0, task.tracking, duration=0.05, dt=1e-3,
                        allow_start_outside_limits=True)

    bare = run_with(WeightedQP([task], limits=limits, relax_bounds=True))
    wrapped = run_with(FallbackResolver(
        WeightedQP([task], limits=limits, relax_bounds=True), mode="hold"
    ))
    assert len(bare.events) > 20 and {e["kind"] for e in bare.events} == {"relaxed_bounds"}
    assert wrapped.events == bare.events
    np.testing.assert_array_equal(wrapped.q, bare.q)
