"""QP solvers: failures, NaN answers and missing solvers, met by a run or a backend."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from unittest import mock

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError, NonFiniteError, SolverFailureError, SolverNotAvailableError
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.objectives.joint_range import LiegeoisObjective
from clikqp.qp import available_solvers, make_backend
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate
from tests.bad_inputs._common import START, ellipse_task, mentions, planar_arm
from tests.bad_inputs.cases import Case, register
from tests.helpers import at

AREA = "QP solvers"


def failing_from(step: int, result: Callable[[np.ndarray], np.ndarray], solve: Callable):
    """Return a `solve` that calls the real one for `step` calls, then returns result(q)."""
    calls = {"n": 0}

    def patched(P, q, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > step:
            return result(q)
        return solve(P, q, *args, **kwargs)

    return patched


def raise_failure(q: np.ndarray) -> np.ndarray:
    raise SolverFailureError("QP solver daqp failed (status monkeypatched)")


def run_with_solve(result: Callable[[np.ndarray], np.ndarray], _workdir: Path) -> str:
    """A weighted QP run whose backend's solve gives result(q) from the sixth step on."""
    arm, task = planar_arm(), ellipse_task()
    resolver = WeightedQP([task], limits=[VelocityLimit([3.0] * 3)])
    with mock.patch.object(resolver.backend, "solve",
                           failing_from(5, result, resolver.backend.solve)):
        try:
            simulate(arm, resolver, START, task.tracking, duration=0.1, dt=0.01)
        except ClikqpError as exc:
            assert getattr(exc, "step", None) == 5, exc
            raise
    return "runs"


def daqp_nan(_workdir: Path) -> str:
    backend = make_backend("daqp")
    with mock.patch.object(backend, "_run", lambda P, q, warm: (1, np.full(2, np.nan))):
        backend.solve(np.eye(2), np.ones(2))
    return "solved"


def qpsolvers_raises(_workdir: Path) -> str:
    from clikqp.qp import qpsolvers_backend

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("matrix G is not positive definite")

    with mock.patch.object(qpsolvers_backend.qpsolvers, "solve_problem", broken):
        make_backend("quadprog", fast=False).solve(np.eye(2), np.ones(2))
    return "solved"


def missing_solver(_workdir: Path) -> str:
    try:
        make_backend("nope")
    except SolverNotAvailableError as exc:
        mentions(exc, *available_solvers())
        raise
    return "a backend"


def daqp_twice(_workdir: Path) -> str:
    """It once failed its warm update without constraint rows (every weighted QP without
    limits then failed at step 1)."""
    backend = make_backend("daqp")
    P, q = np.eye(2), np.array([1.0, -2.0])
    np.testing.assert_allclose(backend.solve(P, q), [-1.0, 2.0])
    second = backend.solve(P, q)
    np.testing.assert_allclose(second, [-1.0, 2.0])
    return f"solved: {second.tolist()}"


def piqp_with_bounds(_workdir: Path) -> str:
    """hierarchical_qp.py clips the backend's returned array in place; piqp's was read-only
    (a ValueError traceback) until the qpsolvers backend returned its own copy."""
    from clikqp.resolvers.hierarchical_qp import HierarchicalQP

    if "piqp" not in available_solvers():
        return "finite step (piqp not installed: skipped)"
    arm = planar_arm([3.0] * 3)
    term = ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 250.0)
    task = at(ellipse_task(), 0.0)
    limits = [PositionLimit(arm.lower, arm.upper), VelocityLimit(arm.velocity_limit)]
    qdot = HierarchicalQP([[task], [term]], limits, solver="piqp").velocity(
        Configuration(arm, START), 0.0, 1e-3)
    assert np.all(np.isfinite(qdot))
    return f"finite step {np.round(qdot, 6).tolist()}"


register(
    Case("QP backend raises SolverFailureError at t = 0.05 s (monkeypatched)", AREA,
         lambda workdir: run_with_solve(raise_failure, workdir), SolverFailureError,
         "step 5, t=0.05 s: "),
    Case("QP backend returns NaN at t = 0.05 s (monkeypatched solve)", AREA,
         lambda workdir: run_with_solve(lambda q: np.full(q.size, np.nan), workdir),
         NonFiniteError, "non-finite"),
    Case("DAQP itself returns a NaN solution (monkeypatched daqp run)", AREA, daqp_nan,
         SolverFailureError),
    Case("qpsolvers raises ValueError inside the quadprog backend", AREA, qpsolvers_raises,
         SolverFailureError, "ValueError"),
    Case('make_backend("nope")', AREA, missing_solver, SolverNotAvailableError, "'nope'"),
    Case("the daqp backend asked to solve an unconstrained QP a second time", AREA, daqp_twice,
         None, "solved"),
    Case("hierarchical QP with hard bounds and solver piqp", AREA, piqp_with_bounds, None,
         "finite step"),
)
