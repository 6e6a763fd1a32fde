"""Percentiles and means of trial results that skip missing values."""

import math

import numpy as np

from teamloc.experiments.stats import finite_mean, percentile


def test_percentile_skips_nan_and_optionally_infinity():
    x = np.array([4.0, np.nan, 1.0, 3.0, np.inf, 2.0])
    assert percentile(x, 50) == 2.5 and percentile(x, 100) == 4.0
    # A diverged estimate is a large error, not a missing one: it moves the median.
    assert percentile(x, 50, keep_inf=True) == 3.0
    assert math.isnan(percentile(np.array([np.nan, np.inf]), 50))
    assert math.isnan(percentile(np.array([]), 50))


def test_finite_mean():
    assert finite_mean(np.array([1.0, np.inf, 3.0, np.nan])) == 2.0
    assert math.isnan(finite_mean(np.array([np.nan])))


def test_percentile_between_two_infinities_is_infinite():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy warned "invalid value" and returned NaN
        assert percentile(np.array([1.0, np.inf, np.inf]), 90, keep_inf=True) == np.inf
