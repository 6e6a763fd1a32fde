"""The rerun log: graph edges between the true sensor origins, rays along the measured
directions, the bearing-error series against an independent computation, and every stream's
declared views in the written file."""

import math
import re
import subprocess
import sys
import uuid
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from teamloc.sim.analysis import frames, true_bearings
from teamloc.sim.recording import KINDS
from teamloc.sim.registry import STREAMS
from teamloc.sim.rerun_log import (
    CYLINDER_BODY,
    HEADING_LENGTH,
    KIND_COLORS,
    RERUN_FOV_Y,
    _measured_rays,
    _segments,
    log_recording,
    series_unit,
)
from teamloc.sim.world import simulate

SCENARIO = {
    "name": "rerun-geometry",
    "seed": 5,
    "duration": 1.5,
    "arena": {"kind": "open", "landmarks": [[0.0, 1.5], [1.5, 0.0]]},
    "robots": [
        {"kind": "epuck", "count": 3, "motion": "random_waypoints"},
        {"kind": "quadrotor", "count": 1, "altitude": 0.8},
    ],
    "sensors": {"bearing": {"noise": {"kind": "gaussian", "std_deg": 3.0}}},
}


@pytest.fixture(scope="module")
def rec():
    return simulate(SCENARIO)


def _flat(rec):
    rot, eyes = frames(rec)
    points = np.concatenate([eyes.reshape(-1, 3), rec.landmarks])
    return rot.reshape(-1, 9), eyes, points


def test_segments_are_the_true_sensor_origins(rec):
    _, eyes, points = _flat(rec)
    b = rec.bearings
    src = b["tick"].astype(np.int64) * rec.n_robots + b["observer"]
    dst = b["tick"].astype(np.int64) * rec.n_robots + b["target"]
    seg = _segments(points, src, dst)
    assert seg.dtype == np.float32 and seg.shape == (len(b), 2, 3)
    np.testing.assert_allclose(seg[:, 0], eyes[b["tick"], b["observer"]], atol=1e-6)
    np.testing.assert_allclose(seg[:, 1], eyes[b["tick"], b["target"]], atol=1e-6)


def test_bearing_rays_follow_the_measured_direction_with_the_true_length(rec):
    rot, eyes, points = _flat(rec)
    b = rec.bearings
    assert np.any(rec.kinds == "quadrotor") and np.any(b["elevation"] != 0)
    src = b["tick"].astype(np.int64) * rec.n_robots + b["observer"]
    dst = b["tick"].astype(np.int64) * rec.n_robots + b["target"]
    vec, az_true = _measured_rays(rot, points, src, dst, b["azimuth"], b["elevation"])
    # Independent: analysis.true_bearings (einsum over the rotation matrices).
    np.testing.assert_allclose(az_true, true_bearings(rec)[0], atol=1e-12)
    body = np.einsum("kji,kj->ki", rot[src].reshape(-1, 3, 3), vec.astype(float))
    np.testing.assert_allclose(np.arctan2(body[:, 1], body[:, 0]), b["azimuth"], atol=1e-5)
    el = np.arctan2(body[:, 2], np.hypot(body[:, 0], body[:, 1]))
    np.testing.assert_allclose(el, b["elevation"], atol=1e-5)
    length = np.linalg.norm(eyes[b["tick"], b["target"]] - eyes[b["tick"], b["observer"]], axis=1)
    np.testing.assert_allclose(np.linalg.norm(vec, axis=1), length, rtol=1e-6)


def test_landmark_rays_end_near_the_landmark(rec):
    rot, eyes, points = _flat(rec)
    lb = rec.landmark_bearings
    src = lb["tick"].astype(np.int64) * rec.n_robots + lb["observer"]
    dst = len(points) - rec.n_landmarks + lb["landmark"].astype(np.int64)
    vec, _ = _measured_rays(rot, points, src, dst, lb["azimuth"], lb["elevation"])
    tip = eyes[lb["tick"], lb["observer"]] + vec
    miss = np.linalg.norm(tip - rec.landmarks[lb["landmark"]], axis=1)
    dist = np.linalg.norm(rec.landmarks[lb["landmark"]] - eyes[lb["tick"], lb["observer"]], axis=1)
    # A ray of length d off by the angle noise e misses its landmark by 2 d sin(e / 2) <= d e;
    # 0.5 deg default noise, 6 sigma.
    assert len(lb) > 0 and np.all(miss <= dist * np.deg2rad(6 * 0.5 * np.sqrt(2)) + 1e-6)


