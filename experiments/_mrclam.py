"""What the MRCLAM evaluations share: the default dataset and a per-process parsed copy."""

from __future__ import annotations

import functools
from pathlib import Path

from teamloc.sim.datasets import MrclamData, read_mrclam

# The archive every session and CI has at ../shared from the project root.
DEFAULT_DATASET = str(
    Path(__file__).resolve().parents[1].parent
    / "shared"
    / "data"
    / "mrclam"
    / "MRCLAM_Dataset6.tar.xz"
)


@functools.lru_cache(maxsize=2)
def load_dataset(path: str) -> MrclamData:
    """The parsed dataset, once per process (about 1-2 s): every trial of a sweep reuses it."""
    return read_mrclam(str(path))
