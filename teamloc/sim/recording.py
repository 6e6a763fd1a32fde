"""The one measurement-stream data model: :class:`Recording`.

The simulator writes it, real-data loaders produce it, and every downstream consumer
(estimator adapters, experiments, environments, rerun logging) reads it.

Conventions (see DESIGN.md):

* ``times`` (T,) are the sensing tick times in seconds; every stream refers to a tick index.
* ``truth`` (T, N, 7) is the world pose ``x y z qw qx qy qz`` of each robot's body frame
  (x forward, y left, z up) at each tick; quaternions in MuJoCo's w-x-y-z order.
* Angles are radians. Azimuth is ``atan2(y, x)`` of the target in the observer's body frame
  (counter-clockwise positive, in [-pi, pi)); elevation is the angle above the observer's
  body x-y plane, in [-pi/2, pi/2].
* ``odometry`` holds, for ground robots, cumulative wheel-encoder ticks and the pose
  dead-reckoned from them in the robot's own start frame (x, y, theta).
* ``quad_odometry`` holds, for quadrotors, the pose integrated from noisy body velocities in
  the quadrotor's start frame (x, y, z, yaw).

Storage: one uncompressed ``.npz`` file (``recording.npz``), no pickles. ``config`` and
``meta`` are stored as JSON text. ``save``/``load`` round-trip exactly.

Precision: by default every floating-point field is float64. A recording may instead hold
``truth`` and all stream floats in float32 (``precision = "float32"`` in a scenario's
``[recording]`` table) to halve the memory of long runs; ``times`` stay float64. One
recording uses one precision throughout, the one of ``truth``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.geometry import yaw_of

FILENAME = "recording.npz"
FORMAT_VERSION = 1

BEARING_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("observer", np.int16),
        ("target", np.int16),
        ("azimuth", np.float64),
        ("elevation", np.float64),
    ]
)
RANGE_DTYPE = np.dtype(
    [("tick", np.int32), ("i", np.int16), ("j", np.int16), ("range", np.float64)]
)
LANDMARK_BEARING_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("observer", np.int16),
        ("landmark", np.int16),
        ("azimuth", np.float64),
        ("elevation", np.float64),
    ]
)
LANDMARK_RANGE_DTYPE = np.dtype(
    [("tick", np.int32), ("observer", np.int16), ("landmark", np.int16), ("range", np.float64)]
)
ODOMETRY_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("robot", np.int16),
        ("left_ticks", np.int32),
        ("right_ticks", np.int32),
        ("x", np.float64),
        ("y", np.float64),
        ("theta", np.float64),
    ]
)
QUAD_ODOMETRY_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("robot", np.int16),
        ("x", np.float64),
        ("y", np.float64),
        ("z", np.float64),
        ("yaw", np.float64),
    ]
)

PRECISIONS = ("float64", "float32")


def _with_floats(dtype: np.dtype, float_type: type) -> np.dtype:
    return np.dtype([(n, float_type if dtype[n].kind == "f" else dtype[n]) for n in dtype.names])


_STREAMS: dict[str, np.dtype] = {
    "bearings": BEARING_DTYPE,
    "ranges": RANGE_DTYPE,
    "landmark_bearings": LANDMARK_BEARING_DTYPE,
    "landmark_ranges": LANDMARK_RANGE_DTYPE,
    "odometry": ODOMETRY_DTYPE,
    "quad_odometry": QUAD_ODOMETRY_DTYPE,
}
KINDS = ("epuck", "quadrotor")


def stream_dtype(name: str, precision: str = "float64") -> np.dtype:
    """The record dtype of a stream; ``precision="float32"`` stores its floating-point fields
    in single precision (long runs: half the memory, ~7 significant digits)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    base = _STREAMS[name]
    return base if precision == "float64" else _with_floats(base, np.float32)


def empty_stream(name: str, precision: str = "float64") -> np.ndarray:
    """An empty record array of the named stream's dtype."""
    return np.zeros(0, dtype=stream_dtype(name, precision))


