"""The Recording: its streams come from the registry, its contract is checked on construction
and load, storage round-trips exactly and format-1 files still load."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from teamloc.sim.recording import (
    BEARING_DTYPE,
    FORMAT_VERSION,
    GROUND_KINDS,
    KINDS,
    Recording,
    empty_stream,
    is_ground,
    stream_dtype,
)
from teamloc.sim.registry import STREAMS

DATA = Path(__file__).parent / "data"


def _truth(t: int, n: int) -> np.ndarray:
    truth = np.zeros((t, n, 7))
    truth[..., 3] = 1.0
    return truth


def _tiny(**changes) -> Recording:
    """3 ticks, an e-puck and a quadrotor, one landmark, two bearings."""
    bearings = np.zeros(2, dtype=BEARING_DTYPE)
    bearings["tick"] = [0, 2]
    bearings["target"] = 1
    bearings["azimuth"] = [0.1, -3.0]
    kwargs = {
        "times": np.arange(3) * 0.05,
        "kinds": np.array(["epuck", "quadrotor"]),
        "truth": _truth(3, 2),
        "landmarks": np.zeros((1, 3)),
        "bearings": bearings,
        "config": {"seed": 1, "nested": {"a": [1.5, 2]}},
        "meta": {"source": "test"},
    }
    kwargs.update(changes)
    return Recording(**kwargs)


def test_save_load_roundtrip(tmp_path):
    rec = _tiny()
    path = rec.save(tmp_path)
    assert path.name == "recording.npz"
    back = Recording.load(tmp_path)
    assert back.equals(rec)
    assert back.config == rec.config
    assert back.at_tick("bearings", 2)["azimuth"][0] == -3.0
    with np.load(path) as z:
        assert int(z["format_version"]) == FORMAT_VERSION == 2
        assert set(STREAMS) <= set(z.files)


def test_save_writes_what_np_savez_writes(tmp_path):
    # The file is np.savez's, entry for entry and byte for byte, without its copies: record
    # arrays, float sub-arrays, a 0-d string, an empty array and a non-contiguous one.
    from teamloc.sim.recording import _write_npz

    rec = _tiny()
    arrays = {
        **rec.arrays(),
        "config_json": np.array(json.dumps(rec.config)),
        "empty": np.zeros((0, 3)),
        "strided": np.arange(20.0).reshape(4, 5)[:, ::2],
        "fortran": np.asfortranarray(np.arange(6.0).reshape(2, 3)),
    }
    np.savez(tmp_path / "ref.npz", **arrays)
    _write_npz(tmp_path / "new.npz", arrays)
    with zipfile.ZipFile(tmp_path / "ref.npz") as a, zipfile.ZipFile(tmp_path / "new.npz") as b:
        assert a.namelist() == b.namelist() == [k + ".npy" for k in arrays]
        for name in a.namelist():
            assert a.read(name) == b.read(name), name


def test_every_registered_stream_is_an_attribute_and_absent_ones_are_empty():
    rec = _tiny()
    assert list(rec.streams) == list(STREAMS)
    for name, stream in STREAMS.items():
        assert getattr(rec, name).dtype == stream.dtype()
    assert len(rec.ranges) == 0 and len(rec.truth_samples) == 0
    summary = rec.summary()
    assert {k: summary[k] for k in STREAMS} == {k: (2 if k == "bearings" else 0) for k in STREAMS}
    assert summary["robots"] == {"epuck": 1, "quadrotor": 1}
    assert "bearings=2" in repr(rec)


def test_unknown_stream_is_a_type_error():
    with pytest.raises(TypeError, match="unknown stream 'bearing'"):
        _tiny(bearing=empty_stream("bearings"))


def test_equals_sees_every_array_config_and_meta():
    rec = _tiny()
    assert rec.equals(_tiny())
    other = _tiny()
    other.bearings["azimuth"][0] += 1e-12
    assert not rec.equals(other)
    assert not rec.equals(_tiny(meta={"source": "other"}))
    assert not rec.equals(_tiny(config={}))


def test_nbytes_counts_streams():
    small = _tiny()
    rows = np.zeros(1000, dtype=stream_dtype("ranges"))
    rows["j"] = 1
    big = _tiny(ranges=rows)
    assert big.nbytes - small.nbytes == rows.nbytes


def test_time_column_is_float64_in_both_precisions():
    for name, stream in STREAMS.items():
        single = stream_dtype(name, "float32")
        if stream.has_time:
            assert single["time"] == np.float64
        floats = [f for f in single.names if single[f].kind == "f" and f != "time"]
        assert all(single[f] == np.float32 for f in floats)


def test_is_ground():
    assert set(GROUND_KINDS) < set(KINDS)
    assert is_ground(np.array(["epuck", "quadrotor", "ground"])).tolist() == [True, False, True]


# --- the contract ---------------------------------------------------------------------------
def test_bad_truth_shape_named():
    with pytest.raises(ValueError, match="truth: shape"):
        _tiny(truth=_truth(3, 1))


def test_mixed_precision_rejected():
    with pytest.raises(ValueError, match="float32 layout"):
        _tiny(truth=_truth(3, 2).astype(np.float32))


def test_times_strictly_increasing_and_finite():
    with pytest.raises(ValueError, match="times: must be strictly increasing"):
        _tiny(times=np.array([0.0, 0.1, 0.1]))
    with pytest.raises(ValueError, match="times: must be finite"):
        _tiny(times=np.array([0.0, 0.1, np.nan]))


def test_unknown_kind_named():
    with pytest.raises(ValueError, match="kinds: unknown kind 'tank'"):
        _tiny(kinds=np.array(["epuck", "tank"]))


def test_unsorted_stream_rejected():
    """An unsorted stream would make at_tick silently return too few rows."""
    rec = _tiny()
    rows = rec.bearings[::-1].copy()
    with pytest.raises(ValueError, match=r"bearings.tick: rows must be sorted by tick, row 1"):
        _tiny(bearings=rows)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("tick", 3, r"bearings.tick: 3 is outside \[0, 3\) \(tick indices\)"),
        ("tick", -1, r"bearings.tick: -1 is outside \[0, 3\)"),
        ("observer", 2, r"bearings.observer: 2 is outside \[0, 2\) \(robot indices\)"),
        ("target", -1, r"bearings.target: -1 is outside \[0, 2\)"),
    ],
)
def test_index_ranges_checked(field, value, message):
    rows = _tiny().bearings.copy()
    rows[field][0 if value < 0 else -1] = value
    with pytest.raises(ValueError, match=message):
        _tiny(bearings=rows)


def test_landmark_index_range_checked():
    rows = np.zeros(1, dtype=stream_dtype("landmark_ranges"))
    rows["landmark"] = 1
    with pytest.raises(ValueError, match=r"landmark_ranges.landmark: 1 is outside \[0, 1\)"):
        _tiny(landmark_ranges=rows)
    rows["landmark"] = 0
    assert len(_tiny(landmark_ranges=rows).landmark_ranges) == 1


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_measurement_values_must_be_finite(bad):
    rows = _tiny().bearings.copy()
    rows["azimuth"][1] = bad
    with pytest.raises(ValueError, match="bearings.azimuth: row 1 is .*must be finite"):
        _tiny(bearings=rows)
    rows = _tiny().bearings.copy()
    rows["time"][0] = bad
    with pytest.raises(ValueError, match="bearings.time: row 0"):
        _tiny(bearings=rows)


def test_truth_nan_only_where_declared_missing():
    truth = _truth(3, 2)
    truth[2, 1] = np.nan
    with pytest.raises(ValueError, match="robot quadrotor1 has 1 ticks without truth"):
        _tiny(truth=truth)
    rec = _tiny(truth=truth, meta={"truth_missing_ticks": {"quadrotor1": 1}})
    assert np.isnan(rec.truth[2, 1]).all()
    with pytest.raises(ValueError, match="declares 2"):
        _tiny(truth=truth, meta={"truth_missing_ticks": {"quadrotor1": 2}})


def test_truth_pose_is_finite_or_all_nan():
    truth = _truth(3, 2)
    truth[1, 0, 2] = np.nan
    with pytest.raises(ValueError, match=r"truth\[1, 0\]: a pose is finite or all NaN"):
        _tiny(truth=truth, meta={"truth_missing_ticks": {"epuck0": 1}})
    truth = _truth(3, 2)
    truth[1, 0] = np.inf
    with pytest.raises(ValueError, match=r"truth\[1, 0\]"):
        _tiny(truth=truth)


def test_contract_checked_on_load(tmp_path):
    path = _tiny().save(tmp_path)
    with np.load(path) as z:
        arrays = dict(z)
    arrays["bearings"]["observer"][0] = 5
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=r"bearings.observer: 5 is outside \[0, 2\)"):
        Recording.load(path)


def test_unknown_format_rejected(tmp_path):
    path = _tiny().save(tmp_path)
    with np.load(path) as z:
        arrays = dict(z)
    arrays["format_version"] = np.array(7)
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="recording format 7"):
        Recording.load(path)


def _flip(b: bytes) -> bytes:
    return b[: len(b) // 2] + bytes(8) + b[len(b) // 2 + 8 :]


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda b: b[: len(b) // 2], "not a readable teamloc recording"),
        (lambda b: b[:-10], "not a readable teamloc recording"),
        (lambda b: b"", "not a readable teamloc recording"),
        (_flip, "not a readable teamloc recording"),
        (lambda b: bytes(range(256)) * 20, "not a .npz archive"),
    ],
    ids=["half", "tail", "empty", "bit-flip", "random"],
)
def test_a_damaged_file_is_a_value_error_naming_it(tmp_path, damage, message):
    path = _tiny().save(tmp_path)
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(ValueError, match=message) as exc:
        Recording.load(path)
    assert str(path) in str(exc.value)


def test_foreign_npz_and_npy_files_are_named(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(ValueError, match="no format_version entry"):
        Recording.load(tmp_path / "other.npz")
    np.save(tmp_path / "one.npy", np.zeros(2))
    with pytest.raises(ValueError, match="a single array"):
        Recording.load(tmp_path / "one.npy")
    path = _tiny().save(tmp_path / "r")
    with np.load(path) as z:
        arrays = dict(z)
    arrays["config_json"] = np.array("[1, 2]")
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="JSON objects"):
        Recording.load(path)
    del arrays["config_json"]
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="not a readable teamloc recording"):
        Recording.load(path)


# --- format 1 ---------------------------------------------------------------------------------
def test_format1_simulated_recording_loads_as_the_same_run():
    """tests/sim/data/format1_sim.npz was written by the simulator before the reshaping (format
    1, no time columns, no landmark range sensor). Loaded, it equals a fresh run of its own
    scenario byte for byte: the time column filled from the tick times, every other array and
    the config and meta as they were."""
    from teamloc.sim.world import World

    old = Recording.load(DATA / "format1_sim.npz")
    with np.load(DATA / "format1_sim.npz") as z:
        assert int(z["format_version"]) == 1 and "time" not in z["bearings"].dtype.names
    fresh = World(old.config).run()
    assert len(old.bearings) > 50 and len(old.landmark_bearings) > 10 and len(old.quad_odometry)
    np.testing.assert_array_equal(old.bearings["time"], old.times[old.bearings["tick"]])
    assert fresh.equals(old)


def test_format1_mrclam_recording_takes_times_from_meta():
    """tests/sim/data/format1_mrclam.npz: the synthetic dataset of test_datasets.py loaded
    (tick 0.25 s) and saved before the reshaping, with its exact instants in
    ``meta["measurement_times"]``."""
    with np.load(DATA / "format1_mrclam.npz") as z:
        import json

        kept = json.loads(str(z["meta_json"]))["measurement_times"]
    old = Recording.load(DATA / "format1_mrclam.npz")
    assert "measurement_times" not in old.meta
    np.testing.assert_array_equal(old.bearings["time"], kept["robot"])
    np.testing.assert_array_equal(old.ranges["time"], kept["robot"])
    np.testing.assert_array_equal(old.landmark_ranges["time"], kept["landmark"])
    assert not np.array_equal(old.bearings["time"], old.times[old.bearings["tick"]])
    assert np.all(old.kinds == "epuck")  # as stored; fresh loads say "ground"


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
    assert rec.bearings.dtype["azimuth"] == np.float32 and rec.bearings.dtype["time"] == np.float64
    assert rec.odometry.dtype["left_ticks"] == np.int32 and rec.times.dtype == np.float64
    rec.save(tmp_path)
    assert Recording.load(tmp_path).equals(rec)
    full = World({**sc, "recording": {"precision": "float64"}}).run()
    assert rec.nbytes < 0.75 * full.nbytes
    np.testing.assert_allclose(rec.bearings["azimuth"], full.bearings["azimuth"], atol=1e-6)
    np.testing.assert_array_equal(rec.bearings["time"], full.bearings["time"])


def test_a_failed_save_leaves_nothing(tmp_path, monkeypatch):
    # A full disk during the write left a partial file behind.
    from teamloc.sim import recording as recording_module
    from teamloc.sim.world import simulate

    rec = simulate({"duration": 0.1, "robots": [{"kind": "epuck", "count": 2}]})

    def full_disk(file, arrays):
        Path(file).write_bytes(b"PK\x03\x04partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recording_module, "_write_npz", full_disk)
    with pytest.raises(OSError, match="No space"):
        rec.save(tmp_path / "recording.npz")
    assert list(tmp_path.iterdir()) == []


def test_save_paths(tmp_path):
    # Missing folders are created; an existing directory gets recording.npz whatever its
    # name (as load reads it); a file of the temporary name's old pattern is left alone.
    rec = _tiny()
    deep = rec.save(tmp_path / "a" / "b" / "run.npz")
    assert deep == tmp_path / "a" / "b" / "run.npz" and Recording.load(deep).equals(rec)
    (tmp_path / "x.npz").mkdir()
    inside = rec.save(tmp_path / "x.npz")
    assert inside == tmp_path / "x.npz" / "recording.npz"
    assert Recording.load(tmp_path / "x.npz").equals(rec)
    mine = tmp_path / "x.npz" / "recording.tmp.npz"
    mine.write_bytes(b"a user's file")
    rec.save(tmp_path / "x.npz")
    assert mine.read_bytes() == b"a user's file"
    assert sorted(p.name for p in (tmp_path / "x.npz").iterdir()) == [
        "recording.npz",
        "recording.tmp.npz",
    ]


def test_at_tick_gives_each_ticks_rows():
    rec = _tiny()
    ticks = rec.bearings["tick"]
    for t in range(-1, rec.n_ticks + 2):  # ticks without rows too, and outside the run
        np.testing.assert_array_equal(rec.at_tick("bearings", t), rec.bearings[ticks == t])
