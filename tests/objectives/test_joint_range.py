"""OM A and OM B: values as the paper defines them, gradients and Hessians by finite differences."""

import decimal
from decimal import Decimal

import numpy as np
import pytest

from clikqp.errors import ModelInputError
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective, equilibrium_reference
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.simulation import simulate
from clikqp.tasks.position import PositionTask
from clikqp.tracking import Tracking
from clikqp.trajectories import ClosedCurve
from tests.helpers import finite_difference_gradient, paper_planar_arm

LOWER = np.deg2rad([-360.0, -160.0, -160.0, -100.0])
UPPER = np.deg2rad([360.0, 160.0, 160.0, 90.0])


def objectives():
    yield LiegeoisObjective(LOWER, UPPER)
    for p in (2, 3, 4, 6, 10):
        yield PNormObjective(LOWER, UPPER, p)
    yield PostureObjective(np.array([0.1, -0.2, 0.3, 0.0]))


def test_om_a_is_the_mean_squared_normalised_distance():
    q = np.deg2rad([90.0, -80.0, 40.0, 0.0])
    u = (q - 0.5 * (LOWER + UPPER)) / (UPPER - LOWER)
    assert LiegeoisObjective(LOWER, UPPER).value(q) == pytest.approx(np.mean(u**2))


def test_om_b_is_the_p_norm_and_approaches_the_max_for_large_p():
    q = np.deg2rad([90.0, -80.0, 40.0, 0.0])
    u = np.abs((q - 0.5 * (LOWER + UPPER)) / (UPPER - LOWER))
    assert PNormObjective(LOWER, UPPER, 4).value(q) == pytest.approx(np.sum(u**4) ** 0.25)
    assert PNormObjective(LOWER, UPPER, 200).value(q) == pytest.approx(u.max(), rel=1e-2)


