"""Shared fixtures of the simulator tests: small scenes with noise-free sensors."""

import pytest

NOISE_FREE = {
    "bearing": {"noise": {"kind": "none"}, "max_range": 10.0},
    "range": {"noise_std": 0.0, "max_range": 10.0},
    "landmark_bearing": {"noise": {"kind": "none"}},
}


def make_scene(poses, arena=None, sensors=None, quads=None, duration=0.5):
    """A scenario dict: e-pucks at ``poses`` (and quadrotors at ``quads``), seed 5."""
    robots = [{"kind": "epuck", "count": len(poses), "poses": poses}]
    if quads:
        robots.append({"kind": "quadrotor", "count": len(quads), "poses": quads, "altitude": 1.0})
    return {
        "seed": 5,
        "duration": duration,
        "arena": arena or {"kind": "open", "size": [4.0, 4.0]},
        "robots": robots,
        "sensors": NOISE_FREE if sensors is None else sensors,
    }


@pytest.fixture
def scene():
    """The :func:`make_scene` factory."""
    return make_scene


@pytest.fixture
def noise_free():
    """Noise-free settings of the bearing, range and landmark bearing sensors (a copy)."""
    return {k: dict(v) for k, v in NOISE_FREE.items()}
