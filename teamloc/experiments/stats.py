"""Statistics of trial results that the studies share: percentiles and means that skip the
values a window or an instant could not produce (NaN), as trial rows report them."""

from __future__ import annotations

import math

import numpy as np


def percentile(x: np.ndarray, q: float, keep_inf: bool = False) -> float:
    """A percentile of the finite values (or of all but NaN).

    Parameters
    ----------
    x : numpy.ndarray
        Values; NaN marks "not available".
    q : float
        Percentile, 0-100.
    keep_inf : bool, default False
        Count infinities (an estimate that diverged is a very large error, not a missing
        one); NaN is always left out.

    Returns
    -------
    float
        ``numpy.percentile`` of the kept values; NaN when none is left.

    Examples
    --------
    >>> x = np.array([1.0, 2.0, np.inf, np.inf, np.nan])
    >>> percentile(x, 25), percentile(x, 25, keep_inf=True)
    (1.25, 1.75)
    """
    x = np.asarray(x)
    x = x[~np.isnan(x)] if keep_inf else x[np.isfinite(x)]
    if not len(x):
        return math.nan
    with np.errstate(invalid="ignore"):  # interpolating between two infinities: inf - inf
        v = float(np.percentile(x, q))
    return math.inf if math.isnan(v) else v


def finite_mean(x: np.ndarray) -> float:
    """The mean of the finite values.

    Parameters
    ----------
    x : numpy.ndarray
        Values.

    Returns
    -------
    float
        Their mean; NaN when there are none.

    Examples
    --------
    >>> finite_mean(np.array([1.0, np.nan, 2.0]))
    1.5
    """
    x = np.asarray(x)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else math.nan