@pytest.mark.parametrize("objective", list(objectives()), ids=lambda o: f"{o.name}")
def test_gradient_and_hessian_match_finite_differences(objective):
    rng = np.random.default_rng(3)
    for _ in range(25):
        q = rng.uniform(LOWER, UPPER)
        np.testing.assert_allclose(
            objective.gradient(q), finite_difference_gradient(objective.value, q),
            rtol=1e-6, atol=1e-8,
        )
        fd_hessian = np.column_stack([
            finite_difference_gradient(lambda x, i=i: objective.gradient(x)[i], q)
            for i in range(q.size)
        ])
        np.testing.assert_allclose(objective.hessian(q), fd_hessian, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("objective", list(objectives()), ids=lambda o: f"{o.name}")
def test_hessian_is_symmetric_positive_semidefinite(objective):
    rng = np.random.default_rng(4)
    for _ in range(25):
        h = objective.hessian(rng.uniform(LOWER, UPPER))
        np.testing.assert_allclose(h, h.T, atol=1e-12)
        assert np.linalg.eigvalsh(h).min() > -1e-10


def test_p_norm_gradient_is_zero_at_the_middle():
    middle = 0.5 * (LOWER + UPPER)
    assert np.all(PNormObjective(LOWER, UPPER, 6).gradient(middle) == 0.0)


@pytest.mark.parametrize("p", [1.0, 1.99, np.inf, np.nan])
def test_om_b_rejects_p_below_two_or_not_finite(p):
    with pytest.raises(ModelInputError):
        PNormObjective(LOWER, UPPER, p)


def test_equilibrium_reference_makes_the_start_the_minimum_of_posture_plus_limits():
    start = np.deg2rad([120.0, -70.0, -100.0, 30.0])
    om_a, om_b = LiegeoisObjective(LOWER, UPPER), PNormObjective(LOWER, UPPER, 6)
    reference = equilibrium_reference(start, 100.0, [(om_a, 250.0), (om_b, 50.0)])
    posture = PostureObjective(reference)
    gradient = 100.0 * posture.gradient(start) + 250.0 * om_a.gradient(start)
    gradient += 50.0 * om_b.gradient(start)
    np.testing.assert_allclose(gradient, 0.0, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# OM B at large p: the scaled form against the unscaled formula in 60-digit decimal arithmetic
# ----------------------------------------------------------------------------------------------

LARGE_P = (2.0, 7.5, 100.0, 1000.0, 1e4)


def decimal_p_norm(u: np.ndarray, p: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Return ||u||_p, its gradient and Hessian in u from the unscaled definitions, computed
    with 60 significant digits (exponents down to 1e-999999, so |u|^p never underflows)."""
    with decimal.localcontext() as context:
        context.prec = 60
        pd = Decimal(repr(p))
        mags = [abs(Decimal(repr(float(x)))) for x in u]
        signs = [1 if x > 0 else -1 if x < 0 else 0 for x in u]
        norm = sum(m**pd for m in mags) ** (1 / pd)
        grad = [s * (m / norm) ** (pd - 1) for s, m in zip(signs, mags, strict=True)]
        n = len(mags)
        hess = [[-(pd - 1) * grad[i] * grad[j] / norm for j in range(n)] for i in range(n)]
        powers = [m**pd for m in mags]
        for i in range(n):
            # |u_i|^(p-2) / N^(p-1) - g_i^2 / N, written so that its terms do not cancel.
            power = mags[i] ** (pd - 2) if mags[i] > 0 else Decimal(int(pd == 2))
            others = sum(powers[j] for j in range(n) if j != i)
            hess[i][i] = (pd - 1) * power / norm ** (pd - 1) * others / norm**pd
        return (float(norm), np.array([float(g) for g in grad]),
                np.array([[float(h) for h in row] for row in hess]))


def large_p_points() -> list[np.ndarray]:
    """Random q in range, plus q whose two largest |u| differ by 1e-4 and by 1e-12."""
    rng = np.random.default_rng(11)
    points = [rng.uniform(LOWER, UPPER) for _ in range(6)]
    middle, span = 0.5 * (LOWER + UPPER), UPPER - LOWER
    for gap in (1e-4, 1e-12):
        points.append(middle + span * np.array([0.05, -0.3, 0.3 * (1 - gap), 0.2]))
    points.append(middle + span * np.array([1e-3, 0.0, 0.0, 0.0]))  # tiny, three joints at 0
    return points


@pytest.mark.parametrize("p", LARGE_P)
def test_om_b_value_gradient_and_hessian_match_a_60_digit_computation(p):
    objective = PNormObjective(LOWER, UPPER, p)
    span = UPPER - LOWER
    for q in large_p_points():
        value, grad_u, hess_u = decimal_p_norm(objective.normalised(q), p)
        assert objective.value(q) == pytest.approx(value, rel=1e-12)
        np.testing.assert_allclose(objective.gradient(q), grad_u / span, rtol=1e-10, atol=1e-300)
        np.testing.assert_allclose(
            objective.hessian(q), hess_u / np.outer(span, span), rtol=1e-9, atol=1e-300
        )


@pytest.mark.parametrize("p", [1000.0, 1e4])
def test_om_b_gradient_at_large_p_matches_finite_differences_and_is_not_zero(p):
    objective = PNormObjective(LOWER, UPPER, p)
    for q in large_p_points():
        gradient = objective.gradient(q)
        # The largest |u| carries a gradient of at least n^(-1) / range: never underflows.
        assert np.max(np.abs(gradient) * (UPPER - LOWER)) >= 1.0 / q.size
        # Steps small against the scale |u| / p on which the gradient turns.
        h = 1e-4 * np.abs(objective.normalised(q)).max() / p
        np.testing.assert_allclose(
            gradient, finite_difference_gradient(objective.value, q, h), rtol=1e-5, atol=1e-9
        )


def test_om_b_for_huge_and_tiny_u_neither_overflows_nor_underflows():
    """u far outside the range (1e200) and very close to the middle (1e-200), p = 1e4."""
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    objective = PNormObjective(lower, upper, 1e4)
    for scale in (1e-200, 1e200):
        q = scale * np.array([1.0, 0.5])
        assert objective.value(q) == pytest.approx(scale / 2 * (1 + 0.5**1e4) ** 1e-4, rel=1e-12)
        gradient, hessian = objective.gradient(q), objective.hessian(q)
        assert np.all(np.isfinite(gradient)) and np.all(np.isfinite(hessian))
        np.testing.assert_allclose(gradient, [0.5, 0.0], atol=1e-300)


@pytest.mark.parametrize("p", [1000.0, 1e4])
def test_om_b_with_a_large_p_still_keeps_case_a_in_range(p):
    """Case A (the paper's planar arm and ellipse, 4 s): free motion takes q2, q3 below
    -160 deg; OM B with p = 1000 or 1e4 keeps every joint in range (measured: q2 >= -129.6,
    q3 >= -113.8 deg). Unscaled, its gradient underflowed to zero while every |u| < 0.47: q2
    and q3 then reached -182 and -187 deg (p = 1000), and p = 1e4 was the free motion."""
    arm = paper_planar_arm()
    curve = ClosedCurve(2.0, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])
    task = PositionTask(axes=("x", "y"), gain=100.0)
    term = ObjectiveTerm(PNormObjective(arm.lower, arm.upper, p), 250.0)
    start = np.deg2rad([180.0, -90.0, -90.0])
    tracking = Tracking(task, curve)
    run = simulate(arm, ProjectedGradient([task], [term]), start, tracking, 4.0, 1e-3)
    free = simulate(arm, ProjectedGradient([task]), start, tracking, 4.0, 1e-3)
    assert np.any(free.q.min(axis=0) < arm.lower)
    margin = np.deg2rad(20.0)
    assert np.all(run.q.min(axis=0) > arm.lower + margin)
    assert np.all(run.q.max(axis=0) < arm.upper - margin)
    assert np.max(run.position_error) < 1e-3


def test_objectives_and_their_terms_have_a_repr_with_name_size_gain_and_order():
    from clikqp.objectives.manipulability import ManipulabilityObjective

    lower, upper = -np.ones(3), np.ones(3)
    assert repr(LiegeoisObjective(lower, upper)) == "LiegeoisObjective('om_a', joints=3)"
    assert repr(PNormObjective(lower, upper, 6)) == "PNormObjective('om_b', p=6, joints=3)"
    assert repr(ObjectiveTerm(LiegeoisObjective(lower, upper), 50.0, 2)) == (
        "ObjectiveTerm(LiegeoisObjective('om_a', joints=3), gain k0=50, order=2)")
    assert "frame='tool'" in repr(ManipulabilityObjective("tool"))
