"""Fuzzing ``Recording.load``: damaged and foreign ``.npz`` files either load (as a recording
that keeps its contract) or raise ``ValueError``; a path with nothing there raises
``FileNotFoundError``.

Three kinds of case: real recordings (the format-1 test files and their format-2 saves) with
their entries mutated and saved again - arrays of other shapes, dtypes and values, entries
dropped or added, broken version and JSON entries -, the same files with their bytes damaged,
and foreign files (random bytes, single ``.npy`` arrays, zips of other things).
"""

from __future__ import annotations

import io
import json
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from teamloc.sim.recording import Recording
from teamloc.sim.registry import STREAMS

BOUNDARY = "recording"
DATA = Path(__file__).resolve().parents[1] / "sim" / "data"
FORMAT1 = [DATA / "format1_sim.npz", DATA / "format1_mrclam.npz"]


def _entries(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _format2(path: Path) -> dict[str, np.ndarray]:
    buf = io.BytesIO()
    rec = Recording.load(path)
    arrays = rec.arrays()
    arrays["config_json"] = np.array(json.dumps(rec.config))
    arrays["meta_json"] = np.array(json.dumps(rec.meta))
    arrays["format_version"] = np.array(2)
    np.savez(buf, **arrays)
    buf.seek(0)
    with np.load(buf) as z:
        return {k: z[k] for k in z.files}


BASES = [_entries(p) for p in FORMAT1] + [_format2(p) for p in FORMAT1]
KEYS = sorted({k for base in BASES for k in base})

# Array dtypes a foreign or damaged entry may have: the streams' own record layouts (both
# formats), plain numbers, strings, booleans, complex.
RECORD_DTYPES = sorted(
    {base[k].dtype for base in BASES for k in STREAMS if k in base}, key=lambda d: str(d)
)
PLAIN_DTYPES = [np.float64, np.float32, np.int64, np.int16, np.uint64, np.bool_, np.complex128]
PLAIN_DTYPES += [np.dtype("<U8"), np.dtype("S4")]
JUNK_ARRAYS = hnp.arrays(
    dtype=st.sampled_from(RECORD_DTYPES + [np.dtype(d) for d in PLAIN_DTYPES]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5),
)
JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner),
    max_leaves=10,
)


@st.composite
def meta_json(draw) -> str:
    """Meta that the loader reads (truth_missing_ticks, measurement_times) with odd values."""
    keys = st.sampled_from(["truth_missing_ticks", "measurement_times", "source"])
    meta = draw(st.dictionaries(keys, JSON, max_size=3))
    if draw(st.booleans()):
        robots = st.sampled_from(["epuck0", "Robot1", "quadrotor3"])
        counts = JSON | st.integers(-2, 50)
        meta["truth_missing_ticks"] = draw(st.dictionaries(robots, counts, max_size=3))
    return json.dumps(meta)


@st.composite
def stream_change(draw, entries: dict[str, np.ndarray]) -> None:
    """Damage the values of one stream in place: an index out of range, rows out of order,
    a NaN or infinite value."""
    names = [k for k in STREAMS if k in entries and entries[k].ndim == 1 and len(entries[k])]
    names = [k for k in names if entries[k].dtype.names]
    if not names:
        return
    name = draw(st.sampled_from(names))
    rows = entries[name].copy()
    field = draw(st.sampled_from(rows.dtype.names))
    k = draw(st.integers(0, len(rows) - 1))
    if rows.dtype[field].kind == "f":
        rows[field][k] = draw(
            st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -0.0])
            | st.floats(-1e6, 1e6, width=rows.dtype[field].itemsize * 8)
        )
    else:
        info = np.iinfo(rows.dtype[field])
        rows[field][k] = draw(st.sampled_from([-1, info.min, info.max, 1000, 5, 0, 1]))
    if draw(st.booleans()):
        rows = rows[::-1]
    entries[name] = rows


@st.composite
def fewer_rows(draw, entries: dict[str, np.ndarray]) -> None:
    """Keep a subset of one stream's rows, in order (a valid recording stays valid)."""
    names = [k for k in STREAMS if k in entries and entries[k].ndim == 1]
    if names:
        name = draw(st.sampled_from(names))
        rows = entries[name]
        keep = draw(st.lists(st.booleans(), min_size=len(rows), max_size=len(rows)))
        entries[name] = rows[np.array(keep, dtype=bool)] if len(rows) else rows


