"""Rigid components of a simulated run, coloured in its rerun log."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from teamloc.estimators.bearing import RigidComponent
from teamloc.experiments.papers import kennedy_components as kc
from teamloc.experiments.registry import get, trial_seed

RERUN = Path(sys.executable).with_name("rerun")


def _comp(*nodes):
    return RigidComponent(np.array(nodes), np.array([0]), np.zeros((len(nodes), 2)), 0.0, 1.0)


def test_colours_follow_components_over_time():
    ticks = [
        [_comp(0, 1, 2, 3), _comp(4, 5, 6), _comp(7, 8)],
        # 4-5-6 grew and is now the largest; 0-1-2-3 lost a node; 7-8 stays grey.
        [_comp(3, 4, 5, 6, 9), _comp(0, 1, 2), _comp(7, 8)],
        [_comp(10, 11, 12)],  # a new component: a colour unused at the last tick
    ]
    a, b, c = kc.track_colours(ticks)
    assert a[2] == -1 and b[2] == -1 and a[0] != a[1]
    assert b[0] == a[1] and b[1] == a[0]
    assert c[0] not in (b[0], b[1])


def test_trial_report_and_rrd(tmp_path):
    exp = get("kennedy_components")
    assert exp.grid == {"scenario": ["pillars"]} and exp.fixed["max_range"] == 1.0
    point = {**next(exp.points()), "duration": 1.0}
    row = exp.trial(trial_seed(exp.name, point, 0), **point)
    again = exp.trial(trial_seed(exp.name, point, 0), **point)
    assert {k: v for k, v in row.items() if k != "median_solve_ms"} == {
        k: v for k, v in again.items() if k != "median_solve_ms"
    }
    assert row["n_robots"] == 20 and row["n_ticks"] == 21
    assert row["mean_components"] >= 1 and 0 < row["median_error_mm"] < 100
    paths = exp.report([{**point, "trial": 0, **row}], tmp_path)
    assert [p.name for p in paths] == ["kennedy_components.md", "kennedy_components.png", "run.rrd"]
    assert paths[1].stat().st_size > 10_000
    done = subprocess.run(
        [str(RERUN), "rrd", "verify", str(paths[2])], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    stats = subprocess.run(
        [str(RERUN), "rrd", "stats", str(paths[2])], capture_output=True, text=True, timeout=60
    )
    for entity in (
        "/world/sensing/rigid_components",
        "/world/sensing/rigid_component_nodes",
        "/errors/rigid_component_error_mm",
    ):
        assert entity in stats.stdout


def test_unknown_scenario_is_a_one_line_error():
    with pytest.raises(ValueError, match="no_such_scenario"):
        kc._scenario_file("no_such_scenario")
