"""Programmatic scene building with :class:`mujoco.MjSpec` (no string templating).

A scene is an arena (floor, boundary walls, interior walls, cylindrical pillars, landmark
beacons) plus N robots, each attached from its own MJCF file under the name prefix
``"<name>/"`` and given a free joint.

Geom groups, shared by every piece so sensors can select what their rays see:

====== ===========================================================
group  contents
====== ===========================================================
0      floor and visual-only geoms (contype 0: robot top plates, nose stripes, wheels,
       quadrotor arms, board and rotors); never ray-cast
1      static occluders: walls, pillars, landmark beacons
2      robot bodies: e-puck chassis, quadrotor hull (ray-cast)
3      wheels and sliders (never ray-cast: a robot's own wheels must not block its rays)
4      sites only: sensor origins, motor sites, landmark points (no geoms)
5      boundary walls (never ray-cast: a segment between two points inside the convex
       arena cannot reach them, so casting against them is wasted work)
====== ===========================================================

MuJoCo's viewer, :class:`mujoco.Renderer` and the environments' ``rgb_array`` frames show
groups 0-2 by default, so a frame shows the robots as they look (the e-pucks' orange plate
with a dark nose stripe, the quadrotors' rotors, the front pair red) and hides the
collision-only wheel spheres and sliders; enable 3 and 5 in ``mjvOption.geomgroup`` for
those and the boundary.

Cameras: ``top`` looks straight down with an orthographic projection whose image height is
the arena's larger side plus a margin (the environments' ``render_camera="top"``; MuJoCo's
viewer lists it). Lighting: a sun straight above (soft specular, so the floor does not
glare) and a brighter headlight than MuJoCo's default, so vertical faces are not black.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources

import mujoco
import numpy as np

GROUP_FLOOR, GROUP_STATIC, GROUP_BODY, GROUP_WHEELS, GROUP_SITES, GROUP_BOUNDARY = range(6)
# Visual-only geoms share the floor's group: never ray-cast and shown by MuJoCo by default.
GROUP_VISUAL = GROUP_FLOOR
# The groups MuJoCo's renderers show unless told otherwise (mjvOption's default).
DEFAULT_VISIBLE_GROUPS = (0, 1, 2)
# Rays see static occluders and robot bodies only.
RAY_GEOMGROUP = np.array([0, 1, 1, 0, 0, 0], dtype=np.uint8)

# contype/conaffinity bits (see the MJCF files): the e-puck chassis never meets the floor,
# so no chassis-floor pair reaches the narrow phase.
BIT_FLOOR, BIT_WHEELS, BIT_STATIC, BIT_BODY, BIT_AIR = 1, 2, 4, 8, 16

ROBOT_FILES = {"epuck": "epuck.xml", "quadrotor": "quadrotor.xml"}

# Facts of the models that controllers, sensors and tests rely on (kept equal to the MJCF).
EPUCK_WHEEL_RADIUS = 0.0205  # m
EPUCK_WHEEL_SEPARATION = 0.053  # m
EPUCK_MAX_WHEEL_SPEED = 2.0 * np.pi  # rad/s: 1000 steps/s of a 1000-step/rev stepper
EPUCK_RADIUS = 0.035  # m, chassis
EPUCK_REST_HEIGHT = EPUCK_WHEEL_RADIUS  # m, body origin above the floor at rest
EPUCK_EYE = np.array([0.0, 0.0, 0.0075])  # m, sensor origin in the body frame
QUAD_MASS = 0.027  # kg
QUAD_INERTIA = np.array([1.4e-5, 1.4e-5, 2.2e-5])  # kg m^2
QUAD_ARM = 0.0325  # m, motor x and y offsets from the centre (92 mm diagonal)
QUAD_MAX_THRUST = 0.149  # N per motor
QUAD_YAW_COEFF = 7.94e-12 / 3.16e-10  # m, reaction moment per newton of thrust (km / kf)
QUAD_YAW_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])  # reaction moment sign of motors 1..4
QUAD_HALF_HEIGHT = 0.012  # m, hull half height: rest height of the origin
QUAD_RADIUS = 0.046 * np.sqrt(2.0)  # m, hull half diagonal
QUAD_EYE = np.zeros(3)
EYE = {"epuck": EPUCK_EYE, "quadrotor": QUAD_EYE}
REST_HEIGHT = {"epuck": EPUCK_REST_HEIGHT, "quadrotor": QUAD_HALF_HEIGHT}
FOOTPRINT_RADIUS = {"epuck": EPUCK_RADIUS, "quadrotor": QUAD_RADIUS}
TOP_CAMERA = "top"
TOP_CAMERA_MARGIN = 0.3  # m added to the arena's larger side: the boundary walls and a border


@dataclass(frozen=True)
class ArenaLayout:
    """Concrete arena geometry, all in metres in the world frame.

    Attributes
    ----------
    size : numpy.ndarray
        (2,) floor extent (x, y), centred on the origin; boundary walls stand just outside it.
    height : float
        Wall and pillar height (the arena's ceiling for quadrotors).
    walls : numpy.ndarray
        (k, 4) interior wall segments x0 y0 x1 y1 (centre lines).
    pillars : numpy.ndarray
        (k, 3) cylindrical pillars x y radius.
    landmarks : numpy.ndarray
        (L, 3) landmark points; each stands on a thin beacon pole.
    wall_thickness : float
        Interior wall thickness.
    boundary : bool
        Whether to build boundary walls.
    landmark_radius : float
        Beacon pole radius.
    """

    size: np.ndarray
    height: float = 2.0
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    pillars: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    landmarks: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wall_thickness: float = 0.02
    boundary: bool = True
    landmark_radius: float = 0.015


@dataclass(frozen=True)
class RobotPlacement:
    """One robot of the scene: kind (a key of :data:`ROBOT_FILES`), unique name, initial planar
    pose (x [m], y [m], yaw [rad])."""

    kind: str
    name: str
    pose: tuple[float, float, float]


def _quat_yaw(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _add_static_box(body, name, pos, size, yaw, rgba, group=GROUP_STATIC) -> None:
    """A static box geom (walls) that collides with robot bodies and quadrotors."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(pos),
        quat=_quat_yaw(yaw),
        size=list(size),
        group=group,
        contype=BIT_STATIC,
        conaffinity=BIT_BODY | BIT_AIR,
        rgba=rgba,
    )


