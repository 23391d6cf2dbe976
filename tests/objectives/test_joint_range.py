"""OM A and OM B: values as the paper defines them, gradients and Hessians by finite differences."""

import numpy as np
import pytest

from clikqp.errors import ModelInputError
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.posture import PostureObjective, equilibrium_reference
from tests.helpers import finite_difference_gradient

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
