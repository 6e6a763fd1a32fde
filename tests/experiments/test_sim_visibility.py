"""The MuJoCo arena and the pure-geometry generator give the same visibility graph."""

import numpy as np
import pytest

from teamloc.estimators.visibility import random_layout
from teamloc.experiments.kennedy_table1 import visible
from teamloc.experiments.sim_visibility import mujoco_adjacency
from teamloc.models.scene import EPUCK_RADIUS


@pytest.mark.parametrize("model", ["radius", "walls", "pillars"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_graph_on_the_same_layout(model, seed):
    rng = np.random.default_rng(seed)
    layout = random_layout(
        model,
        rng,
        n=20,
        arena=4.0,
        max_range=2.0,
        wall_thickness=0.02,
        clearance=0.05,
        min_separation=0.09,
    )
    sim = mujoco_adjacency(layout)
    geo = layout.graph(node_radius=EPUCK_RADIUS).adjacency
    np.testing.assert_array_equal(sim, geo)
    in_range = layout.graph(node_radius=0.0).n_in_range
    assert sim.sum() > 20  # the test is about something
    assert sim.sum() // 2 < in_range  # and something was occluded (a wall, pillar or robot)


def test_backend_is_registered():
    rng = np.random.default_rng(3)
    layout = random_layout("pillars", rng, n=10, max_range=3.0, clearance=0.05, min_separation=0.09)
    np.testing.assert_array_equal(visible(layout, "mujoco"), mujoco_adjacency(layout))
