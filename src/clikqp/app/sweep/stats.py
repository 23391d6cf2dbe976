"""Intervals for a sweep's rates and medians: Wilson score intervals, percentile bootstrap."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
BOOTSTRAP_BATCH = 250  # resamples drawn at once: memory of BATCH x n floats


def wilson(successes: float, n: int, z: float = Z95) -> tuple[float, float, float]:
    """Return (rate, low, high) of `successes` in `n` trials with the Wilson score interval
    (95 % for the default z); NaNs for n = 0."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    rate = successes / n
    scale = 1.0 + z * z / n
    center = (rate + z * z / (2 * n)) / scale
    half = z * math.sqrt(rate * (1.0 - rate) / n + z * z / (4 * n * n)) / scale
    return rate, max(0.0, center - half), min(1.0, center + half)


def bootstrap_median(
    values: np.ndarray, rng: np.random.Generator, resamples: int = 2000, level: float = 0.95
) -> tuple[float, float, float]:
    """Return (median, low, high): the sample median of the finite values and its
    percentile-bootstrap interval at `level` from `resamples` resamples; NaNs if none."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    medians = np.empty(resamples)
    for start in range(0, resamples, BOOTSTRAP_BATCH):
        count = min(BOOTSTRAP_BATCH, resamples - start)
        picks = rng.integers(0, x.size, size=(count, x.size))
        medians[start:start + count] = np.median(x[picks], axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(medians, [tail, 100.0 - tail])
    return float(np.median(x)), float(low), float(high)
