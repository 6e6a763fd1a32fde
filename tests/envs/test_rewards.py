"""Reward functions on hand-made graphs and bearings."""

import numpy as np
import pytest

from teamloc.envs import rewards

TRIANGLE = [[0, 1], [1, 2], [0, 2]]
K4 = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
BOWTIE = [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4]]  # two triangles sharing node 2


def test_mutual_edges_need_both_directions():
    mask = np.zeros((4, 4), dtype=bool)
    mask[0, 1] = mask[1, 0] = True  # mutual
    mask[2, 3] = True  # one way only
    mask[1, 3] = mask[3, 1] = True
    np.testing.assert_array_equal(rewards.mutual_edges(mask), [[0, 1], [1, 3]])
    assert rewards.mutual_edges(np.zeros((3, 3), dtype=bool)).shape == (0, 2)


@pytest.mark.parametrize(
    ("n", "edges", "components", "cycles"),
    [
        (3, TRIANGLE, 1, 1),
        (4, K4, 1, 3),
        (6, TRIANGLE + [[3, 4], [4, 5], [3, 5]], 2, 2),
        (5, [[0, 1], [1, 2], [3, 4]], 2, 0),  # a forest
        (4, [], 4, 0),
        (5, BOWTIE, 1, 2),
    ],
)
def test_components_and_independent_cycles(n, edges, components, cycles):
    e = np.array(edges, dtype=int).reshape(-1, 2)
    assert rewards.connected_component_count(n, e) == components
    assert rewards.independent_cycles(n, e) == cycles


@pytest.mark.parametrize(
    ("n", "edges", "largest"),
    [(3, TRIANGLE, 3), (4, K4, 4), (3, [[0, 1], [1, 2]], 2), (5, BOWTIE, 3), (4, [], 1)],
)
def test_largest_rigid_component_in_the_plane(n, edges, largest):
    e = np.array(edges, dtype=int).reshape(-1, 2)
    assert rewards.largest_rigid_component(n, e) == largest


def test_orientation_error_of_exact_bearings_is_zero_and_unreachable_robots_count_as_guesses():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 1, (5, 2))
    yaw = rng.uniform(-np.pi, np.pi, 5)
    d = pos[None, :, :] - pos[:, None, :]
    az = np.arctan2(d[..., 1], d[..., 0]) - yaw[:, None]  # bearing of j in i's frame
    edges = np.array([[0, 1], [1, 2], [0, 2], [2, 3]])  # robot 4 is not connected
    rms, err = rewards.orientation_error(
        5, edges, az[edges[:, 0], edges[:, 1]], az[edges[:, 1], edges[:, 0]], yaw
    )
    np.testing.assert_allclose(err[:4], 0.0, atol=1e-9)
    assert err[4] == rewards.UNINFORMED_HEADING_RMS
    assert rms == pytest.approx(rewards.UNINFORMED_HEADING_RMS / np.sqrt(5))
    rms, err = rewards.orientation_error(5, np.zeros((0, 2), int), [], [], yaw)
    assert err[0] == 0.0 and np.all(err[1:] == rewards.UNINFORMED_HEADING_RMS)
