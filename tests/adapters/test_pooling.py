"""Tick windows and circular means."""

import numpy as np
import pytest

from teamloc.adapters.pooling import circular_mean, pair_means, tick_window


def test_tick_window_selects_the_ticks(rec):
    rows = tick_window(rec.bearings, 10, 3)
    assert len(rows) and set(np.unique(rows["tick"])) <= {10, 11, 12}
    assert len(tick_window(rec.bearings, 10, 1)) == np.sum(rec.bearings["tick"] == 10)
    with pytest.raises(ValueError, match="window must be >= 1 tick, got 0"):
        tick_window(rec.bearings, 0, 0)


def test_circular_mean_wraps_and_counts():
    key = np.array([0, 0, 1, 1, 1, 3])
    angle = np.array([np.pi - 0.1, -np.pi + 0.1, 0.2, 0.4, 0.3, -1.0])
    mean, count = circular_mean(key, angle, 4)
    assert abs(abs(mean[0]) - np.pi) < 1e-12  # across +-pi: pi, not 0
    assert mean[1] == pytest.approx(0.3) and mean[3] == pytest.approx(-1.0)
    assert count.tolist() == [2, 3, 0, 1]


def test_pair_means_key_ordered_pairs():
    mean, count = pair_means(3, np.array([2, 0, 2]), np.array([0, 2, 0]), np.array([1.0, 2.0, 1.2]))
    assert count.reshape(3, 3)[2, 0] == 2 and count.reshape(3, 3)[0, 2] == 1
    assert mean[2 * 3 + 0] == pytest.approx(1.1) and mean[0 * 3 + 2] == pytest.approx(2.0)