OPS = ["values", "values", "fewer", "fewer", "array", "drop", "slice", "version", "json", "add"]
VERSIONS = st.sampled_from([0, 1, 2, 3, -1, 2**62, 2.0, 2.5, math.nan, math.inf, "2", b"2", True])


@st.composite
def mutated(draw) -> dict[str, np.ndarray]:
    """A real recording's entries with 1-3 mutations."""
    entries = dict(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.sampled_from([1, 1, 2, 3]))):
        key = draw(st.sampled_from(KEYS))
        op = draw(st.sampled_from(OPS))
        if op == "fewer":
            draw(fewer_rows(entries))
        elif op == "values":
            draw(stream_change(entries))
        elif op == "array":
            entries[key] = draw(JUNK_ARRAYS)
        elif op == "drop":
            entries.pop(key, None)
        elif op == "slice" and key in entries and entries[key].ndim:
            # One row fewer or more than the other arrays agree on.
            a = entries[key]
            entries[key] = a[:-1] if draw(st.booleans()) else np.concatenate([a, a[:1]])
        elif op == "version":
            entries["format_version"] = np.array(draw(VERSIONS | st.just([2, 2])))
        elif op == "json":
            which = draw(st.sampled_from(["config_json", "meta_json"]))
            deep = st.sampled_from(["[" * 100_000, '{"a": ' * 50_000])  # RecursionError
            text = meta_json() | JSON.map(json.dumps) | st.text(max_size=20) | deep
            entries[which] = np.array(draw(text))
        else:
            entries[draw(st.text(min_size=1, max_size=8).filter(str.isidentifier))] = draw(
                JUNK_ARRAYS
            )
    return entries


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("recording_fuzz")


def _check(fuzz, path: Path) -> None:
    """The property; a recording that loads keeps the contract it is checked against, so it
    saves and loads back equal."""
    rec = fuzz(BOUNDARY, lambda: Recording.load(path), quiet=True)
    if isinstance(rec, BaseException):
        return
    again = Recording.load(rec.save(path.with_name("again.npz")))
    assert again.equals(rec)


def _changed(base: int, drop: tuple[str, ...] = (), **entries) -> dict[str, np.ndarray]:
    """``BASES[base]`` (0, 1: format 1; 2, 3: format 2) with entries dropped or replaced."""
    out = {k: v for k, v in BASES[base].items() if k not in drop}
    out.update({k: np.asarray(v) for k, v in entries.items()})
    return out


def _ticks_shifted(base: int, stream: str, tick: int) -> dict[str, np.ndarray]:
    rows = BASES[base][stream].copy()
    rows["tick"][-1] = tick
    return _changed(base, **{stream: rows})


# Found by this fuzzer, each an undocumented exception before the fix: a missing entry
# (KeyError, or TypeError from the constructor), a record array as times (TypeError), a 0-d
# names entry (TypeError), an infinite or array format_version (OverflowError, TypeError),
# deeply nested JSON (RecursionError), truth_missing_ticks that is not an object
# (AttributeError), a format-1 tick past the end (IndexError while adding the time column).
@given(mutated())
@example(_changed(0, drop=("truth",)))
@example(_changed(2, drop=("kinds",)))
@example(_changed(2, times=BASES[2]["ranges"]))
@example(_changed(2, names=np.array("epuck0")))
@example(_changed(2, format_version=math.inf))
@example(_changed(2, format_version=[2, 2]))
@example(_changed(2, meta_json="[" * 100_000))
@example(_changed(2, meta_json='{"truth_missing_ticks": [1]}'))
@example(_ticks_shifted(0, "bearings", -(2**31)))
# An empty record array as kinds (TypeError casting it to strings); a 0-d or 2-d times entry
# of a format-1 file (IndexError, TypeError while adding the time column).
@example(_changed(2, kinds=BASES[2]["ranges"][:0]))
@example(_changed(0, times=np.array(0.5)))
@example(_changed(0, times=np.zeros((21, 2))))
def test_mutated_recordings(fuzz, folder, entries):
    path = folder / "case.npz"
    np.savez(path, **entries)
    _check(fuzz, path)


