"""Tests of the MRCLAM loader (teamloc.sim.datasets).

Most checks run on a small synthetic dataset written to tmp_path (exact, fast); a module
fixture reads the real dataset-6 archive once when it is present.
"""

from __future__ import annotations

import io
import math
import os
import tarfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import (
    dead_reckoning,
    find_dataset,
    has_dataset,
    integrate_odometry,
    interpolate_pose,
    load_mrclam,
    measurement_times,
    mrclam_recording,
    read_mrclam,
    truth_at,
)
from teamloc.sim.recording import Recording

# The real archive, found through TEAMLOC_DATA (the Makefile points it at ../shared/data).
ARCHIVE = find_dataset("MRCLAM_Dataset6") if has_dataset("MRCLAM_Dataset6") else Path("-")
HEADER = (
    "# synthetic MRCLAM-format test data\n# written by tests/sim/test_datasets.py\n# {}\n# {}\n"
)

# --- a synthetic mini dataset ------------------------------------------------------------
T0 = 1_300_000_000.0  # Unix time of the first stamp
ROBOT_CODES = {1: 11, 2: 12, 3: 13}
LANDMARK_CODES = {4: 21, 5: 22, 6: 23, 7: 24}
UNKNOWN_SUBJECT = (8, 30)  # in Barcodes.dat but neither a robot nor a landmark
LANDMARK_XY = {4: (1.0, 2.0), 5: (-1.5, 0.5), 6: (3.0, -2.0), 7: (0.0, -3.0)}
# Start pose, v [m/s], omega [rad/s] per robot. Robot 1 starts near +pi and turns left, so
# its heading crosses +-pi; robot 3 drives straight.
MOTION = {
    1: ((0.5, -0.5, 3.0), 0.1, 0.5),
    2: ((-1.0, 1.0, -1.0), 0.08, -0.3),
    3: ((2.0, 0.0, 0.3), 0.12, 0.0),
}
ODO_START, ODO_DT, ODO_N = 0.5, 0.015, 600  # about 67 Hz from 0.5 s to 9.5 s
GT_DT, GT_N = 0.01, 1001  # Vicon-like stamps on 0.01 s, 0 .. 10 s
# Per frame: the barcodes robot k sees. 99 is not in Barcodes.dat; a robot's own code is a
# self-observation; 30 is the unknown subject. All three count as spurious.
FRAMES = {
    1: [[12, 21], [13], [22, 99], [11], [12, 13, 23]],
    2: [[11, 24], [30], [21, 22, 23]],
    3: [[11, 12, 21], [99, 99], [24]],
}
FRAME_DT = 0.23


def _arc_pose(robot: int, t: np.ndarray) -> np.ndarray:
    """Closed-form pose of a synthetic robot: at rest, a constant (v, w) arc, at rest."""
    (x0, y0, th0), v, w = MOTION[robot]
    tau = np.clip(t - ODO_START, 0.0, (ODO_N - 1) * ODO_DT)
    th = th0 + w * tau
    if w == 0.0:
        return np.stack([x0 + v * tau * np.cos(th0), y0 + v * tau * np.sin(th0), th], axis=1)
    x = x0 + v / w * (np.sin(th) - np.sin(th0))
    y = y0 - v / w * (np.cos(th) - np.cos(th0))
    return np.stack([x, y, wrap_angle(th)], axis=1)


def _write(path: Path, header: tuple[str, str], rows: list[str]) -> None:
    path.write_text(HEADER.format(*header) + "".join(r + "\n" for r in rows))


