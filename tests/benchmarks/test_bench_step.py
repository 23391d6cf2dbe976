"""Smoke tests of the step benchmark (benchmarks/step/): it runs, its floor stays independent.

No timing is asserted: the benchmark's numbers are for reading, not for CI.
"""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.step.configuration import run_configuration
from benchmarks.step.floor import NATIVE_SOLVERS
from benchmarks.step.problem import load_case
from clikqp.qp import available_solvers

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
FLOOR = BENCHMARKS / "step" / "floor"


def _args(steps: int = 20) -> argparse.Namespace:
    """Return the options of a tiny run."""
    return argparse.Namespace(steps=steps, warmup=5, block=10, check_steps=5)


def test_one_configuration_runs_and_agrees_with_the_floor() -> None:
    """20 steps of the Panda's weighted QP with daqp: a full record, clikqp equal to the floor."""
    case = load_case("panda", 22)
    record = run_configuration(case, "weighted_qp", "daqp", _args())
    assert "error" not in record
    assert record["check_ok"]
    assert record["final_q_drift"] < 1e-8
    for key in ("step_us", "floor_us", "ratio_to_floor", "kin_us", "floor_solve_us"):
        assert np.isfinite(record[key])


def test_the_floor_imports_nothing_from_clikqp() -> None:
    """The floor's modules build the QP themselves: no clikqp import anywhere in them."""
    for path in FLOOR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            )
            assert not any(name.split(".")[0] == "clikqp" for name in names), path.name


@pytest.mark.parametrize("name", sorted(NATIVE_SOLVERS))
def test_every_floor_adapter_solves_a_small_qp(name: str) -> None:
    """Each adapter, twice on its object (set-up then update), gives daqp's minimiser."""
    if name not in available_solvers():
        pytest.skip(f"{name} is not installed")
    rng = np.random.default_rng(3)
    J = rng.standard_normal((3, 5))
    P, c = J.T @ J + 1e-3 * np.eye(5), rng.standard_normal(5)
    lb, ub = -0.5 * np.ones(5), 0.5 * np.ones(5)
    A = rng.standard_normal((1, 5))
    b = A @ (0.1 * np.ones(5))
    solver, exact = NATIVE_SOLVERS[name](), NATIVE_SOLVERS["daqp"]()
    for rows in ((A, b), (None, None)):  # a new structure: set up again, then update
        for scale in (1.0, 2.0):
            x = np.array(solver.solve(scale * P, c, lb, ub, *rows))
            np.testing.assert_allclose(x, exact.solve(scale * P, c, lb, ub, *rows), atol=1e-6)


def test_the_script_entry_still_parses_its_options() -> None:
    """``python benchmarks/bench_step.py --help`` works from anywhere (the documented command)."""
    result = subprocess.run([sys.executable, str(BENCHMARKS / "bench_step.py"), "--help"],
                            capture_output=True, text=True, check=True, cwd="/")
    assert "--steps" in result.stdout and "--block" in result.stdout


@pytest.mark.parametrize(("robot", "resolver"), [
    ("spatial4", "sns"), ("panda", "sns"), ("planar3", "weighted_least_norm"),
    ("panda", "weighted_least_norm"),
])
def test_the_sns_and_weighted_least_norm_rows_run_and_agree_with_their_floor(robot, resolver):
    """Their rows come from the WQP row (SNS: the same OM A and box; WLN: the task alone), run
    on numpy, and clikqp equals the floor's own implementation step by step."""
    case = load_case(robot, 22)
    assert case.specs[resolver].resolver == resolver
    record = run_configuration(case, resolver, "numpy", _args())
    assert "error" not in record and "floor_skipped" not in record, record
    assert record["check_ok"] and record["final_q_drift"] < 1e-10
    assert np.isnan(record["check_clikqp_vs_exact"])  # no QP: nothing for daqp to solve
    if (robot, resolver) == ("spatial4", "sns"):  # its bounds bind from the first step
        assert record["active_share"] > 0.5


def test_the_floor_sns_saturates_as_clikqps_on_random_boxes() -> None:
    """The floor's SNS, written apart from clikqp's, gives its step where bounds bind."""
    from benchmarks.step.floor.resolvers import SaturationInNullSpace as FloorSNS
    from benchmarks.step.floor.spec import JointSpec, ResolverSpec
    from clikqp.resolvers.sns import SaturationInNullSpace

    rng = np.random.default_rng(11)
    n, m = 7, 3
    joints = JointSpec(lower=-np.ones(n), upper=np.ones(n), velocity_limit=np.full(n, 0.3),
                       margin=0.0, position_gain=1.0)
    floor = FloorSNS(joints, ResolverSpec("sns", k0=0.0, order=1), 1e-3)
    clikqp = SaturationInNullSpace([])
    saturated = 0
    for _ in range(200):
        jacobian, v, q = rng.normal(size=(m, n)), rng.normal(size=m), rng.uniform(-0.5, 0.5, n)
        qdot = floor.velocity(q, jacobian, v)
        lb, ub = floor.lb.copy(), floor.ub.copy()
        expected, scale, _ = clikqp.solve(jacobian, v, np.zeros(n), lb, ub)
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-12)
        saturated += scale < 1.0
    assert saturated > 50


def test_the_public_step_runs_the_fast_paths_trajectory_bit_for_bit() -> None:
    """The `public` contender (set_target + solve_ik + integrate) solves the same problem as
    clikqp's runner: the same q after every step, so its ratio compares equal work."""
    from benchmarks.step.clikqp_runner import ClikqpRunner
    from benchmarks.step.public_runner import PublicRunner

    case = load_case("panda", 62)
    public, fast = PublicRunner(case, "daqp"), ClikqpRunner(case, "weighted_qp", "daqp")
    for k in range(60):
        public.step(k)
        fast.step(k)
        public.after(k)
        np.testing.assert_array_equal(public.q, fast.q)
    reached = np.array([case.targets.position[k + 1] for k in range(60)])
    assert 0.0 < public.max_error == pytest.approx(
        float(np.max(np.linalg.norm(public._reached[:60] - reached, axis=1))))
    public.rewind()
    assert public.max_error == 0.0
    np.testing.assert_array_equal(public.q, case.q0)
