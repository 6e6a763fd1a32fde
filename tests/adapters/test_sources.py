"""Poses and logs at exact instants: each access function is the source's own data."""

import numpy as np

from teamloc.adapters import sources
from teamloc.sim.datasets import integrate_odometry


def test_access_functions_read_the_source(exact):
    data = exact.data
    t = np.array([0.2, 1.234, 5.0, 9.9])
    for r in range(data.n_robots):
        log = sources.velocity_samples(data, r)
        assert log.shape[1] == 3 and np.all(np.diff(log[:, 0]) > 0)
        gt = sources.truth_samples(data, r)
        assert gt.shape[1] == 4 and gt[0, 0] == 0.0
        # Ground truth between samples: the exact arcs to interpolation error.
        np.testing.assert_allclose(
            sources.truth_poses(data, r, t)[:, :2], exact.pose(np.full(4, r), t)[:, :2], atol=1e-6
        )
        dr = sources.odometry_poses(data, r, t, 1.234)
        np.testing.assert_array_equal(
            dr, integrate_odometry(log[:, 0], log[:, 1], log[:, 2], t, 1.234)
        )
        np.testing.assert_allclose(dr[1], 0.0, atol=1e-15)  # the frame's own instant
    assert np.isnan(sources.truth_poses(data, 0, np.array([-1.0, 20.0]))).all()
    assert sources.end_time(data) == max(
        a[-1, 0] for a in data.measurements + data.odometry + data.groundtruth
    )
