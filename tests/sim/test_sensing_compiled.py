"""The compiled sensing tick against the Python one it replaced: the same draws and the same
bytes, and pair sensors written in pure Python still run through the suite."""

import numpy as np
import pytest

import teamloc.sim.sensing as sensing
from teamloc.geometry import wrap_angle
from teamloc.sim.config import NoiseConfig
from teamloc.sim.registry import SENSORS, STREAMS
from teamloc.sim.sensors.base import (
    AngleSensor,
    DistanceSensor,
    PairSensor,
    SenseFrame,
    angle_rows,
    compiled_reach_rule,
    distance_rows,
    reach_mask,
    row_maker,
)
from teamloc.sim.sensors.range import RangeSensor, RangeSettings
from teamloc.sim.world import World

MIXED = {
    "seed": 3,
    "duration": 2.0,
    "arena": {"kind": "pillars", "size": [4.0, 4.0], "landmarks": [[0, 1.5], [1.5, 0], [-1, -1]]},
    "robots": [
        {"kind": "epuck", "count": 6, "motion": "random_waypoints"},
        {"kind": "quadrotor", "count": 2, "motion": "random_waypoints"},
    ],
    "sensors": {
        "bearing": {
            "max_range": 3.0,
            "fov_deg": 200.0,
            "dropout": 0.2,
            "outlier_rate": 0.1,
            "noise": {"kind": "uniform", "half_width_deg": 2.0},
        },
        "range": {"dropout": 0.3, "bias": 0.05, "noise_std": 0.5, "line_of_sight": True},
        "landmark_bearing": {"max_range": 4.0, "fov_deg": 120.0, "dropout": 0.25},
        "landmark_range": {"enabled": True, "max_range": 3.0, "dropout": 0.1, "bias": -0.1},
    },
}


def python_angle_rows(stream, frame, pairs, measures_el, noise, dropout, outlier_rate, rng):
    """The numpy implementation the compiled one replaced, draw for draw."""
    i, j = pairs
    if dropout > 0:
        keep = rng.random(len(i)) >= dropout
        i, j = i[keep], j[keep]
    block = frame.targets("landmarks" if stream.target_kind == "landmark" else "robots")
    az, el = frame.az[:, block], frame.el[:, block]
    rows = python_new_rows(stream, frame, i, j)
    azimuth = az[i, j]
    measured = measures_el[i, j]
    elevation = np.where(measured, el[i, j], 0.0)
    if noise.kind != "none":
        azimuth = azimuth + noise.sample(rng, len(i))
        elevation = np.where(measured, elevation + noise.sample(rng, len(i)), 0.0)
    if outlier_rate > 0:
        out = rng.random(len(i)) < outlier_rate
        azimuth[out] = rng.uniform(-np.pi, np.pi, int(out.sum()))
    rows["azimuth"] = wrap_angle(azimuth)
    rows["elevation"] = np.clip(elevation, -np.pi / 2, np.pi / 2)
    return rows


def python_distance_rows(stream, frame, pairs, cfg, rng):
    """The numpy implementation the compiled one replaced, draw for draw."""
    i, j = pairs
    if cfg.dropout > 0:
        keep = rng.random(len(i)) >= cfg.dropout
        i, j = i[keep], j[keep]
    block = frame.targets("landmarks" if stream.target_kind == "landmark" else "robots")
    rows = python_new_rows(stream, frame, i, j)
    noise = cfg.noise_std * rng.standard_normal(len(i))
    rows["range"] = np.maximum(frame.dist[:, block][i, j] + cfg.bias + noise, 0.0)
    return rows


def python_new_rows(stream, frame, i, j):
    rows = np.empty(len(i), dtype=stream.dtype())
    rows["tick"], rows["time"] = frame.tick, frame.time
    rows[stream.ends[0]], rows[stream.ends[1]] = i, j
    return rows


def random_frame(rng, n=7, n_lm=3):
    m = n + n_lm
    az = rng.uniform(-np.pi, np.pi, size=(n, m))
    # Angles where wrapping and clipping decide the last bit.
    az.flat[:4] = [np.pi, -np.pi, np.nextafter(np.pi, 0), np.nextafter(-np.pi, -4)]
    return SenseFrame(
        tick=int(rng.integers(1000)),
        time=float(rng.uniform(0, 50)),
        period=0.05,
        data=None,
        n=n,
        eye=rng.normal(size=(n, 3)),
        rel=rng.normal(size=(n, m, 3)),
        dist=rng.uniform(0.0, 3.0, size=(n, m)),
        az=az,
        el=rng.uniform(-1.6, 1.6, size=(n, m)),
    )


NOISES = [
    NoiseConfig("gaussian", std_deg=5.0),
    NoiseConfig("uniform", half_width_deg=30.0),
    NoiseConfig("none"),
]


@pytest.mark.parametrize("noise", NOISES, ids=lambda c: c.kind)
@pytest.mark.parametrize(("dropout", "outliers"), [(0.0, 0.0), (0.3, 0.0), (0.2, 0.4)])
@pytest.mark.parametrize("stream", ["bearings", "landmark_bearings"])
def test_angle_rows_are_the_python_rows_byte_for_byte(noise, dropout, outliers, stream):
    rng = np.random.default_rng(11)
    for _ in range(20):
        f = random_frame(rng)
        width = f.n if stream == "bearings" else f.az.shape[1] - f.n
        pairs = np.nonzero(rng.random((f.n, width)) < 0.6)
        measures_el = rng.random((f.n, width)) < 0.5
        args = (STREAMS[stream], f, pairs, measures_el, noise, dropout, outliers)
        seed = int(rng.integers(1 << 30))
        got = angle_rows(*args, np.random.default_rng(seed))
        want = python_angle_rows(*args, np.random.default_rng(seed))
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


