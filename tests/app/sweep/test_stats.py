"""Wilson intervals and bootstrap medians, against hand computations and known laws."""

import math

import numpy as np
import pytest

from clikqp.app.sweep.stats import Z95, bootstrap_median, wilson


def test_wilson_matches_the_closed_form_at_hand_checked_points():
    # 0 of 10: the interval is [0, z^2 / (n + z^2)].
    rate, low, high = wilson(0, 10)
    assert (rate, low) == (0.0, 0.0)
    assert high == pytest.approx(Z95**2 / (10 + Z95**2), abs=1e-12)  # 0.2775
    # 5 of 10: symmetric about 1/2, half width z sqrt(n/4 + z^2/4) / (n + z^2).
    rate, low, high = wilson(5, 10)
    half = Z95 * math.sqrt(10 / 4 + Z95**2 / 4) / (10 + Z95**2)
    assert rate == 0.5 and low == pytest.approx(0.5 - half) and high == pytest.approx(0.5 + half)
    assert (round(low, 4), round(high, 4)) == (0.2366, 0.7634)
    # 10 of 10 mirrors 0 of 10.
    assert wilson(10, 10)[1] == pytest.approx(1 - wilson(0, 10)[2])


def test_wilson_of_no_trials_is_undefined():
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_wilson_covers_the_true_rate_about_95_percent_of_the_time():
    rng = np.random.default_rng(3)
    n, p = 200, 0.3
    hits = rng.binomial(n, p, size=4000)
    covered = [lo <= p <= hi for lo, hi in (wilson(k, n)[1:] for k in hits)]
    assert 0.93 < np.mean(covered) < 0.97


def test_bootstrap_median_interval_has_the_asymptotic_width_of_a_normal_sample():
    rng = np.random.default_rng(11)
    x = rng.normal(2.0, 1.0, size=1000)
    median, low, high = bootstrap_median(x, np.random.default_rng(5), resamples=2000)
    assert median == np.median(x)
    assert low < 2.0 < high
    # The sample median's standard error is sqrt(pi/2) sigma / sqrt(n).
    expected = 2 * Z95 * math.sqrt(math.pi / 2) / math.sqrt(1000)
    assert (high - low) == pytest.approx(expected, rel=0.25)


def test_bootstrap_ignores_missing_values_and_is_seeded():
    x = np.array([1.0, np.nan, 3.0, 2.0, np.inf, 5.0, 4.0])
    first = bootstrap_median(x, np.random.default_rng(1), resamples=500)
    again = bootstrap_median(x, np.random.default_rng(1), resamples=500)
    assert first == again and first[0] == 3.0
    assert 1.0 <= first[1] <= first[0] <= first[2] <= 5.0
    assert all(math.isnan(v) for v in bootstrap_median(np.array([np.nan]), np.random.default_rng()))