RERUN = Path(sys.executable).with_name("rerun")


def entities(path):
    """Entity paths in an .rrd file, from ``rerun rrd print``."""
    out = subprocess.run(
        [str(RERUN), "rrd", "print", str(path)], capture_output=True, text=True, check=True
    ).stdout
    return set(re.findall(r"(/(?:world|errors)[^\s,\]]*)", out))


@pytest.mark.skipif(not RERUN.exists(), reason="no rerun executable beside the interpreter")
def test_every_declared_view_is_drawn(tmp_path):
    sc = dict(SCENARIO, sensors={**SCENARIO["sensors"], "landmark_range": {"enabled": True}})
    rec = simulate(sc)
    path = log_recording(rec, tmp_path / "run.rrd", rays_every=2)
    got = entities(path)
    for stream in STREAMS.values():
        for view in stream.views if len(getattr(rec, stream.name)) else ():
            names = [getattr(view, k) for k in ("entity", "paths", "points") if hasattr(view, k)]
            assert {"/" + n for n in names} <= got, stream.name
    assert "/world/sensing/landmark_range_graph" in got and "/errors/bearing_abs_error_deg" in got
    assert {f"/world/robots/{n}" for n in rec.names} <= got
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True)
    assert verify.returncode == 0
    plain = log_recording(simulate(SCENARIO), tmp_path / "plain.rrd")
    assert "/world/sensing/landmark_range_graph" not in entities(plain)


def test_ground_robots_of_real_data_have_a_body():
    assert set(KIND_COLORS) == set(HEADING_LENGTH) == set(CYLINDER_BODY) | {"quadrotor"}
    assert set(KIND_COLORS) == set(KINDS)


def test_rays_every_must_be_positive(rec, tmp_path):
    with pytest.raises(ValueError, match="rays_every: must be >= 1"):
        log_recording(rec, tmp_path / "x.rrd", rays_every=0)


def test_the_file_appears_only_when_complete(rec, tmp_path):
    # While the stream is written, the final name does not exist (a kill then leaves no
    # truncated run.rrd); a failure leaves neither the file nor its partial.
    final = tmp_path / "run.rrd"
    seen = []

    def during(stream, times):
        seen.append((final.exists(), sorted(p.name for p in tmp_path.iterdir())))

    log_recording(rec, final, extra_logging=during)
    assert seen == [(False, [".run.rrd.partial"])]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(final)], capture_output=True)
    assert verify.returncode == 0

    def fail(stream, times):
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        log_recording(rec, tmp_path / "full.rrd", extra_logging=fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]


# --- the file as the viewer reads it ---------------------------------------------------------
def chunks(path, blueprint=False):
    """(entity path, is static, pyarrow record batch) of every chunk of the file's recording
    (or blueprint) store."""
    reader = rr.chunk.RrdReader(path)
    store = reader.blueprints()[0] if blueprint else reader.recordings()[0]
    return [(c.entity_path, c.is_static, c.to_record_batch()) for c in reader.stream(store=store)]


def components(path):
    """Entity path -> set of component column names (``Archetype:field``)."""
    out = {}
    for entity, _, batch in chunks(path):
        out.setdefault(entity, set()).update(n for n in batch.schema.names if ":" in n)
    return out


def time_series_views(path):
    """Title -> list of content queries of every time-series view of the file's blueprint."""
    views, queries = {}, {}
    for entity, _, batch in chunks(path, blueprint=True):
        cols = batch.schema.names
        if "ViewBlueprint:class_identifier" in cols:
            kind = batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
            views[entity] = (kind, batch.column("ViewBlueprint:display_name").to_pylist()[0][0])
        if "ViewContents:query" in cols:
            queries[entity.removesuffix("/ViewContents")] = batch.column(
                "ViewContents:query"
            ).to_pylist()[0]
    return {name: queries[v] for v, (kind, name) in views.items() if kind == "TimeSeries"}


