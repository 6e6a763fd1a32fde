"""Every scenario shipped in scenarios/ loads, runs, and keeps its robots upright."""

from pathlib import Path

import numpy as np
import pytest

from teamloc.cli import DEMO_SCENARIO
from teamloc.sim.scenario import load_scenario
from teamloc.sim.world import World

SCENARIOS = sorted((Path(__file__).parents[2] / "teamloc" / "scenarios").glob("*.toml"))


def tilt_deg(truth: np.ndarray) -> np.ndarray:
    q = truth[..., 3:7]
    zz = 1 - 2 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.rad2deg(np.arccos(np.clip(zz, -1, 1)))


def test_the_card_scenarios_exist():
    names = {p.stem for p in SCENARIOS}
    assert {"open", "walls", "pillars", "two_landmarks", "ring", "mixed_team"} <= names


@pytest.mark.parametrize("path", SCENARIOS + ["demo"], ids=lambda p: getattr(p, "stem", p))
def test_runs_without_flips(path):
    sc = load_scenario(DEMO_SCENARIO if path == "demo" else path).to_dict()
    sc["duration"] = min(sc["duration"], 6.0)
    rec = World(sc).run()
    tilt = tilt_deg(rec.truth)
    ground = rec.kinds == "epuck"
    assert tilt[:, ground].max(initial=0) < 10
    assert tilt[:, ~ground].max(initial=0) < 35
    air = ~ground
    if air.any():
        assert np.all(rec.truth[-1, air, 2] > 0.5)  # airborne after take-off
