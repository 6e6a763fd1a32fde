"""What the MRCLAM evaluations share: the default dataset and a per-process parsed copy."""

from __future__ import annotations

import functools

from teamloc.sim.datasets import MrclamData, find_dataset, read_mrclam

# A dataset name, found through teamloc.sim.datasets.find_dataset (TEAMLOC_DATA or the user
# data directory); pass a path with --set dataset=PATH to use another one.
DEFAULT_DATASET = "MRCLAM_Dataset6"


@functools.lru_cache(maxsize=2)
def load_dataset(path: str) -> MrclamData:
    """The parsed dataset, once per process (about 1-2 s): every trial of a sweep reuses it."""
    return read_mrclam(find_dataset(path))
