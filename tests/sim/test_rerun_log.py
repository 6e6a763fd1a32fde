"""The rerun log: graph edges between the true sensor origins, rays along the measured
directions, the bearing-error series against an independent computation, and every stream's
declared views in the written file."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from teamloc.sim.analysis import frames, true_bearings
from teamloc.sim.recording import KINDS
from teamloc.sim.registry import STREAMS
from teamloc.sim.rerun_log import (
    BODY_CENTER,
    BODY_HALF,
    KIND_COLORS,
    _measured_rays,
    _segments,
    log_recording,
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
    assert set(KIND_COLORS) == set(BODY_HALF) == set(BODY_CENTER) == set(KINDS)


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