def write_synthetic(folder: Path) -> Path:
    """Write an MRCLAM-format dataset of 3 robots and 4 landmarks into ``folder``."""
    folder.mkdir(parents=True)
    codes = {**ROBOT_CODES, **LANDMARK_CODES, UNKNOWN_SUBJECT[0]: UNKNOWN_SUBJECT[1]}
    _write(
        folder / "Barcodes.dat",
        ("Barcode", "Subject # Barcode #"),
        [f"{s:3d} \t{b:4d} " for s, b in codes.items()],
    )
    _write(
        folder / "Landmark_Groundtruth.dat",
        ("Landmark", "Subject # x y sx sy"),
        [
            f"{s:3d} \t{x:.8f} \t{y:.8f} \t{1e-4 * s:.8f} \t{2e-4:.8f} "
            for s, (x, y) in LANDMARK_XY.items()
        ],
    )
    for k in MOTION:
        t_gt = np.arange(GT_N) * GT_DT
        pose = _arc_pose(k, t_gt)
        _write(
            folder / f"Robot{k}_Groundtruth.dat",
            ("Groundtruth", "Time x y theta"),
            [
                f"{T0 + t:.3f} \t{x:.10f} \t{y:.10f} \t{th:.12f} "
                for t, (x, y, th) in zip(t_gt, pose, strict=True)
            ],
        )
        _, v, w = MOTION[k]
        t_odo = ODO_START + np.arange(ODO_N) * ODO_DT
        _write(
            folder / f"Robot{k}_Odometry.dat",
            ("Odometry", "Time v w"),
            [f"{T0 + t:.3f} \t{v:.3f} \t{w:.3f} " for t in t_odo],
        )
        rows = []
        for f, frame in enumerate(FRAMES[k]):
            t = T0 + 1.0 + 0.05 * k + FRAME_DT * f
            rows += [
                f"{t:.3f} \t{c:4d} \t{1.0 + 0.1 * i:.3f} \t{0.05 * (i - 1):.3f} "
                for i, c in enumerate(frame)
            ]
        _write(
            folder / f"Robot{k}_Measurement.dat",
            ("Measurement", "Time Subject range bearing"),
            rows,
        )
    return folder


def make_archive(folder: Path, path: Path, mode: str) -> Path:
    with tarfile.open(path, mode) as tar:
        tar.add(folder, arcname=folder.name)
    return path


@pytest.fixture
def synthetic(tmp_path: Path) -> Path:
    return write_synthetic(tmp_path / "MRCLAM_Dataset99")


# --- an independent plain-Python parse -----------------------------------------------------
def independent_counts(texts: dict[str, str]) -> dict[int, Counter]:
    """Per observer (0-based): Counter of ("robot", j) / ("landmark", subject) / "spurious"."""

    def rows(name: str) -> list[list[str]]:
        return [
            line.split()
            for line in texts[name].splitlines()
            if line.strip() and not line.lstrip().startswith("#")
        ]

    subject_of = {int(b): int(s) for s, b in rows("Barcodes.dat")}
    landmarks = {int(r[0]) for r in rows("Landmark_Groundtruth.dat")}
    n = sum(1 for name in texts if name.endswith("_Odometry.dat"))
    out = {}
    for k in range(1, n + 1):
        counts: Counter = Counter()
        for r in rows(f"Robot{k}_Measurement.dat"):
            s = subject_of.get(int(float(r[1])))
            if s is not None and 1 <= s <= n and s != k:
                counts["robot", s - 1] += 1
            elif s in landmarks:
                counts["landmark", s] += 1
            else:
                counts["spurious"] += 1
        out[k - 1] = counts
    return out


def recording_counts(rec: Recording) -> dict[int, Counter]:
    out = {i: Counter() for i in range(rec.n_robots)}
    for i, j in zip(rec.ranges["i"], rec.ranges["j"], strict=True):
        out[int(i)]["robot", int(j)] += 1
    subjects = rec.meta["landmark_subjects"]
    for i, l in zip(rec.landmark_ranges["observer"], rec.landmark_ranges["landmark"], strict=True):
        out[int(i)]["landmark", subjects[l]] += 1
    for name, c in rec.meta["spurious"]["by_robot"].items():
        if c:
            out[int(name.removeprefix("Robot")) - 1]["spurious"] = c
    return out


def folder_texts(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in folder.glob("*.dat")}


# --- the real archive, read once -----------------------------------------------------------
@pytest.fixture(scope="module")
def real() -> tuple:
    if not ARCHIVE.is_file():
        pytest.skip(f"no MRCLAM archive at {ARCHIVE}")
    data = read_mrclam(ARCHIVE)
    texts = {}
    with tarfile.open(ARCHIVE, "r:xz") as tar:
        for m in tar.getmembers():
            if m.isfile() and m.name.endswith(".dat"):
                texts[Path(m.name).name] = tar.extractfile(m).read().decode()
    return data, mrclam_recording(data), texts


