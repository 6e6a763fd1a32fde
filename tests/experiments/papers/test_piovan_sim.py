"""Piovan's studies on MuJoCo teams: exact recovery without noise, pooling, reports."""

import numpy as np
import pytest

from teamloc.adapters import mutual_bearings
from teamloc.estimators.graphs import disk_graph
from teamloc.experiments.papers import piovan_sim as ps
from teamloc.experiments.registry import get, trial_seed
from teamloc.geometry import quat_to_matrix
from teamloc.sim.world import World

EXACT = 1e-20  # rad^2: noise-free static e-pucks are level, so headings agree to round-off


def test_planar_row_on_a_noisy_ring():
    rng = np.random.default_rng(0)
    edges = np.array([[0, 1], [1, 2], [2, 3], [0, 3]])  # the ring 0-1-2-3, one edge reversed
    yaw = rng.uniform(-np.pi, np.pi, 4)
    y_true = yaw[edges[:, 1]] - yaw[edges[:, 0]]
    sigma = np.full(4, 0.05)
    row = ps.planar_row(4, edges, y_true + sigma * rng.standard_normal(4), sigma, yaw)
    assert row["is_ring"] and row["n_cycles"] == 1
    # On one cycle the ring formula, (4.7) and synchronize are the same least squares.
    assert row["mse_ring"] == pytest.approx(row["mse_sync"], rel=1e-6)
    assert row["mse_cd"] == pytest.approx(row["mse_sync"], rel=1e-6)
    assert row["mse_crlb"] == pytest.approx(0.05**2 * 3 / 4)


@pytest.mark.parametrize(("n", "hops", "cycles"), [(8, 1, 1), (6, 3, 10), (12, 2, 13)])
def test_noise_free_ring_teams_give_exact_headings(n, hops, cycles):
    row = ps.ring_trial(trial_seed(ps.RING, {"n": n}, 0), n, hops, 0.0)
    assert row["connected"] and row["n_cycles"] == cycles and row["is_ring"] == (hops == 1)
    for key in ("mse_meas", "mse_cd", "mse_cd_min", "mse_sync", "node_mse_sync"):
        assert row[key] < EXACT, key
    if hops == 1:
        assert row["mse_ring"] < EXACT
    assert row["certified"] and row["sync_not_worse"]


def test_noisy_ring_trial_is_seeded_and_beats_the_measurements():
    seed = trial_seed(ps.RING, {"n": 12, "hops": 2, "sigma_deg": 5.73}, 0)
    row = ps.ring_trial(seed, 12, 2, 5.73)
    again = ps.ring_trial(seed, 12, 2, 5.73)
    timing = {"sim_s", "sync_ms", "cd_ms"}
    assert {k: v for k, v in row.items() if k not in timing} == {
        k: v for k, v in again.items() if k not in timing
    }
    assert all(isinstance(v, int | float | bool) for v in row.values())
    # One tick: y has variance 2 sigma^2; 13 cycles average a good part of it out.
    sigma_y2 = 2 * np.deg2rad(5.73) ** 2
    assert row["mse_crlb"] == pytest.approx(sigma_y2 * 11 / 24)
    assert row["mse_sync"] < row["mse_meas"] and row["mse_sync"] <= row["mse_cd"] + 1e-12


def test_static_ticks_pool_with_counts():
    sc = ps.ring_scenario(8, 1, 1.0, seed=3, ticks=3)
    rec = World(sc).run()
    mb = mutual_bearings(rec, 0, window=3)
    assert len(mb.edges) == 8 and np.all(mb.counts == 3)
    tilt = np.arccos(np.clip(quat_to_matrix(rec.truth[:, :, 3:7])[..., 2, 2], -1, 1))
    assert tilt.max() < 1e-8  # resting e-pucks stay level: body-frame azimuths are planar
    assert np.ptp(rec.yaw(), axis=0).max() < 1e-9
    row = ps.ring_trial(3, 8, 1, 1.0, ticks=3)
    assert row["mse_crlb"] == pytest.approx(2 / 3 * np.deg2rad(1.0) ** 2 * 7 / 8)


@pytest.mark.parametrize("arena", ["open", "pillars"])
def test_noise_free_random_team(arena):
    row = ps.random_team_trial(11, arena, 2.0, 0.0)
    assert row["n_nodes"] == row["n_robots"] == 10 and row["connected"]
    assert row["mse_sync"] < EXACT and row["mse_cd"] < EXACT and row["node_mse_sync"] < EXACT
    # The simulated mutual graph is the disk graph less what bodies and pillars occlude.
    sc = ps.random_team_scenario(arena, 10, 2.0, 0.0, ps._scenario_seed(11, row["draws"] - 1))
    rec = World(sc).run()
    mb = mutual_bearings(rec, 0)
    disk = {tuple(e) for e in disk_graph(rec.truth[0, :, :2], 2.0).tolist()}
    assert {tuple(e) for e in mb.edges.tolist()} <= disk and len(mb.edges) == row["n_edges"]


def test_noise_free_quadrotors_recover_full_rotations():
    row = ps.quad_trial(5, 5, 6.0, 0.0, "cruise")
    assert row["localizable"] and row["n_edges"] == 10 and row["tilt_max_deg"] > 2.0
    assert row["rot_max_deg"] < np.degrees(1e-3) and row["edge_mse_sync"] < 1e-12
    assert row["yaw_rms_deg_3d"] < 1e-6
    # Tilted bodies break the planar model: azimuths alone give heading errors.
    assert row["yaw_rms_deg_planar"] > 0.05
    hover = ps.quad_trial(5, 4, 6.0, 0.0, "hover")
    assert hover["tilt_max_deg"] < 0.1 and hover["altitude_spread"] > 0.1
    assert hover["yaw_rms_deg_planar"] < 1e-6 and hover["rot_max_deg"] < np.degrees(1e-3)


def _rows(name: str, points: list[dict]) -> list[dict]:
    exp = get(name)
    rows = []
    for p in points:
        point = {**exp.fixed, **p}
        rows.append({**point, "trial": 0, **exp.trial(trial_seed(name, point, 0), **point)})
    return rows


def test_reports_render(tmp_path):
    ring = _rows(ps.RING, [{"n": 6, "hops": h, "sigma_deg": 5.73} for h in (1, 2)])
    cyc = _rows(
        ps.CYCLES, [{"arena": a, "max_range": 2.0, "sigma_deg": 1.0} for a in ("open", "pillars")]
    )
    quad = _rows(ps.SIM3D, [{"motion": "hover", "n": 4, "max_range": 6.0, "sigma_deg": 0.5}])
    for name, rows in ((ps.RING, ring), (ps.CYCLES, cyc), (ps.SIM3D, quad)):
        out = get(name).report(rows, tmp_path)
        assert [p.name for p in out] == [f"{name}.{x}" for x in ("md", "csv", "png")]
        assert out[2].stat().st_size > 10_000
    text = (tmp_path / f"{ps.RING}.md").read_text()
    assert "| 6 | 1 | 5.73 | 1 | 1 |" in text  # n, hops, sigma, trials, cycles
    assert "| pillars | 1 | 2 | 1 |" in (tmp_path / f"{ps.CYCLES}.md").read_text()
    assert "| hover | 4 | 6 | 0.5 | 1 | 1 |" in (tmp_path / f"{ps.SIM3D}.md").read_text()
