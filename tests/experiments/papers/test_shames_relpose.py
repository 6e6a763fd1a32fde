"""The synthetic Shames et al. relative-pose experiments: seeded flat rows, the pair's
geometry, reports render."""

import math

import numpy as np
import pytest

from teamloc.experiments.papers import shames_relpose as sr
from teamloc.experiments.registry import get, run_serial, trial_seed
from teamloc.experiments.relpose_setup import ARENA


@pytest.mark.parametrize("name", [sr.NOISE, sr.VS_LINEAR])
def test_trials_are_seeded_and_flat(name):
    exp = get(name)
    point = next(exp.points())
    seed = trial_seed(name, point, 0)
    row = exp.trial(seed, **point)

    def untimed(r):
        return {k: v for k, v in r.items() if not k.startswith("time")}

    assert all(isinstance(v, int | float | bool | str) for v in row.values())
    assert untimed(row) == untimed(exp.trial(seed, **point))


def test_relpose_trajectories_and_report(tmp_path):
    a, b, p, phi = sr.epuck_pair(np.random.default_rng(1), 10)
    assert np.allclose(a[0], 0) and np.allclose(b[0], 0)
    world_b = p + b @ np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
    assert np.all(np.abs(world_b).max(0) < 2 * np.array(ARENA))
    rows = run_serial(get(sr.VS_LINEAR), trials=1)
    out = get(sr.VS_LINEAR).report(rows, tmp_path)
    assert {p.name for p in out} == {f"{sr.VS_LINEAR}.{e}" for e in ("md", "csv", "png")}
    assert all(math.isfinite(r["err_p_ml"]) and r["crlb_p"] > 0 for r in rows)
    assert "ML mean errors <= linear" in out[0].read_text()


def test_noise_report_has_both_cases(tmp_path):
    exp = get(sr.NOISE)
    rows = [{**p, "trial": 0, **exp.trial(trial_seed(exp.name, p, 0), **p)} for p in exp.points()]
    md, _ = exp.report(rows, tmp_path)
    text = md.read_text()
    assert "| range | 1 |" in text and "| odometry | 1 |" in text
