"""Infeasible or broken QPs raise typed errors; a backend never returns None or NaN."""

from __future__ import annotations

import numpy as np
import pytest

import clikqp.qp.qpsolvers_backend as qpsolvers_backend
from clikqp.errors import InfeasibleQPError, SolverFailureError, SolverNotAvailableError
from clikqp.qp import SOLVERS, available_solvers, make_backend

from .test_reference_solver import QP, random_qp, reference_solve

REGISTERED = list(SOLVERS)
PATHS = [(s, True) for s in REGISTERED] + [(s, False) for s in REGISTERED]
PATH_IDS = [f"{s}-{'native' if f else 'qpsolvers'}" for s, f in PATHS]

P3 = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 1.5]])
Q3 = np.array([-4.0, 1.0, 0.5])
BOX = {"lb": -np.ones(3), "ub": np.ones(3)}

INFEASIBLE = {
    "lb above ub": QP(P3, Q3, lb=np.array([-1.0, 0.5, -1.0]), ub=np.array([1.0, 0.2, 1.0])),
    "row impossible inside the box": QP(
        P3, Q3, G=np.array([[1.0, 1.0, 0.0]]), h=np.array([-2.5]), **BOX
    ),
    "two contradictory rows": QP(
        P3, Q3, G=np.array([[1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]]), h=np.array([-0.5, -0.5])
    ),
    "contradictory equalities": QP(
        P3, Q3, A=np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]), b=np.array([0.0, 1.0])
    ),
    "equality outside the box": QP(
        P3, Q3, A=np.array([[1.0, 1.0, 1.0]]), b=np.array([4.0]), **BOX
    ),
    "rows and box jointly": QP(
        P3, Q3, G=np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0]]), h=np.array([-1.2, -1.2]),
        **BOX,
    ),
}


def backend_for(solver: str, fast: bool = True):
    """Return the backend; a solver that is not installed fails the test here, loudly."""
    if solver not in available_solvers():
        pytest.fail(f"QP solver {solver!r} is not installed; installed: {available_solvers()}")
    return make_backend(solver, fast=fast)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("case", list(INFEASIBLE))
def test_infeasible_problems_raise_infeasible_qp_error_and_never_return(solver, fast, case) -> None:
    qp = INFEASIBLE[case]
    with pytest.raises(InfeasibleQPError) as info:
        x = backend_for(solver, fast).solve(**qp.args())
        pytest.fail(f"{solver} returned {x} for an infeasible QP ({case})")
    message = str(info.value)
    assert solver in message
    # Either the conflict is named, or an independent LP confirmed the solver's verdict.
    assert any(key in message for key in ("lb[", "row G[", "row A[", "confirmed by an LP"))


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_conflicting_bounds_are_named_in_the_error(solver, fast) -> None:
    with pytest.raises(InfeasibleQPError, match=r"lb\[1\]=0\.5 > ub\[1\]=0\.2"):
        backend_for(solver, fast).solve(**INFEASIBLE["lb above ub"].args())


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_a_row_that_cannot_hold_inside_the_box_is_named(solver, fast) -> None:
    with pytest.raises(InfeasibleQPError, match=r"row G\[0\]"):
        backend_for(solver, fast).solve(**INFEASIBLE["row impossible inside the box"].args())
    with pytest.raises(InfeasibleQPError, match=r"row A\[0\]"):
        backend_for(solver, fast).solve(**INFEASIBLE["equality outside the box"].args())


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_a_backend_recovers_after_an_infeasible_step(solver, fast) -> None:
    backend = backend_for(solver, fast)
    rng = np.random.default_rng(12)
    good = [random_qp(rng, 3, n_ineq=2, n_eq=0) for _ in range(3)]
    bad = QP(good[0].P, good[0].q, good[0].G, np.array([-50.0, -50.0]), lb=good[0].lb,
             ub=good[0].ub)
    backend.solve(**good[0].args())
    with pytest.raises((InfeasibleQPError, SolverFailureError)):
        backend.solve(**bad.args())
    for qp in good[1:]:
        np.testing.assert_allclose(backend.solve(**qp.args()), reference_solve(qp), atol=1e-6)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("where", ["P", "q", "G", "h", "A", "b", "lb", "ub"])
def test_nan_in_the_data_raises_instead_of_returning_garbage(solver, fast, where) -> None:
    # A NaN in an inactive row would simply be ignored by some solvers: it must be refused.
    qp = QP(P3, Q3, G=np.array([[1.0, 1.0, 0.0]]), h=np.array([5.0]),
            A=np.array([[0.0, 0.0, 1.0]]), b=np.array([0.1]), **BOX)
    args = qp.args()
    args[where] = args[where].copy()
    args[where].flat[0] = np.nan
    with pytest.raises(SolverFailureError, match="NaN"):
        backend_for(solver, fast).solve(**args)


def test_unknown_solver_raises_listing_the_installed_ones() -> None:
    with pytest.raises(SolverNotAvailableError) as info:
        make_backend("gurobi-deluxe")
    assert info.value.available == available_solvers()
    for name in REGISTERED:
        assert name in str(info.value)
    assert "gurobi-deluxe" in str(info.value)


