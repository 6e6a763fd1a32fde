"""The one measurement-stream data model: :class:`Recording`.

The simulator writes it, real-data loaders produce it, and every downstream consumer
(estimator adapters, experiments, environments, rerun logging) reads it.

Conventions:

* ``times`` (T,) are the sensing tick times in seconds; every stream row refers to a tick
  index, and the pair streams carry the measurement's own instant in a ``time`` column (the
  tick's time for simulated rows, the sensor's time stamp for real data).
* ``truth`` (T, N, 7) is the world pose ``x y z qw qx qy qz`` of each robot's body frame
  (x forward, y left, z up) at each tick; quaternions in MuJoCo's w-x-y-z order. A pose is
  either finite or all NaN (truth missing, e.g. outside a motion-capture track); the NaN
  poses of each robot are counted in ``meta["truth_missing_ticks"][name]``.
* Angles are radians. Azimuth is ``atan2(y, x)`` of the target in the observer's body frame
  (counter-clockwise positive, in [-pi, pi)); elevation is the angle above the observer's
  body x-y plane, in [-pi/2, pi/2].
* The streams are the ones of :data:`teamloc.sim.registry.STREAMS`, one attribute each
  (``rec.bearings``, ``rec.odometry``, ...), every one sorted by tick.

Contract, checked on construction and load (one-line ``ValueError`` naming the stream, the
field and the allowed range): times strictly increasing and finite; every stream sorted by
tick, ticks in [0, T), robot indices in [0, N), landmark indices in [0, L), float fields
finite; truth finite but for the declared missing poses; kinds from :data:`KINDS`.

Storage: one uncompressed ``.npz`` file (``recording.npz``), no pickles. ``config`` and
``meta`` are stored as JSON text. ``save``/``load`` round-trip exactly; :meth:`Recording.load`
also reads format-1 files (no ``time`` columns: filled from the tick times, or from
``meta["measurement_times"]`` where real data kept them there).

Precision: by default every floating-point field is float64. A recording may instead hold
``truth`` and all stream floats in float32 (``precision = "float32"`` in a scenario's
``[recording]`` table) to halve the memory of long runs; ``times`` and the ``time`` columns
stay float64. One recording uses one precision throughout, the one of ``truth``.
"""

from __future__ import annotations

import bisect
import json
import os
import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.geometry import yaw_of
from teamloc.sim.registry import STREAMS
from teamloc.sim.streams import LANDMARK, PRECISIONS, ROBOT, TICK, TIME

FILENAME = "recording.npz"
FORMAT_VERSION = 2
READABLE_FORMATS = (1, 2)
# "ground": a generic differential-drive ground robot without a MuJoCo model (real data).
KINDS = ("epuck", "quadrotor", "ground")
GROUND_KINDS = ("epuck", "ground")
AIR_KINDS = ("quadrotor",)

__all__ = [
    "FILENAME",
    "FORMAT_VERSION",
    "GROUND_KINDS",
    "KINDS",
    "PRECISIONS",
    "Recording",
    "empty_stream",
    "is_ground",
    "stream_dtype",
]


def is_ground(kinds: Any) -> np.ndarray:
    """Which robots are planar ground robots (kinds in :data:`GROUND_KINDS`).

    Parameters
    ----------
    kinds : array_like of str
        Robot kinds, e.g. ``rec.kinds``.

    Returns
    -------
    numpy.ndarray
        (N,) bool.

    Examples
    --------
    >>> is_ground(["epuck", "quadrotor", "ground"]).tolist()
    [True, False, True]
    """
    return np.isin(np.asarray(kinds), GROUND_KINDS)


def stream_dtype(name: str, precision: str = "float64") -> np.dtype:
    """The record dtype of stream ``name``; ``precision="float32"`` stores its floats (but
    ``time``) in single precision (long runs: less memory, ~7 significant digits)."""
    return STREAMS[name].dtype(precision)


def empty_stream(name: str, precision: str = "float64") -> np.ndarray:
    """An empty record array of stream ``name``."""
    return STREAMS[name].empty(precision)


# The record dtypes by their historical names (float64 layout).
BEARING_DTYPE = stream_dtype("bearings")
RANGE_DTYPE = stream_dtype("ranges")
LANDMARK_BEARING_DTYPE = stream_dtype("landmark_bearings")
LANDMARK_RANGE_DTYPE = stream_dtype("landmark_ranges")
ODOMETRY_DTYPE = stream_dtype("odometry")
QUAD_ODOMETRY_DTYPE = stream_dtype("quad_odometry")

