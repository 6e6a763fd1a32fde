"""Shared fixtures: small, short scenarios so that the environment tests stay fast."""

import os

# Headless offscreen rendering; must be set before MuJoCo is first imported (CI sets it too).
os.environ.setdefault("MUJOCO_GL", "egl")

import copy  # noqa: E402

import pytest  # noqa: E402

SMALL = {
    "name": "small",
    "seed": 5,
    "duration": 1.0,
    "physics_dt": 0.01,
    "control_rate": 20.0,
    "sensing_rate": 20.0,
    "arena": {"kind": "open", "size": [2.0, 2.0], "landmarks": [[0.0, 0.9], [0.9, 0.0]]},
    "robots": [{"kind": "epuck", "count": 4}],
    "sensors": {"bearing": {"max_range": 2.0, "noise": {"kind": "gaussian", "std_deg": 1.0}}},
}

MIXED = {
    "name": "mixed",
    "seed": 2,
    "duration": 1.0,
    "physics_dt": 0.01,
    "control_rate": 20.0,
    "sensing_rate": 20.0,
    "arena": {"kind": "open", "size": [3.0, 3.0], "landmarks": [[0.0, 1.4]]},
    "robots": [
        {"kind": "epuck", "count": 3},
        {"kind": "quadrotor", "count": 2, "altitude": 0.8},
    ],
}


@pytest.fixture
def small():
    return copy.deepcopy(SMALL)


@pytest.fixture
def mixed():
    return copy.deepcopy(MIXED)