@dataclass(eq=False)
class Recording:
    """Every sensor stream of one run, with ground truth.

    Attributes:
        times: (T,) sensing tick times [s], strictly increasing.
        kinds: (N,) robot kinds, ``"epuck"`` or ``"quadrotor"``.
        truth: (T, N, 7) world pose of each robot at each tick (x y z qw qx qy qz).
        landmarks: (L, 3) landmark positions in the world frame [m].
        bearings: record array (tick, observer, target, azimuth, elevation).
        ranges: record array (tick, i, j, range); one row per measured pair, ``i < j``
            for symmetric (two-way) ranging.
        landmark_bearings: record array (tick, observer, landmark, azimuth, elevation).
        odometry: record array (tick, robot, left_ticks, right_ticks, x, y, theta), ground
            robots only; pose dead-reckoned in the robot's start frame.
        config: the scenario (or dataset description) as a plain dict.
        names: (N,) robot names.
        landmark_ranges: record array (tick, observer, landmark, range) (real data; the
            simulator leaves it empty).
        landmark_sigma: (L, 2) standard deviation of the landmark positions (x, y) [m]
            (zero when landmarks are known exactly).
        quad_odometry: record array (tick, robot, x, y, z, yaw), quadrotors only.
        meta: free-form JSON-serialisable provenance (source, dropped counts, ...).
    """

    times: np.ndarray
    kinds: np.ndarray
    truth: np.ndarray
    landmarks: np.ndarray
    bearings: np.ndarray
    ranges: np.ndarray
    landmark_bearings: np.ndarray
    odometry: np.ndarray
    config: dict[str, Any]
    names: np.ndarray | None = None
    landmark_ranges: np.ndarray = field(default_factory=lambda: empty_stream("landmark_ranges"))
    landmark_sigma: np.ndarray | None = None
    quad_odometry: np.ndarray = field(default_factory=lambda: empty_stream("quad_odometry"))
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64)
        self.kinds = np.asarray(self.kinds, dtype="<U16")
        self.truth = np.asarray(self.truth)
        if self.truth.dtype not in (np.float64, np.float32):
            self.truth = self.truth.astype(np.float64)
        precision = str(self.truth.dtype)
        self.landmarks = np.asarray(self.landmarks, dtype=np.float64).reshape(-1, 3)
        n = len(self.kinds)
        if self.names is None:
            self.names = np.array([f"{k}{i}" for i, k in enumerate(self.kinds)], dtype="<U32")
        self.names = np.asarray(self.names, dtype="<U32")
        if self.landmark_sigma is None:
            self.landmark_sigma = np.zeros((len(self.landmarks), 2))
        self.landmark_sigma = np.asarray(self.landmark_sigma, dtype=np.float64)
        for name in _STREAMS:
            arr = np.asarray(getattr(self, name))
            dtype = stream_dtype(name, precision)
            if arr.dtype != dtype:
                if len(arr) == 0 and arr.dtype.names == dtype.names:
                    arr = arr.astype(dtype)
                else:
                    raise ValueError(
                        f"Recording.{name}: dtype {arr.dtype} is not {dtype} "
                        f"(the {precision} layout, as for truth)"
                    )
            setattr(self, name, arr)
        t = len(self.times)
        if self.truth.shape != (t, n, 7):
            raise ValueError(f"Recording.truth: shape {self.truth.shape}, expected {(t, n, 7)}")
        if t > 1 and not np.all(np.diff(self.times) > 0):
            raise ValueError("Recording.times: must be strictly increasing")
        if len(self.names) != n:
            raise ValueError("Recording.names: one name per robot")
        if self.landmark_sigma.shape != (len(self.landmarks), 2):
            raise ValueError("Recording.landmark_sigma: shape must be (L, 2)")
        bad = [k for k in self.kinds if k not in KINDS]
        if bad:
            raise ValueError(f"Recording.kinds: unknown kind {bad[0]!r}")

    # --- sizes -------------------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        return len(self.kinds)

    @property
    def n_ticks(self) -> int:
        return len(self.times)

    @property
    def n_landmarks(self) -> int:
        return len(self.landmarks)

    @property
    def precision(self) -> str:
        """``"float64"`` or ``"float32"``: the storage precision of truth and the streams."""
        return str(self.truth.dtype)

    @property
    def nbytes(self) -> int:
        """Memory held by the arrays [bytes]."""
        return sum(
            getattr(self, f.name).nbytes
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        )

    # --- derived views -----------------------------------------------------------------
    def yaw(self) -> np.ndarray:
        """(T, N) true heading (rotation about world z) of each robot, in [-pi, pi)."""
        return yaw_of(self.truth[..., 3:7])

    def at_tick(self, name: str, tick: int) -> np.ndarray:
        """Rows of stream ``name`` at one tick (streams are sorted by tick)."""
        arr = getattr(self, name)
        lo, hi = np.searchsorted(arr["tick"], [tick, tick + 1])
        return arr[lo:hi]

    # --- storage -----------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``path`` (a ``.npz`` file, or a directory that gets ``recording.npz``)."""
        path = Path(path)
        if path.suffix != ".npz":
            path.mkdir(parents=True, exist_ok=True)
            path = path / FILENAME
        arrays = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }
        arrays["config_json"] = np.array(json.dumps(self.config, sort_keys=True))
        arrays["meta_json"] = np.array(json.dumps(self.meta, sort_keys=True))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Recording:
        """Read a recording saved by :meth:`save` (file or directory)."""
        path = Path(path)
        if path.is_dir():
            path = path / FILENAME
        if not path.is_file():
            raise FileNotFoundError(f"no recording at {path}")
        with np.load(path, allow_pickle=False) as z:
            version = int(z["format_version"]) if "format_version" in z else -1
            if version != FORMAT_VERSION:
                raise ValueError(f"{path}: recording format {version}, expected {FORMAT_VERSION}")
            kwargs: dict[str, Any] = {f.name: z[f.name] for f in fields(cls) if f.name in z.files}
            kwargs["config"] = json.loads(str(z["config_json"]))
            kwargs["meta"] = json.loads(str(z["meta_json"]))
        return cls(**kwargs)

    def equals(self, other: Recording) -> bool:
        """Exact equality of every array and of config/meta."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
                    return False
            elif a != b:
                return False
        return True

    def summary(self) -> dict[str, Any]:
        """Counts and spans, for ``teamloc info``."""
        kinds, counts = np.unique(self.kinds, return_counts=True)
        return {
            "robots": {str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
            "landmarks": self.n_landmarks,
            "ticks": self.n_ticks,
            "duration_s": float(self.times[-1] - self.times[0]) if self.n_ticks else 0.0,
            "bearings": len(self.bearings),
            "ranges": len(self.ranges),
            "landmark_bearings": len(self.landmark_bearings),
            "landmark_ranges": len(self.landmark_ranges),
            "odometry": len(self.odometry),
            "quad_odometry": len(self.quad_odometry),
            "memory_MB": round(self.nbytes / 1e6, 3),
        }
