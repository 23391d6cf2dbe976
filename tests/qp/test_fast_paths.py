"""The native backends (DAQP, ProxQP, OSQP, Clarabel, PIQP) give the qpsolvers path's answer,
warm start or not."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import clikqp.qp.osqp_backend as osqp_backend
from clikqp.qp import SOLVERS, available_solvers, make_backend
from clikqp.qp.backend import _backend_class
from clikqp.qp.osqp_backend import OsqpBackend
from clikqp.qp.qpsolvers_backend import QpsolversBackend

from .test_reference_solver import QP, drifting_sequence, random_qp, reference_solve

FAST_SOLVERS = list(SOLVERS)  # every registered solver has a native backend
TOL_SAME = 1e-8


def both_paths(solver: str):
    """Return (native, qpsolvers) backends; a solver that is not installed fails loudly."""
    if solver not in available_solvers():
        pytest.fail(f"QP solver {solver!r} is not installed; installed: {available_solvers()}")
    fast, general = make_backend(solver, fast=True), make_backend(solver, fast=False)
    assert isinstance(fast, _backend_class(SOLVERS[solver].backend))
    assert isinstance(general, QpsolversBackend)
    return fast, general


def active_set(qp: QP, x: np.ndarray, tol: float = 1e-9) -> frozenset[str]:
    active = {f"lb{i}" for i in np.flatnonzero(np.abs(x - qp.lb) < tol)}
    active |= {f"ub{i}" for i in np.flatnonzero(np.abs(x - qp.ub) < tol)}
    if qp.G is not None:
        active |= {f"G{j}" for j in np.flatnonzero(np.abs(qp.G @ x - qp.h) < tol)}
    return frozenset(active)


def live_solver(backend):
    """Return the solver object a native backend keeps between calls (None before the first);
    quadprog has none: its kept constraint matrix."""
    return backend._C if backend.name == "quadprog" else backend._solver


def test_make_backend_picks_the_native_path_unless_asked_for_qpsolvers() -> None:
    for solver in available_solvers():
        backend = make_backend(solver)
        assert backend.name == solver
        assert isinstance(backend, _backend_class(SOLVERS[solver].backend)), (solver, backend)
        assert isinstance(make_backend(solver, fast=False), QpsolversBackend)


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_fast_path_equals_the_qpsolvers_path_on_random_problems(solver) -> None:
    fast, general = both_paths(solver)
    rng = np.random.default_rng(77)
    compared = 0
    for _ in range(150):
        qp = random_qp(rng)
        x_fast = fast.solve(**qp.args())
        np.testing.assert_allclose(x_fast, reference_solve(qp), atol=1e-6)
        general.reset()
        try:
            x_general = general.solve(**qp.args())
        except Exception as exc:
            known = SOLVERS[solver].unreliable_infeasibility  # through qpsolvers only
            assert known and "an LP finds a point" in str(exc), exc
            continue
        np.testing.assert_allclose(x_fast, x_general, atol=TOL_SAME, rtol=0)
        compared += 1
    assert compared >= 145


@pytest.mark.parametrize("inequalities", [True, False], ids=["rows", "box-only"])
@pytest.mark.parametrize("n_eq", [0, 1, 3], ids=["no-equality", "one-equality", "3-equalities"])
@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_warm_started_fast_path_stays_exact_over_300_drifting_steps(
    solver, n_eq, inequalities
) -> None:
    fast, general = both_paths(solver)
    sequence = drifting_sequence(
        np.random.default_rng(5 + n_eq), n=7, steps=300, n_eq=n_eq, inequalities=inequalities
    )
    active_sets = set()
    for k, qp in enumerate(sequence):
        x_fast = fast.solve(**qp.args())
        x_general = general.solve(**qp.args())
        np.testing.assert_allclose(x_fast, x_general, atol=TOL_SAME, rtol=0, err_msg=f"step {k}")
        if k % 10 == 0:
            np.testing.assert_allclose(x_fast, reference_solve(qp), atol=1e-8, err_msg=f"step {k}")
        active_sets.add(active_set(qp, x_fast))
    assert len(active_sets) >= 5, "the sequence should move through several active sets"


def test_osqp_without_its_extension_object_serves_through_the_public_api(monkeypatch) -> None:
    sequence = drifting_sequence(np.random.default_rng(11), n=7, steps=60, n_eq=1)
    backend = OsqpBackend()
    private = [backend.solve(**qp.args()) for qp in sequence]
    monkeypatch.setattr(osqp_backend, "_extension_solver", lambda solver: None)
    backend = OsqpBackend()
    public = [backend.solve(**qp.args()) for qp in sequence]
    np.testing.assert_allclose(public, private, atol=TOL_SAME, rtol=0)


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_fast_path_keeps_one_solver_alive_while_the_structure_is_unchanged(solver) -> None:
    fast, _ = both_paths(solver)
    sequence = drifting_sequence(np.random.default_rng(1), n=7, steps=20)
    fast.solve(**sequence[0].args())
    live = live_solver(fast)
    assert live is not None
    for qp in sequence[1:]:
        fast.solve(**qp.args())
        assert live_solver(fast) is live


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_fast_path_follows_changes_of_dimension_and_structure(solver) -> None:
    fast, _ = both_paths(solver)
    rng = np.random.default_rng(3)
    shapes = [(7, 2, 0), (7, 2, 0), (4, 0, 1), (7, 2, 0), (7, 3, 1), (2, 1, 0), (2, 0, 0)]
    for n, n_ineq, n_eq in shapes * 3:
        qp = random_qp(rng, n, n_ineq=n_ineq, n_eq=n_eq, box=bool(rng.integers(0, 2)))
        np.testing.assert_allclose(fast.solve(**qp.args()), reference_solve(qp), atol=1e-8)


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_lower_or_upper_bounds_may_come_and_go_between_calls(solver) -> None:
    fast, _ = both_paths(solver)
    qp = random_qp(np.random.default_rng(8), 5, n_ineq=1, n_eq=0)
    variants = [
        QP(qp.P, qp.q, qp.G, qp.h, lb=qp.lb, ub=qp.ub),
        QP(qp.P, qp.q, qp.G, qp.h, lb=qp.lb),
        QP(qp.P, qp.q, qp.G, qp.h, ub=qp.ub),
        QP(qp.P, qp.q, qp.G, qp.h, lb=qp.lb, ub=qp.ub),
    ]
    for variant in variants * 2:
        np.testing.assert_allclose(
            fast.solve(**variant.args()), reference_solve(variant), atol=1e-8
        )


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_bound_entries_may_turn_infinite_and_back_between_calls(solver) -> None:
    fast, _ = both_paths(solver)
    rng = np.random.default_rng(10)
    for k, qp in enumerate(drifting_sequence(np.random.default_rng(9), n=6, steps=60)):
        lb, ub = qp.lb.copy(), qp.ub.copy()
        if k % 3:  # two calls in three drop a new random selection of entries
            lb[rng.random(6) < 0.3] = -np.inf
            ub[rng.random(6) < 0.3] = np.inf
        variant = QP(qp.P, qp.q, qp.G, qp.h, lb=lb, ub=ub)
        np.testing.assert_allclose(
            fast.solve(**variant.args()), reference_solve(variant), atol=1e-8, err_msg=f"step {k}"
        )


def test_clarabel_is_set_up_afresh_exactly_when_the_set_of_finite_bounds_changes() -> None:
    # Clarabel's cones take no infinite entry, and its presolve drops rows with |b| >= 1e20 (and
    # then refuses data updates): such bounds are left out, which changes the problem's shape.
    fast, _ = both_paths("clarabel")
    qp = random_qp(np.random.default_rng(11), 4, n_ineq=1, n_eq=0, inf_fraction=0.0)
    one_infinite, one_huge = qp.ub.copy(), qp.ub.copy()
    one_infinite[1], one_huge[1] = np.inf, 1e25
    solvers = []
    for ub in [qp.ub, qp.ub + 0.1, one_infinite, one_infinite, one_huge, qp.ub]:
        variant = QP(qp.P, qp.q, qp.G, qp.h, lb=qp.lb, ub=ub)
        np.testing.assert_allclose(
            fast.solve(**variant.args()), reference_solve(variant), atol=1e-8
        )
        solvers.append(fast._solver)
    kept = [before is after for before, after in itertools.pairwise(solvers)]
    assert kept == [True, False, True, True, False]


@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_reset_gives_the_same_answer_as_a_fresh_backend(solver) -> None:
    fast, _ = both_paths(solver)
    sequence = drifting_sequence(np.random.default_rng(2), n=6, steps=40)
    for qp in sequence[:-1]:
        fast.solve(**qp.args())
    fast.reset()
    fresh, _ = both_paths(solver)
    np.testing.assert_allclose(
        fast.solve(**sequence[-1].args()), fresh.solve(**sequence[-1].args()), atol=1e-12
    )


@pytest.mark.parametrize("solver", FAST_SOLVERS)
@pytest.mark.parametrize("fast", [True, False], ids=["default-path", "qpsolvers-path"])
def test_a_returned_solution_is_not_overwritten_by_the_next_solve(solver, fast) -> None:
    if solver not in available_solvers():
        pytest.fail(f"QP solver {solver!r} is not installed; installed: {available_solvers()}")
    backend = make_backend(solver, fast=fast)
    first, second = drifting_sequence(np.random.default_rng(4), n=5, steps=200)[::150][:2]
    x1 = backend.solve(**first.args())
    kept = x1.copy()
    x2 = backend.solve(**second.args())
    np.testing.assert_array_equal(x1, kept)
    assert not np.allclose(x1, x2)


@pytest.mark.parametrize("solver", FAST_SOLVERS)
@pytest.mark.parametrize("fast", [True, False], ids=["default-path", "qpsolvers-path"])
def test_the_caller_owns_the_returned_array_and_may_overwrite_it(solver, fast) -> None:
    if solver not in available_solvers():
        pytest.fail(f"QP solver {solver!r} is not installed; installed: {available_solvers()}")
    backend = make_backend(solver, fast=fast)
    qp = drifting_sequence(np.random.default_rng(6), n=5, steps=10)[3]
    expected = reference_solve(qp)
    for _ in range(3):
        x = backend.solve(**qp.args())
        assert x.dtype == np.float64 and x.shape == (5,) and x.flags.writeable
        np.testing.assert_allclose(x, expected, atol=1e-6)
        x[:] = 1e6  # e.g. clipped or scaled in place by a resolver


@pytest.mark.parametrize("fast", [True, False], ids=["native", "qpsolvers"])
@pytest.mark.parametrize("solver", FAST_SOLVERS)
def test_many_inequality_rows_mixed_with_bounds_and_equalities_give_the_exact_optimum(
    solver, fast
) -> None:
    # The shape of a step with collision rows: up to 10 rows G x <= h, an equality row and
    # box bounds, several of them active at once.
    backend = make_backend(solver, fast=fast)
    rng = np.random.default_rng(31)
    rows_active = 0
    for k in range(40):
        qp = random_qp(rng, 7, n_ineq=int(rng.integers(4, 11)), n_eq=k % 2)
        expected = reference_solve(qp)
        x = backend.solve(**qp.args())
        np.testing.assert_allclose(x, expected, atol=1e-8, rtol=0, err_msg=f"problem {k}")
        rows_active += int(np.sum(np.abs(qp.G @ expected - qp.h) < 1e-9))
    assert rows_active >= 40  # the rows do bind