def test_solver_names_are_case_insensitive() -> None:
    assert make_backend("DAQP").name == "daqp"


# --- what the solver does is checked, not trusted --------------------------------------------


class _Boom(RuntimeError):
    pass


def test_an_exception_inside_qpsolvers_becomes_a_solver_failure(monkeypatch) -> None:
    def explode(*args, **kwargs):
        raise _Boom("segfault averted")

    monkeypatch.setattr(qpsolvers_backend.qpsolvers, "solve_problem", explode)
    with pytest.raises(SolverFailureError, match="quadprog raised _Boom") as info:
        make_backend("quadprog", fast=False).solve(P3, Q3, **BOX)
    assert isinstance(info.value.__cause__, _Boom)


def test_quadprogs_own_errors_become_typed_errors() -> None:
    with pytest.raises(SolverFailureError, match="quadprog raised ValueError: matrix G is not"):
        make_backend("quadprog").solve(-np.eye(2), np.ones(2), lb=-np.ones(2), ub=np.ones(2))
    with pytest.raises(InfeasibleQPError):
        make_backend("quadprog").solve(np.eye(2), np.ones(2), lb=np.ones(2), ub=-np.ones(2))


# What each native backend calls into, by solver: replaced by something that raises.
SOLVER_ENTRY_POINTS = {
    "daqp": "daqp.Model",
    "proxqp": "proxsuite.proxqp.dense.QP",
    "osqp": "osqp.OSQP",
    "clarabel": "clarabel.DefaultSolver",
    "piqp": "piqp.DenseSolver",
    "quadprog": "quadprog.solve_qp",
}


def test_every_registered_solver_has_an_entry_point_to_break() -> None:
    assert set(SOLVER_ENTRY_POINTS) == set(REGISTERED)


@pytest.mark.parametrize("solver", REGISTERED)
def test_an_exception_inside_a_native_solver_becomes_a_solver_failure(
    monkeypatch, solver
) -> None:
    def explode(*args, **kwargs):
        raise _Boom("bad dims")

    monkeypatch.setattr(SOLVER_ENTRY_POINTS[solver], explode)
    with pytest.raises(SolverFailureError, match=f"{solver} raised _Boom") as info:
        make_backend(solver).solve(P3, Q3, **BOX)
    assert isinstance(info.value.__cause__, _Boom)
    assert info.value.problem.n == 3  # the error carries the problem


@pytest.mark.parametrize("solver", REGISTERED)
def test_an_exception_in_a_warm_update_is_a_solver_failure_and_the_next_call_starts_afresh(
    solver,
) -> None:
    backend = make_backend(solver)
    qp = QP(P3, Q3, G=np.array([[1.0, 1.0, 0.0]]), h=np.array([0.5]), **BOX)
    backend.solve(**qp.args())
    live = backend._solver
    if live is None:
        pytest.skip(f"{solver} keeps no solver object between calls")

    class Broken:
        def __getattr__(self, name):
            raise _Boom(f"{name} on a broken solver")

    backend._solver = Broken()
    with pytest.raises(SolverFailureError, match=f"{solver} raised _Boom"):
        backend.solve(**qp.args())
    np.testing.assert_allclose(backend.solve(**qp.args()), reference_solve(qp), atol=1e-12)
    assert backend._solver is not live and not isinstance(backend._solver, Broken)


@pytest.mark.parametrize("bad_x", [None, np.array([np.nan, 0.0, 0.0])], ids=["None", "NaN"])
def test_a_reported_success_without_a_finite_solution_is_a_failure(monkeypatch, bad_x) -> None:
    real = qpsolvers_backend.qpsolvers.solve_problem

    def lying(problem, **kwargs):
        solution = real(problem, **kwargs)
        solution.found, solution.x = True, bad_x
        return solution

    monkeypatch.setattr(qpsolvers_backend.qpsolvers, "solve_problem", lying)
    with pytest.raises(SolverFailureError, match="osqp"):
        make_backend("osqp", fast=False).solve(P3, Q3, **BOX)


def test_a_false_claim_of_infeasibility_is_reported_as_a_solver_failure(monkeypatch) -> None:
    real = qpsolvers_backend.qpsolvers.solve_problem

    def pessimistic(problem, **kwargs):
        solution = real(problem, **kwargs)
        solution.found, solution.x = False, None
        solution.extras = {"status": "primal infeasible"}
        return solution

    monkeypatch.setattr(qpsolvers_backend.qpsolvers, "solve_problem", pessimistic)
    with pytest.raises(SolverFailureError, match="an LP finds a point"):
        make_backend("clarabel", fast=False).solve(P3, Q3, **BOX)


