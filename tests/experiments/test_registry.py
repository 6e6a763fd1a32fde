"""The registry: discovery of the paper modules, names, seeds and the serial engine."""

from __future__ import annotations

import pytest

from teamloc.experiments import registry
from teamloc.experiments.registry import Experiment, get, names, register, run_serial, trial_seed

# The registered experiments: moving modules around must not rename any.
NAMES = {
    "kennedy_components",
    "kennedy_fig5",
    "kennedy_quadrotors",
    "kennedy_table1",
    "kennedy_table1_backends",
    "localization_mrclam",
    "localization_sim",
    "mrclam_bearing",
    "mrclam_landmarks",
    "mrclam_orientation",
    "mrclam_relpose",
    "piovan_fig4_1_2",
    "piovan_fig4_3",
    "piovan_sim_3d",
    "piovan_sim_cycles",
    "piovan_sim_ring",
    "shames_agents_noise",
    "shames_landmarks_noise",
    "shames_relpose_noise",
    "shames_relpose_vs_linear",
    "shames_sensitivity",
    "shames_sim_agents",
    "shames_sim_landmarks",
    "shames_sim_relpose_noise",
    "shames_sim_relpose_vs_linear",
    "shames_sim_tracking",
    "shames_solution_counts",
}


def test_discovery_finds_every_paper_experiment():
    found = {n for n in names() if not n.startswith("_")}
    assert found == NAMES
    for name in NAMES:
        assert get(name).trial.__module__.startswith("teamloc.experiments.papers.")


def _trial(seed: int, k: int) -> dict:
    return {"k2": k * k, "seed_mod": seed % 7}


def test_points_seeds_and_serial_runs():
    exp = register(Experiment("_test_registry", "", {"k": [1, 2]}, _trial, lambda r, o: [], 2))
    assert [p["k"] for p in exp.points()] == [1, 2]
    assert list(exp.points({"k": [5]})) == [{"k": 5}]
    rows = run_serial(exp)
    assert [(r["k"], r["trial"]) for r in rows] == [(1, 0), (1, 1), (2, 0), (2, 1)]
    assert rows[0]["seed_mod"] == trial_seed("_test_registry", {"k": 1}, 0) % 7
    # Seeds depend on the experiment, the point and the index only, not on dict order.
    assert trial_seed("e", {"a": 1, "b": 2}, 0) == trial_seed("e", {"b": 2, "a": 1}, 0)
    assert trial_seed("e", {"a": 1}, 0) != trial_seed("e", {"a": 1}, 1)
    assert register(exp) is exp  # the same object again is fine
    with pytest.raises(ValueError, match="registered twice"):
        register(Experiment("_test_registry", "", {}, _trial, lambda r, o: []))
    with pytest.raises(ValueError, match="unknown experiment '_none'; known: "):
        get("_none")
    assert "_test_registry" in registry.names()