# Non-stream arrays of a Recording, in storage order.
_ARRAYS = ("times", "kinds", "truth", "landmarks", "names", "landmark_sigma")


class Recording:
    """Every sensor stream of one run, with ground truth (see the module docstring).

    Parameters
    ----------
    times : array_like
        (T,) sensing tick times [s], strictly increasing.
    kinds : array_like of str
        (N,) robot kinds, from :data:`KINDS`.
    truth : array_like
        (T, N, 7) world pose of each robot at each tick (x y z qw qx qy qz); float64 or
        float32 (the recording's precision).
    landmarks : array_like
        (L, 3) landmark positions in the world frame [m].
    config : dict, optional
        The scenario (or dataset description) as a plain dict.
    names : array_like of str, optional
        (N,) robot names (default ``<kind><index>``).
    landmark_sigma : array_like, optional
        (L, 2) standard deviation of the landmark positions (x, y) [m] (default zeros).
    meta : dict, optional
        Free-form JSON-serialisable provenance (source, dropped counts, ...).
    **streams : numpy.ndarray
        One record array per stream of :data:`teamloc.sim.registry.STREAMS` (by name; absent
        streams are empty), in the precision of ``truth``.

    Raises
    ------
    TypeError
        An unknown stream name.
    ValueError
        A broken contract (see the module docstring), naming the field.

    Examples
    --------
    >>> import numpy as np
    >>> truth = np.zeros((2, 1, 7)); truth[..., 3] = 1.0
    >>> rec = Recording(times=[0.0, 0.05], kinds=["epuck"], truth=truth, landmarks=[])
    >>> rec.n_ticks, rec.n_robots, len(rec.bearings)
    (2, 1, 0)
    """

    def __init__(
        self,
        *,
        times: Any,
        kinds: Any,
        truth: Any,
        landmarks: Any,
        config: dict[str, Any] | None = None,
        names: Any = None,
        landmark_sigma: Any = None,
        meta: dict[str, Any] | None = None,
        **streams: np.ndarray,
    ) -> None:
        unknown = sorted(set(streams) - set(STREAMS))
        if unknown:
            raise TypeError(f"Recording: unknown stream {unknown[0]!r} (streams: {list(STREAMS)})")
        # Each array is checked for its kind and number of dimensions before it is converted,
        # so that a foreign array (a record array as times, a 0-d array as names) is a
        # ValueError naming the field, not a TypeError of the conversion.
        self.times = _numbers("times", times, 1).astype(np.float64)
        self.kinds = _strings("kinds", kinds).astype("<U16")
        self.truth = _numbers("truth", truth, 3)
        if self.truth.dtype not in (np.float64, np.float32):
            self.truth = self.truth.astype(np.float64)
        landmarks = _numbers("landmarks", landmarks, None).astype(np.float64)
        if landmarks.size % 3:
            raise ValueError(f"Recording.landmarks: shape (L, 3), got {landmarks.shape}")
        self.landmarks = landmarks.reshape(-1, 3)
        if names is None:
            names = [f"{k}{i}" for i, k in enumerate(self.kinds)]
        self.names = np.asarray([str(n) for n in _strings("names", names)], dtype=str)  # no cut
        if landmark_sigma is None:
            landmark_sigma = np.zeros((len(self.landmarks), 2))
        self.landmark_sigma = _numbers("landmark_sigma", landmark_sigma, 2).astype(np.float64)
        self.config = {} if config is None else config
        self.meta = {} if meta is None else meta
        for name in ("config", "meta"):
            if not isinstance(getattr(self, name), dict):
                kind = type(getattr(self, name)).__name__
                raise ValueError(f"Recording.{name}: must be a dict, got {kind}")
        for name, stream in STREAMS.items():
            arr = streams.get(name)
            setattr(self, name, _as_stream(name, stream.empty() if arr is None else arr, self))
        _check_contract(self)

    def replace(self, **changes: Any) -> Recording:
        """A copy with some fields or streams replaced (validated like a new recording).

        Parameters
        ----------
        **changes
            Constructor arguments to change: ``times``, ``kinds``, ``truth``, ``landmarks``,
            ``config``, ``names``, ``landmark_sigma``, ``meta`` or a stream's name.

        Returns
        -------
        Recording

        Examples
        --------
        >>> import numpy as np
        >>> truth = np.zeros((2, 1, 7)); truth[..., 3] = 1.0
        >>> rec = Recording(times=[0.0, 0.05], kinds=["epuck"], truth=truth, landmarks=[])
        >>> rec.replace(names=["alpha"]).names.tolist(), rec.names.tolist()
        (['alpha'], ['epuck0'])
        """
        kwargs: dict[str, Any] = {
            "times": self.times,
            "kinds": self.kinds,
            "truth": self.truth,
            "landmarks": self.landmarks,
            "config": self.config,
            "names": self.names,
            "landmark_sigma": self.landmark_sigma,
            "meta": self.meta,
            **self.streams,
        }
        unknown = sorted(set(changes) - set(kwargs))
        if unknown:
            raise TypeError(f"Recording.replace: unknown field {unknown[0]!r}")
        kwargs.update(changes)
        return Recording(**kwargs)

    # --- sizes -------------------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        """N, the number of robots."""
        return len(self.kinds)

    @property
    def n_ticks(self) -> int:
        """T, the number of sensing ticks."""
        return len(self.times)

    @property
    def n_landmarks(self) -> int:
        """L, the number of landmarks."""
        return len(self.landmarks)

    @property
    def precision(self) -> str:
        """``"float64"`` or ``"float32"``: the storage precision of truth and the streams."""
        return str(self.truth.dtype)

    @property
    def streams(self) -> dict[str, np.ndarray]:
        """Every stream by name, in registry order."""
        return {name: getattr(self, name) for name in STREAMS}

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the recording by name (the non-stream ones, then the streams)."""
        return {**{name: getattr(self, name) for name in _ARRAYS}, **self.streams}

    @property
    def nbytes(self) -> int:
        """Memory held by the arrays [bytes]."""
        return sum(a.nbytes for a in self.arrays().values())

    # --- derived views -----------------------------------------------------------------
    def yaw(self) -> np.ndarray:
        """(T, N) true heading (rotation about world z) of each robot, in [-pi, pi)."""
        return yaw_of(self.truth[..., 3:7])

    def at_tick(self, name: str, tick: int) -> np.ndarray:
        """Rows of stream ``name`` at one tick (a slice: streams are sorted by tick).

        Parameters
        ----------
        name : str
            Stream name.
        tick : int
            Tick index.

        Returns
        -------
        numpy.ndarray
            The rows (a view).
        """
        arr = getattr(self, name)
        # bisect on the field view: np.searchsorted would copy the strided field first (a
        # copy of the whole stream per call).
        ticks = arr["tick"]
        lo = bisect.bisect_left(ticks, tick)
        return arr[lo : bisect.bisect_left(ticks, tick + 1, lo)]

    # --- storage -----------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``path``: a ``.npz`` file, or a directory that gets ``recording.npz``
        (an existing directory always does, whatever its name, as :meth:`load` reads it).
        Missing folders are created. The file is written under a temporary name of this
        process in the same folder and renamed when complete: a failed or concurrent save
        never leaves a partial file under the final name.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        path = Path(path)
        if path.is_dir() or path.suffix != ".npz":
            path.mkdir(parents=True, exist_ok=True)
            path = path / FILENAME
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()
        arrays["config_json"] = np.array(json.dumps(self.config, sort_keys=True))
        arrays["meta_json"] = np.array(json.dumps(self.meta, sort_keys=True))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        write_npz(path, arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Recording:
        """Read a recording saved by :meth:`save` (file or directory), format 1 or 2.

        Raises
        ------
        FileNotFoundError
            Nothing at ``path``.
        ValueError
            An unknown format version, or a broken contract.
        """
        path = Path(path)
        if path.is_dir():
            path = path / FILENAME
        if not path.is_file():
            raise FileNotFoundError(f"no recording at {path}")
        try:
            kwargs, version = _read_npz(path)
        except _UNREADABLE as exc:
            # Truncated, empty, bit-flipped or foreign files: name the file, not the zip layer.
            reason = str(exc) or type(exc).__name__
            raise ValueError(f"{path}: not a readable teamloc recording ({reason})") from None
        if version == 1:
            _upgrade_format1(kwargs)
        return cls(**kwargs)

    def equals(self, other: Recording) -> bool:
        """Exact equality of every array (dtype, shape, bytes) and of config/meta."""
        mine, theirs = self.arrays(), other.arrays()
        for name, a in mine.items():
            b = theirs[name]
            if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
                return False
        return self.config == other.config and self.meta == other.meta

    def summary(self) -> dict[str, Any]:
        """Counts and spans, for ``teamloc info``: robots per kind, landmarks, ticks,
        duration [s], the rows of every stream, memory [MB]."""
        kinds, counts = np.unique(self.kinds, return_counts=True)
        out: dict[str, Any] = {
            "robots": {str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
            "landmarks": self.n_landmarks,
            "ticks": self.n_ticks,
            "duration_s": float(self.times[-1] - self.times[0]) if self.n_ticks else 0.0,
        }
        out.update({name: len(rows) for name, rows in self.streams.items()})
        out["memory_MB"] = round(self.nbytes / 1e6, 3)
        return out

    def __repr__(self) -> str:
        rows = ", ".join(f"{k}={len(v)}" for k, v in self.streams.items() if len(v))
        return (
            f"Recording({self.n_ticks} ticks, {self.n_robots} robots, "
            f"{self.n_landmarks} landmarks, {self.precision}; {rows or 'no rows'})"
        )


# --- the contract ---------------------------------------------------------------------------
def _array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value)``; ragged or unconvertible input is a ValueError naming the field."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"Recording.{name}: not an array (ragged rows or objects)") from None


def _numbers(name: str, value: Any, ndim: int | None) -> np.ndarray:
    """``value`` as an array of real numbers with ``ndim`` dimensions (None: any)."""
    arr = _array(name, value)
    if arr.dtype.kind not in "biuf" or (ndim is not None and arr.ndim != ndim):
        want = "an array" if ndim is None else f"a {ndim}-d array"
        raise ValueError(
            f"Recording.{name}: {want} of real numbers, got dtype {arr.dtype} shape {arr.shape}"
        )
    return arr


def _strings(name: str, value: Any) -> np.ndarray:
    """``value`` as a 1-d array of strings (an empty one of any dtype)."""
    arr = _array(name, value)
    if arr.ndim != 1 or (arr.size and arr.dtype.kind not in "USO"):
        raise ValueError(
            f"Recording.{name}: a 1-d array of strings, got dtype {arr.dtype} shape {arr.shape}"
        )
    return arr if arr.size else np.zeros(0, dtype="<U1")  # an empty record array: no strings


def _as_stream(name: str, arr: Any, rec: Recording) -> np.ndarray:
    """``arr`` as stream ``name`` in the recording's precision (an empty array of another
    layout with the same fields is converted)."""
    arr = _array(name, arr)
    if arr.ndim != 1:
        raise ValueError(f"Recording.{name}: a 1-d record array, got shape {arr.shape}")
    dtype = STREAMS[name].dtype(rec.precision)
    if arr.dtype == dtype:
        return arr
    if len(arr) == 0 and arr.dtype.names == dtype.names:
        return arr.astype(dtype)
    raise ValueError(
        f"Recording.{name}: dtype {arr.dtype} is not {dtype} "
        f"(the {rec.precision} layout, as for truth)"
    )


def _check_contract(rec: Recording) -> None:
    """Raise ``ValueError`` naming the first broken rule (vectorised checks only)."""
    _check_shapes(rec)
    _check_truth(rec)
    bounds = {TICK: rec.n_ticks, ROBOT: rec.n_robots, LANDMARK: rec.n_landmarks}
    for name, stream in STREAMS.items():
        _check_stream(name, getattr(rec, name), stream, bounds)


def _check_shapes(rec: Recording) -> None:
    t, n = rec.n_ticks, rec.n_robots
    if rec.truth.shape != (t, n, 7):
        raise ValueError(f"Recording.truth: shape {rec.truth.shape}, expected {(t, n, 7)}")
    if not np.isfinite(rec.times).all():
        raise ValueError("Recording.times: must be finite")
    if t > 1 and not np.all(np.diff(rec.times) > 0):
        raise ValueError("Recording.times: must be strictly increasing")
    if rec.names.shape != (n,):
        raise ValueError(f"Recording.names: one name per robot, {rec.names.shape} for {n}")
    if rec.landmark_sigma.shape != (rec.n_landmarks, 2):
        raise ValueError("Recording.landmark_sigma: shape must be (L, 2)")
    if not (np.isfinite(rec.landmarks).all() and np.isfinite(rec.landmark_sigma).all()):
        raise ValueError("Recording.landmarks: positions and sigmas must be finite")
    bad = [str(k) for k in rec.kinds if k not in KINDS]
    if bad:
        raise ValueError(f"Recording.kinds: unknown kind {bad[0]!r}, allowed {KINDS}")


def _check_truth(rec: Recording) -> None:
    """Poses finite, or all NaN where ``meta["truth_missing_ticks"]`` says truth is missing."""
    missing = ~np.isfinite(rec.truth).all(axis=2)
    if missing.any():  # only the few poses without truth are looked at closely
        t, r = np.nonzero(missing)
        partial = ~np.isnan(rec.truth[t, r]).all(axis=1)
        if partial.any():
            k = int(np.argmax(partial))
            raise ValueError(
                f"Recording.truth[{t[k]}, {r[k]}]: a pose is finite or all NaN (missing), "
                f"got {rec.truth[t[k], r[k]]}"
            )
    declared = rec.meta.get("truth_missing_ticks", {})
    if not isinstance(declared, dict) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in declared.values()
    ):
        raise ValueError(
            "Recording.meta['truth_missing_ticks']: must map robot names to tick counts"
        )
    counts = missing.sum(axis=0)
    for r in np.flatnonzero(counts != [declared.get(str(nm), 0) for nm in rec.names]):
        name = str(rec.names[r])
        raise ValueError(
            f"Recording.truth: robot {name} has {counts[r]} ticks without truth, "
            f"meta['truth_missing_ticks'] declares {declared.get(name, 0)}"
        )


def _check_stream(name: str, arr: np.ndarray, stream: Any, bounds: dict[str, int]) -> None:
    if len(arr) == 0:
        return
    tick = arr["tick"]
    back = np.flatnonzero(tick[1:] < tick[:-1])
    if len(back):
        k = int(back[0]) + 1
        raise ValueError(
            f"Recording.{name}.tick: rows must be sorted by tick, row {k} has tick "
            f"{tick[k]} after {tick[k - 1]}"
        )
    for field, kind in stream.index.items():
        values, bound = arr[field], bounds[kind]
        lo, hi = values.min(), values.max()
        if lo < 0 or hi >= bound:
            bad = lo if lo < 0 else hi
            raise ValueError(
                f"Recording.{name}.{field}: {bad} is outside [0, {bound}) ({kind} indices)"
            )
    for field in stream.value_fields:
        ok = np.isfinite(arr[field])
        if not ok.all():
            k = int(np.argmin(ok))
            raise ValueError(
                f"Recording.{name}.{field}: row {k} is {arr[field][k]}, values must be finite"
            )


# --- format 1 -------------------------------------------------------------------------------
# Where format 1 kept real data's measurement instants: meta["measurement_times"][key].
_FORMAT1_TIME_KEYS = {
    "bearings": "robot",
    "ranges": "robot",
    "landmark_bearings": "landmark",
    "landmark_ranges": "landmark",
}


def _read_npz(path: Path) -> tuple[dict[str, Any], int]:
    """The arrays, config and meta of a recording file, and its format version."""
    try:
        z = np.load(path, allow_pickle=False)
    except ValueError:  # not numpy's format at all (numpy's message suggests unpickling)
        raise ValueError(f"{path}: not a .npz archive, so not a teamloc recording") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: a single array, not a teamloc recording (.npz archive)")
    with z:
        if "format_version" not in z.files:
            raise ValueError(f"{path}: no format_version entry: not a teamloc recording")
        v = z["format_version"]
        if v.shape != () or v.dtype.kind not in "iu":
            raise ValueError(f"{path}: format_version must be an integer, got {v.dtype} {v.shape}")
        version = int(v)
        if version not in READABLE_FORMATS:
            raise ValueError(f"{path}: recording format {version}, readable: {READABLE_FORMATS}")
        missing = [k for k in _REQUIRED if k not in z.files]
        if missing:
            raise ValueError(f"{path}: not a readable teamloc recording (no {missing[0]} entry)")
        kwargs: dict[str, Any] = {k: z[k] for k in (*_ARRAYS, *STREAMS) if k in z.files}
        config, meta = (_json_object(path, k, z[k]) for k in ("config_json", "meta_json"))
    kwargs["config"], kwargs["meta"] = config, meta
    return kwargs, version


# What reading a damaged zip raises besides ValueError: truncated or bit-flipped files
# (OSError, EOFError, BadZipFile, zlib.error, a member listed but absent: KeyError), a
# flipped flag or method field (RuntimeError: "encrypted, password required";
# NotImplementedError: an unknown compression method) and a .npy header that declares an
# array of terabytes (MemoryError when numpy allocates it before reading), a .npy header cut
# inside its dict (tokenize.TokenError from numpy's header parser).
_UNREADABLE = (OSError, EOFError, KeyError, RuntimeError, NotImplementedError, MemoryError)
_UNREADABLE += (zipfile.BadZipFile, zlib.error, tokenize.TokenError)

# Entries every readable file has (names and landmark_sigma have defaults, absent streams
# are empty).
_REQUIRED = ("times", "kinds", "truth", "landmarks", "config_json", "meta_json")


def _json_object(path: Path, key: str, entry: np.ndarray) -> dict[str, Any]:
    """The JSON object stored as the text of ``entry`` (a 0-d string array)."""
    if entry.shape != () or entry.dtype.kind != "U":
        raise ValueError(f"{path}: {key} must be JSON text, got {entry.dtype} {entry.shape}")
    try:
        value = json.loads(str(entry))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {key} is not valid JSON ({e})") from None
    except RecursionError:
        raise ValueError(f"{path}: {key} is nested too deeply to be read") from None
    if not isinstance(value, dict):
        kind = type(value).__name__
        raise ValueError(f"{path}: config_json and meta_json must be JSON objects, {key}: {kind}")
    return value


def _upgrade_format1(kwargs: dict[str, Any]) -> None:
    """Add the ``time`` column to format-1 streams (from ``meta["measurement_times"]``
    where present, else the tick times) and drop that meta entry, in place."""
    meta = kwargs["meta"]
    kept = meta.pop("measurement_times", {})
    if not isinstance(kept, dict):
        raise ValueError("Recording.meta['measurement_times']: must be a JSON object")
    truth, times = kwargs["truth"], kwargs["times"]
    precision = str(truth.dtype) if truth.dtype in (np.float32, np.float64) else "float64"
    for name, stream in STREAMS.items():
        old = kwargs.get(name)
        new_dtype = stream.dtype(precision)
        # Only a 1-d record array of the format-1 layout is upgraded; anything else is left
        # as it is for the constructor to report.
        if (
            old is None
            or not stream.has_time
            or old.ndim != 1
            or not old.dtype.names
            or TIME in old.dtype.names
            or not set(old.dtype.names) <= set(new_dtype.names)
        ):
            continue
        new = np.zeros(len(old), dtype=new_dtype)
        for field in old.dtype.names:
            new[field] = old[field]
        t = kept.get(_FORMAT1_TIME_KEYS.get(name, ""))
        if t is None:
            # Ticks outside the recording get NaN; the contract then names the tick.
            # Times that are not a 1-d array of numbers are left for the constructor to name.
            new[TIME] = np.nan
            if times.ndim == 1 and times.dtype.kind in "biuf":
                tick = old["tick"]
                ok = (tick >= 0) & (tick < len(times))
                new[TIME][ok] = times[tick[ok]]
        else:
            try:
                t = np.asarray(t, dtype=np.float64)
            except (TypeError, ValueError):
                t = None
            if t is None or t.shape != (len(old),):
                raise ValueError(
                    f"Recording.meta['measurement_times']: {name} needs {len(old)} numbers"
                )
            new[TIME] = t
        kwargs[name] = new


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to the ``.npz`` file ``path`` (the file ``np.savez`` writes) under a
    temporary name of this process in the same folder, renamed when complete: a failed or
    concurrent write never leaves a partial file under the final name, nor touches a user's
    file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        _write_npz(tmp, arrays)
        os.replace(tmp, path)
    finally:
        if tmp.exists():  # a failed write (a full disk) leaves nothing behind
            tmp.unlink()


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez(path, **arrays)``, the same file, without copying the arrays.

    ``np.savez`` copies each array through 16 MiB ``bytes`` blocks on their way into the zip
    entry; blocks of that size come from the C heap (glibc raises its mmap threshold to 32 MiB
    once the world's stream chunks are freed), and a fragmented heap keeps them resident: a
    600 s run's save left ~15 MB behind. Here each C-contiguous array goes in as a byte view
    of itself (the header is the same version 1.0 header ``np.save`` writes).
    """
    with zipfile.ZipFile(path, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as z:
        for key, value in arrays.items():
            a = np.asanyarray(value)
            with z.open(key + ".npy", "w", force_zip64=True) as fid:
                if not a.flags.c_contiguous or a.dtype.hasobject:
                    np.lib.format.write_array(fid, a, allow_pickle=False)
                    continue
                np.lib.format.write_array_header_1_0(
                    fid, np.lib.format.header_data_from_array_1_0(a)
                )
                if a.size:
                    fid.write(memoryview(a.reshape(-1).view(np.uint8)))
