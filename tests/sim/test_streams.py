"""Stream declarations: layouts in both precisions, the checks on the declaration itself."""

import numpy as np
import pytest

from teamloc.sim.registry import STREAMS
from teamloc.sim.streams import PRECISIONS, Graph, Stream

PINGS = (("tick", np.int32), ("robot", np.int16), ("time", np.float64), ("rssi", np.float64))


def test_dtype_in_both_precisions_keeps_time_double():
    s = Stream("pings", PINGS, {"tick": "tick", "robot": "robot"}, "signal strength")
    assert s.dtype() == np.dtype(list(PINGS))
    single = s.dtype("float32")
    assert single["rssi"] == np.float32 and single["time"] == np.float64
    assert single["tick"] == np.int32 and single["robot"] == np.int16
    assert s.has_time and s.value_fields == ("time", "rssi") and s.target_kind is None
    assert s.empty("float32").dtype == single and len(s.empty()) == 0
    with pytest.raises(ValueError, match="precision must be one of"):
        s.dtype("float16")
    assert PRECISIONS == ("float64", "float32")


@pytest.mark.parametrize(
    ("fields", "index", "ends", "message"),
    [
        (PINGS[1:], {"robot": "robot"}, None, "first field must be the tick"),
        (PINGS, {"tick": "tick", "observer": "robot"}, None, "index field 'observer'"),
        (PINGS, {"tick": "tick", "robot": "beacon"}, None, "index field 'robot'"),
        (PINGS, {"tick": "tick", "robot": "robot"}, ("robot", "rssi"), "ends"),
    ],
)
def test_bad_declarations_rejected(fields, index, ends, message):
    with pytest.raises(ValueError, match=message):
        Stream("pings", fields, index, "x", ends=ends)


def test_registered_pair_streams_name_their_ends_and_targets():
    kinds = {name: s.target_kind for name, s in STREAMS.items() if s.ends}
    assert kinds == {
        "bearings": "robot",
        "ranges": "robot",
        "landmark_bearings": "landmark",
        "landmark_ranges": "landmark",
    }
    for s in STREAMS.values():
        for view in s.views:
            if isinstance(view, Graph):
                assert s.ends is not None and view.entity.startswith("world/sensing/")
        for metric in s.metrics:
            assert metric.key.endswith(("_deg", "_m"))