def _add_static_cylinder(body, name, pos, radius, half_height, rgba) -> None:
    """A static upright cylinder geom (pillars, beacon poles)."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        pos=list(pos),
        size=[radius, half_height, 0],
        group=GROUP_STATIC,
        contype=BIT_STATIC,
        conaffinity=BIT_BODY | BIT_AIR,
        rgba=rgba,
    )


def build_scene(
    layout: ArenaLayout,
    robots: Sequence[RobotPlacement],
    physics_dt: float = 0.002,
) -> mujoco.MjSpec:
    """Compose the arena and the robots into one :class:`mujoco.MjSpec`.

    Robots are attached from the package's MJCF files under the prefix ``"<name>/"`` at
    their rest height, each with a free joint named ``"<name>/root"``.

    Parameters
    ----------
    layout : ArenaLayout
        The arena.
    robots : sequence of RobotPlacement
        The team (unique names).
    physics_dt : float
        MuJoCo time step [s].

    Returns
    -------
    mujoco.MjSpec
        The scene; ``.compile()`` gives the model.

    Raises
    ------
    ValueError
        Duplicate robot names or an unknown robot kind.

    Examples
    --------
    >>> import numpy as np
    >>> spec = build_scene(ArenaLayout(size=np.array([2.0, 2.0])),
    ...                    [RobotPlacement("epuck", "e0", (0.0, 0.0, 0.0))])
    >>> spec.compile().body("e0/epuck").name
    'e0/epuck'
    """
    names = [r.name for r in robots]
    if len(set(names)) != len(names):
        raise ValueError("build_scene: robot names must be unique")
    bad = [r.kind for r in robots if r.kind not in ROBOT_FILES]
    if bad:
        raise ValueError(f"build_scene: unknown robot kind {bad[0]!r}, allowed {list(ROBOT_FILES)}")
    spec = _new_spec(physics_dt)
    world = spec.worldbody
    _add_floor(world, layout)
    if layout.boundary:
        _add_boundary(world, layout)
    _add_obstacles(world, layout)
    _add_landmarks(world, layout)
    _add_top_camera(world, layout)
    for robot in robots:
        _attach_robot(world, robot)
    return spec


def _new_spec(physics_dt: float) -> mujoco.MjSpec:
    """An empty spec with the simulator's options and offscreen buffer size."""
    spec = mujoco.MjSpec()
    spec.modelname = "teamloc_arena"
    spec.option.timestep = physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    # No meshes (midphase BVHs buy nothing) and robots rarely touch (island discovery costs
    # more than it saves): together about a quarter of a team's step time, same physics.
    spec.option.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_MIDPHASE | mujoco.mjtDisableBit.mjDSBL_ISLAND
    )
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    # MuJoCo's default headlight (ambient 0.1) leaves faces the sun does not reach nearly black.
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    return spec


