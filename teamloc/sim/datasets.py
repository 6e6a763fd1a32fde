"""Real-data loader: UTIAS MRCLAM datasets as a :class:`~teamloc.sim.recording.Recording`.

The UTIAS Multi-Robot Cooperative Localization and Mapping dataset (Leung, Halpern, Barfoot,
Liu, IJRR 2011) logs, for each of its robots ``RobotK`` (K = 1..N), tab-separated text files
with ``#`` header lines:

* ``RobotK_Odometry.dat``: time [s], forward velocity v [m/s], angular velocity omega [rad/s]
  (about 67 Hz). These are velocities, not wheel-encoder counts.
* ``RobotK_Measurement.dat``: time [s], barcode, range [m], bearing [rad] (the column headed
  "Subject #" holds the *barcode*, mapped to a subject through ``Barcodes.dat``).
* ``RobotK_Groundtruth.dat``: time [s], x [m], y [m], orientation [rad] (Vicon).

plus ``Barcodes.dat`` (subject, barcode; subjects 1..N are the robots, the others landmarks)
and ``Landmark_Groundtruth.dat`` (subject, x, y, sigma_x, sigma_y [m]).

Reading is plain text parsing only: nothing is executed or unpickled, and an archive is read
member by member into memory with :mod:`tarfile` in streaming mode, never extracted to disk.

Time base ("dataset clock"): every time in the returned objects is in seconds since
``t0_unix``, the earliest time stamp in any of the dataset's files, rounded to the
microsecond (MRCLAM stamps have millisecond resolution, so the rounding only removes the
float error of subtracting two ~1.2e9 s numbers). ``start``/``end`` arguments use this clock.

What goes where in the Recording (:func:`mrclam_recording`):

* ``kinds`` all ``"ground"`` (a generic differential-drive ground robot without a MuJoCo
  model; see ``meta["platform"]``), ``names`` ``Robot1..RobotN`` (robot i = subject i+1).
* ``truth`` (T, N, 7): Vicon pose interpolated at ``times`` (heading on the circle),
  z = 0, yaw-only quaternion (w, 0, 0, z). NaN rows outside a robot's Vicon span (dataset
  6's Robot1 track ends about 128 s early); ``meta["truth_missing_ticks"]`` counts them.
* ``landmarks`` (L, 3) with z = 0, ``landmark_sigma`` (L, 2), in ascending subject order
  (``meta["landmark_subjects"]``).
* ``odometry``: one row per tick and robot, the pose dead-reckoned from (v, omega) by
  exact arc integration (:func:`integrate_odometry`) in the robot's body frame at
  ``times[0]`` (``meta["odometry_origin_time"]``). MRCLAM has no wheel-encoder counts:
  ``left_ticks``/``right_ticks`` are 0; use x, y, theta.
* ``bearings`` (azimuth = MRCLAM bearing, elevation 0) and ``ranges`` (i = observer,
  j = target) from robot-to-robot sightings, row-aligned with each other. They are
  one-way (observer -> target), so ``i < j`` does not hold and (i, j), (j, i) are
  independent measurements.
* ``landmark_bearings`` / ``landmark_ranges`` (row-aligned) from landmark sightings.
* ``velocity_odometry`` (the logged v, omega samples) and ``truth_samples`` (the Vicon
  samples) of the window, plus each robot's last sample before it and first after it
  (in the first and last tick).
* Barcodes not in ``Barcodes.dat``, or naming the observer itself or a subject that is
  neither a robot nor a landmark of the dataset, are dropped and counted in
  ``meta["spurious"]``.

Measurement streams are sorted by (tick, exact time, observer, target), the raw sample
streams by (tick, time, robot).

Measured on dataset 6 against its own ground truth (not used by the loader): the bearing
convention is the project's one (counter-clockwise positive, target's azimuth in the
observer's body frame); robot-to-robot bearing errors have a robust sigma of about
0.006-0.016 rad, ranges a bias of a few centimetres.
"""

from __future__ import annotations

import io
import math
import os
import re
import tarfile
import warnings
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from teamloc.geometry import wrap_angle
from teamloc.sim.recording import Recording, stream_dtype
from teamloc.sim.registry import STREAMS

BARCODES = "Barcodes.dat"
LANDMARKS = "Landmark_Groundtruth.dat"
_ROBOT_FILE = re.compile(r"Robot([1-9][0-9]*)_(Odometry|Measurement|Groundtruth)\.dat")
_ROBOT_KINDS = ("Odometry", "Measurement", "Groundtruth")
_COLUMNS = {BARCODES: 2, LANDMARKS: 5, "Odometry": 3, "Measurement": 4, "Groundtruth": 4}
_ARCHIVE_SUFFIXES = (".tar.xz", ".txz", ".tar.gz", ".tgz", ".tar")
# A guard against decompression bombs: dataset 6's largest file is 3.4 MB.
MAX_FILE_BYTES = 256 * 2**20
MAX_ROBOTS = 64  # the MRCLAM datasets have 5; a larger number is a stray or hostile file
CLOCK_TICKS_PER_S = 1e6  # the dataset clock is rounded to the microsecond
DEFAULT_TICK = 0.2  # [s] just under the cameras' ~0.23 s frame interval
# Barcodes and subject numbers are small integers (MRCLAM: 2 digits); beyond int32 they
# would be cut when stored as integers.
MAX_CODE = 2**31 - 1
# A dataset spans under an hour (dataset 6: 1500 s); a stamp this far from the first is a
# stray one (and its microsecond clock value would overflow for 1e308).
MAX_SPAN_S = 1e7
# Ticks of one Recording: the longest dataset at 1 ms ticks has 2.5 million; a stray stamp
# years away would make arrays of terabytes (MemoryError, or the machine swapping).
MAX_TICKS = 10**7


