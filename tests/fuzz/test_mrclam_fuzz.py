"""Fuzzing the MRCLAM parser: generated dataset folders and tar archives either read (and
then build a Recording, or fail its documented ``ValueError``) or raise ``ValueError``.

The cases are a small valid dataset in MRCLAM's format (2 robots, 2 landmarks; the layout of
``tests/sim/test_datasets.py``'s synthetic one, shorter) with its files mutated: tokens
replaced by junk (NaN, inf, 1e400, words, empty), lines dropped, repeated or swapped (time
going back), bytes flipped, files removed, emptied or added (a stray ``Robot70``), barcodes
repeated; and the same folders as ``.tar``/``.tar.gz`` archives, also with hostile members
(unsafe names, links, directories named like data files, duplicates).
"""

from __future__ import annotations

import io
import math
import shutil
import tarfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from teamloc.sim.datasets import mrclam_recording, read_mrclam

BOUNDARY = "mrclam"
T0 = 1_300_000_000.0
BARCODES = {1: 5, 2: 14, 3: 41, 4: 32}  # robots 1, 2; landmarks 3, 4
LANDMARKS = {3: (1.0, 2.0), 4: (-1.5, 0.5)}


def _table(header: str, rows: list[str]) -> str:
    return f"# {header}\n# written by tests/fuzz/test_mrclam_fuzz.py\n" + "".join(
        r + "\n" for r in rows
    )


def dataset() -> dict[str, str]:
    """The files of a valid 2-robot dataset: {name: text}."""
    files = {
        "Barcodes.dat": _table("Subject # Barcode #", [f"{s}\t{b}" for s, b in BARCODES.items()]),
        "Landmark_Groundtruth.dat": _table(
            "Subject # x y sx sy",
            [f"{s}\t{x:.6f}\t{y:.6f}\t0.001\t0.002" for s, (x, y) in LANDMARKS.items()],
        ),
    }
    for k in (1, 2):
        t = np.arange(30) * 0.1
        files[f"Robot{k}_Groundtruth.dat"] = _table(
            "Time x y theta",
            [f"{T0 + ti:.3f}\t{0.1 * ti:.5f}\t{k - 1.5:.5f}\t{0.2 * ti - 3:.5f}" for ti in t],
        )
        files[f"Robot{k}_Odometry.dat"] = _table(
            "Time v w", [f"{T0 + 0.05 + ti:.3f}\t0.100\t{0.05 * k:.3f}" for ti in t[:25]]
        )
        seen = [BARCODES[3 - k], BARCODES[3], 99, BARCODES[4], BARCODES[k]]
        files[f"Robot{k}_Measurement.dat"] = _table(
            "Time Subject range bearing",
            [
                f"{T0 + 0.3 + 0.23 * i:.3f}\t{c}\t{1.0 + 0.1 * i:.3f}\t0.05"
                for i, c in enumerate(seen)
            ],
        )
    return files


BASE = dataset()
TOKENS = st.sampled_from(["nan", "inf", "-inf", "1e400", "-1", "0", "1.5", "abc", "", "#", "1e9"])
TOKENS |= st.sampled_from(["1e308", "1e20", "2.7e9", "4294967296", "-0"])
TOKENS = TOKENS | st.floats().map(repr) | st.integers().map(str) | st.text(max_size=6)


OPS = ["token", "token", "last", "drop", "repeat", "swap", "bytes", "remove", "empty", "stray"]
OPS += ["copy"]


@st.composite
def mutated_files(draw) -> dict[str, bytes]:
    """The base dataset with 1-3 mutations of its files."""
    files = {name: text.encode() for name, text in BASE.items()}
    for _ in range(draw(st.sampled_from([1, 1, 2, 3]))):
        name = draw(st.sampled_from(sorted(files)))
        lines = files[name].split(b"\n")
        k = draw(st.integers(0, max(len(lines) - 1, 0)))
        op = draw(st.sampled_from(OPS))
        if op == "last":
            # The last data line's time: a stamp far after the others keeps the order.
            k = max(i for i, line in enumerate(lines) if line.strip() or i == 0)
            op = "token"
        if op == "token" and lines[k].strip() and not lines[k].startswith(b"#"):
            cols = lines[k].split(b"\t")
            cols[draw(st.integers(0, len(cols) - 1))] = draw(TOKENS).encode("utf-8", "replace")
            lines[k] = b"\t".join(cols)
        elif op == "drop":
            del lines[k]
        elif op == "repeat":
            lines.insert(k, lines[k])
        elif op == "swap" and k + 1 < len(lines):
            lines[k], lines[k + 1] = lines[k + 1], lines[k]
        elif op == "bytes" and lines[k]:
            at = draw(st.integers(0, len(lines[k]) - 1))
            lines[k] = lines[k][:at] + draw(st.binary(max_size=3)) + lines[k][at + 1 :]
        elif op == "remove":
            del files[name]
            continue
        elif op == "empty":
            lines = []
        elif op == "stray":
            kind = draw(st.sampled_from(["Odometry", "Measurement", "Groundtruth"]))
            number = draw(st.sampled_from([3, 64, 65, 70, 10**6]))
            files[f"Robot{number}_{kind}.dat"] = files.get(f"Robot1_{kind}.dat", b"")
        elif op == "copy":
            # One robot's file as another's (other columns for a different kind).
            files[name] = files[draw(st.sampled_from(sorted(files)))]
            continue
        files[name] = b"\n".join(lines)
    return files


