"""The shared sensor parts: reach masks, row makers and their draw order, the frame."""

import numpy as np
import pytest

from teamloc.sim.config import NoiseConfig
from teamloc.sim.registry import STREAMS
from teamloc.sim.sensors.base import (
    ALL_PAIRS,
    LANDMARKS,
    OTHER_ROBOTS,
    ROBOTS,
    UPPER_PAIRS,
    SenseFrame,
    angle_rows,
    distance_rows,
    half_fov,
    reach_mask,
)
from teamloc.sim.sensors.range import RangeSettings


def frame(n=3, n_lm=2, seed=0):
    rng = np.random.default_rng(seed)
    m = n + n_lm
    return SenseFrame(
        tick=4,
        time=0.2,
        period=0.05,
        data=None,
        n=n,
        eye=rng.normal(size=(n, 3)),
        rel=rng.normal(size=(n, m, 3)),
        dist=rng.uniform(0.5, 3.0, size=(n, m)),
        az=rng.uniform(-np.pi, np.pi, size=(n, m)),
        el=rng.uniform(-0.5, 0.5, size=(n, m)),
    )


def test_reach_mask_matches_its_definition():
    f = frame()
    dist, az = f.dist[:, :3], f.az[:, :3]
    inside = (dist <= 2.0) & (np.abs(az) <= 1.0)
    np.testing.assert_array_equal(reach_mask(dist, az, 2.0, 1.0, ALL_PAIRS), inside)
    off = inside & ~np.eye(3, dtype=bool)
    np.testing.assert_array_equal(reach_mask(dist, az, 2.0, 1.0, OTHER_ROBOTS), off)
    upper = inside & np.triu(np.ones((3, 3), dtype=bool), 1)
    np.testing.assert_array_equal(reach_mask(dist, az, 2.0, 1.0, UPPER_PAIRS), upper)
    assert not reach_mask(dist, az, -1.0, np.inf, ALL_PAIRS).any()


def test_half_fov():
    assert half_fov(360.0) == np.inf
    assert half_fov(90.0) == pytest.approx(np.pi / 4)


def test_frame_target_blocks():
    f = frame()
    assert f.dist[:, f.targets(ROBOTS)].shape == (3, 3)
    assert f.dist[:, f.targets(LANDMARKS)].shape == (3, 2)


def test_angle_rows_noise_free_are_the_frame_angles():
    f = frame()
    pairs = (np.array([0, 1, 2]), np.array([1, 0, 1]))
    el_mask = np.zeros((3, 3), dtype=bool)
    el_mask[2, 1] = True
    rows = angle_rows(
        STREAMS["bearings"],
        f,
        pairs,
        el_mask,
        NoiseConfig("none"),
        0.0,
        0.0,
        np.random.default_rng(1),
    )
    assert rows.dtype == STREAMS["bearings"].dtype()
    np.testing.assert_array_equal(rows["tick"], 4)
    np.testing.assert_array_equal(rows["time"], 0.2)
    np.testing.assert_array_equal(rows["target"], [1, 0, 1])
    np.testing.assert_allclose(rows["azimuth"], f.az[pairs])
    np.testing.assert_allclose(rows["elevation"], [0.0, 0.0, f.el[2, 1]])
    # Landmark rows read the landmark block of the frame.
    lm = angle_rows(
        STREAMS["landmark_bearings"],
        f,
        (np.array([0]), np.array([1])),
        np.zeros((3, 2), dtype=bool),
        NoiseConfig("none"),
        0.0,
        0.0,
        np.random.default_rng(1),
    )
    assert lm["landmark"][0] == 1 and lm["azimuth"][0] == pytest.approx(f.az[0, 4])


def test_angle_rows_draw_in_a_fixed_order():
    """Dropout, azimuth noise, elevation noise, outliers: reproduced draw for draw."""
    f = frame()
    pairs = (np.array([0, 0, 1, 2, 2]), np.array([1, 2, 0, 0, 1]))
    noise = NoiseConfig("gaussian", std_deg=1.0)
    el_mask = np.ones((3, 3), dtype=bool)
    rows = angle_rows(
        STREAMS["bearings"], f, pairs, el_mask, noise, 0.3, 0.5, np.random.default_rng(7)
    )
    rng = np.random.default_rng(7)
    keep = rng.random(5) >= 0.3
    i, j = pairs[0][keep], pairs[1][keep]
    az = f.az[i, j] + rng.normal(0.0, np.deg2rad(1.0), len(i))
    el = f.el[i, j] + rng.normal(0.0, np.deg2rad(1.0), len(i))
    out = rng.random(len(i)) < 0.5
    az[out] = rng.uniform(-np.pi, np.pi, int(out.sum()))
    np.testing.assert_array_equal(rows["observer"], i)
    np.testing.assert_allclose(rows["azimuth"], (az + np.pi) % (2 * np.pi) - np.pi, atol=1e-15)
    np.testing.assert_allclose(rows["elevation"], el, atol=1e-15)


def test_distance_rows_add_bias_and_noise_and_clip_at_zero():
    f = frame()
    pairs = (np.array([0, 1]), np.array([1, 2]))
    cfg = RangeSettings(noise_std=0.1, bias=0.05)
    rows = distance_rows(STREAMS["ranges"], f, pairs, cfg, np.random.default_rng(3))
    expected = f.dist[pairs] + 0.05 + 0.1 * np.random.default_rng(3).standard_normal(2)
    np.testing.assert_allclose(rows["range"], expected)
    assert rows["i"].tolist() == [0, 1] and rows["j"].tolist() == [1, 2]
    far = RangeSettings(noise_std=0.0, bias=-10.0)
    assert np.all(
        distance_rows(STREAMS["ranges"], f, pairs, far, np.random.default_rng(3))["range"] == 0
    )


def test_angle_sensors_measure_elevation_only_with_a_quadrotor():
    from types import SimpleNamespace

    from teamloc.sim.sensors.bearing import BearingSensor, BearingSettings
    from teamloc.sim.sensors.landmark_bearing import (
        LandmarkBearingSensor,
        LandmarkBearingSettings,
    )

    team = SimpleNamespace(n=3, air=np.array([2]), landmark_pos=np.zeros((2, 3)))
    b = BearingSensor(BearingSettings(), team, np.random.default_rng(0))
    expected = np.zeros((3, 3), bool)
    expected[2, :] = expected[:, 2] = True
    np.testing.assert_array_equal(b.measures_elevation, expected)
    lb = LandmarkBearingSensor(LandmarkBearingSettings(), team, np.random.default_rng(0))
    np.testing.assert_array_equal(lb.measures_elevation, [[False] * 2, [False] * 2, [True] * 2])