# --- geometry helpers --------------------------------------------------------------------
def interpolate_pose(
    t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray, query: np.ndarray
) -> np.ndarray:
    """Planar pose linearly interpolated at ``query`` times.

    Positions are interpolated linearly; the heading on the circle (unwrapped, interpolated,
    wrapped back to [-pi, pi)), so a pass through +-pi does not swing the long way round.
    Outside [t[0], t[-1]] the pose is NaN (no extrapolation).

    Parameters
    ----------
    t : numpy.ndarray
        (K,) sample times [s], increasing.
    x, y, theta : numpy.ndarray
        (K,) sampled positions [m] and headings [rad].
    query : numpy.ndarray
        (M,) times [s].

    Returns
    -------
    numpy.ndarray
        (M, 3) x [m], y [m], theta [rad].
    """
    query = np.asarray(query, dtype=np.float64)
    if len(t) == 0:
        return np.full((len(query), 3), np.nan)
    out = np.empty((len(query), 3))
    out[:, 0] = np.interp(query, t, x, left=np.nan, right=np.nan)
    out[:, 1] = np.interp(query, t, y, left=np.nan, right=np.nan)
    out[:, 2] = wrap_angle(np.interp(query, t, np.unwrap(theta), left=np.nan, right=np.nan))
    return out


def _arc(
    v: np.ndarray, w: np.ndarray, dt: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact displacement (dx, dy) of a constant (v, w) motion of duration dt from heading theta.

    The path is a circular arc whose chord has length ``2 v/w sin(w dt/2) = v dt sinc(w dt/2)``
    and points along ``theta + w dt/2``; np.sinc keeps the straight-line limit w -> 0 exact.
    """
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)
    return chord * np.cos(theta + half), chord * np.sin(theta + half)


def integrate_odometry(
    t: np.ndarray, v: np.ndarray, w: np.ndarray, query: np.ndarray, origin_time: float
) -> np.ndarray:
    """Dead-reckoned planar pose at ``query`` times from velocity samples (t, v, w).

    Model: sample k's (v_k, w_k) is held constant on [t_k, t_{k+1}) (zero-order hold, as the
    robots executed them); the robot is at rest before t_0 and after the last sample. Each
    piece is integrated exactly as a circular arc (no Euler error), so the result is exact for
    piecewise-constant velocities. The pose is expressed in the robot's body frame at
    ``origin_time`` (x forward, y left), i.e. it is (0, 0, 0) at ``origin_time``.

    Parameters
    ----------
    t : numpy.ndarray
        (K,) sample times [s], non-decreasing.
    v : numpy.ndarray
        (K,) forward velocities [m/s].
    w : numpy.ndarray
        (K,) angular velocities [rad/s], counter-clockwise positive.
    query : numpy.ndarray
        (M,) times [s] (any order, any range).
    origin_time : float
        Time [s] whose pose defines the frame.

    Returns
    -------
    numpy.ndarray
        (M, 3) x [m], y [m], theta [rad] (theta wrapped to [-pi, pi)).
    """
    t = np.asarray(t, dtype=np.float64)
    query = np.asarray(query, dtype=np.float64)
    if len(t) == 0:
        return np.zeros((len(query), 3))
    dt = np.diff(t)
    theta_k = np.concatenate([[0.0], np.cumsum(w[:-1] * dt)])
    dx, dy = _arc(v[:-1], w[:-1], dt, theta_k[:-1])
    x_k = np.concatenate([[0.0], np.cumsum(dx)])
    y_k = np.concatenate([[0.0], np.cumsum(dy)])

    def at(q: np.ndarray) -> np.ndarray:
        k = np.searchsorted(t, q, side="right") - 1  # last sample at or before q
        kc = np.clip(k, 0, len(t) - 1)
        moving = (k >= 0) & (k < len(t) - 1)  # at rest before the first and after the last
        tau = np.where(moving, q - t[kc], 0.0)
        ex, ey = _arc(v[kc], w[kc], tau, theta_k[kc])
        return np.stack([x_k[kc] + ex, y_k[kc] + ey, theta_k[kc] + w[kc] * tau], axis=-1)

    pose = at(query)
    origin = at(np.array([origin_time]))[0]
    c, s = math.cos(origin[2]), math.sin(origin[2])
    ddx, ddy = pose[:, 0] - origin[0], pose[:, 1] - origin[1]
    # R(-theta_o) (p - p_o): re-express in the body frame at origin_time.
    return np.stack([c * ddx + s * ddy, -s * ddx + c * ddy, wrap_angle(pose[:, 2] - origin[2])], 1)


# --- parsing -------------------------------------------------------------------------------
def _data_lines(data: bytes):
    """(line number, tokens) of each non-comment, non-blank line (error path only)."""
    for lineno, raw in enumerate(data.split(b"\n"), start=1):
        tokens = raw.split(b"#", 1)[0].split()
        if tokens:
            yield lineno, tokens


def _line_of_row(data: bytes, row: int) -> int:
    """File line number (1-based) of data row ``row`` (0-based)."""
    for r, (lineno, _) in enumerate(_data_lines(data)):
        if r == row:
            return lineno
    raise AssertionError("row beyond the data")  # callers pass rows that exist


def _first_bad_line(data: bytes, ncols: int) -> tuple[int, str] | None:
    """Locate the first line that does not hold ``ncols`` finite numbers."""
    for lineno, tokens in _data_lines(data):
        if len(tokens) != ncols:
            return lineno, f"{len(tokens)} columns, expected {ncols}"
        for col, token in enumerate(tokens, start=1):
            try:
                value = float(token.decode("ascii"))
            except (UnicodeDecodeError, ValueError):
                return lineno, f"column {col}: {token[:40]!r} is not a number"
            if not math.isfinite(value):
                return lineno, f"column {col}: {token[:40]!r} is not finite"
    return None


def parse_table(data: bytes, name: str, ncols: int) -> np.ndarray:
    """Parse a whitespace-separated numeric table with ``#`` comments into (M, ncols) float64.

    The normal path is numpy's C parser; only when it fails (or the result holds non-finite
    values) is the text scanned line by line to name the first bad line.

    Parameters
    ----------
    data : bytes
        The file's contents.
    name : str
        The file's name, for error messages.
    ncols : int
        Columns per data line.

    Returns
    -------
    numpy.ndarray
        (M, ncols) float64.

    Raises
    ------
    ValueError
        ``"<name> line <n>: <what>"`` for the first malformed line.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            # latin-1 never fails, so comments may hold any bytes; data tokens are checked.
            text = io.StringIO(data.decode("latin-1"))
            table = np.loadtxt(text, comments="#", ndmin=2, dtype=np.float64)
    except ValueError as err:
        bad = _first_bad_line(data, ncols)
        if bad is None:
            raise ValueError(f"{name}: {err}") from err
        raise ValueError(f"{name} line {bad[0]}: {bad[1]}") from err
    if table.size == 0:
        return np.zeros((0, ncols))
    if table.shape[1] != ncols or not np.isfinite(table).all():
        bad = _first_bad_line(data, ncols)
        assert bad is not None  # the scan checks exactly these two properties
        raise ValueError(f"{name} line {bad[0]}: {bad[1]}")
    return table