# --- counts and barcode mapping ------------------------------------------------------------
def test_counts_match_independent_parse_synthetic(synthetic: Path) -> None:
    rec = load_mrclam(synthetic, tick=0.1)
    assert recording_counts(rec) == independent_counts(folder_texts(synthetic))
    # Row alignment: bearings and ranges describe the same sightings.
    assert np.array_equal(rec.bearings["observer"], rec.ranges["i"])
    assert np.array_equal(rec.bearings["target"], rec.ranges["j"])
    assert np.array_equal(rec.landmark_bearings["landmark"], rec.landmark_ranges["landmark"])
    assert np.all(rec.bearings["elevation"] == 0.0)


def test_spurious_barcodes_dropped_and_counted(synthetic: Path) -> None:
    rec = load_mrclam(synthetic)
    spurious = rec.meta["spurious"]
    # Robot1 sees 99 and itself (11); Robot2 the unknown subject 30; Robot3 99 twice.
    assert spurious["by_robot"] == {"Robot1": 2, "Robot2": 1, "Robot3": 2}
    assert spurious["by_barcode"] == {"11": 1, "30": 1, "99": 3}
    assert spurious["total"] == 5
    assert not np.any(rec.bearings["observer"] == rec.bearings["target"])


def test_counts_match_independent_parse_real(real: tuple) -> None:
    _, rec, texts = real
    assert recording_counts(rec) == independent_counts(texts)
    assert rec.meta["spurious"]["by_barcode"] == {"34": 2, "43": 1, "50": 3}
    assert len(rec.ranges) + len(rec.landmark_ranges) + 6 == sum(
        1
        for name, t in texts.items()
        if name.endswith("_Measurement.dat")
        for line in t.splitlines()
        if line.strip() and not line.startswith("#")
    )


def test_real_dataset_facts(real: tuple) -> None:
    data, rec, _ = real
    assert rec.n_robots == 5 and rec.n_landmarks == 15
    assert list(rec.names) == [f"Robot{k}" for k in range(1, 6)]
    assert np.all(rec.kinds == "ground")
    assert rec.meta["t0_unix"] == 1248444175.103
    assert data.end_time == 900.0
    assert rec.landmark_sigma[0].tolist() == [0.0000457, 0.00027395]
    # Robot1's Vicon track ends at 771.873 s: NaN truth after it, never extrapolated.
    assert data.groundtruth[0][-1, 0] == 771.873
    after = rec.times > 771.873
    assert np.isnan(rec.truth[after, 0]).all() and np.isfinite(rec.truth[~after, 0]).all()
    assert rec.meta["truth_missing_ticks"]["Robot1"] == after.sum()


def test_real_measurements_agree_with_ground_truth(real: tuple) -> None:
    """Barcode mapping and bearing convention checked against Vicon at the exact instants."""
    data, rec, _ = real
    t = measurement_times(rec, "bearings")
    b = rec.bearings
    p = np.empty((len(b), 3))  # observer and target poses at each sighting's instant
    q = np.empty((len(b), 3))
    for j in range(5):
        p[b["observer"] == j] = data.truth_at(j, t[b["observer"] == j])
        q[b["target"] == j] = data.truth_at(j, t[b["target"] == j])
    predicted = np.arctan2(q[:, 1] - p[:, 1], q[:, 0] - p[:, 0]) - p[:, 2]
    residual = wrap_angle(b["azimuth"] - predicted)
    ok = np.isfinite(residual)
    assert ok.mean() > 0.95
    assert np.median(np.abs(residual[ok])) < 0.01  # rad; sigma is about 0.4 deg
    rng_err = rec.ranges["range"] - np.hypot(q[:, 0] - p[:, 0], q[:, 1] - p[:, 1])
    assert abs(np.median(rng_err[ok])) < 0.1  # a few cm of bias


