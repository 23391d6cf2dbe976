"""Every solver, through every path, returns the true optimum of small dense QPs."""

from __future__ import annotations

import numpy as np
import pytest

from clikqp.errors import SolverFailureError
from clikqp.qp import SOLVERS as SOLVERS_INFO
from clikqp.qp import available_solvers, kkt_residuals, make_backend
from clikqp.qp.qpsolvers_backend import QpsolversBackend

from .test_reference_solver import QP, ik_like_qp, random_qp, reference_solve

SOLVERS = list(SOLVERS_INFO)
# (solver, fast): every solver's native path and its qpsolvers path.
PATHS = [(s, True) for s in SOLVERS] + [(s, False) for s in SOLVERS]
PATH_IDS = [f"{s}-{'native' if fast else 'qpsolvers'}" for s, fast in PATHS]

TOL_X = 1e-6
TOL_KKT = 1e-6
N_PROBLEMS = 200


@pytest.fixture(scope="module")
def problems() -> list[tuple[QP, np.ndarray]]:
    """Seeded random problems (n = 2..8, active bounds and rows, +-equalities) and exact optima."""
    rng = np.random.default_rng(20240601)
    out = []
    for k in range(N_PROBLEMS):
        qp = random_qp(rng, n_eq=0 if k % 2 else None)  # half without equalities, for sure
        out.append((qp, reference_solve(qp)))
    return out


def backend_for(solver: str, fast: bool = True):
    """Return the backend; a solver that is not installed fails the test here, loudly."""
    if solver not in available_solvers():
        pytest.fail(f"QP solver {solver!r} is not installed; installed: {available_solvers()}")
    return make_backend(solver, fast=fast)


def solve_all(backend, problems):
    """Return the solutions, with the known ProxQP-through-qpsolvers false infeasibility as None.

    qpsolvers cannot pass ProxQP its infeasibility threshold, so on ~0.4% of these feasible
    problems it claims infeasibility; the backend must then raise a SolverFailureError saying an
    LP found a feasible point (never return).  At most 2% of problems may do so.
    """
    solutions = []
    for qp, _ in problems:
        try:
            solutions.append(backend.solve(**qp.args()))
        except SolverFailureError as exc:
            known = SOLVERS_INFO[backend.name].unreliable_infeasibility and (
                "an LP finds a point" in str(exc))
            if not (known and isinstance(backend, QpsolversBackend)):
                raise
            solutions.append(None)
    assert sum(x is None for x in solutions) <= 0.02 * len(problems)
    return solutions


def test_every_registered_solver_is_installed() -> None:
    assert available_solvers() == SOLVERS


def test_the_problems_have_active_box_bounds_and_rows(problems) -> None:
    bound_active = row_active = 0
    for qp, x in problems:
        assert qp.lb is not None and qp.ub is not None
        bound_active += int(np.sum(np.isclose(x, qp.lb) | np.isclose(x, qp.ub)))
        if qp.G is not None:
            row_active += int(np.sum(np.isclose(qp.G @ x, qp.h)))
    assert bound_active >= 1.5 * len(problems)
    assert row_active >= 0.3 * len(problems)
    assert sum(qp.A is not None for qp, _ in problems) >= 0.25 * len(problems)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_every_solver_finds_the_optimum_with_active_bounds(problems, solver, fast) -> None:
    backend = backend_for(solver, fast)
    errors = [
        np.max(np.abs(x - x_ref))
        for x, (_, x_ref) in zip(solve_all(backend, problems), problems, strict=True)
        if x is not None
    ]
    worst = int(np.argmax(errors))
    assert errors[worst] <= TOL_X, f"{solver}: problem {worst} off by {errors[worst]:.2e}"


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_every_solution_satisfies_the_kkt_conditions(problems, solver, fast) -> None:
    backend = backend_for(solver, fast)
    for k, (x, (qp, _)) in enumerate(zip(solve_all(backend, problems), problems, strict=True)):
        if x is None:
            continue
        residuals = kkt_residuals(x, **qp.args())
        assert max(residuals.values()) <= TOL_KKT, f"{solver}: problem {k}: {residuals}"


CONSTRAINT_KINDS = {
    "unconstrained": {},
    "lower bounds only": {"lb": np.array([-np.inf, 0.0, -1.0])},
    "upper bounds only": {"ub": np.array([1.0, np.inf, 0.0])},
    "all bounds infinite": {"lb": np.full(3, -np.inf), "ub": np.full(3, np.inf)},
    "equality only": {"A": np.array([[1.0, 1.0, 1.0]]), "b": np.array([0.3])},
    "inequality only": {"G": np.array([[1.0, 1.0, 0.0]]), "h": np.array([0.2])},
}


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("kind", list(CONSTRAINT_KINDS))
def test_any_subset_of_constraint_kinds_may_be_absent(solver, fast, kind) -> None:
    P = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 1.5]])
    qp = QP(P, np.array([-4.0, 1.0, 0.5]), **CONSTRAINT_KINDS[kind])
    backend = backend_for(solver, fast)
    for _ in range(3):  # the first solve is cold, the next ones take the warm path
        x = backend.solve(**qp.args())
        assert x.shape == (3,)
        np.testing.assert_allclose(x, reference_solve(qp), atol=TOL_X)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
def test_solve_does_not_modify_its_inputs(problems, solver, fast) -> None:
    backend = backend_for(solver, fast)
    for qp, _ in problems[:10]:
        before = {k: None if v is None else v.copy() for k, v in qp.args().items()}
        backend.solve(**qp.args())
        for key, value in qp.args().items():
            if value is not None:
                np.testing.assert_array_equal(value, before[key], err_msg=key)


@pytest.mark.parametrize(("solver", "fast"), PATHS, ids=PATH_IDS)
@pytest.mark.parametrize("box", [True, False], ids=["box", "unconstrained"])
def test_every_solver_is_exact_when_the_hessian_is_nearly_singular(solver, fast, box) -> None:
    # P = J'J + 1e-6 I with J of rank 1..2 < n: residual r leaves an error ~ r / 1e-6 in x, which
    # the KKT residuals (below 1e-6 here) cannot see.  Iterative solvers were off by up to 1e-3
    # before their answers were polished (kkt.polish); the reference is exact.
    rng = np.random.default_rng(99)
    backend = backend_for(solver, fast)
    for k in range(60):
        qp = ik_like_qp(rng, int(rng.integers(3, 8)), int(rng.integers(1, 3)), 1e-6, box=box)
        x_ref = reference_solve(qp)
        x = backend.solve(**qp.args())
        assert np.max(np.abs(x - x_ref)) <= 1e-7, f"{solver}: problem {k}"
