"""The streams only recorded data fills: declared with a time column, empty when simulated."""

import numpy as np

from teamloc.sim.sensors.recorded import RECORDED_STREAMS, TRUTH_SAMPLES, VELOCITY_ODOMETRY
from teamloc.sim.world import simulate


def test_declarations():
    assert [s.name for s in RECORDED_STREAMS] == ["velocity_odometry", "truth_samples"]
    assert VELOCITY_ODOMETRY.dtype().names == ("tick", "robot", "time", "v", "w")
    assert TRUTH_SAMPLES.dtype().names == ("tick", "robot", "time", "x", "y", "theta")
    for s in RECORDED_STREAMS:
        assert s.has_time and s.index == {"tick": "tick", "robot": "robot"} and s.ends is None


def test_simulated_recordings_leave_them_empty():
    rec = simulate({"duration": 0.5, "robots": [{"kind": "epuck", "count": 2}]})
    for s in RECORDED_STREAMS:
        rows = getattr(rec, s.name)
        assert len(rows) == 0 and rows.dtype == s.dtype()
    assert np.all(rec.kinds == "epuck")