def _add_floor(world, layout: ArenaLayout) -> None:
    """The sun and the floor plane (half a metre beyond the arena on each side)."""
    sx, sy = (float(v) for v in layout.size)
    world.add_light(
        name="sun",
        pos=[0, 0, 2.0 * float(layout.height) + 2.0],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.55, 0.55, 0.55],
        specular=[0.08, 0.08, 0.08],
    )
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[sx / 2 + 0.5, sy / 2 + 0.5, 0.05],
        group=GROUP_FLOOR,
        contype=BIT_FLOOR,
        conaffinity=BIT_WHEELS | BIT_AIR,
        rgba=[0.55, 0.6, 0.55, 1],
    )


def _add_boundary(world, layout: ArenaLayout) -> None:
    """Four walls just outside the floor extent (group 5: never ray-cast)."""
    sx, sy = (float(v) for v in layout.size)
    h, t = float(layout.height), 0.05
    sides = [
        (0.0, sy / 2 + t, sx / 2 + 2 * t, t),
        (0.0, -sy / 2 - t, sx / 2 + 2 * t, t),
        (sx / 2 + t, 0.0, t, sy / 2),
        (-sx / 2 - t, 0.0, t, sy / 2),
    ]
    for k, (cx, cy, hx, hy) in enumerate(sides):
        _add_static_box(
            world,
            f"boundary{k}",
            (cx, cy, h / 2),
            (hx, hy, h / 2),
            0.0,
            [0.6, 0.6, 0.65, 1],
            group=GROUP_BOUNDARY,
        )


def _add_obstacles(world, layout: ArenaLayout) -> None:
    """Interior walls (boxes along their centre lines) and pillars, full height."""
    h = float(layout.height)
    for k, (x0, y0, x1, y1) in enumerate(np.asarray(layout.walls, dtype=float)):
        length = float(np.hypot(x1 - x0, y1 - y0))
        _add_static_box(
            world,
            f"wall{k}",
            ((x0 + x1) / 2, (y0 + y1) / 2, h / 2),
            (length / 2, layout.wall_thickness / 2, h / 2),
            float(np.arctan2(y1 - y0, x1 - x0)),
            [0.75, 0.55, 0.4, 1],
        )
    for k, (x, y, r) in enumerate(np.asarray(layout.pillars, dtype=float)):
        _add_static_cylinder(world, f"pillar{k}", (x, y, h / 2), r, h / 2, [0.45, 0.45, 0.7, 1])


def _add_landmarks(world, layout: ArenaLayout) -> None:
    """A beacon pole (geom ``landmark<k>``, an occluder) up to just above each landmark
    point, and the point itself as site ``landmark<k>``."""
    for k, (x, y, z) in enumerate(np.asarray(layout.landmarks, dtype=float)):
        pole = max(z, 0.02) + 0.02
        _add_static_cylinder(
            world,
            f"landmark{k}",
            (x, y, pole / 2),
            layout.landmark_radius,
            pole / 2,
            [0.95, 0.75, 0.1, 1],
        )
        world.add_site(name=f"landmark{k}", pos=[x, y, z], size=[0.01, 0, 0], group=GROUP_SITES)


def top_camera_extent(layout: ArenaLayout) -> float:
    """Image height [m] of the ``top`` camera: the arena's larger side plus the margin."""
    return float(max(layout.size)) + TOP_CAMERA_MARGIN


def _add_top_camera(world, layout: ArenaLayout) -> None:
    """Camera ``top``: straight down over the arena's centre (image up = world +y),
    orthographic, framing the whole arena."""
    world.add_camera(
        name=TOP_CAMERA,
        pos=[0.0, 0.0, float(layout.height) + 1.0],
        quat=[1.0, 0.0, 0.0, 0.0],
        proj=mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC,
        fovy=top_camera_extent(layout),
    )


def _attach_robot(world, robot: RobotPlacement) -> None:
    """Attach the robot's MJCF under ``"<name>/"`` at its rest height, with a free joint."""
    child = mujoco.MjSpec.from_file(
        str(resources.files("teamloc.models").joinpath(ROBOT_FILES[robot.kind]))
    )
    x, y, yaw = robot.pose
    frame = world.add_frame(pos=[x, y, REST_HEIGHT[robot.kind]], quat=_quat_yaw(yaw))
    body = frame.attach_body(child.body(robot.kind), f"{robot.name}/", "")
    body.add_freejoint(name=f"{robot.name}/root")
