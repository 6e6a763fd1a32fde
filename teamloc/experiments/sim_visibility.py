"""The MuJoCo visibility backend: a Kennedy et al. visibility layout (Fig. 4) built as a
simulated arena and measured with the simulator's ray-cast bearing sensor.

Each node becomes a static e-puck at its position, walls become boxes of the layout's wall
thickness and pillars cylinders, all as tall as the arena; the bearing sensor (360 deg field of
view, the layout's range, no noise) then reports who sees whom. Robot bodies occlude too, as
discs of the e-puck's 35 mm radius — the pure-geometry generator gives the same graph with
``layout.graph(node_radius=EPUCK_RADIUS)`` (see ``tests/experiments/test_sim_visibility.py``).

Importing this module registers the backend as ``"mujoco"`` for the Kennedy experiments.
"""

from __future__ import annotations

import mujoco
import numpy as np

from teamloc.estimators.visibility import VisibilityLayout
from teamloc.experiments.kennedy_table1 import register_visibility_backend
from teamloc.models.scene import EPUCK_RADIUS
from teamloc.sim.world import World

MIN_WALL_THICKNESS = 1e-3  # m: a zero-thickness layout wall becomes a 1 mm box


def layout_scenario(layout: VisibilityLayout) -> dict:
    """The scenario of a layout: the arena is the layout's square (shifted to be centred on the
    origin), grown to contain every wall and pillar; the boundary does not affect visibility."""
    shift = -layout.arena / 2.0
    pos = np.asarray(layout.positions, dtype=float) + shift
    walls = np.asarray(layout.walls, dtype=float).reshape(-1, 4) + shift
    pillars = np.asarray(layout.pillars, dtype=float).reshape(-1, 3).copy()
    pillars[:, :2] += shift
    extent = max(
        layout.arena / 2.0,
        float(np.abs(walls).max(initial=0.0)),
        float((np.abs(pillars[:, :2]) + pillars[:, 2:3]).max(initial=0.0)),
        float(np.abs(pos).max(initial=0.0)) + EPUCK_RADIUS,
    )
    size = 2.0 * extent + 0.2
    return {
        "name": f"visibility-{layout.model}",
        "seed": 0,
        "duration": 0.05,
        "arena": {
            "kind": "walls" if len(walls) else ("pillars" if len(pillars) else "open"),
            "size": [size, size],
            "walls": walls.tolist(),
            "pillars": pillars.tolist(),
            "wall_thickness": max(layout.wall_thickness, MIN_WALL_THICKNESS),
        },
        "robots": [
            {
                "kind": "epuck",
                "count": len(pos),
                "motion": "static",
                "poses": [[float(x), float(y), 0.0] for x, y in pos],
            }
        ],
        "sensors": {
            "bearing": {"max_range": float(min(layout.max_range, 1e3)), "noise": {"kind": "none"}},
            "range": {"enabled": False},
            "landmark_bearing": {"enabled": False},
        },
    }


def mujoco_adjacency(layout: VisibilityLayout) -> np.ndarray:
    """(n, n) symmetric visibility of the layout's nodes from ray casts in MuJoCo.

    Raises:
        teamloc.sim.scenario.ScenarioError: when nodes are closer than two e-puck radii or
            touch an obstacle (draw the layout with ``min_separation`` and ``clearance``).
    """
    world = World(layout_scenario(layout))
    mujoco.mj_kinematics(world.model, world.data)
    bearings = world.sensors.measure(0, world.data)["bearings"]
    n = len(layout.positions)
    adj = np.zeros((n, n), dtype=bool)
    adj[bearings["observer"], bearings["target"]] = True
    return adj | adj.T


register_visibility_backend("mujoco", mujoco_adjacency)