@st.composite
def damaged_bytes(draw) -> bytes:
    """A recording file's bytes with a few bytes flipped, cut or inserted."""
    buf = io.BytesIO()
    np.savez(buf, **draw(st.sampled_from(BASES)))
    data = bytearray(buf.getvalue())
    # Zip headers (local, central directory, end record): their fields - flags, method,
    # sizes, name lengths - are where a flipped byte turns into odd errors.
    headers = [m.start() for m in re.finditer(rb"PK(\x01\x02|\x03\x04|\x05\x06)", data)]
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(data)))
        op = draw(st.sampled_from(["flip", "cut", "insert", "truncate", "header", "header"]))
        if op == "header":
            at = draw(st.sampled_from(headers)) + draw(st.integers(4, 44))
            data[at : at + 2] = draw(st.binary(min_size=2, max_size=2))
        elif op == "flip" and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[at : at + draw(st.integers(1, 200))]
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:
            del data[at:]
    return bytes(data)


def _npy_declaring(shape: tuple[int, ...], end: str = ", }") -> bytes:
    """A .npy member whose header declares ``shape`` (float64) but holds 3 values (``end``:
    how the header's dict ends)."""
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {shape!r}{end}"
    header = header.ljust(117) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + bytes(24)


def _with_member(name: str, member: bytes) -> bytes:
    """A real recording file with one member replaced by raw bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for key, value in BASES[0].items():
            one = io.BytesIO()
            np.save(one, value)
            zf.writestr(f"{key}.npy", member if key == name else one.getvalue())
    return buf.getvalue()


def _central_field(offset: int, value: int) -> bytes:
    """A real recording file with a 2-byte field of every central directory entry set."""
    buf = io.BytesIO()
    np.savez(buf, **BASES[0])
    data = bytearray(buf.getvalue())
    for m in re.finditer(rb"PK\x01\x02", bytes(data)):
        data[m.start() + offset : m.start() + offset + 2] = value.to_bytes(2, "little")
    return bytes(data)


# Found by this fuzzer: an encrypted-flag bit (RuntimeError), an unknown compression method
# (NotImplementedError) and a .npy header declaring 7 TiB (MemoryError) leaked from numpy
# and zipfile.
@given(damaged_bytes())
@example(_central_field(8, 1))
@example(_central_field(10, 99))
@example(_with_member("times", _npy_declaring((10**12,))))
# A header cut inside its dict: tokenize.TokenError from numpy's header parser.
@example(_with_member("times", _npy_declaring((3,), end="")))
def test_damaged_recording_files(fuzz, folder, data):
    path = folder / "damaged.npz"
    path.write_bytes(data)
    _check(fuzz, path)


@st.composite
def foreign_files(draw) -> bytes:
    """Not recordings: random bytes, a lone .npy array, a zip of other members."""
    kind = draw(st.sampled_from(["bytes", "npy", "zip", "npz"]))
    buf = io.BytesIO()
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    if kind == "npy":
        np.save(buf, draw(JUNK_ARRAYS))
    elif kind == "zip":
        with zipfile.ZipFile(buf, "w") as zf:
            names = st.text(min_size=1, max_size=12).map(lambda n: n.replace("\x00", "_"))
            for name in draw(st.lists(names, max_size=3, unique=True)):
                zf.writestr(name, draw(st.binary(max_size=50)))
    else:
        np.savez(buf, **draw(st.dictionaries(st.sampled_from(KEYS), JUNK_ARRAYS, max_size=4)))
    return buf.getvalue()


@given(foreign_files())
@example(b"")
@example(b"PK\x05\x06" + b"\x00" * 18)  # an empty zip archive
def test_foreign_files(fuzz, folder, data):
    path = folder / "foreign.npz"
    path.write_bytes(data)
    _check(fuzz, path)


def test_nothing_there_is_file_not_found(folder):
    # The one documented non-ValueError: no file (or folder holding recording.npz) at path.
    with pytest.raises(FileNotFoundError):
        Recording.load(folder / "missing.npz")
    with pytest.raises(FileNotFoundError):
        Recording.load(folder)
