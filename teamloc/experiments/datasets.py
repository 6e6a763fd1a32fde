"""What the real-data evaluations share: the default MRCLAM dataset and a per-process parsed
copy of it."""

from __future__ import annotations

import functools

from teamloc.sim.datasets import MrclamData, find_dataset, read_mrclam

# A dataset name, found through teamloc.sim.datasets.find_dataset (TEAMLOC_DATA or the user
# data directory); pass a path with --set dataset=PATH to use another one.
DEFAULT_DATASET = "MRCLAM_Dataset6"
# s: MRCLAM's logged (v, omega) lead the Vicon motion by 0.16-0.22 s depending on the robot
# (dataset 6, measured by mrclam_orientation's odometry_latency), so the motion models of the
# real-data evaluations read the log this much later.
ODOMETRY_LAG = 0.2


@functools.lru_cache(maxsize=2)
def load_dataset(path: str) -> MrclamData:
    """The parsed dataset, once per process (about 1-2 s): every trial of a sweep reuses it.

    Parameters
    ----------
    path : str
        A dataset name (found in ``TEAMLOC_DATA`` or the user data directory) or a path to an
        ``MRCLAM_DatasetN`` folder or archive.

    Returns
    -------
    MrclamData
        The parsed, validated files (shared: do not modify).

    Raises
    ------
    FileNotFoundError
        If no such dataset is found.
    ValueError
        If the files are malformed.

    Examples
    --------
    >>> data = load_dataset(DEFAULT_DATASET)  # doctest: +SKIP
    >>> data.n_robots  # doctest: +SKIP
    5
    """
    return read_mrclam(find_dataset(path))