# --- ground truth --------------------------------------------------------------------------
def test_truth_at_raw_stamp_equals_raw_value(synthetic: Path) -> None:
    rec = load_mrclam(synthetic, tick=0.1)  # tick centres 0.05 + 0.1 k are raw Vicon stamps
    raw = np.loadtxt(synthetic / "Robot1_Groundtruth.dat")
    raw_t = np.round((raw[:, 0] - T0) * 1e6) / 1e6
    for k in (0, 7, 40, 95):
        row = np.flatnonzero(raw_t == rec.times[k])
        assert len(row) == 1
        x, y, th = raw[row[0], 1:]
        assert rec.truth[k, 0, 0] == x and rec.truth[k, 0, 1] == y
        assert abs(wrap_angle(rec.yaw()[k, 0] - th)) < 1e-12
        assert rec.truth[k, 0, 2] == 0.0
        assert np.allclose(
            rec.truth[k, 0, 3:], [math.cos(th / 2), 0, 0, math.sin(th / 2)], rtol=0, atol=1e-12
        )


def test_truth_at_raw_stamps_real(real: tuple) -> None:
    data, _, _ = real
    for k in range(5):
        g = data.groundtruth[k]
        pose = data.truth_at(k, g[:, 0])
        assert np.array_equal(pose[:, :2], g[:, 1:3])
        assert np.all(np.abs(wrap_angle(pose[:, 2] - g[:, 3])) < 1e-12)


def test_heading_interpolated_on_circle() -> None:
    t = np.array([0.0, 1.0, 2.0])
    theta = np.array([3.0, -3.1, -2.9])  # crosses +pi between 0 and 1
    pose = interpolate_pose(t, np.zeros(3), np.zeros(3), theta, np.array([0.5, 1.5, -1.0, 3.0]))
    step = (2 * np.pi - 6.1) / 2  # half the short way from 3.0 to -3.1
    assert pose[0, 2] == pytest.approx(wrap_angle(3.0 + step), abs=1e-12)
    assert abs(pose[0, 2]) > 3.0  # not the long way through 0
    assert pose[1, 2] == pytest.approx(-3.0, abs=1e-12)
    assert np.isnan(pose[2:]).all()  # no extrapolation


# --- odometry ------------------------------------------------------------------------------
def test_constant_velocity_integrates_to_exact_arc() -> None:
    v, w = 0.1, 0.5
    t = 2.0 + np.arange(700) * (1 / 67)  # ~67 Hz, from 2 s
    query = np.array([0.0, 2.0, 2.01, 3.333, 7.5, t[-1], 20.0])
    pose = integrate_odometry(t, np.full(700, v), np.full(700, w), query, origin_time=2.0)
    tau = np.clip(query - 2.0, 0.0, t[-1] - 2.0)  # at rest before and after the samples
    expected = np.stack(
        [v / w * np.sin(w * tau), v / w * (1 - np.cos(w * tau)), wrap_angle(w * tau)], axis=1
    )
    np.testing.assert_allclose(pose, expected, rtol=0, atol=1e-12)
    # Straight line, and a different origin: pose relative to the body frame at 5 s.
    line = integrate_odometry(t, np.full(700, v), np.zeros(700), np.array([9.0]), 5.0)
    np.testing.assert_allclose(line, [[v * 4.0, 0.0, 0.0]], rtol=0, atol=1e-12)
    rel = integrate_odometry(t, np.full(700, v), np.full(700, w), np.array([6.0]), 5.0)
    np.testing.assert_allclose(
        rel, [[v / w * np.sin(w), v / w * (1 - np.cos(w)), w]], rtol=0, atol=1e-12
    )


def test_dead_reckoning_in_start_frame_matches_truth(synthetic: Path) -> None:
    """Odometry rows, composed with the true start pose, follow the synthetic ground truth."""
    rec = load_mrclam(synthetic, tick=0.1)
    assert np.all(rec.odometry["left_ticks"] == 0) and np.all(rec.odometry["right_ticks"] == 0)
    yaw = rec.yaw()
    for k in range(3):
        o = rec.odometry[rec.odometry["robot"] == k]
        assert np.array_equal(o["tick"], np.arange(rec.n_ticks))
        assert (o["x"][0], o["y"][0], o["theta"][0]) == (0.0, 0.0, 0.0)
        c, s = np.cos(yaw[0, k]), np.sin(yaw[0, k])
        x = rec.truth[0, k, 0] + c * o["x"] - s * o["y"]
        y = rec.truth[0, k, 1] + s * o["x"] + c * o["y"]
        # Vicon-like stamps every 10 ms: linear interpolation of the arc costs < 1e-5 m.
        np.testing.assert_allclose(x, rec.truth[:, k, 0], atol=1e-5)
        np.testing.assert_allclose(y, rec.truth[:, k, 1], atol=1e-5)
        assert np.abs(wrap_angle(yaw[0, k] + o["theta"] - yaw[:, k])).max() < 1e-5


