"""The MuJoCo visibility backend: a Kennedy et al. visibility layout (Fig. 4) built as a
simulated arena and measured with the simulator's ray-cast bearing sensor.

Each node becomes a static e-puck at its position, walls become boxes of the layout's wall
thickness and pillars cylinders, all as tall as the arena; the bearing sensor (360 deg field of
view, the layout's range, no noise) then reports who sees whom. Robot bodies occlude too, as
discs of the e-puck's 35 mm radius: the pure-geometry generator gives the same graph with
``layout.graph(node_radius=EPUCK_RADIUS)`` on layouts drawn with room for the bodies.

Importing this module registers the backend as ``"mujoco"`` in
:mod:`teamloc.experiments.visibility` (which imports it on first use).
"""

from __future__ import annotations

import mujoco
import numpy as np

from teamloc.estimators.visibility import VisibilityLayout
from teamloc.experiments.visibility import register_visibility_backend
from teamloc.models.scene import EPUCK_RADIUS
from teamloc.sim.world import World

MIN_WALL_THICKNESS = 1e-3  # m: a zero-thickness layout wall becomes a 1 mm box


def layout_scenario(layout: VisibilityLayout) -> dict:
    """The scenario of a layout: static e-pucks at the nodes, walls and pillars as obstacles.

    The arena is the layout's square (shifted to be centred on the origin), grown to contain
    every wall and pillar; the boundary does not affect visibility.

    Parameters
    ----------
    layout : VisibilityLayout
        The scene.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World` (bearings only, no noise).

    Examples
    --------
    >>> from teamloc.experiments.visibility import make_layout
    >>> lay = make_layout("walls", np.random.default_rng(1), 5, 4.0, 1.5, bodies=True)
    >>> layout_scenario(lay)["arena"]["kind"]
    'walls'
    """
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
    """Symmetric visibility of the layout's nodes from ray casts in MuJoCo.

    Parameters
    ----------
    layout : VisibilityLayout
        The scene, drawn with room for e-puck bodies.

    Returns
    -------
    numpy.ndarray
        (n, n) bool adjacency (i sees j or j sees i).

    Raises
    ------
    teamloc.sim.scenario.ScenarioError
        When nodes are closer than two e-puck radii or touch an obstacle (draw the layout
        with ``min_separation`` and ``clearance``).

    Examples
    --------
    >>> from teamloc.experiments.visibility import make_layout
    >>> lay = make_layout("2", np.random.default_rng(1), 5, 4.0, 1.5, bodies=True)
    >>> mujoco_adjacency(lay).shape  # doctest: +SKIP
    (5, 5)
    """
    world = World(layout_scenario(layout))
    mujoco.mj_kinematics(world.model, world.data)
    bearings = world.sensors.measure(0, world.data)["bearings"]
    n = len(layout.positions)
    adj = np.zeros((n, n), dtype=bool)
    adj[bearings["observer"], bearings["target"]] = True
    return adj | adj.T


register_visibility_backend("mujoco", mujoco_adjacency)