def _check_rows(data: bytes, name: str, bad_rows: np.ndarray, what: str) -> None:
    """Raise naming the line of the first True entry of ``bad_rows``."""
    rows = np.flatnonzero(bad_rows)
    if len(rows):
        raise ValueError(f"{name} line {_line_of_row(data, int(rows[0]))}: {what}")


# --- reading files -------------------------------------------------------------------------
def _wanted(filename: str) -> bool:
    return filename in (BARCODES, LANDMARKS) or _ROBOT_FILE.fullmatch(filename) is not None


def _is_archive(path: Path) -> bool:
    return path.is_file() and path.name.lower().endswith(_ARCHIVE_SUFFIXES)


def _archive_stem(name: str) -> str:
    for suffix in _ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def _read_archive(path: Path) -> tuple[str, dict[str, bytes]]:
    """Dataset name and {file name: bytes} of the MRCLAM files in a tar archive.

    Members are read sequentially into memory (``r|*``: gzip, xz, bzip2 or plain). Member
    names that are absolute (``/`` or a drive letter), contain ``..`` or backslashes are
    refused even though nothing is written to disk, as are data files that are links or
    devices, oversized members, duplicate names, and data files spread over more than one
    folder. Other members are ignored.
    """
    files: dict[str, bytes] = {}
    parents: set[str] = set()
    try:
        with tarfile.open(path, mode="r|*") as archive:
            for member in archive:
                name = member.name
                parts = PurePosixPath(name).parts
                if name.startswith("/") or "\\" in name or ".." in parts or ":" in name:
                    raise ValueError(f"{path.name}: unsafe archive member name {name!r}")
                if not parts or not _wanted(parts[-1]):
                    continue
                if not member.isfile():
                    raise ValueError(f"{path.name}: member {name!r} is not a regular file")
                if member.size > MAX_FILE_BYTES:
                    raise ValueError(f"{path.name}: member {name!r} is {member.size} bytes")
                if parts[-1] in files:
                    raise ValueError(f"{path.name}: more than one {parts[-1]} in the archive")
                parents.add("/".join(parts[:-1]))
                handle = archive.extractfile(member)
                assert handle is not None  # regular files always have one
                files[parts[-1]] = handle.read()
    except tarfile.TarError as err:
        raise ValueError(f"{path.name}: not a readable tar archive ({err})") from err
    if len(parents) > 1:
        raise ValueError(f"{path.name}: MRCLAM files in several folders: {sorted(parents)}")
    parent = parents.pop() if parents else ""
    return (PurePosixPath(parent).name or _archive_stem(path.name)), files


def _read_folder(path: Path) -> tuple[str, dict[str, bytes]]:
    files = {}
    for entry in sorted(os.listdir(path)):
        full = path / entry
        if _wanted(entry) and full.is_file():
            if full.stat().st_size > MAX_FILE_BYTES:
                raise ValueError(f"{entry}: {full.stat().st_size} bytes is too large")
            files[entry] = full.read_bytes()
    return path.resolve().name, files


