"""An exact reference QP solver, independent of the six solvers under test, and its own checks.

The reference is a textbook primal active-set method (a feasible start from scipy's HiGHS LP,
then equality-constrained steps).  Its final answer is recomputed from the final active set by
one exact KKT solve and certified: primal feasible and every inequality multiplier >= 0.  For a
strictly convex QP that certificate proves the point is *the* optimum, whatever found the set.

The random problem generator used by every test in this folder lives here too.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import linprog

from clikqp.qp import QP as Problem

Array = NDArray[np.float64]


@dataclass
class QP(Problem):
    """One dense QP (clikqp's data type) with what the generator knows about it (`meta`)."""

    meta: dict[str, object] = field(default_factory=dict)


# ----------------------------------------------------------------------------------------------
# Random problems
# ----------------------------------------------------------------------------------------------


def random_spd(rng: np.random.Generator, n: int) -> Array:
    """Return an (n, n) SPD matrix shaped like J'J + damping, J possibly rank deficient."""
    k = int(rng.integers(max(1, n - 2), n + 2))
    J = rng.standard_normal((k, n))
    damping = 10.0 ** rng.uniform(-2.0, 0.0)
    P = J.T @ J + damping * np.eye(n)
    return 0.5 * (P + P.T)


def random_qp(
    rng: np.random.Generator,
    n: int | None = None,
    *,
    n_ineq: int | None = None,
    n_eq: int | None = None,
    box: bool = True,
    inf_fraction: float = 0.15,
) -> QP:
    """Return a feasible random QP whose box bounds and rows cut through the free optimum.

    Shaped like an IK step: P = J'J + damping (J possibly rank deficient), so the free optimum
    can be large, while the bounds stay O(1) around it (clipped to [-2, 2]) and bind.
    """
    n = int(rng.integers(2, 9)) if n is None else n
    P = random_spd(rng, n)
    q = 3.0 * rng.standard_normal(n)
    x_free = np.linalg.solve(P, -q)
    target = np.clip(x_free, -2.0, 2.0)
    lb = ub = None
    center = target.copy()
    if box:
        width = rng.uniform(0.5, 1.5, n)
        lb = target - rng.uniform(-0.7, 1.0, n) * width
        ub = target + rng.uniform(-0.7, 1.0, n) * width
        too_narrow = ub - lb < 0.1 * width
        ub[too_narrow] = lb[too_narrow] + 0.1 * width[too_narrow]
        lb[rng.random(n) < inf_fraction] = -np.inf
        ub[rng.random(n) < inf_fraction] = np.inf
        finite_lb, finite_ub = np.isfinite(lb), np.isfinite(ub)
        mid = 0.5 * (np.where(finite_lb, lb, 0.0) + np.where(finite_ub, ub, 0.0))
        center = np.where(finite_lb & finite_ub, mid, center)
        center = np.where(finite_lb & ~finite_ub, lb + 0.5 * width, center)
        center = np.where(~finite_lb & finite_ub, ub - 0.5 * width, center)
    G = h = A = b = None
    m = int(rng.integers(0, 4)) if n_ineq is None else n_ineq
    if m > 0:
        G = rng.standard_normal((m, n))
        gap = np.abs(G @ (target - center))
        h = G @ center + rng.uniform(0.05, 1.0, m) * gap + 0.01
    me = int(rng.integers(0, min(2, n - 1) + 1)) if n_eq is None else n_eq
    if me > 0:
        A = rng.standard_normal((me, n))
        b = A @ center
    return QP(P, q, G, h, A, b, lb, ub, meta={"x_free": x_free, "center": center})


def ik_like_qp(
    rng: np.random.Generator, n: int, k: int, damping: float, *, box: bool = True
) -> QP:
    """Return a weighted IK step: ||J x - v||^2 + damping (||x||^2 + 2 g'x) s.t. |x| <= 0.8.

    With k < n the Hessian J'J + damping I is nearly singular (condition ~ 1/damping) and the
    objective gradient g acts in the null space of J, where the curvature is only ``damping``:
    an iterative solver's residual r then leaves an error of about r / damping in x.
    """
    J = rng.standard_normal((k, n))
    v = 2.0 * rng.standard_normal(k)
    g = rng.standard_normal(n)
    P = J.T @ J + damping * np.eye(n)
    q = -J.T @ v + damping * g
    bound = np.full(n, 0.8)
    return QP(0.5 * (P + P.T), q, lb=-bound if box else None, ub=bound if box else None)


def drifting_sequence(
    rng: np.random.Generator, n: int, steps: int, n_eq: int = 0, inequalities: bool = True
) -> list[QP]:
    """Return ``steps`` QPs whose P, q, bounds and rows drift smoothly (active set changes);
    without `inequalities`, box bounds and equality rows only (the hierarchical QP's shape)."""
    P0, P1 = random_spd(rng, n), random_spd(rng, n)
    q0, q1 = 3.0 * rng.standard_normal(n), 3.0 * rng.standard_normal(n)
    G = rng.standard_normal((2, n))
    A = rng.standard_normal((n_eq, n)) if n_eq else None
    phase = rng.uniform(0.0, 2.0 * np.pi, n)
    problems = []
    for k in range(steps):
        s = 0.5 - 0.5 * np.cos(np.pi * k / steps)
        P = (1.0 - s) * P0 + s * P1
        q = (1.0 - s) * q0 + s * q1 + np.sin(0.05 * k + phase)
        half = 0.6 + 0.4 * np.sin(0.03 * k + phase)
        lb, ub = -half, half + 0.2 * np.cos(0.02 * k)
        h = np.array([0.8 + 0.5 * np.sin(0.04 * k), 0.6 + 0.5 * np.cos(0.025 * k)])
        b = 0.1 * np.sin(0.01 * k) * np.ones(n_eq) if n_eq else None
        if inequalities:
            problems.append(QP(P, q, G, h, A, b, lb, ub))
        else:
            problems.append(QP(P, q, None, None, A, b, lb, ub))
    return problems


# ----------------------------------------------------------------------------------------------
# Reference solver
# ----------------------------------------------------------------------------------------------


def _rows(qp: QP) -> tuple[Array, Array, Array, Array]:
    """Return (C, d, E, e): every finite inequality as C x <= d, every equality as E x = e."""
    n = qp.n
    C_parts: list[Array] = []
    d_parts: list[Array] = []
    if qp.G is not None and qp.h is not None:
        C_parts.append(qp.G)
        d_parts.append(qp.h)
    eye = np.eye(n)
    if qp.ub is not None:
        fin = np.isfinite(qp.ub)
        C_parts.append(eye[fin])
        d_parts.append(qp.ub[fin])
    if qp.lb is not None:
        fin = np.isfinite(qp.lb)
        C_parts.append(-eye[fin])
        d_parts.append(-qp.lb[fin])
    C = np.vstack(C_parts) if C_parts else np.zeros((0, n))
    d = np.concatenate(d_parts) if d_parts else np.zeros(0)
    E = qp.A if qp.A is not None else np.zeros((0, n))
    e = qp.b if qp.b is not None else np.zeros(0)
    return C, d, E, e


def _eqp(P: Array, rhs_x: Array, M: Array, rhs_m: Array) -> tuple[Array, Array]:
    """Return (x, lam) of  P x + M' lam = rhs_x,  M x = rhs_m  (lam: multipliers of M's rows)."""
    n, k = P.shape[0], M.shape[0]
    K = np.zeros((n + k, n + k))
    K[:n, :n] = P
    K[:n, n:] = M.T
    K[n:, :n] = M
    rhs = np.concatenate([rhs_x, rhs_m])
    sol = np.linalg.solve(K, rhs)
    if not np.allclose(K @ sol, rhs, rtol=0.0, atol=1e-9 * (1.0 + np.abs(rhs).max())):
        raise np.linalg.LinAlgError("singular KKT system")
    return sol[:n], sol[n:]


class ReferenceInfeasible(Exception):
    """The reference found the QP infeasible."""


def certify(qp: QP, active: list[int], tol: float = 1e-9) -> Array | None:
    """Return the exact minimiser for this active inequality set, or None if not optimal."""
    C, d, E, e = _rows(qp)
    M = np.vstack([E, C[active]])
    try:
        x, lam = _eqp(qp.P, -qp.q, M, np.concatenate([e, d[active]]))
    except np.linalg.LinAlgError:
        return None
    scale = 1.0 + np.abs(d).max(initial=0.0)
    if np.any(C @ x - d > tol * scale) or np.any(lam[E.shape[0]:] < -tol * scale):
        return None
    return x


def reference_solve(qp: QP, max_iter: int = 500) -> Array:
    """Return the exact miniser (n,) by a primal active-set method; raise ReferenceInfeasible."""
    C, d, E, e = _rows(qp)
    n, me = qp.n, E.shape[0]
    # Feasible start: the feasible point nearest (in L1) to the unconstrained minimiser.
    x_free = np.linalg.solve(qp.P, -qp.q)
    eye, m = np.eye(n), C.shape[0]
    A_ub = np.block([[C, np.zeros((m, n))], [eye, -eye], [-eye, -eye]])
    b_ub = np.concatenate([d, x_free, -x_free])
    lp = linprog(
        np.concatenate([np.zeros(n), np.ones(n)]), A_ub=A_ub, b_ub=b_ub,
        A_eq=np.hstack([E, np.zeros((me, n))]) if me else None, b_eq=e if me else None,
        bounds=(None, None), method="highs",
    )
    if lp.status == 2:
        raise ReferenceInfeasible("linprog: infeasible")
    assert lp.status == 0, lp.message
    x = lp.x[:n]
    # Initial working set: active rows that are linearly independent of equalities + chosen rows.
    working: list[int] = []
    basis = E.copy()
    for i in np.flatnonzero(C @ x - d > -1e-9):
        trial = np.vstack([basis, C[i]])
        if np.linalg.matrix_rank(trial, tol=1e-9) == trial.shape[0]:
            working.append(int(i))
            basis = trial
    at_face_minimum = False  # x minimises the cost on the face of the working set
    for _ in range(max_iter):
        g = qp.P @ x + qp.q
        M = np.vstack([E, C[working]])
        p, lam = _eqp(qp.P, -g, M, np.zeros(M.shape[0]))
        if at_face_minimum or M.shape[0] >= n or np.linalg.norm(p, np.inf) <= 1e-13:
            at_face_minimum = False
            lam_in = lam[me:]
            if lam_in.size == 0 or lam_in.min() >= -1e-12:
                break
            working.pop(int(np.argmin(lam_in)))
            continue
        Cp = C @ p
        alpha, blocking = 1.0, -1
        for i in range(C.shape[0]):
            if i not in working and Cp[i] > 1e-14:
                step = (d[i] - C[i] @ x) / Cp[i]
                if step < alpha:
                    alpha, blocking = max(step, 0.0), i
        x = x + alpha * p
        if blocking >= 0:
            working.append(blocking)
        else:
            at_face_minimum = True
    else:
        raise AssertionError("reference active-set method did not converge")
    exact = certify(qp, working)
    assert exact is not None, "reference result failed its own KKT certificate"
    return exact


def brute_force_solve(qp: QP) -> Array:
    """Return the minimiser (n,) by trying every active set (only for tiny problems)."""
    C, _, E, _ = _rows(qp)
    best = None
    for size in range(0, qp.n - E.shape[0] + 1):
        for active in itertools.combinations(range(C.shape[0]), size):
            x = certify(qp, list(active))
            if x is not None:
                if best is not None:
                    assert np.allclose(x, best, atol=1e-8), "two certified optima"
                best = x
    assert best is not None, "no active set certified"
    return best


# ----------------------------------------------------------------------------------------------
# Checks of the reference itself
# ----------------------------------------------------------------------------------------------


def test_reference_agrees_with_brute_force_enumeration_of_active_sets() -> None:
    rng = np.random.default_rng(1234)
    for _ in range(120):
        qp = random_qp(rng, n=int(rng.integers(2, 5)))
        np.testing.assert_allclose(reference_solve(qp), brute_force_solve(qp), atol=1e-9)


def test_random_problems_have_several_active_constraints() -> None:
    rng = np.random.default_rng(99)
    counts = []
    for _ in range(100):
        qp = random_qp(rng)
        x = reference_solve(qp)
        C, d, _, _ = _rows(qp)
        counts.append(int(np.sum(np.abs(C @ x - d) < 1e-9)))
    assert np.mean(counts) >= 1.5, counts
    assert sum(c >= 2 for c in counts) >= 40, counts


def test_reference_reports_infeasible_problems() -> None:
    qp = QP(np.eye(2), np.zeros(2), G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=np.array([-1.0, -1.0]))
    with pytest.raises(ReferenceInfeasible):
        reference_solve(qp)
