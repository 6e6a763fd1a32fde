import numpy as np
import pytest

from teamloc.sim.recording import BEARING_DTYPE, Recording, empty_stream


def _tiny() -> Recording:
    t = 3
    truth = np.zeros((t, 2, 7))
    truth[..., 3] = 1.0
    bearings = np.zeros(2, dtype=BEARING_DTYPE)
    bearings["tick"] = [0, 2]
    bearings["azimuth"] = [0.1, -3.0]
    return Recording(
        times=np.arange(t) * 0.05,
        kinds=np.array(["epuck", "quadrotor"]),
        truth=truth,
        landmarks=np.zeros((1, 3)),
        bearings=bearings,
        ranges=empty_stream("ranges"),
        landmark_bearings=empty_stream("landmark_bearings"),
        odometry=empty_stream("odometry"),
        config={"seed": 1, "nested": {"a": [1.5, 2]}},
        meta={"source": "test"},
    )


def test_save_load_roundtrip(tmp_path):
    rec = _tiny()
    rec.save(tmp_path)
    back = Recording.load(tmp_path)
    assert back.equals(rec)
    assert back.config == rec.config
    assert back.at_tick("bearings", 2)["azimuth"][0] == -3.0


def test_bad_shape_named():
    rec = _tiny()
    with pytest.raises(ValueError, match="truth"):
        Recording(
            times=rec.times,
            kinds=rec.kinds,
            truth=rec.truth[:, :1],
            landmarks=rec.landmarks,
            bearings=rec.bearings,
            ranges=rec.ranges,
            landmark_bearings=rec.landmark_bearings,
            odometry=rec.odometry,
            config={},
        )


def test_float32_precision_roundtrip(tmp_path):
    from teamloc.sim.world import World

    sc = {
        "seed": 2,
        "duration": 1.0,
        "arena": {"kind": "open", "landmarks": [[0, 1.5]]},
        "robots": [{"kind": "epuck", "count": 3, "motion": "random_waypoints"}],
        "recording": {"precision": "float32"},
    }
    rec = World(sc).run()
    assert rec.precision == "float32" and rec.truth.dtype == np.float32
    assert rec.bearings.dtype["azimuth"] == np.float32
    assert rec.odometry.dtype["left_ticks"] == np.int32 and rec.times.dtype == np.float64
    rec.save(tmp_path)
    assert Recording.load(tmp_path).equals(rec)
    full = World({**sc, "recording": {"precision": "float64"}}).run()
    assert rec.nbytes < 0.7 * full.nbytes
    np.testing.assert_allclose(rec.bearings["azimuth"], full.bearings["azimuth"], atol=1e-6)


def test_mixed_precision_rejected():
    rec = _tiny()
    with pytest.raises(ValueError, match="float32 layout"):
        Recording(
            times=rec.times,
            kinds=rec.kinds,
            truth=rec.truth.astype(np.float32),
            landmarks=rec.landmarks,
            bearings=rec.bearings,
            ranges=rec.ranges,
            landmark_bearings=rec.landmark_bearings,
            odometry=rec.odometry,
            config={},
        )
