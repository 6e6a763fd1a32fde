"""Pair ranges and ranges with dead reckoning."""

import numpy as np
import pytest

from teamloc.adapters.ranges import pair_ranges, range_odometry
from teamloc.sim.recording import RANGE_DTYPE


def test_range_odometry_closes_the_loop(rec):
    ro = range_odometry(rec, 0, 1)
    assert len(ro.d) == rec.n_ticks
    c, s = np.cos(ro.truth_phi), np.sin(ro.truth_phi)
    b_in_a = ro.truth_p + ro.b @ np.array([[c, s], [-s, c]])
    resid = np.linalg.norm(ro.a - b_in_a, axis=1) - ro.d
    assert np.abs(resid).max() < 0.01  # dead reckoning of the simulated wheels: mm-level
    part = range_odometry(rec, 1, 0, tick=10, window=5)
    np.testing.assert_array_equal(part.ticks, np.arange(10, 15))
    with pytest.raises(ValueError, match="differ"):
        range_odometry(rec, 2, 2)


def test_pair_ranges_pool_both_directions_per_group():
    r = np.zeros(5, dtype=RANGE_DTYPE)
    r["i"], r["j"], r["range"] = [0, 1, 2, 0, 1], [1, 0, 0, 1, 2], [1.0, 1.4, 2.0, 3.0, 0.5]
    r["tick"] = [0, 0, 0, 1, 1]
    groups, edges, dist = pair_ranges(r, 3)
    assert groups.tolist() == [0, 0, 0] and edges.tolist() == [[0, 1], [0, 2], [1, 2]]
    np.testing.assert_allclose(dist, [(1.0 + 1.4 + 3.0) / 3, 2.0, 0.5])
    groups, edges, dist = pair_ranges(r, 3, group=r["tick"])
    assert groups.tolist() == [0, 0, 1, 1] and edges.tolist() == [[0, 1], [0, 2], [0, 1], [1, 2]]
    np.testing.assert_allclose(dist, [1.2, 2.0, 3.0, 0.5])
    g, e, d = pair_ranges(r[:0], 3)
    assert e.shape == (0, 2) and len(d) == len(g) == 0
