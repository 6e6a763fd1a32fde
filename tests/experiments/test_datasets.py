"""The real-data evaluations' dataset: found by name, parsed once per process."""

import pytest

from teamloc.experiments.datasets import DEFAULT_DATASET, ODOMETRY_LAG, load_dataset
from teamloc.sim.datasets import has_dataset


@pytest.mark.skipif(not has_dataset(DEFAULT_DATASET), reason="MRCLAM dataset 6 not available")
def test_loaded_once_per_process():
    data = load_dataset(DEFAULT_DATASET)
    assert load_dataset(DEFAULT_DATASET) is data  # cached: every trial reuses it
    assert data.n_robots == 5 and data.name == DEFAULT_DATASET


def test_unknown_dataset_is_a_one_line_error():
    with pytest.raises(FileNotFoundError):
        load_dataset("MRCLAM_Dataset_none")
    assert 0.1 < ODOMETRY_LAG < 0.3
