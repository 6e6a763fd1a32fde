"""Visibility backends for the Kennedy et al. scenes: who sees whom in a random layout.

A backend maps a :class:`~teamloc.estimators.visibility.VisibilityLayout` (nodes, walls,
pillars, a range) to its (n, n) adjacency, so every backend sees the same layout for the same
seed. Built in:

* ``"geometry"``: the pure-geometry generator of :mod:`teamloc.estimators.visibility` on the
  paper's point nodes;
* ``"geometry_bodies"``: the same generator with every node an e-puck body (a 35 mm disc that
  occludes the lines of sight through it);
* ``"mujoco"``: the layout built as a MuJoCo arena of static e-pucks and measured with the
  simulator's ray-cast bearing sensor (:mod:`teamloc.experiments.sim_visibility`, imported on
  first use so the geometry backends never load MuJoCo).

Point-node backends use layouts drawn as the paper does (nodes anywhere, zero-thickness walls).
Body backends (``"geometry_bodies"``, ``"mujoco"``, or any registered with ``bodies=True``)
need layouts with room for the robots: node centres at least :data:`BODY_SEPARATION` apart and
:data:`BODY_CLEARANCE` from walls and pillars, walls :data:`BODY_WALL_THICKNESS` thick
(:func:`make_layout` with ``bodies=True``); on such a layout ``"mujoco"`` and
``"geometry_bodies"`` give the same graph.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from teamloc.estimators.visibility import VisibilityLayout, random_layout

# E-puck bodies (teamloc.models.scene.EPUCK_RADIUS, not imported: that module loads MuJoCo).
BODY_RADIUS = 0.035  # m, chassis radius: a node's occluding disc
BODY_SEPARATION = 0.09  # m between node centres: two chassis radii plus 2 cm of play
BODY_CLEARANCE = 0.05  # m from a node centre to a wall or pillar: the chassis plus 1.5 cm
BODY_WALL_THICKNESS = 0.02  # m, the simulator's interior walls

VisibilityBackend = Callable[[VisibilityLayout], np.ndarray]
_BACKENDS: dict[str, VisibilityBackend] = {
    "geometry": lambda lay: lay.graph().adjacency,
    "geometry_bodies": lambda lay: lay.graph(node_radius=BODY_RADIUS).adjacency,
}
_BODY_BACKENDS = {"geometry_bodies", "mujoco"}
# Backends that register themselves when their module is imported, on first use.
_LAZY_BACKENDS = {"mujoco": "teamloc.experiments.sim_visibility"}


def register_visibility_backend(
    name: str, backend: VisibilityBackend, *, bodies: bool = False
) -> None:
    """Add a visibility backend.

    Parameters
    ----------
    name : str
        The name trials select it by (their ``visibility_backend`` parameter).
    backend : callable
        ``backend(layout) -> (n, n) bool adjacency``.
    bodies : bool, default False
        Its nodes are physical robots, so its layouts are drawn with room for them.

    Raises
    ------
    ValueError
        If another backend is registered under ``name``.

    Examples
    --------
    >>> register_visibility_backend("_all", lambda lay: ~np.eye(len(lay.positions), dtype=bool))
    >>> has_bodies("_all")
    False
    """
    if name in _BACKENDS and _BACKENDS[name] is not backend:
        raise ValueError(f"visibility backend {name!r} registered twice")
    _BACKENDS[name] = backend
    if bodies:
        _BODY_BACKENDS.add(name)


def has_bodies(backend: str) -> bool:
    """Whether ``backend`` places robot bodies (and so needs layouts with room for them).

    Parameters
    ----------
    backend : str
        A backend name.

    Returns
    -------
    bool
        True for body backends.

    Examples
    --------
    >>> has_bodies("geometry"), has_bodies("mujoco")
    (False, True)
    """
    return backend in _BODY_BACKENDS


def body_room(bodies: bool) -> dict[str, float]:
    """The ``random_layout`` keywords that leave room for robot bodies (none for point nodes).

    Parameters
    ----------
    bodies : bool
        Whether the nodes are robot bodies.

    Returns
    -------
    dict
        ``wall_thickness``, ``clearance`` and ``min_separation`` [m], or nothing.

    Examples
    --------
    >>> body_room(False)
    {}
    >>> sorted(body_room(True))
    ['clearance', 'min_separation', 'wall_thickness']
    """
    if not bodies:
        return {}
    return {
        "wall_thickness": BODY_WALL_THICKNESS,
        "clearance": BODY_CLEARANCE,
        "min_separation": BODY_SEPARATION,
    }


def make_layout(
    visibility: str,
    rng: np.random.Generator,
    n_nodes: int,
    arena: float,
    occluded_range: float,
    bodies: bool = False,
) -> VisibilityLayout:
    """The scene of one trial.

    Parameters
    ----------
    visibility : str
        A range in metres (``"1.5"``), or ``"walls"`` / ``"pillars"`` (two random walls or
        two random pillar pairs, with ``occluded_range``).
    rng : numpy.random.Generator
        The layout's random stream.
    n_nodes : int
        Number of nodes.
    arena : float
        Side of the square [m].
    occluded_range : float
        Sensing range with walls or pillars [m].
    bodies : bool, default False
        Leave room for e-puck bodies (the random draws differ).

    Returns
    -------
    VisibilityLayout
        The layout.

    Raises
    ------
    ValueError
        If ``visibility`` is neither a number nor ``"walls"`` / ``"pillars"``.

    Examples
    --------
    >>> lay = make_layout("2", np.random.default_rng(0), 10, 4.0, 1.5)
    >>> lay.positions.shape, lay.max_range
    ((10, 2), 2.0)
    """
    room = body_room(bodies)
    if visibility in ("walls", "pillars"):
        return random_layout(visibility, rng, n_nodes, arena, occluded_range, **room)
    try:
        radius = float(visibility)
    except ValueError:
        raise ValueError(
            f"visibility must be a range in metres or 'walls'/'pillars', got {visibility!r}"
        ) from None
    return random_layout("radius", rng, n_nodes, arena, radius, **room)


def visible(layout: VisibilityLayout, backend: str) -> np.ndarray:
    """Who sees whom in a layout, by a backend.

    Parameters
    ----------
    layout : VisibilityLayout
        The scene.
    backend : str
        A registered backend (lazy ones are imported on first use).

    Returns
    -------
    numpy.ndarray
        (n, n) bool adjacency.

    Raises
    ------
    ValueError
        If the backend is unknown or returns an adjacency of the wrong shape.

    Examples
    --------
    >>> lay = make_layout("2", np.random.default_rng(0), 10, 4.0, 1.5)
    >>> visible(lay, "geometry").shape
    (10, 10)
    """
    if backend not in _BACKENDS and backend in _LAZY_BACKENDS:
        importlib.import_module(_LAZY_BACKENDS[backend])
    if backend not in _BACKENDS:
        raise ValueError(
            f"unknown visibility_backend {backend!r}; known: "
            f"{', '.join(sorted(set(_BACKENDS) | set(_LAZY_BACKENDS)))}"
        )
    adj = np.asarray(_BACKENDS[backend](layout), dtype=bool)
    n = len(layout.positions)
    if adj.shape != (n, n):
        raise ValueError(f"backend {backend!r} returned adjacency of shape {adj.shape}")
    return adj