@pytest.mark.parametrize("solver", [s for s in REGISTERED if SOLVERS[s].needs_polish])
def test_an_unconverged_status_with_a_kkt_certified_point_returns_the_optimum(
    monkeypatch, solver
) -> None:
    # e.g. clarabel's AlmostSolved on degenerate hierarchical-QP levels: the point is checked,
    # not the status, and a point the KKT conditions certify is the optimum.
    real = qpsolvers_backend.qpsolvers.solve_problem

    def modest(problem, **kwargs):
        solution = real(problem, **kwargs)
        solution.found = False
        solution.x = solution.x + 1e-7  # close, but not converged
        solution.extras = {"status": "AlmostSolved"}
        return solution

    monkeypatch.setattr(qpsolvers_backend.qpsolvers, "solve_problem", modest)
    qp = QP(P3, Q3, G=np.array([[1.0, 1.0, 0.0]]), h=np.array([0.5]), **BOX)
    x = make_backend(solver, fast=False).solve(**qp.args())
    np.testing.assert_allclose(x, reference_solve(qp), atol=1e-12)


# --- the same checks on every native backend ----------------------------------------------------
# Their ``_solve_once(qp, warm, settings)`` returns (status, x, solved, claims_infeasible); the
# tests replace it on one backend instance by a solver that misbehaves.

QP_ROW = QP(P3, Q3, G=np.array([[1.0, 1.0, 0.0]]), h=np.array([0.5]), **BOX)


@pytest.mark.parametrize("solver", REGISTERED)
@pytest.mark.parametrize("bad_x", [None, np.array([np.nan, 0.0, 0.0])], ids=["None", "NaN"])
def test_a_native_success_without_a_finite_solution_is_a_failure(monkeypatch, solver, bad_x):
    backend = make_backend(solver)
    monkeypatch.setattr(backend, "_solve_once", lambda qp, warm, s: ("solved", bad_x, True, False))
    with pytest.raises(SolverFailureError, match=solver):
        backend.solve(**QP_ROW.args())


@pytest.mark.parametrize("solver", REGISTERED)
def test_a_native_false_claim_of_infeasibility_is_a_solver_failure(monkeypatch, solver) -> None:
    backend = make_backend(solver)
    monkeypatch.setattr(
        backend, "_solve_once", lambda qp, warm, s: ("primal infeasible", None, False, True)
    )
    with pytest.raises(SolverFailureError, match="an LP finds a point"):
        backend.solve(**QP_ROW.args())


@pytest.mark.parametrize("solver", [s for s in REGISTERED if SOLVERS[s].needs_polish])
def test_a_native_unconverged_status_with_a_kkt_certified_point_returns_the_optimum(
    monkeypatch, solver
) -> None:
    backend = make_backend(solver)
    real = backend._solve_once

    def modest(qp, warm, settings):
        _, x, _, _ = real(qp, warm, settings)
        return "AlmostSolved", x + 1e-7, False, False  # close, but not converged

    monkeypatch.setattr(backend, "_solve_once", modest)
    np.testing.assert_allclose(backend.solve(**QP_ROW.args()), reference_solve(QP_ROW), atol=1e-12)


@pytest.mark.parametrize("solver", [s for s in REGISTERED if SOLVERS[s].warm_start])
def test_a_failed_warm_solve_is_retried_from_a_fresh_solver(monkeypatch, solver) -> None:
    backend = make_backend(solver)
    backend.solve(**QP_ROW.args())
    real, calls = backend._solve_once, []

    def stale(qp, warm, settings):
        calls.append(warm)
        if warm:
            return "max iterations", None, False, False
        return real(qp, warm, settings)

    monkeypatch.setattr(backend, "_solve_once", stale)
    shifted = QP(P3, Q3 + 0.3, G=QP_ROW.G, h=QP_ROW.h, **BOX)
    x = backend.solve(**shifted.args())
    np.testing.assert_allclose(x, reference_solve(shifted), atol=1e-12)
    assert calls == [True, False]


@pytest.mark.parametrize("fast", [True, False], ids=["native", "qpsolvers"])
@pytest.mark.parametrize("solver", [s for s in REGISTERED if SOLVERS[s].fallback])
def test_a_failed_cold_solve_is_retried_once_with_the_fallback_settings(
    monkeypatch, solver, fast
) -> None:
    backend = make_backend(solver, fast=fast)
    if backend._fallback is None:
        pytest.skip(f"the {solver} backend has no fallback settings on this path")
    real, used = backend._solve_once, []

    def picky(qp, warm, settings):
        used.append(dict(settings))
        if len(used) == 1:
            return "max iterations", None, False, False
        return real(qp, warm, settings)

    monkeypatch.setattr(backend, "_solve_once", picky)
    np.testing.assert_allclose(backend.solve(**QP_ROW.args()), reference_solve(QP_ROW), atol=1e-12)
    assert len(used) == 2
    assert used[1] == backend._fallback != used[0]


def test_an_exception_in_daqps_warm_hot_path_is_a_solver_failure(monkeypatch) -> None:
    backend = make_backend("daqp")
    backend.solve(P3, Q3, **BOX)  # a live model: the next call takes the warm hot path

    class BrokenModel:
        def update(self, *args, **kwargs):
            raise _Boom("update failed")

    monkeypatch.setattr(backend, "_solver", BrokenModel())
    with pytest.raises(SolverFailureError, match="daqp raised _Boom"):
        backend.solve(P3, Q3, **BOX)
