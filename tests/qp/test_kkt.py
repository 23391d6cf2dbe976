"""kkt_residuals certifies optimal points and exposes non-optimal or infeasible ones."""

from __future__ import annotations

import numpy as np
import qpsolvers

from clikqp.qp import QP as Problem
from clikqp.qp import kkt_residuals
from clikqp.qp.kkt import polish

from .test_reference_solver import QP, random_qp, reference_solve

KEYS = {"stationarity", "primal", "dual", "complementarity"}


def problems(count: int = 60, seed: int = 31) -> list[QP]:
    rng = np.random.default_rng(seed)
    return [random_qp(rng) for _ in range(count)]


def test_the_exact_optimum_has_zero_residuals() -> None:
    for qp in problems():
        residuals = kkt_residuals(reference_solve(qp), **qp.args())
        assert set(residuals) == KEYS
        assert all(isinstance(v, float) for v in residuals.values())
        assert max(residuals.values()) < 1e-9, residuals


def test_a_feasible_but_suboptimal_point_fails_stationarity() -> None:
    for qp in problems():
        x = reference_solve(qp)
        # Move towards a strictly feasible interior point: still feasible, no longer optimal.
        inner = x + 0.01 * (qp.meta["center"] - x)
        residuals = kkt_residuals(inner, **qp.args())
        assert residuals["primal"] < 1e-9
        assert residuals["stationarity"] > 1e-4, residuals


def test_an_infeasible_point_shows_a_primal_residual() -> None:
    for qp in problems(20):
        x = reference_solve(qp)
        finite = np.flatnonzero(np.isfinite(qp.ub))
        x[finite[0]] = qp.ub[finite[0]] + 1e-3
        assert kkt_residuals(x, **qp.args())["primal"] >= 1e-3 - 1e-12


def test_positional_call_with_every_argument() -> None:
    qp = problems(1)[0]
    x = reference_solve(qp)
    residuals = kkt_residuals(x, qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)
    assert max(residuals.values()) < 1e-9


def test_a_solvers_own_multipliers_can_be_checked() -> None:
    for qp in problems(30):
        solution = qpsolvers.solve_problem(qpsolvers.Problem(**qp.args()), solver="quadprog")
        assert solution.found
        duals = {"y": solution.y, "z": solution.z, "z_box": solution.z_box}
        residuals = kkt_residuals(solution.x, **qp.args(), **duals)
        assert max(residuals.values()) < 1e-8, residuals


def test_multipliers_of_the_wrong_sign_are_dual_infeasible() -> None:
    P, q = np.eye(2), np.array([-2.0, 0.0])
    ub = np.array([1.0, 1.0])
    x = np.array([1.0, 0.0])
    good = kkt_residuals(x, P, q, ub=ub, z_box=np.array([1.0, 0.0]))
    assert max(good.values()) == 0.0
    # Pushing against a lower bound that does not exist: stationary but dual infeasible.
    wrong = kkt_residuals(x, P, q, G=np.array([[1.0, 0.0]]), h=np.array([1.0]),
                          z=np.array([-1.0]), z_box=np.array([2.0, 0.0]), ub=ub)
    assert wrong["stationarity"] == 0.0 and wrong["dual"] == 1.0


def test_a_multiplier_on_a_slack_constraint_breaks_complementarity() -> None:
    P, q = np.eye(2), np.array([-0.5, 0.0])
    ub = np.array([1.0, 1.0])
    x = np.array([0.5, 0.0])  # the bound x0 <= 1 is slack by 0.5
    residuals = kkt_residuals(x, P, q, ub=ub, z_box=np.array([0.2, 0.0]))
    assert residuals["complementarity"] == 0.2 * 0.5


def test_recovered_multipliers_ignore_constraints_that_are_not_tight() -> None:
    P, q = np.eye(2), np.array([-2.0, -2.0])
    ub = np.array([1.0, 5.0])
    optimum = np.array([1.0, 2.0])
    assert max(kkt_residuals(optimum, P, q, ub=ub).values()) == 0.0
    # At x1 = 1.5 the gradient in x1 (-0.5) has no tight constraint to balance it.
    assert kkt_residuals(np.array([1.0, 1.5]), P, q, ub=ub)["stationarity"] == 0.5


def test_non_finite_points_give_nan_residuals() -> None:
    qp = problems(1)[0]
    x = np.full(qp.n, np.nan)
    assert all(np.isnan(v) for v in kkt_residuals(x, **qp.args()).values())


def test_polish_recovers_the_exact_optimum_from_an_approximate_solution() -> None:
    rng = np.random.default_rng(5)
    for qp in problems(100, seed=8):
        x = reference_solve(qp)
        rough = x + 1e-6 * rng.standard_normal(qp.n)  # what a 1e-6-accurate solver returns
        np.testing.assert_allclose(polish(rough, Problem(**qp.args())), x, atol=1e-10, rtol=0)


def test_polish_drops_a_wrongly_active_bound_and_adds_a_missed_one() -> None:
    P, q = np.diag([1.0, 1.0]), np.array([-0.5, -2.0])
    ub = np.array([1.0, 1.0])  # optimum (0.5, 1): only x1 <= 1 is active
    start = np.array([1.0, 0.9])  # claims x0 <= 1 active and misses x1 <= 1
    np.testing.assert_allclose(polish(start, Problem(P, q, ub=ub), guess_tol=1e-12), [0.5, 1.0])


def test_polish_gives_up_rather_than_return_an_uncertified_point() -> None:
    # Contradictory equalities: no point satisfies the active set's KKT system.
    P, q = np.eye(2), np.zeros(2)
    A, b = np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([0.0, 1.0])
    assert polish(np.zeros(2), Problem(P, q, A=A, b=b)) is None