@pytest.mark.parametrize("stream", ["ranges", "landmark_ranges"])
def test_distance_rows_are_the_python_rows_byte_for_byte(stream):
    rng = np.random.default_rng(5)
    for dropout, bias, std in [(0.0, 0.0, 0.02), (0.4, -1.5, 0.3), (0.1, 2, 0)]:
        cfg = RangeSettings(noise_std=std, bias=bias, dropout=dropout)
        f = random_frame(rng)
        width = f.n if stream == "ranges" else f.az.shape[1] - f.n
        pairs = np.nonzero(rng.random((f.n, width)) < 0.7)
        got = distance_rows(STREAMS[stream], f, pairs, cfg, np.random.default_rng(9))
        want = python_distance_rows(STREAMS[stream], f, pairs, cfg, np.random.default_rng(9))
        assert got.tobytes() == want.tobytes()


def test_noise_sampler_draws_what_sample_draws():
    for noise in NOISES[:2]:
        a = noise.sample(np.random.default_rng(2), 9)
        b = noise.sampler(np.random.default_rng(2))(9)
        assert a.tobytes() == b.tobytes()
    assert NoiseConfig("none").sampler(np.random.default_rng(2)) is None


def python_twin(cls):
    """A pure-Python subclass of a shipped pair sensor: its own ``reach`` and
    ``measure_pairs`` (the numpy code), as a user-written sensor would have."""

    def reach(self, frame):
        cols = frame.targets(self.targets)
        max_range, fov, rule = cls.reach_rule(self)
        return reach_mask(frame.dist[:, cols], frame.az[:, cols], max_range, fov, rule)

    def measure_pairs(self, frame, pairs):
        c = self.cfg
        if issubclass(cls, AngleSensor):
            rate = getattr(c, "outlier_rate", 0.0)
            el = self.measures_elevation
            args = (self.stream, frame, pairs, el, c.noise, c.dropout, rate, self.rng)
            return python_angle_rows(*args)
        return python_distance_rows(self.stream, frame, pairs, c, self.rng)

    return type(f"Py{cls.__name__}", (cls,), {"reach": reach, "measure_pairs": measure_pairs})


def test_python_pair_sensors_give_the_compiled_sensors_bytes(monkeypatch):
    compiled = World(MIXED)
    twins = tuple(python_twin(c) if issubclass(c, PairSensor) else c for c in SENSORS)
    monkeypatch.setattr(sensing, "SENSORS", twins)
    python = World(MIXED)
    for sensor in python.sensors.sensors.values():
        if isinstance(sensor, PairSensor):
            assert compiled_reach_rule(sensor) is None
            assert row_maker(sensor).func is PairSensor.measure_listed
    a, b = compiled.run(), python.run()
    assert len(a.bearings) and len(a.landmark_ranges)
    for name, value in a.arrays().items():
        assert value.tobytes() == b.arrays()[name].tobytes(), name


def test_shipped_pair_sensors_take_the_compiled_steps():
    w = World(MIXED)
    for sensor in w.sensors.sensors.values():
        if isinstance(sensor, AngleSensor | DistanceSensor):
            assert compiled_reach_rule(sensor) == sensor.reach_rule()
            assert row_maker(sensor) == sensor.measure_listed


def test_a_sensor_with_a_reach_rule_only_uses_the_default_reach():
    class Near(RangeSensor):
        def reach_rule(self):
            return 0.5, np.inf, 2

    f = random_frame(np.random.default_rng(0), n=4, n_lm=0)
    team = type("T", (), {"n": 4, "air": np.array([], int), "landmark_pos": np.zeros((0, 3))})
    s = Near(RangeSettings(), team, np.random.default_rng(0))
    np.testing.assert_array_equal(s.reach(f), reach_mask(f.dist, f.az, 0.5, np.inf, 2))

    class Bare(PairSensor):
        targets = "robots"

    with pytest.raises(NotImplementedError, match="reach"):
        Bare(RangeSettings(), team, np.random.default_rng(0)).reach(f)


def test_geometry_arrays_are_reused_and_measure_keeps_no_mjdata():
    w = World(MIXED)
    w.step(5)
    first = w.sensors.geometry(w.data)
    w.step(5)
    again = w.sensors.geometry(w.data)
    assert all(a is b for a, b in zip(first, again, strict=True))
    w.sensors.measure(0, w.data)
    assert w.sensors._frame.data is None


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_lean_tick_records_the_bytes_of_a_full_one(backend):
    # Full fields of view and compiled sensors: the angles of the listed pairs only.
    sc = {**MIXED, "sensors": {**MIXED["sensors"], "line_of_sight_backend": backend}}
    for name in ("bearing", "landmark_bearing"):
        sc["sensors"][name] = {**sc["sensors"][name], "fov_deg": 360.0}
    lean, full = World(sc), World(sc)
    assert lean.sensors._lean
    full.sensors._lean = False
    a, b = lean.run().arrays(), full.run().arrays()
    assert all(a[k].tobytes() == b[k].tobytes() for k in a) and len(lean.run().bearings)


def test_a_tick_is_lean_only_where_no_sensor_reads_the_frame_angles():
    assert not World(MIXED).sensors._lean  # the bearing's 200 deg field of view reads az

    class Peeking(RangeSensor):
        def measure_pairs(self, frame, pairs):
            return super().measure_pairs(frame, pairs)

    team = World(MIXED).team
    assert sensing.reads_frame_angles(Peeking(RangeSettings(), team, np.random.default_rng(0)))
    quiet = {**MIXED, "sensors": {"bearing": {"max_range": 2.0}}}
    assert World(quiet).sensors._lean
