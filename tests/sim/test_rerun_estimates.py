"""Estimates in a rerun log."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from teamloc.sim import World
from teamloc.sim.rerun_estimates import Estimates, _ellipses, log_localization

RERUN = Path(sys.executable).with_name("rerun")


def test_ellipses_are_two_sigma_along_the_principal_axes():
    cov = np.zeros((1, 4, 4))
    cov[0, :2, :2] = [[4e-2, 0.0], [0.0, 1e-2]]
    centres, half, quat = _ellipses(np.zeros((1, 3)), cov)
    assert half[0, :2] == pytest.approx([0.4, 0.2])  # 2 sigma of x (larger), then of y
    # The larger axis along x: no rotation (x-y-z-w quaternion of the identity, up to sign).
    assert abs(quat[0, 3]) == pytest.approx(1.0)


def test_log_localization_writes_the_estimate_entities(tmp_path):
    rec = World({"duration": 1.0, "robots": [{"kind": "epuck", "count": 2}]}).run()
    T, N = rec.n_ticks, rec.n_robots
    est = Estimates(
        positions=rec.truth[..., :3] + 0.01,
        yaw=np.zeros((T, N)),
        covariance=np.broadcast_to(np.diag([1e-4, 1e-4, 0.0, 1e-4]), (T, N, 4, 4)).copy(),
        localized=np.ones((T, N), bool),
    )
    path = log_localization(rec, est, tmp_path / "run.rrd", baseline=est)
    assert path.stat().st_size > 5000
    if not RERUN.exists():
        pytest.skip("rerun CLI not installed next to the interpreter")
    assert (
        subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True).returncode
        == 0
    )
    out = subprocess.run(
        [str(RERUN), "rrd", "print", str(path)], capture_output=True, text=True
    ).stdout
    for entity in ("/world/estimate/paths", "/world/estimate/covariance", "/errors_m/estimate/",
                   "/errors_deg/estimate/", "/world/dead_reckoning/points"):  # fmt: skip
        assert entity in out, entity