def looks_like_mrclam(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a folder holding ``Barcodes.dat`` or a tar archive (by suffix)."""
    path = Path(path)
    return (path.is_dir() and (path / BARCODES).is_file()) or _is_archive(path)


DATA_ENV = "TEAMLOC_DATA"


def data_dirs() -> list[Path]:
    """Where datasets are looked for by name, in order: the folders listed in the
    ``TEAMLOC_DATA`` environment variable (separated by ``os.pathsep``), then the user data
    directory ``$XDG_DATA_HOME/teamloc`` (default ``~/.local/share/teamloc``)."""
    dirs = [Path(p) for p in os.environ.get(DATA_ENV, "").split(os.pathsep) if p]
    xdg = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return [*dirs, Path(xdg) / "teamloc"]


def find_dataset(name: str | os.PathLike) -> Path:
    """The path of an MRCLAM dataset given as a path or as a name such as ``"MRCLAM_Dataset6"``.

    An existing path is returned as it is. A name is looked up in each folder of
    :func:`data_dirs`, as ``NAME``, ``NAME.tar.xz``, ``NAME.tar.gz`` or ``NAME.tgz``, directly
    or under ``mrclam/``. Nothing is downloaded.

    Parameters
    ----------
    name : str or os.PathLike
        A path, or a dataset name.

    Returns
    -------
    pathlib.Path
        The folder or archive.

    Raises
    ------
    FileNotFoundError
        Nothing found; the message lists where it looked.
    """
    path = Path(name)
    if path.exists():
        return path
    stem = path.name
    for base in data_dirs():
        for folder in (base, base / "mrclam"):
            for candidate in (stem, *(stem + s for s in (".tar.xz", ".tar.gz", ".tgz"))):
                if (folder / candidate).exists():
                    return folder / candidate
    where = ", ".join(str(d) for d in data_dirs())
    raise FileNotFoundError(
        f"{str(name)!r}: no such file or folder, and no dataset of that name in {where} "
        f"(set {DATA_ENV} to the folder that holds it)"
    )


def has_dataset(name: str | os.PathLike) -> bool:
    """Whether :func:`find_dataset` finds ``name``."""
    try:
        find_dataset(name)
    except FileNotFoundError:
        return False
    return True


# --- the parsed dataset --------------------------------------------------------------------
@dataclass(eq=False)
class MrclamData:
    """The parsed, validated files of one MRCLAM dataset, on the dataset clock.

    Robot k (0-based) is ``Robot{k+1}`` and MRCLAM subject k+1. Landmark l is subject
    ``landmark_subjects[l]`` (ascending subject order).

    Attributes
    ----------
    name : str
        Dataset name (folder name, e.g. ``"MRCLAM_Dataset6"``).
    source : str
        Basename of the path it was read from.
    t0_unix : float
        Unix time [s] of the dataset clock's zero (earliest stamp in any file).
    barcode_subject : dict
        {barcode: subject} from ``Barcodes.dat``.
    landmark_subjects : numpy.ndarray
        (L,) subject numbers of the landmarks.
    landmarks : numpy.ndarray
        (L, 2) landmark positions x, y [m] (world frame = Vicon frame).
    landmark_sigma : numpy.ndarray
        (L, 2) their standard deviations [m].
    groundtruth : list of numpy.ndarray
        Per robot, (M, 4) time [s], x [m], y [m], theta [rad], strictly increasing times
        (exact repeats of a stamp are dropped, first kept).
    odometry : list of numpy.ndarray
        Per robot, (M, 3) time [s], v [m/s], omega [rad/s].
    measurements : list of numpy.ndarray
        Per robot, (M, 4) time [s], barcode, range [m], bearing [rad].
    groundtruth_repeats : list of int
        Per robot, number of repeated ground-truth stamps dropped.
    """

    name: str
    source: str
    t0_unix: float
    barcode_subject: dict[int, int]
    landmark_subjects: np.ndarray
    landmarks: np.ndarray
    landmark_sigma: np.ndarray
    groundtruth: list[np.ndarray]
    odometry: list[np.ndarray]
    measurements: list[np.ndarray]
    groundtruth_repeats: list[int]

    @property
    def n_robots(self) -> int:
        """N, the number of robots."""
        return len(self.groundtruth)

    @property
    def end_time(self) -> float:
        """Latest stamp in any robot file [s on the dataset clock]."""
        ends = [a[-1, 0] for a in (*self.groundtruth, *self.odometry, *self.measurements) if len(a)]
        return float(max(ends))

    def truth_at(self, robot: int, times: np.ndarray) -> np.ndarray:
        """Ground truth of ``robot`` at arbitrary ``times`` (:func:`interpolate_pose`).

        Parameters
        ----------
        robot : int
            Robot index (0-based).
        times : numpy.ndarray
            (M,) instants [s].

        Returns
        -------
        numpy.ndarray
            (M, 3) x, y, theta (NaN outside Vicon's span).
        """
        g = self.groundtruth[robot]
        return interpolate_pose(g[:, 0], g[:, 1], g[:, 2], g[:, 3], times)

    def dead_reckoning(self, robot: int, times: np.ndarray, origin_time: float) -> np.ndarray:
        """Dead-reckoned pose of ``robot`` at arbitrary ``times`` (:func:`integrate_odometry`).

        Same model as the Recording's ``odometry`` stream; pass
        ``origin_time=rec.meta["odometry_origin_time"]`` to match a loaded Recording, or a
        measurement's own time to get motion relative to that instant.

        Parameters
        ----------
        robot : int
            Robot index (0-based).
        times : numpy.ndarray
            (M,) instants [s].
        origin_time : float
            The instant [s] whose body frame the poses are in.

        Returns
        -------
        numpy.ndarray
            (M, 3) x, y, theta.
        """
        o = self.odometry[robot]
        return integrate_odometry(o[:, 0], o[:, 1], o[:, 2], times, origin_time)


def read_mrclam(path: str | os.PathLike) -> MrclamData:
    """Read and validate an ``MRCLAM_DatasetN`` folder or a ``.tar.xz``/``.tar.gz`` of one.

    Parameters
    ----------
    path : str or os.PathLike
        The folder or archive.

    Returns
    -------
    MrclamData
        The parsed files on the dataset clock.

    Raises
    ------
    ValueError
        Missing files, malformed lines (naming file and line), decreasing time stamps,
        duplicate barcodes, unsafe archive members.
    FileNotFoundError
        ``path`` does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no MRCLAM dataset at {path}")
    name, files = _read_archive(path) if path.is_file() else _read_folder(path)
    n = _robot_count(path, files)
    tables = {f: parse_table(data, f, _COLUMNS[_kind(f)]) for f, data in files.items()}
    _check_robot_tables(tables, files, n)
    t0 = _to_dataset_clock(tables, files)
    barcode_subject = _barcodes(tables[BARCODES], files[BARCODES], n)
    lm = _landmark_table(tables[LANDMARKS], files[LANDMARKS], n)
    groundtruth, repeats, odometry, measurements = [], [], [], []
    for k in range(1, n + 1):
        g = tables[f"Robot{k}_Groundtruth.dat"]
        keep = np.diff(g[:, 0], prepend=-np.inf) > 0  # np.interp needs distinct stamps
        groundtruth.append(g[keep])
        repeats.append(int((~keep).sum()))
        odometry.append(tables[f"Robot{k}_Odometry.dat"])
        m_name = f"Robot{k}_Measurement.dat"
        m = tables[m_name]
        _check_rows(
            files[m_name], m_name, _not_code(m[:, 1]), f"barcode not integer in 0..{MAX_CODE}"
        )
        _check_rows(files[m_name], m_name, m[:, 2] < 0, "negative range")
        measurements.append(m)
    return MrclamData(
        name=name,
        source=path.name,
        t0_unix=t0,
        barcode_subject=barcode_subject,
        landmark_subjects=lm[:, 0].astype(np.int64),
        landmarks=lm[:, 1:3].copy(),
        landmark_sigma=lm[:, 3:5].copy(),
        groundtruth=groundtruth,
        odometry=odometry,
        measurements=measurements,
        groundtruth_repeats=repeats,
    )


def _robot_count(path: Path, files: dict[str, bytes]) -> int:
    """N, the highest robot number; every robot's three files and the two shared ones must
    be there."""
    robots = sorted({int(m.group(1)) for f in files if (m := _ROBOT_FILE.fullmatch(f))})
    n = max(robots, default=0)
    if n > MAX_ROBOTS:
        odd = next(f for f in sorted(files) if (m := _ROBOT_FILE.fullmatch(f)) and int(m[1]) == n)
        raise ValueError(f"{path.name}: {odd}: robot numbers go up to {MAX_ROBOTS}, got {n}")
    required = [BARCODES, LANDMARKS] + [
        f"Robot{k}_{kind}.dat" for k in range(1, n + 1) for kind in _ROBOT_KINDS
    ]
    missing = [f for f in required if f not in files] or ([] if n else ["Robot1_*.dat"])
    if missing:
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise ValueError(f"{path.name}: not a complete MRCLAM dataset, missing {missing[:5]}{more}")
    return n


def _check_robot_tables(tables: dict[str, np.ndarray], files: dict[str, bytes], n: int) -> None:
    """Robot files: time never goes back; odometry and ground truth are not empty."""
    for f, table in tables.items():
        if _ROBOT_FILE.fullmatch(f) and len(table):
            _check_rows(files[f], f, np.diff(table[:, 0], prepend=-np.inf) < 0, "time goes back")
    for k in range(1, n + 1):
        for kind in ("Odometry", "Groundtruth"):
            if len(tables[f"Robot{k}_{kind}.dat"]) == 0:
                raise ValueError(f"Robot{k}_{kind}.dat: no data lines")


def _to_dataset_clock(tables: dict[str, np.ndarray], files: dict[str, bytes]) -> float:
    """Shift the robot files' times to the dataset clock in place; returns ``t0_unix``.

    Raises
    ------
    ValueError
        A stamp more than :data:`MAX_SPAN_S` after the first (naming file and line).
    """
    starts = [t[0, 0] for f, t in tables.items() if _ROBOT_FILE.fullmatch(f) and len(t)]
    t0 = float(min(starts))
    for f, table in tables.items():
        if _ROBOT_FILE.fullmatch(f):
            far = ~(table[:, 0] - t0 <= MAX_SPAN_S)
            _check_rows(files[f], f, far, f"time more than {MAX_SPAN_S:g} s after the first")
            # Exact difference of two doubles, then snapped to the microsecond clock.
            table[:, 0] = _on_clock(table[:, 0] - t0)
    return t0


def _barcodes(barcodes: np.ndarray, data: bytes, n: int) -> dict[int, int]:
    """``Barcodes.dat`` as {barcode: subject}: integers, no repeats, one per robot."""
    not_int = _not_code(barcodes).any(axis=1)
    _check_rows(data, BARCODES, not_int, f"not an integer in 0..{MAX_CODE}")
    _check_rows(data, BARCODES, _repeats(barcodes[:, 1]), "barcode listed twice")
    _check_rows(data, BARCODES, _repeats(barcodes[:, 0]), "subject listed twice")
    barcode_subject = {int(b): int(s) for s, b in barcodes}
    missing_codes = [k for k in range(1, n + 1) if k not in barcode_subject.values()]
    if missing_codes:
        raise ValueError(f"{BARCODES}: no barcode for robot subject(s) {missing_codes}")
    return barcode_subject


def _landmark_table(lm: np.ndarray, data: bytes, n: int) -> np.ndarray:
    """``Landmark_Groundtruth.dat`` checked (integer subjects above the robots', listed once,
    non-negative sigmas) and sorted by subject."""
    _check_rows(data, LANDMARKS, _not_code(lm[:, 0]), f"subject not an integer in 0..{MAX_CODE}")
    _check_rows(data, LANDMARKS, lm[:, 0] <= n, f"subject is a robot (1..{n})")
    _check_rows(data, LANDMARKS, _repeats(lm[:, 0]), "subject listed twice")
    _check_rows(data, LANDMARKS, (lm[:, 3:5] < 0).any(axis=1), "negative std-dev")
    return lm[np.argsort(lm[:, 0], kind="stable")]


def _not_code(values: np.ndarray) -> np.ndarray:
    """True where a barcode or subject number is not an integer in [0, MAX_CODE]."""
    return ~((values == np.round(values)) & (values >= 0) & (values <= MAX_CODE))


def _kind(filename: str) -> str:
    m = _ROBOT_FILE.fullmatch(filename)
    return m.group(2) if m else filename


def _repeats(values: np.ndarray) -> np.ndarray:
    """True where a value already occurred earlier in ``values``."""
    _, first = np.unique(values, return_index=True)
    out = np.ones(len(values), dtype=bool)
    out[first] = False
    return out


# --- the Recording -------------------------------------------------------------------------
@dataclass(frozen=True)
class TickGrid:
    """The tick windows of a loaded time span, in integer microseconds of the dataset clock.

    Tick k covers ``[start_us + k tick_us, start_us + (k+1) tick_us)``; ``times[k]`` [s] is its
    centre.
    """

    start_us: int
    tick_us: int
    n_ticks: int
    times: np.ndarray

    @classmethod
    def over(cls, data: MrclamData, tick: float, start: float | None, end: float | None):
        """The whole windows of ``tick`` seconds in ``[start, end)`` (defaults: the dataset's
        first and last stamp).

        Raises
        ------
        ValueError
            ``tick`` not finite or below 1 ms; ``start >= end``; a span outside the dataset or
            shorter than a tick.
        """
        if not (math.isfinite(tick) and tick >= 1e-3):
            raise ValueError(f"tick: {tick!r} s, must be a finite value >= 0.001 s")
        start = 0.0 if start is None else float(start)
        stop = data.end_time if end is None else float(end)
        if not (math.isfinite(start) and math.isfinite(stop) and start < stop):
            raise ValueError(f"start/end: need start < end, got [{start}, {stop})")
        if start < 0 or stop > data.end_time:
            raise ValueError(
                f"start/end: [{start}, {stop}) s is outside the dataset's [0, {data.end_time}] s"
            )
        start_us, stop_us, tick_us = (round(v * CLOCK_TICKS_PER_S) for v in (start, stop, tick))
        n_ticks = (stop_us - start_us) // tick_us
        if n_ticks < 1:
            raise ValueError(f"start/end: [{start}, {stop}) is shorter than one tick ({tick} s)")
        if n_ticks > MAX_TICKS:
            raise ValueError(
                f"start/end: [{start}, {stop}) s is {n_ticks} ticks of {tick} s, "
                f"at most {MAX_TICKS} (a longer tick or a shorter span)"
            )
        # (2 start + (2k + 1) tick) / 2 in integer microseconds: one correctly rounded division.
        times = (2 * start_us + (2 * np.arange(n_ticks) + 1) * tick_us) / (2 * CLOCK_TICKS_PER_S)
        return cls(start_us=start_us, tick_us=tick_us, n_ticks=int(n_ticks), times=times)

    def tick_of(self, t: np.ndarray) -> np.ndarray:
        """The tick index of each time [s] (outside ``[0, n_ticks)`` when outside the span)."""
        return (np.round(t * CLOCK_TICKS_PER_S).astype(np.int64) - self.start_us) // self.tick_us

    @property
    def end(self) -> float:
        """End of the last whole window [s]."""
        return (self.start_us + self.n_ticks * self.tick_us) / CLOCK_TICKS_PER_S


def mrclam_recording(
    data: MrclamData,
    tick: float = DEFAULT_TICK,
    start: float | None = None,
    end: float | None = None,
) -> Recording:
    """Build the :class:`Recording` of an MRCLAM dataset on a tick grid.

    Tick grid: tick k's window is ``[start + k tick, start + (k+1) tick)`` for
    k < K = floor((end - start) / tick) (whole windows only: a trailing part shorter than a
    tick is left out, so every tick time lies inside the data); ``times[k]`` is the window's
    *centre*. ``start``, ``end`` and ``tick`` are rounded to the microsecond clock and window
    membership is decided in integer microseconds, so it is exact. Each measurement goes to
    the tick whose window contains its time stamp; the real robots do not measure synchronously,
    so a tick gathers the camera frames of all robots within ``tick`` seconds. Ground truth
    and dead reckoning are sampled at the centre ``times[k]``; the exact instant of each
    measurement row is its ``time`` column (also :func:`measurement_times`), and the pose at any
    instant comes from the raw streams: :func:`truth_at` and :func:`dead_reckoning`. With a tick
    longer than a camera frame interval (~0.23 s) one robot can report the same target twice in
    a tick; ``meta["repeated_in_tick"]`` counts such rows.

    What goes where in the Recording: see the module docstring.

    Parameters
    ----------
    data : MrclamData
        From :func:`read_mrclam`.
    tick : float
        Window length [s], >= 1 ms.
    start, end : float, optional
        The time window [start, end) to load, on the dataset clock (seconds since
        ``data.t0_unix``); defaults: the first and the last stamp of the dataset.
        ``config["end"]`` records the end of the last whole window.

    Returns
    -------
    Recording
        The dataset on the tick grid.

    Raises
    ------
    ValueError
        Bad tick or window.
    """
    grid = TickGrid.over(data, tick, start, end)
    truth, missing = _truth_on_grid(data, grid.times)
    robot_rows, landmark_rows, spurious = _sightings(data, grid)
    bearings, ranges, robot_repeats = _pair_streams(robot_rows, "bearings", "ranges")
    lbearings, lranges, landmark_repeats = _pair_streams(
        landmark_rows, "landmark_bearings", "landmark_ranges"
    )
    n = data.n_robots
    return Recording(
        times=grid.times,
        kinds=np.full(n, "ground"),
        truth=truth,
        landmarks=np.column_stack([data.landmarks, np.zeros(len(data.landmarks))]),
        config=_config(data, grid),
        names=np.array(_names(n)),
        landmark_sigma=data.landmark_sigma,
        meta=_meta(data, grid, missing, spurious, robot_repeats, landmark_repeats),
        bearings=bearings,
        ranges=ranges,
        landmark_bearings=lbearings,
        landmark_ranges=lranges,
        odometry=_odometry_rows(data, grid.times),
        velocity_odometry=_sample_rows(data.odometry, grid, "velocity_odometry", ("v", "w")),
        truth_samples=_sample_rows(data.groundtruth, grid, "truth_samples", ("x", "y", "theta")),
    )


def _names(n: int) -> list[str]:
    return [f"Robot{k + 1}" for k in range(n)]


def _truth_on_grid(data: MrclamData, times: np.ndarray) -> tuple[np.ndarray, dict[str, int]]:
    """(T, N, 7) Vicon poses at ``times`` (NaN outside a robot's span) and, per robot name,
    the number of ticks without truth."""
    n = data.n_robots
    truth = np.empty((len(times), n, 7))
    missing = {}
    for r, name in enumerate(_names(n)):
        x, y, theta = data.truth_at(r, times).T  # NaN outside the Vicon span stays NaN
        half = 0.5 * theta
        zero = np.where(np.isnan(x), np.nan, 0.0)
        truth[:, r] = np.stack([x, y, zero, np.cos(half), zero, zero, np.sin(half)], axis=1)
        missing[name] = int(np.isnan(x).sum())
    return truth, missing


def _odometry_rows(data: MrclamData, times: np.ndarray) -> np.ndarray:
    """One ``odometry`` row per tick and robot: the dead-reckoned pose at ``times`` in each
    robot's body frame at ``times[0]`` (no encoder ticks)."""
    n, n_ticks = data.n_robots, len(times)
    odometry = np.zeros(n_ticks * n, dtype=stream_dtype("odometry"))
    odometry["tick"] = np.repeat(np.arange(n_ticks), n)
    odometry["robot"] = np.tile(np.arange(n), n_ticks)
    for r in range(n):
        dr = data.dead_reckoning(r, times, times[0])
        for c, field in enumerate(("x", "y", "theta")):
            odometry[field][r::n] = dr[:, c]
    return odometry


def _sightings(data: MrclamData, grid: TickGrid) -> tuple[np.ndarray, np.ndarray, dict]:
    """The measurements inside the grid as (6, M) columns (tick, time, observer, target,
    range, bearing), split into robot and landmark sightings (target: robot or landmark
    index), and the ``meta["spurious"]`` counts of the dropped ones."""
    codes = np.array(sorted(data.barcode_subject), dtype=np.float64)
    subjects = np.array([data.barcode_subject[int(c)] for c in codes], dtype=np.int64)
    n, n_landmarks = data.n_robots, len(data.landmark_subjects)
    robot_parts, landmark_parts = [], []
    by_robot: dict[str, int] = {}
    by_code: dict[str, int] = {}
    for r, name in enumerate(_names(n)):
        m = data.measurements[r]
        k = grid.tick_of(m[:, 0])
        inside = (k >= 0) & (k < grid.n_ticks)
        m, k = m[inside], k[inside]
        subject = _lookup(codes, subjects, m[:, 1], missing=0)
        landmark = _lookup(data.landmark_subjects, np.arange(n_landmarks), subject, missing=-1)
        is_robot = (subject >= 1) & (subject <= n) & (subject != r + 1)
        is_landmark = landmark >= 0  # landmark subjects are > n (checked by read_mrclam)
        spurious = ~(is_robot | is_landmark)
        by_robot[name] = int(spurious.sum())
        for code in m[spurious, 1].astype(np.int64):
            by_code[str(code)] = by_code.get(str(code), 0) + 1
        columns = np.stack([k, m[:, 0], np.full(len(m), r), subject - 1, m[:, 2], m[:, 3]])
        robot_parts.append(columns[:, is_robot])  # a copy: safe to reuse columns below
        columns[3] = landmark
        landmark_parts.append(columns[:, is_landmark])
    spurious_counts = {
        "total": sum(by_robot.values()),
        "by_barcode": dict(sorted(by_code.items(), key=lambda kv: int(kv[0]))),
        "by_robot": by_robot,
    }
    return (
        np.concatenate(robot_parts, axis=1),
        np.concatenate(landmark_parts, axis=1),
        (spurious_counts),
    )


def _pair_streams(columns: np.ndarray, bearing: str, ranging: str) -> tuple:
    """Row-aligned bearing and range streams from (6, M) sighting columns.

    ``columns`` rows: tick, time, observer, target, range, bearing. Returns the two record
    arrays sorted by (tick, time, observer, target) and how many rows repeat an earlier row's
    (tick, observer, target).
    """
    k, t, obs, tgt, rng, brg = columns[:, np.lexsort(columns[[3, 2, 1, 0]])]
    b_stream, r_stream = STREAMS[bearing], STREAMS[ranging]
    bearings = np.zeros(len(k), dtype=b_stream.dtype())
    ranges = np.zeros(len(k), dtype=r_stream.dtype())
    for rows, stream in ((bearings, b_stream), (ranges, r_stream)):
        rows["tick"], rows["time"] = k, t
        rows[stream.ends[0]], rows[stream.ends[1]] = obs, tgt
    bearings["azimuth"] = wrap_angle(brg)
    ranges["range"] = rng
    repeats = len(k) - len(np.unique(np.stack([k, obs, tgt], axis=1), axis=0))
    return bearings, ranges, int(repeats)


def _sample_rows(
    tables: list[np.ndarray], grid: TickGrid, name: str, values: tuple[str, ...]
) -> np.ndarray:
    """Raw samples (time, values...) per robot as stream ``name``: those inside the grid, plus
    each robot's last one before and first one after it (in the first and last tick)."""
    ticks, robots, cols = [], [], []
    for r, table in enumerate(tables):
        k = grid.tick_of(table[:, 0])
        inside = np.flatnonzero((k >= 0) & (k < grid.n_ticks))
        if len(inside):
            lo, hi = inside[0], inside[-1] + 1
        else:  # none inside: the samples on either side of the window
            lo = hi = int(np.searchsorted(k, 0))
        keep = slice(max(lo - 1, 0), min(hi + 1, len(table)))
        ticks.append(np.clip(k[keep], 0, grid.n_ticks - 1))
        robots.append(np.full(keep.stop - keep.start, r))
        cols.append(table[keep, : 1 + len(values)])
    tick, robot, col = np.concatenate(ticks), np.concatenate(robots), np.concatenate(cols)
    order = np.lexsort((robot, col[:, 0], tick))
    # Fields filled from sorted plain columns: copying packed record arrays is far slower.
    rows = np.zeros(len(order), dtype=stream_dtype(name))
    rows["tick"], rows["robot"], rows["time"] = tick[order], robot[order], col[order, 0]
    for c, field in enumerate(values, start=1):
        rows[field] = col[order, c]
    return rows


def _config(data: MrclamData, grid: TickGrid) -> dict:
    return {
        "dataset": data.name,
        "format": "MRCLAM",
        "source": data.source,
        "tick": grid.tick_us / CLOCK_TICKS_PER_S,
        "start": grid.start_us / CLOCK_TICKS_PER_S,
        "end": grid.end,
    }


def _meta(
    data: MrclamData,
    grid: TickGrid,
    missing: dict[str, int],
    spurious: dict,
    robot_repeats: int,
    landmark_repeats: int,
) -> dict:
    names = _names(data.n_robots)
    return {
        "platform": "MRCLAM differential-drive robots (kind 'ground': no MuJoCo model)",
        "t0_unix": data.t0_unix,
        "clock": "seconds since t0_unix (earliest stamp in the dataset), microsecond resolution",
        "tick_window": "tick k covers [start + k*tick, start + (k+1)*tick), whole windows "
        "only; times[k] is its centre; truth and odometry are sampled at times[k]",
        "robot_subjects": list(range(1, data.n_robots + 1)),
        "robot_barcodes": [_code_of(data, k) for k in range(1, data.n_robots + 1)],
        "landmark_subjects": [int(s) for s in data.landmark_subjects],
        "landmark_barcodes": [_code_of(data, int(s)) for s in data.landmark_subjects],
        "odometry_origin_time": float(grid.times[0]),
        "odometry_model": "zero-order-hold (v, omega) between samples, exact arc integration; "
        "at rest before the first and after the last sample",
        "odometry_ticks": "none: MRCLAM logs (v, omega), left_ticks/right_ticks are 0",
        "repeated_in_tick": {"robot": robot_repeats, "landmark": landmark_repeats},
        "spurious": spurious,
        "truth_missing_ticks": missing,
        "groundtruth_span": {
            names[r]: [float(g[0, 0]), float(g[-1, 0])] for r, g in enumerate(data.groundtruth)
        },
        "groundtruth_max_gap_s": {
            names[r]: float(np.diff(g[:, 0]).max(initial=0.0))
            for r, g in enumerate(data.groundtruth)
        },
        "groundtruth_repeats_dropped": dict(zip(names, data.groundtruth_repeats, strict=True)),
    }


def _on_clock(t: np.ndarray) -> np.ndarray:
    """Snap times to the dataset clock's microsecond resolution."""
    # Dividing the integer count by 1e6 (exact) rounds correctly: 771.873, not 771.8729999.
    return np.round(t * CLOCK_TICKS_PER_S) / CLOCK_TICKS_PER_S


def _lookup(keys: np.ndarray, values: np.ndarray, query: np.ndarray, missing: int) -> np.ndarray:
    """``values[i]`` where ``keys[i] == query`` (``keys`` sorted), else ``missing``."""
    if len(keys) == 0:
        return np.full(len(query), missing, dtype=np.int64)
    pos = np.minimum(np.searchsorted(keys, query), len(keys) - 1)
    return np.where(keys[pos] == query, values[pos], missing).astype(np.int64)


def _code_of(data: MrclamData, subject: int) -> int | None:
    codes = [b for b, s in data.barcode_subject.items() if s == subject]
    return codes[0] if codes else None


def load_mrclam(
    path: str | os.PathLike,
    tick: float = DEFAULT_TICK,
    start: float | None = None,
    end: float | None = None,
) -> Recording:
    """Load an ``MRCLAM_DatasetN`` folder or a ``.tar.xz``/``.tar.gz`` archive as a Recording.

    ``read_mrclam(path)`` followed by ``mrclam_recording(data, tick, start, end)``; see those
    for validation, the tick grid and what goes where. Poses at exact measurement instants
    come from the recording itself (:func:`truth_at`, :func:`dead_reckoning`).

    Parameters
    ----------
    path : str or os.PathLike
        The dataset folder or archive.
    tick : float
        Window length [s].
    start, end : float, optional
        The span to load [s on the dataset clock].

    Returns
    -------
    Recording
        The dataset on the tick grid.

    Raises
    ------
    FileNotFoundError
        Nothing at ``path``.
    ValueError
        Malformed data, or a bad tick or window.
    """
    return mrclam_recording(read_mrclam(path), tick=tick, start=start, end=end)


def measurement_times(rec: Recording, stream: str) -> np.ndarray:
    """Exact time [s] of each row of ``stream`` of ``rec``.

    Parameters
    ----------
    rec : Recording
        The recording.
    stream : str
        A stream name, e.g. ``"bearings"``, ``"ranges"``, ``"landmark_bearings"`` or
        ``"landmark_ranges"``.

    Returns
    -------
    numpy.ndarray
        (M,) float64: the rows' ``time`` column (the camera time stamps for MRCLAM, the tick
        times for simulated rows); the tick times for streams without one.
    """
    rows = getattr(rec, stream)
    if STREAMS[stream].has_time:
        return np.asarray(rows["time"], dtype=np.float64)
    return rec.times[rows["tick"]]


def _samples_of(rec: Recording, stream: str, robot: int) -> np.ndarray:
    rows = getattr(rec, stream)
    mine = rows[rows["robot"] == robot]
    if len(mine) == 0:
        raise ValueError(f"{stream}: no samples of robot {robot} (simulated recordings have none)")
    return mine


def truth_at(rec: Recording, robot: int, times: np.ndarray) -> np.ndarray:
    """Ground truth of ``robot`` at arbitrary ``times``, from the recording's ``truth_samples``.

    The same interpolation as :meth:`MrclamData.truth_at` (positions linear, heading on the
    circle, NaN outside the Vicon span), on the samples the recording kept.

    Parameters
    ----------
    rec : Recording
        A real-data recording (with ``truth_samples``).
    robot : int
        Robot index.
    times : numpy.ndarray
        (M,) instants [s] within the recording's window.

    Returns
    -------
    numpy.ndarray
        (M, 3) x, y, theta.

    Raises
    ------
    ValueError
        The recording holds no samples of ``robot``.
    """
    s = _samples_of(rec, "truth_samples", robot)
    return interpolate_pose(s["time"], s["x"], s["y"], s["theta"], times)


def dead_reckoning(rec: Recording, robot: int, times: np.ndarray, origin_time: float) -> np.ndarray:
    """Dead-reckoned pose of ``robot`` at arbitrary ``times``, from ``velocity_odometry``.

    The model of :meth:`MrclamData.dead_reckoning` (:func:`integrate_odometry`) on the samples
    the recording kept; ``origin_time=rec.meta["odometry_origin_time"]`` matches the
    recording's ``odometry`` stream.

    Parameters
    ----------
    rec : Recording
        A real-data recording (with ``velocity_odometry``).
    robot : int
        Robot index.
    times : numpy.ndarray
        (M,) instants [s] within the recording's window.
    origin_time : float
        The instant [s] whose body frame the poses are in (within the window).

    Returns
    -------
    numpy.ndarray
        (M, 3) x, y, theta.

    Raises
    ------
    ValueError
        The recording holds no samples of ``robot``.
    """
    s = _samples_of(rec, "velocity_odometry", robot)
    return integrate_odometry(s["time"], s["v"], s["w"], times, origin_time)
