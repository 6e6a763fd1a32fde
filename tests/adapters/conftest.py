"""Recordings the adapter tests share: noise-free simulated teams, and a small MRCLAM-format
dataset whose sightings are exact (so that motion compensation can be checked exactly)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import MrclamData, read_mrclam
from teamloc.sim.world import World

NOISE_FREE = {
    "bearing": {"noise": {"kind": "none"}, "max_range": 3.0},
    "range": {"noise_std": 0.0},
    "landmark_bearing": {"noise": {"kind": "none"}},
}


@pytest.fixture(scope="session")
def rec():
    """Six e-pucks on random waypoints around a pillar, two landmarks, no noise."""
    sc = {
        "seed": 4,
        "duration": 6.0,
        "arena": {
            "kind": "pillars",
            "pillars": [[0.0, 0.0, 0.2]],
            "landmarks": [[-0.5, 1.8], [0.5, 1.8]],
        },
        "robots": [{"kind": "epuck", "count": 6, "motion": "random_waypoints"}],
        "sensors": NOISE_FREE,
    }
    return World(sc).run()


@pytest.fixture(scope="session")
def air_rec():
    """Four quadrotors climbing to different altitudes and flying sideways (tilted)."""
    robots = [
        {
            "kind": "quadrotor",
            "poses": [[x, y, yaw]],
            "altitude": z,
            "motion": "waypoints",
            "waypoints": [[x + 0.6, y, z]],
            "loop": False,
        }
        for x, y, yaw, z in [
            (-1, -1, 0.3, 0.4),
            (0, -1, -2.0, 0.6),
            (-1, 0, 1.5, 0.8),
            (1, 0.5, 3.0, 0.5),
        ]
    ]
    sc = {
        "seed": 2,
        "duration": 2.0,
        "sensing_rate": 10.0,
        "robots": robots,
        "sensors": NOISE_FREE | {"bearing": {"noise": {"kind": "none"}, "max_range": 5.0}},
    }
    return World(sc).run()


# --- an exact MRCLAM-format dataset ---------------------------------------------------------
T0 = 1_300_000_000.0
LANDMARKS = {4: (1.0, 2.0), 5: (-1.5, 0.5), 6: (3.0, -2.0), 7: (0.0, -3.0)}
# Start pose, v [m/s], omega [rad/s]: three robots on arcs (robot 3 straight).
MOTION = {
    1: ((0.5, -0.5, 3.0), 0.1, 0.5),
    2: ((-1.0, 1.0, -1.0), 0.08, -0.3),
    3: ((2.0, 0.0, 0.3), 0.12, 0.0),
}
ODO_START, ODO_DT, ODO_N = 0.5, 0.015, 600  # logged velocities from 0.5 s to 9.5 s
FRAMES = 30  # camera frames per robot, 0.23 s apart from 1 s on


def arc_pose(robot: int, t: np.ndarray) -> np.ndarray:
    """Closed-form pose (x, y, theta) of a synthetic robot (0-based index): at rest, a
    constant (v, w) arc, at rest."""
    (x0, y0, th0), v, w = MOTION[robot + 1]
    tau = np.clip(np.asarray(t, dtype=float) - ODO_START, 0.0, (ODO_N - 1) * ODO_DT)
    th = th0 + w * tau
    if w == 0.0:
        return np.stack([x0 + v * tau * np.cos(th0), y0 + v * tau * np.sin(th0), th], axis=1)
    x = x0 + v / w * (np.sin(th) - np.sin(th0))
    y = y0 - v / w * (np.cos(th) - np.cos(th0))
    return np.stack([x, y, wrap_angle(th)], axis=1)


def _lines(header: str, rows) -> str:
    return f"# exact synthetic data\n# {header}\n" + "".join(r + "\n" for r in rows)


def _sightings(k: int) -> list[str]:
    """Robot k's camera frames: every other robot and every landmark, exact range and
    bearing at the (millisecond) time stamp."""
    rows = []
    for f in range(FRAMES):
        t = round(1.0 + 0.05 * k + 0.23 * f, 3)
        me = arc_pose(k - 1, np.array([t]))[0]
        targets = {11 + j - 1: arc_pose(j - 1, np.array([t]))[0][:2] for j in MOTION if j != k}
        targets |= {21 + s - 4: np.array(xy) for s, xy in LANDMARKS.items()}
        for code, p in targets.items():
            d = p - me[:2]
            bearing = float(wrap_angle(np.arctan2(d[1], d[0]) - me[2]))
            rows.append(f"{T0 + t:.3f} \t{code:4d} \t{np.hypot(*d):.9f} \t{bearing:.12f} ")
    return rows


def write_exact(folder: Path) -> Path:
    folder.mkdir(parents=True)
    codes = {1: 11, 2: 12, 3: 13, 4: 21, 5: 22, 6: 23, 7: 24}
    (folder / "Barcodes.dat").write_text(
        _lines("Subject Barcode", [f"{s} {b}" for s, b in codes.items()])
    )
    (folder / "Landmark_Groundtruth.dat").write_text(
        _lines("Subject x y sx sy", [f"{s} {x} {y} 0.001 0.001" for s, (x, y) in LANDMARKS.items()])
    )
    t_gt = np.arange(1001) * 0.01
    for k in MOTION:
        pose = arc_pose(k - 1, t_gt)
        (folder / f"Robot{k}_Groundtruth.dat").write_text(
            _lines(
                "Time x y theta",
                [
                    f"{T0 + t:.3f} {x:.12f} {y:.12f} {th:.12f}"
                    for t, (x, y, th) in zip(t_gt, pose, strict=True)
                ],
            )
        )
        _, v, w = MOTION[k]
        t_odo = ODO_START + np.arange(ODO_N) * ODO_DT
        (folder / f"Robot{k}_Odometry.dat").write_text(
            _lines("Time v w", [f"{T0 + t:.3f} {v:.3f} {w:.3f}" for t in t_odo])
        )
        (folder / f"Robot{k}_Measurement.dat").write_text(
            _lines("Time Subject range bearing", _sightings(k))
        )
    return folder


@dataclass(frozen=True)
class Exact:
    """The exact dataset: parsed, and its landmarks in the dataset's (sorted) order."""

    data: MrclamData
    landmarks: np.ndarray

    def pose(self, robot: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(k, 3) true poses of ``robot[k]`` at ``t[k]``."""
        out = np.empty((len(t), 3))
        for r in np.unique(robot):
            sel = robot == r
            out[sel] = arc_pose(int(r), t[sel])
        return out


@pytest.fixture(scope="session")
def exact(tmp_path_factory) -> Exact:
    data = read_mrclam(write_exact(tmp_path_factory.mktemp("exact") / "MRCLAM_Exact"))
    return Exact(data=data, landmarks=np.array([LANDMARKS[s] for s in sorted(LANDMARKS)]))