def blueprint_field(path, view_name, field):
    """A component of a view's property (e.g. ``EyeControls3D:position``), or its contents."""
    ids = {}
    for entity, _, batch in chunks(path, blueprint=True):
        if "ViewBlueprint:display_name" in batch.schema.names:
            ids[batch.column("ViewBlueprint:display_name").to_pylist()[0][0]] = entity
    for entity, _, batch in chunks(path, blueprint=True):
        if entity.startswith(ids[view_name] + "/") and field in batch.schema.names:
            return batch.column(field).to_pylist()[0]
    raise KeyError(field)


def content(path):
    """(entity path, is static) -> the sorted rows of every chunk of the file's recording:
    each row's index and component values (every column but the row ids), whatever the
    file's chunking. The recording's properties (its start time) are left out."""
    out = {}
    for entity, static, batch in chunks(path):
        if entity == "/__properties":
            continue
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        values = [batch.column(n).to_pylist() for n in names]
        rows = [tuple(zip(names, map(repr, row), strict=True)) for row in zip(*values, strict=True)]
        out.setdefault((entity, static), []).extend(rows)
    return {key: sorted(rows) for key, rows in out.items()}


def test_a_log_in_windows_holds_what_one_send_holds(tmp_path):
    # Every view (landmark ranges on too), rays at every 3rd tick: windows of 4 ticks leave
    # some windows with no ray at all, and the last window is short.
    sc = dict(SCENARIO, sensors={**SCENARIO["sensors"], "landmark_range": {"enabled": True}})
    rec = simulate(sc)
    assert rec.n_ticks % 4 and all(len(getattr(rec, s.name)) for s in STREAMS.values() if s.views)
    kw = {"rays_every": 3, "recording_id": "same"}
    once = log_recording(rec, tmp_path / "once.rrd", chunk_ticks=rec.n_ticks, **kw)
    windows = log_recording(rec, tmp_path / "windows.rrd", chunk_ticks=4, **kw)
    a, b = content(once), content(windows)
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key], key
    # The windows are real: each per-tick view came in one chunk per window, every tick with
    # its batch (empty where the tick has no rows).
    per_tick = [v.entity for s in STREAMS.values() for v in s.views if hasattr(v, "entity")]
    sends = Counter(e for e, static, _ in chunks(windows) if not static)
    poses = [f"/world/robots/{name}" for name in rec.names]
    for entity in per_tick + ["/world/odometry"] + poses:
        entity = "/" + entity.lstrip("/")
        assert sends[entity] == math.ceil(rec.n_ticks / 4), entity
        assert len(a[(entity, False)]) == rec.n_ticks, entity
    assert Counter(e for e, static, _ in chunks(once) if not static)["/world/odometry"] == 1
    with pytest.raises(ValueError, match="chunk_ticks: must be >= 1"):
        log_recording(rec, tmp_path / "x.rrd", chunk_ticks=0)


# 2.1 s: tick 41 (2.05 s) is one whose float seconds rerun would truncate to 1 ns early.
LOGGED = dict(SCENARIO, duration=2.1, arena={**SCENARIO["arena"], "size": [4.0, 3.0]})


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    rec = simulate(LOGGED)
    return rec, log_recording(rec, tmp_path_factory.mktemp("rrd") / "run.rrd")


def test_sim_time_stamps_are_exact_nanoseconds(logged):
    rec, path = logged
    expected = np.round(rec.times * 1e9).astype(np.int64)
    assert np.any((rec.times * 1e9).astype("m8[ns]").astype(np.int64) != expected)  # the trap
    # Each tick's stamp is an exact multiple of the sensing period in nanoseconds.
    period_ns = round(1e9 / float(rec.config.get("sensing_rate", 20.0)))
    np.testing.assert_array_equal(expected, np.arange(rec.n_ticks) * period_ns)
    checked = 0
    for _, static, batch in chunks(path):
        if static or "sim_time" not in batch.schema.names:
            continue
        tick = np.asarray(batch.column("tick").to_numpy(), dtype=np.int64)
        ns = batch.column("sim_time").cast("int64").to_numpy()
        np.testing.assert_array_equal(ns, expected[tick])
        checked += len(tick)
    assert checked > 10 * rec.n_ticks