def test_dead_reckoning_helper_matches_recording(synthetic: Path) -> None:
    data = read_mrclam(synthetic)
    rec = mrclam_recording(data, tick=0.1)
    origin = rec.meta["odometry_origin_time"]
    o = rec.odometry[rec.odometry["robot"] == 1]
    at_ticks = data.dead_reckoning(1, rec.times, origin)
    assert np.array_equal(at_ticks, np.stack([o["x"], o["y"], o["theta"]], axis=1))
    t = measurement_times(rec, "bearings")
    assert data.dead_reckoning(1, t, origin).shape == (len(t), 3)


# --- tick grid and window ------------------------------------------------------------------
def test_tick_windows_and_exact_times(synthetic: Path) -> None:
    tick = 0.25
    rec = load_mrclam(synthetic, tick=tick)
    assert rec.times[0] == 0.125 and np.allclose(np.diff(rec.times), tick)
    for stream in ("bearings", "ranges", "landmark_bearings", "landmark_ranges"):
        rows = getattr(rec, stream)
        t = measurement_times(rec, stream)
        assert len(t) == len(rows) and np.all(np.diff(rows["tick"]) >= 0)
        assert np.all(np.abs(t - rec.times[rows["tick"]]) <= tick / 2 + 1e-9)
    # A raw stamp: Robot1's first frame is at 1.05 s (after the Robot1 offset of 0.05 s).
    assert measurement_times(rec, "bearings")[0] == 1.05


def test_time_window_subset(synthetic: Path) -> None:
    data = read_mrclam(synthetic)
    full = mrclam_recording(data, tick=0.1)
    part = mrclam_recording(data, tick=0.1, start=1.3, end=1.8)
    assert part.times[0] == 1.35 and part.times[-1] == 1.75
    t_full = measurement_times(full, "landmark_bearings")
    t_part = measurement_times(part, "landmark_bearings")
    assert np.array_equal(t_part, t_full[(t_full >= 1.3) & (t_full < 1.8)])
    assert part.config["start"] == 1.3 and part.config["end"] == 1.8
    # The dead-reckoning frame is the robot's pose at the window's first tick.
    o = part.odometry[part.odometry["tick"] == 0]
    assert np.all(o["x"] == 0.0) and np.all(o["theta"] == 0.0)
    with pytest.raises(ValueError, match="start < end"):
        mrclam_recording(data, start=2.0, end=1.0)
    with pytest.raises(ValueError, match="tick"):
        mrclam_recording(data, tick=0.0)


# --- inputs: archive vs folder, safety, errors ---------------------------------------------
@pytest.mark.parametrize(("suffix", "mode"), [(".tar.gz", "w:gz"), (".tar.xz", "w:xz")])
def test_archive_and_folder_give_identical_recordings(
    synthetic: Path, tmp_path: Path, suffix: str, mode: str
) -> None:
    archive = make_archive(synthetic, tmp_path / f"MRCLAM_Dataset99{suffix}", mode)
    from_folder = load_mrclam(synthetic, tick=0.1)
    from_archive = load_mrclam(archive, tick=0.1)
    assert from_archive.config["source"] == archive.name
    assert from_folder.config["source"] == "MRCLAM_Dataset99"
    # Only the recorded source name differs.
    from_archive.config["source"] = from_folder.config["source"]
    assert from_archive.equals(from_folder)
    assert from_archive.config["dataset"] == "MRCLAM_Dataset99"


def test_save_load_round_trip(synthetic: Path, tmp_path: Path) -> None:
    rec = load_mrclam(synthetic)
    again = Recording.load(rec.save(tmp_path / "rec"))
    assert again.equals(rec)
    assert np.array_equal(measurement_times(again, "ranges"), measurement_times(rec, "ranges"))


