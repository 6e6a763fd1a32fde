"""Motion-compensated windows of real measurements, on an exact MRCLAM-format dataset: every
motion model against the closed-form trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.adapters.motion import relative_motion
from teamloc.adapters.windows import windowed_rows
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import mrclam_recording


def _true_azimuth(exact, rows, t, landmarks: bool) -> np.ndarray:
    """Azimuth of each row's target (as it is at ``t``) from its observer at ``t``."""
    me = exact.pose(rows.observer, t)
    if landmarks:
        p = exact.landmarks[rows.target]
    else:
        p = exact.pose(rows.target, t)[:, :2]
    d = p - me[:, :2]
    return wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - me[:, 2])


@pytest.fixture(scope="module")
def real(exact):
    return mrclam_recording(exact.data, tick=1.0, start=1.0, end=8.0)


def test_landmark_sightings_are_carried_to_the_window_centre(exact, real):
    rows = windowed_rows(real, exact.data, "landmark_bearings", motion="odometry")
    assert len(rows.index) == len(real.landmark_bearings) and rows.n_windows == 7
    np.testing.assert_array_equal(rows.t_ref, real.times[rows.window])
    want = _true_azimuth(exact, rows, rows.t_ref, landmarks=True)
    assert np.abs(wrap_angle(rows.azimuth - want)).max() < 1e-6
    # As measured, the sightings are off by the robots' turn within the window.
    raw = windowed_rows(real, exact.data, "landmark_bearings")
    assert np.abs(wrap_angle(raw.azimuth - want)).max() > 0.1
    assert raw.observer_motion is None and rows.target_motion is None


def test_mutual_sightings_compensate_both_robots(exact, real):
    rows = windowed_rows(real, exact.data, motion="odometry", reference="mean", mutual=True)
    bounds = rows.bounds()
    for w in np.flatnonzero(np.diff(bounds)):
        sl = slice(bounds[w], bounds[w + 1])
        np.testing.assert_allclose(rows.t_ref[sl], rows.time[sl].mean(), rtol=1e-14)
    want = _true_azimuth(exact, rows, rows.t_ref, landmarks=False)
    err = np.abs(wrap_angle(rows.azimuth - want))
    # The target's motion rotated by the first pass's relative heading: second order.
    assert err.max() < 2e-3
    observer_only = windowed_rows(real, exact.data, motion="odometry", reference="mean")
    assert np.abs(wrap_angle(observer_only.azimuth - want)).max() > 10 * err.max()


def test_heading_and_true_heading_models(exact, real):
    rows = windowed_rows(real, exact.data, motion="heading")
    raw = real.bearings["azimuth"][rows.index]
    turn = wrap_angle(
        exact.pose(rows.observer, rows.time)[:, 2] - exact.pose(rows.observer, rows.t_ref)[:, 2]
    )
    np.testing.assert_allclose(wrap_angle(rows.azimuth - raw - turn), 0.0, atol=1e-9)
    world = windowed_rows(real, exact.data, motion="true_heading")
    me = exact.pose(world.observer, world.time)
    d = exact.pose(world.target, world.time)[:, :2] - me[:, :2]
    # Ground truth is interpolated between 10 ms samples: micro-radians of error.
    err = wrap_angle(world.azimuth - np.arctan2(d[:, 1], d[:, 0]))
    assert np.abs(err).max() < 1e-5


def test_explicit_windows_overlap_and_carry_to_their_start(exact, real):
    starts = np.array([1.0, 2.0, 50.0])
    rows = windowed_rows(
        real, exact.data, motion="odometry", lag=0.2, reference="start", starts=starts, length=3.0
    )
    assert rows.n_windows == 3 and np.all(np.diff(rows.window) >= 0)
    counts = np.bincount(rows.window, minlength=3)
    t = real.bearings["time"]
    assert counts.tolist() == [
        sum(1.0 <= x < 4.0 for x in t),
        sum(2.0 <= x < 5.0 for x in t),
        0,
    ]
    assert np.all(rows.t_ref == starts[rows.window])
    assert np.all((rows.time >= rows.t_ref) & (rows.time < rows.t_ref + 3.0))
    for w in range(2):
        sl = slice(*rows.bounds()[w : w + 2])
        assert np.all(np.diff(rows.time[sl]) >= 0)  # time order within a window
    # Each robot's pose at the (delayed) instant, in its frame at the (delayed) start.
    want = relative_motion(
        exact.pose(rows.observer, rows.time - 0.2), exact.pose(rows.observer, rows.t_ref - 0.2)
    )
    np.testing.assert_allclose(rows.observer_motion[:, :2], want[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(rows.observer_motion[:, 2] - want[:, 2]), 0, atol=1e-9)
    them = relative_motion(
        exact.pose(rows.target, rows.time - 0.2), exact.pose(rows.target, rows.t_ref - 0.2)
    )
    np.testing.assert_allclose(rows.target_motion[:, :2], them[:, :2], atol=1e-9)


def test_bad_arguments_name_the_field(exact, real):
    bad = [
        ({"stream": "ranges"}, "stream must be one of"),
        ({"motion": "teleport"}, "motion must be one of"),
        ({"reference": "end"}, "reference must be one of"),
        ({"lag": float("nan")}, "lag must be a finite"),
        ({"stream": "landmark_bearings", "mutual": True}, "mutual"),
        ({"starts": np.array([0.0])}, "length must be positive"),
    ]
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            windowed_rows(real, exact.data, **kwargs)


def test_range_streams_must_be_row_aligned(exact, real):

    shuffled = real.ranges.copy()
    shuffled["j"] = shuffled["j"][::-1]
    for ranges in (real.ranges[1:], shuffled):
        with pytest.raises(ValueError, match="bearings: the range stream is not row-aligned"):
            windowed_rows(real.replace(ranges=ranges), exact.data)
    lm = real.landmark_ranges.copy()
    lm["landmark"] = (lm["landmark"] + 1) % 4
    with pytest.raises(ValueError, match="landmark_bearings: the range stream"):
        windowed_rows(real.replace(landmark_ranges=lm), exact.data, "landmark_bearings")