def test_each_file_is_a_fresh_recording_named_after_the_scenario(logged, tmp_path):
    rec, first = logged
    second = log_recording(rec, tmp_path / "again.rrd")
    ids = [rr.chunk.RrdReader(p).recordings()[0] for p in (first, second)]
    assert [i.application_id for i in ids] == ["rerun-geometry"] * 2
    assert ids[0].recording_id != ids[1].recording_id
    assert all(uuid.UUID(i.recording_id).version == 4 for i in ids)
    fixed = log_recording(rec, tmp_path / "fixed.rrd", recording_id="my-run")
    assert rr.chunk.RrdReader(fixed).recordings()[0].recording_id == "my-run"


def test_one_unit_per_plot_with_named_series(logged):
    rec, path = logged
    comps = components(path)
    series = {e for e, c in comps.items() if "Scalars:scalars" in c}
    # The units, by what each series is (not by the logger's own rule).
    unit = {"/errors/bearing_abs_error_deg": "deg"}
    unit.update({f"/errors/odometry_drift_m/{n}": "m" for n in rec.names[rec.kinds == "epuck"]})
    assert series == set(unit)
    assert all(series_unit(e) == u for e, u in unit.items())
    views = time_series_views(path)
    assert set(views) == {"position error [m]", "angle error [deg]"}
    placed = []
    for title, queries in views.items():
        shown = [q.removeprefix("+ ") for q in queries]
        assert {unit[e] for e in shown} == {title[title.index("[") + 1 : -1]}, title
        placed += shown
    assert sorted(placed) == sorted(series)  # each series in exactly one plot
    # Legend names: the robot and the quantity.
    for entity in series:
        names = [
            b.column("SeriesLines:names").to_pylist()[0]
            for e, static, b in chunks(path)
            if e == entity and static and "SeriesLines:names" in b.schema.names
        ]
        assert len(names) == 1, entity
        robot = entity.rsplit("/", 1)[1]
        if robot in rec.names:
            assert names[0] == [f"{robot} odometry drift"]
        else:
            assert names[0] == ["bearings: mean |azimuth error|"]


def test_the_top_view_camera_frames_the_arena(logged):
    _, path = logged
    eye = np.array(blueprint_field(path, "top view", "EyeControls3D:position")[0])
    target = np.array(blueprint_field(path, "top view", "EyeControls3D:look_target")[0])
    up = np.array(blueprint_field(path, "top view", "EyeControls3D:eye_up")[0])
    np.testing.assert_allclose(eye[:2], target[:2], atol=1e-6)  # straight down
    np.testing.assert_allclose(up, [0, 1, 0])
    # A 4 m x 3 m floor in a panel 1.6 times as wide as tall: its 3 m depth (the 4 m width
    # needs 4 / 1.6 = 2.5 m) fills the 55 degree vertical field of view, 5 % margin.
    seen = 2 * (eye[2] - target[2]) * np.tan(RERUN_FOV_Y / 2)
    assert seen == pytest.approx(3.0 * 1.05, rel=1e-3)
    contents = blueprint_field(path, "top view", "ViewContents:query")
    for hidden in ("boundary", "walls", "pillars"):
        assert f"- /world/arena/{hidden}" in contents
    assert "- /world/sensing/bearing_rays" in contents


def test_robot_shapes_are_cylinders_capsules_and_ellipsoids(logged):
    rec, path = logged
    comps = components(path)
    robots = {e: c for e, c in comps.items() if e.startswith("/world/robots/")}
    assert not any(c.startswith("Boxes3D") for cs in robots.values() for c in cs)
    for name, kind in zip(rec.names, rec.kinds, strict=True):
        base = f"/world/robots/{name}"
        assert "Arrows3D:vectors" in comps[f"{base}/heading"]
        assert "Points3D:positions" in comps[f"{base}/marker"]
        if kind == "quadrotor":
            assert "Ellipsoids3D:half_sizes" in comps[f"{base}/body"]
            assert "Capsules3D:lengths" in comps[f"{base}/arms"]
            assert "Cylinders3D:radii" in comps[f"{base}/rotors"]
        else:
            assert "Cylinders3D:radii" in comps[f"{base}/body"]
