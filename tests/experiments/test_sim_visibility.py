"""The MuJoCo arena and the pure-geometry generator give the same visibility graph."""

import numpy as np
import pytest

from teamloc.estimators.visibility import random_layout
from teamloc.experiments.sim_visibility import layout_scenario, mujoco_adjacency
from teamloc.experiments.visibility import make_layout, visible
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


def test_layout_scenario_centres_the_arena_and_keeps_the_obstacles():
    lay = make_layout("walls", np.random.default_rng(5), 8, 4.0, 1.5, bodies=True)
    sc = layout_scenario(lay)
    poses = np.array(sc["robots"][0]["poses"])
    np.testing.assert_allclose(poses[:, :2], lay.positions - 2.0)
    assert len(sc["arena"]["walls"]) == len(lay.walls) and sc["arena"]["kind"] == "walls"
    assert sc["sensors"]["bearing"]["noise"] == {"kind": "none"}
    half = sc["arena"]["size"][0] / 2
    assert np.abs(poses[:, :2]).max() < half and np.abs(sc["arena"]["walls"]).max() < half