def _tar_with(path: Path, members: dict[str, bytes], link: str | None = None) -> Path:
    with tarfile.open(path, "w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        if link is not None:
            info = tarfile.TarInfo(link)
            info.type = tarfile.SYMTYPE
            info.linkname = "/etc/passwd"
            tar.addfile(info)
    return path


@pytest.mark.parametrize(
    "name", ["../MRCLAM/Barcodes.dat", "/abs/Barcodes.dat", "a\\..\\Barcodes.dat"]
)
def test_unsafe_archive_member_names_refused(tmp_path: Path, name: str) -> None:
    archive = _tar_with(tmp_path / "bad.tar.gz", {name: b"1 5\n"})
    with pytest.raises(ValueError, match="unsafe archive member"):
        read_mrclam(archive)


def test_link_members_refused(synthetic: Path, tmp_path: Path) -> None:
    members = {
        f"D/{p.name}": p.read_bytes() for p in synthetic.glob("*.dat") if p.name != "Barcodes.dat"
    }
    archive = _tar_with(tmp_path / "link.tar.gz", members, link="D/Barcodes.dat")
    with pytest.raises(ValueError, match="not a regular file"):
        read_mrclam(archive)


def test_missing_file_and_not_an_archive(synthetic: Path, tmp_path: Path) -> None:
    (synthetic / "Robot2_Measurement.dat").unlink()
    with pytest.raises(ValueError, match="Robot2_Measurement.dat"):
        read_mrclam(synthetic)
    junk = tmp_path / "junk.tar.xz"
    junk.write_bytes(b"not an archive")
    with pytest.raises(ValueError, match="junk.tar.xz"):
        read_mrclam(junk)
    with pytest.raises(FileNotFoundError):
        read_mrclam(tmp_path / "nowhere")


def test_stray_robot_number_gives_a_short_error(synthetic: Path) -> None:
    # A copied Robot1000000_Odometry.dat listed ~3 million missing files in one line.
    (synthetic / "Robot1000000_Odometry.dat").write_bytes(
        (synthetic / "Robot1_Odometry.dat").read_bytes()
    )
    with pytest.raises(ValueError, match="Robot1000000_Odometry.dat.*up to 64") as err:
        read_mrclam(synthetic)
    assert len(str(err.value)) < 200
    (synthetic / "Robot1000000_Odometry.dat").rename(synthetic / "Robot40_Odometry.dat")
    with pytest.raises(ValueError, match=r"missing \[.*\] and \d+ more") as err:
        read_mrclam(synthetic)
    assert len(str(err.value)) < 400


def _corrupt(path: Path, line: int, text: str) -> None:
    lines = path.read_text().splitlines(keepends=True)
    lines[line - 1] = text + "\n"
    path.write_text("".join(lines))


@pytest.mark.parametrize(
    ("filename", "line", "text", "what"),
    [
        ("Robot2_Odometry.dat", 37, "1300000001.000 \t 0.1", "2 columns, expected 3"),
        ("Robot2_Odometry.dat", 37, "1300000001.000 \t 0.1 \t 0.2 \t 7", "4 columns"),
        ("Robot3_Groundtruth.dat", 120, "1300000001.190 \t abc \t 0.0 \t 0.0", "column 2"),
        ("Robot1_Measurement.dat", 6, "1300000001.050 \t 12 \t nan \t 0.0", "not finite"),
        ("Robot1_Groundtruth.dat", 300, "1300000000.500 \t 0.0 \t 0.0 \t 0.0", "time goes back"),
        ("Robot1_Measurement.dat", 5, "1300000001.050 \t 12.5 \t 1.0 \t 0.0", "not integer"),
        ("Barcodes.dat", 6, "  2 \t  11 ", "barcode listed twice"),
        ("Landmark_Groundtruth.dat", 5, "  4 \t 1.0 \t 2.0 \t -0.1 \t 0.1", "negative std-dev"),
    ],
)
def test_malformed_file_names_file_and_line(
    synthetic: Path, tmp_path: Path, filename: str, line: int, text: str, what: str
) -> None:
    _corrupt(synthetic / filename, line, text)
    for source in (synthetic, make_archive(synthetic, tmp_path / "d.tar.gz", "w:gz")):
        with pytest.raises(ValueError, match=f"{filename} line {line}: .*{what}"):
            read_mrclam(source)


def test_cli_info_and_rerun_log_of_a_dataset(synthetic: Path, tmp_path: Path, capsys) -> None:
    import subprocess
    import sys

    from teamloc.cli import main

    archive = make_archive(synthetic, tmp_path / "MRCLAM_Dataset9.tar.gz", "w:gz")
    assert main(["info", str(archive)]) == 0
    assert "3 ground" in capsys.readouterr().out
    rrd = tmp_path / "real.rrd"
    assert main(["log-rrd", str(archive), "--out", str(rrd)]) == 0
    rerun = Path(sys.executable).with_name("rerun")
    if rerun.exists():
        res = subprocess.run(
            [str(rerun), "rrd", "verify", str(rrd)], capture_output=True, text=True
        )
        assert res.returncode == 0, res.stderr


# --- raw streams, time columns, poses at exact instants from the Recording ------------------
def test_raw_streams_hold_the_logged_samples(synthetic: Path) -> None:
    data = read_mrclam(synthetic)
    rec = mrclam_recording(data, tick=0.1)
    assert np.all(np.diff(rec.truth_samples["tick"]) >= 0)
    for r in range(3):
        vel = rec.velocity_odometry[rec.velocity_odometry["robot"] == r]
        o = data.odometry[r]
        np.testing.assert_array_equal(np.column_stack([vel["time"], vel["v"], vel["w"]]), o)
        gt = rec.truth_samples[rec.truth_samples["robot"] == r]
        g = data.groundtruth[r]
        np.testing.assert_array_equal(
            np.column_stack([gt["time"], gt["x"], gt["y"], gt["theta"]]), g
        )
        inside = (g[:, 0] >= 0.0) & (g[:, 0] < rec.config["end"])
        np.testing.assert_array_equal(
            gt["tick"][inside], np.floor(g[inside, 0] / 0.1 + 1e-9).astype(int)
        )


def test_a_window_keeps_one_sample_either_side(synthetic: Path) -> None:
    data = read_mrclam(synthetic)
    rec = mrclam_recording(data, tick=0.1, start=2.0, end=3.0)
    for stream, tables in (
        ("truth_samples", data.groundtruth),
        ("velocity_odometry", data.odometry),
    ):
        rows = getattr(rec, stream)
        for r in range(3):
            t = rows["time"][rows["robot"] == r]
            all_t = tables[r][:, 0]
            inside = all_t[(all_t >= 2.0) & (all_t < 3.0)]
            assert t[0] < 2.0 <= t[1] and t[-2] < 3.0 <= t[-1]
            np.testing.assert_array_equal(t[1:-1], inside)
        assert rows["tick"].min() == 0 and rows["tick"].max() == rec.n_ticks - 1


def test_time_columns_are_the_sensor_stamps(synthetic: Path) -> None:
    rec = load_mrclam(synthetic, tick=0.25)
    raw = np.sort(
        np.concatenate(
            [np.loadtxt(synthetic / f"Robot{k}_Measurement.dat")[:, 0] for k in (1, 2, 3)]
        )
    )
    stamps = np.sort(np.concatenate([rec.bearings["time"], rec.landmark_bearings["time"]]))
    kept = np.round((raw - T0) * 1e6) / 1e6
    assert set(stamps.tolist()) <= set(kept.tolist())
    np.testing.assert_array_equal(measurement_times(rec, "ranges"), rec.ranges["time"])
    np.testing.assert_array_equal(
        measurement_times(rec, "odometry"), rec.times[rec.odometry["tick"]]
    )


def test_format1_recording_of_the_same_data_equals_a_fresh_load(synthetic: Path) -> None:
    """tests/sim/data/format1_mrclam.npz holds this synthetic dataset loaded (tick 0.25 s) before
    the reshaping; loaded now it has the same streams, with the same instants in ``time``."""
    old = Recording.load(Path(__file__).parent / "data" / "format1_mrclam.npz")
    fresh = load_mrclam(synthetic, tick=0.25)
    for name in ("bearings", "ranges", "landmark_bearings", "landmark_ranges", "odometry"):
        assert getattr(old, name).tobytes() == getattr(fresh, name).tobytes(), name
    for name in ("times", "truth", "landmarks", "landmark_sigma", "names"):
        np.testing.assert_array_equal(getattr(old, name), getattr(fresh, name))
    assert len(old.truth_samples) == 0 and len(fresh.truth_samples) > 0
    assert old.config == fresh.config
    changed = {
        k for k in old.meta.keys() | fresh.meta.keys() if old.meta.get(k) != fresh.meta.get(k)
    }
    assert changed == {"platform"}


def test_poses_at_measurement_instants_from_the_recording(synthetic: Path) -> None:
    data = read_mrclam(synthetic)
    for window in ({}, {"start": 1.3, "end": 2.4}):
        rec = mrclam_recording(data, tick=0.1, **window)
        t = measurement_times(rec, "landmark_bearings")
        origin = rec.meta["odometry_origin_time"]
        for r in range(3):
            np.testing.assert_allclose(truth_at(rec, r, t), data.truth_at(r, t), atol=1e-12)
            np.testing.assert_allclose(
                dead_reckoning(rec, r, t, origin), data.dead_reckoning(r, t, origin), atol=1e-12
            )
        # The odometry stream is the dead reckoning at the tick times.
        o = rec.odometry[rec.odometry["robot"] == 1]
        np.testing.assert_allclose(
            dead_reckoning(rec, 1, rec.times, origin),
            np.column_stack([o["x"], o["y"], o["theta"]]),
            atol=1e-12,
        )


def test_poses_need_recorded_samples() -> None:
    from teamloc.sim.world import simulate

    rec = simulate({"duration": 0.2, "robots": [{"kind": "epuck"}]})
    with pytest.raises(ValueError, match="truth_samples: no samples of robot 0"):
        truth_at(rec, 0, np.array([0.1]))


def test_real_poses_at_instants_and_memory(real: tuple) -> None:
    data, rec, _ = real
    t = measurement_times(rec, "bearings")
    for r in range(5):
        sel = rec.bearings["observer"] == r
        np.testing.assert_allclose(truth_at(rec, r, t[sel]), data.truth_at(r, t[sel]), atol=1e-9)
    part = mrclam_recording(data, tick=0.5, start=100, end=400)
    tp = measurement_times(part, "ranges")
    origin = part.meta["odometry_origin_time"]
    np.testing.assert_allclose(
        dead_reckoning(part, 2, tp, origin), data.dead_reckoning(2, tp, origin), atol=1e-9
    )
    # The raw streams keep the samples at about the size the parsed files take.
    parsed = sum(a.nbytes for a in (*data.groundtruth, *data.odometry))
    raw = rec.truth_samples.nbytes + rec.velocity_odometry.nbytes
    assert raw < 1.3 * parsed and rec.nbytes < 25e6
    assert rec.kinds.tolist() == ["ground"] * 5


def test_datasets_by_name_follow_the_documented_lookup_order(tmp_path, monkeypatch):
    # A path as given; then the TEAMLOC_DATA folders in their order (directly or under
    # mrclam/, folder or archive); then $XDG_DATA_HOME/teamloc; never the source tree.
    from teamloc.sim.datasets import data_dirs, find_dataset

    first, second, xdg = tmp_path / "a", tmp_path / "b", tmp_path / "xdg"
    for d in (first / "mrclam", second, xdg / "teamloc"):
        d.mkdir(parents=True)
    (second / "MRCLAM_Dataset9.tar.xz").write_bytes(b"")
    (xdg / "teamloc" / "MRCLAM_Dataset9").mkdir()
    (xdg / "teamloc" / "MRCLAM_Dataset8").mkdir()
    monkeypatch.setenv("TEAMLOC_DATA", os.pathsep.join([str(first), str(second)]))
    monkeypatch.setenv("XDG_DATA_HOME", str(xdg))
    assert data_dirs() == [first, second, xdg / "teamloc"]
    assert find_dataset("MRCLAM_Dataset9") == second / "MRCLAM_Dataset9.tar.xz"
    (first / "mrclam" / "MRCLAM_Dataset9").mkdir()  # an earlier folder wins
    assert find_dataset("MRCLAM_Dataset9") == first / "mrclam" / "MRCLAM_Dataset9"
    assert find_dataset("MRCLAM_Dataset8") == xdg / "teamloc" / "MRCLAM_Dataset8"
    assert find_dataset(second / "MRCLAM_Dataset9.tar.xz") == second / "MRCLAM_Dataset9.tar.xz"
    with pytest.raises(FileNotFoundError, match="TEAMLOC_DATA"):
        find_dataset("MRCLAM_Dataset7")
