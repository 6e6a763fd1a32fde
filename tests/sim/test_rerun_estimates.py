"""Estimates in a rerun log."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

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


def test_estimate_errors_join_the_plots_of_their_unit(tmp_path):
    rec = World({"name": "est", "duration": 0.5, "robots": [{"kind": "epuck", "count": 2}]}).run()
    T, N = rec.n_ticks, rec.n_robots
    est = Estimates(
        positions=rec.truth[..., :3].astype(float),
        yaw=np.zeros((T, N)),
        covariance=None,
        localized=np.ones((T, N), bool),
    )
    path = log_localization(rec, est, tmp_path / "run.rrd", baseline=est)
    reader = rr.chunk.RrdReader(path)
    names, titles, queries = {}, {}, {}
    for c in reader.stream():
        batch = c.to_record_batch()
        if "SeriesLines:names" in batch.schema.names:
            names[c.entity_path] = batch.column("SeriesLines:names").to_pylist()[0][0]
    for c in reader.stream(store=reader.blueprints()[0]):
        batch = c.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            titles[c.entity_path] = batch.column("ViewBlueprint:display_name").to_pylist()[0][0]
        if "ViewContents:query" in batch.schema.names:
            view = c.entity_path.removesuffix("/ViewContents")
            queries[view] = batch.column("ViewContents:query").to_pylist()[0]
    plots = {titles[v]: q for v, q in queries.items() if titles[v].endswith("]")}
    assert set(plots) == {"position error [m]", "angle error [deg]"}
    m, deg = plots["position error [m]"], plots["angle error [deg]"]
    for who in ("estimate", "dead_reckoning"):
        assert {f"+ /errors_m/{who}/epuck0", f"+ /errors_m/{who}/epuck1"} <= set(m)
        assert {f"+ /errors_deg/{who}/epuck0", f"+ /errors_deg/{who}/epuck1"} <= set(deg)
    assert not [q for q in m if "_deg" in q] and not [q for q in deg if "_m/" in q]
    assert names["/errors_m/estimate/epuck1"] == "epuck1 estimate position error"
    assert names["/errors_deg/dead_reckoning/epuck0"] == "epuck0 dead reckoning heading error"