def _write_folder(root: Path, files: dict[str, bytes]) -> Path:
    folder = root / "MRCLAM_Dataset99"
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return folder


def _check(fuzz, path: Path) -> None:
    """The property; a dataset that reads has one table per robot, on a clock that starts at
    0, and builds a Recording - or fails that with its documented ``ValueError``."""
    data = fuzz(BOUNDARY, lambda: read_mrclam(path), quiet=True)
    if isinstance(data, BaseException):
        return
    n = data.n_robots
    assert n >= 1 and len(data.odometry) == len(data.measurements) == n
    starts = [t[0, 0] for t in (*data.groundtruth, *data.odometry, *data.measurements) if len(t)]
    assert min(starts) == 0.0 and math.isfinite(data.end_time)
    fuzz(BOUNDARY, lambda: mrclam_recording(data), quiet=True)


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("mrclam_fuzz")


def _last_token(name: str, column: int, token: str) -> dict[str, bytes]:
    """The base files with one column of the last line of file ``name`` replaced."""
    files = {n: t.encode() for n, t in BASE.items()}
    lines = files[name].rstrip(b"\n").split(b"\n")
    cols = lines[-1].split(b"\t")
    cols[column] = token.encode()
    lines[-1] = b"\t".join(cols)
    files[name] = b"\n".join(lines) + b"\n"
    return files


# Found by this fuzzer: a last stamp of 1e308 s read as an infinite clock (overflow warning);
# one 1e8 s after the others made a grid of 5e8 ticks (tens of GB: MemoryError or swapping);
# barcodes and subjects of 1e308 passed as "integers" and were cut to garbage int64.
@given(mutated_files())
@example(_last_token("Robot1_Groundtruth.dat", 0, "1e308"))
@example(_last_token("Robot1_Measurement.dat", 0, f"{T0 + 1e8:.3f}"))
@example(_last_token("Barcodes.dat", 1, "1e308"))
@example(_last_token("Landmark_Groundtruth.dat", 0, "1e308"))
@example(_last_token("Robot2_Measurement.dat", 1, "1e308"))
def test_mutated_dataset_folders(fuzz, root, files):
    _check(fuzz, _write_folder(root, files))


@st.composite
def archives(draw) -> bytes:
    """A dataset as a tar archive (plain or gzip), sometimes with hostile members."""
    files = (
        draw(mutated_files()) if draw(st.booleans()) else {n: t.encode() for n, t in BASE.items()}
    )
    buf = io.BytesIO()
    mode = draw(st.sampled_from(["w", "w:gz"]))
    folder = draw(st.sampled_from(["MRCLAM_Dataset99/", "", "a/b/", "other/"]))
    with tarfile.open(fileobj=buf, mode=mode) as tar:
        for name, data in files.items():
            if draw(st.integers(0, 9)) == 0:
                folder = draw(st.sampled_from(["x/", "../", "/abs/", "c:/", "a\\b/"]))
            info = tarfile.TarInfo(folder + name)
            info.size = len(data)
            kind = draw(st.sampled_from([tarfile.REGTYPE] * 8 + [tarfile.SYMTYPE, tarfile.DIRTYPE]))
            info.type = kind
            if kind == tarfile.SYMTYPE:
                info.linkname, info.size = "/etc/passwd", 0
            tar.addfile(info, io.BytesIO(data) if kind == tarfile.REGTYPE else None)
            if draw(st.integers(0, 19)) == 0:  # the same file twice
                tar.addfile(info, io.BytesIO(data) if kind == tarfile.REGTYPE else None)
    raw = buf.getvalue()
    if draw(st.integers(0, 4)) == 0:  # a damaged archive: cut or a flipped byte
        at = draw(st.integers(0, len(raw) - 1))
        raw = (
            raw[:at] if draw(st.booleans()) else raw[:at] + bytes([raw[at] ^ 0xFF]) + raw[at + 1 :]
        )
    return raw


@given(archives(), st.sampled_from([".tar", ".tar.gz", ".tgz", ".tar.xz"]))
def test_dataset_archives(fuzz, root, data, suffix):
    path = root / f"MRCLAM_Dataset99{suffix}"
    path.write_bytes(data)
    try:
        _check(fuzz, path)
    finally:
        path.unlink()


@given(st.dictionaries(st.sampled_from(sorted(BASE)), st.binary(max_size=120), min_size=1))
def test_random_dataset_files(fuzz, root, files):
    _check(fuzz, _write_folder(root, files))


def test_nothing_there_is_file_not_found(root):
    # The one documented non-ValueError: no folder or archive at the path.
    with pytest.raises(FileNotFoundError):
        read_mrclam(root / "MRCLAM_Dataset0")
