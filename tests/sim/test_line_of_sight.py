"""The analytic line-of-sight backend against the MuJoCo one (``mj_multiRay``): the same
visibility on every scenario, exact ties, the geoms it refuses, and the scenario setting."""

import warnings

import mujoco
import numpy as np
import pytest

from teamloc.models.scene import GROUP_BODY, GROUP_STATIC, build_scene
from teamloc.sim.line_of_sight import AnalyticCaster, UnsupportedGeomError
from teamloc.sim.scenario import ScenarioError, load_scenario, scenario_names, seed_streams
from teamloc.sim.sensing import RayCaster, Sensors, TeamIndex, line_of_sight_caster
from teamloc.sim.world import World

# Landmarks off the floor, at several heights: rays from and to the air.
LANDMARKS_3D = [[0.0, 1.5, 0.05], [1.5, 0.0, 0.3], [-1.5, -1.5, 1.0], [0.5, -0.5, 0.0]]


def mixed(kind, n_ground, n_air, seed, **arena):
    """A scenario dict: e-pucks and quadrotors in a 4 x 4 m arena with 3-D landmarks."""
    robots = [{"kind": "epuck", "count": n_ground}]
    if n_air:
        robots.append({"kind": "quadrotor", "count": n_air, "altitude": 1.0})
    arena = {"kind": kind, "size": [4.0, 4.0], "landmarks": LANDMARKS_3D, **arena}
    return {"seed": seed, "duration": 1.0, "arena": arena, "robots": robots}


EXTRA_SCENARIOS = {
    "walls_air": mixed("walls", 10, 5, 1, n_walls=4),
    "pillars_air": mixed("pillars", 10, 5, 2, n_pillars=8),
    "open_air": mixed("open", 6, 8, 3),
}


class Scene:
    """A compiled scene with its team and sensors (for the eyes-to-targets geometry)."""

    def __init__(self, sc, model):
        self.layout, self.model = sc.layout, model
        self.data = mujoco.MjData(model)
        self.team = TeamIndex(model, [r.name for r in sc.robots], sc.kinds)
        rngs = {k: np.random.default_rng(v) for k, v in seed_streams(0).items()}
        self.sensors = Sensors(model, self.team, sc.sensors, rngs, 0.05)

    @classmethod
    def of(cls, source, edit=None):
        """The scene of a scenario, its spec changed by ``edit(spec, scenario)`` first."""
        sc = load_scenario(source)
        spec = build_scene(sc.layout, sc.placements, sc.physics_dt)
        if edit is not None:
            edit(spec, sc)
        return cls(sc, spec.compile())

    def place(self, i, pos, quat):
        a = self.team.qpos[i]
        self.data.qpos[a : a + 3], self.data.qpos[a + 3 : a + 7] = pos, quat

    def both(self, mask):
        """Both backends' visibility on the current state."""
        mujoco.mj_kinematics(self.model, self.data)
        eye, rel, dist, _, _ = self.sensors.geometry(self.data)
        args = (self.data, eye, rel, dist, mask)
        ref = RayCaster(self.model, self.team).cast(*args)
        return ref, AnalyticCaster(self.model, self.team).cast(*args)


def yaw_quat(yaw, tilt=(0.0, 0.0)):
    q = np.array([np.cos(yaw / 2), tilt[0], tilt[1], np.sin(yaw / 2)])
    return q / np.linalg.norm(q)


def scatter(s, rng):
    """Random poses anywhere in the arena (into the obstacles and each other too): e-pucks
    nearly level, quadrotors at any height, tilted or tumbling."""
    half = np.asarray(s.layout.size) / 2
    for i in range(s.team.n):
        x, y = rng.uniform(-half, half)
        if s.team.kinds[i] == "quadrotor":
            if rng.random() < 0.5:
                q = rng.normal(size=4)
                q /= np.linalg.norm(q)
            else:
                q = yaw_quat(rng.uniform(-np.pi, np.pi), rng.normal(0, 0.2, 2))
            s.place(i, (x, y, rng.uniform(0.0, s.layout.height)), q)
        else:
            q = yaw_quat(rng.uniform(-np.pi, np.pi), rng.normal(0, 0.02, 2))
            s.place(i, (x, y, 0.0205 + rng.normal(0, 0.002)), q)


def lattice(s, rng, step=0.05):
    """Poses on a 5 cm lattice, headings a multiple of 90 deg, quadrotors level at the
    e-pucks' eye, chassis top or lattice heights: rays along faces and through edges."""
    half = np.asarray(s.layout.size) / 2
    for i in range(s.team.n):
        x, y = np.round(rng.uniform(-half, half) / step) * step
        q = yaw_quat(rng.integers(4) * np.pi / 2)
        z = 0.0205
        if s.team.kinds[i] == "quadrotor":
            z = rng.choice([0.028, 0.04, 0.065, np.round(rng.uniform(0, s.layout.height), 1)])
        s.place(i, (x, y, z), q)


def full_mask(team):
    """Every ordered robot pair (both directions) and every landmark."""
    n = team.n
    mask = np.ones((n, n + len(team.landmark_pos)), bool)
    mask[np.arange(n), np.arange(n)] = False
    return mask


def mismatches(s, poses, seed):
    """Over random and lattice poses: rays compared, and the first differences."""
    rng, mask, found, pairs = np.random.default_rng(seed), full_mask(s.team), [], 0
    for k in range(poses):
        (scatter if k % 2 else lattice)(s, rng)
        ref, ana = s.both(mask)
        pairs += int(mask.sum())
        found += [(k, int(i), int(j), bool(ref[i, j])) for i, j in np.argwhere(ref != ana)]
    return pairs, found[:5]


@pytest.mark.parametrize("source", [*scenario_names(), *EXTRA_SCENARIOS])
def test_same_visibility_as_mj_multiray(source):
    s = Scene.of(EXTRA_SCENARIOS.get(source, source))
    per_pose = int(full_mask(s.team).sum())
    pairs, found = mismatches(s, max(6, -(-3000 // per_pose)), seed=len(source))
    assert pairs >= 3000 and found == []


def _extras(contype):
    """A spec edit: one static geom of every primitive type, tilted, and one on every robot
    body (off-centre, tilted, colliding with ``contype`` or visual only with 0)."""
    types = [getattr(mujoco.mjtGeom, f"mjGEOM_{t}") for t in G_TYPES]

    def edit(spec, sc):
        rng = np.random.default_rng(4)
        for k in range(10):
            spec.worldbody.add_geom(
                name=f"extra{k}",
                type=types[k % 5],
                pos=[*rng.uniform(-1.3, 1.3, 2), rng.uniform(0, 1)],
                quat=yaw_quat(rng.uniform(-3, 3), rng.normal(0, 1, 2)).tolist(),
                size=rng.uniform(0.03, 0.2, 3).tolist(),
                group=GROUP_STATIC,
            )
        for k, r in enumerate(sc.robots):
            spec.body(f"{r.name}/{r.kind}").add_geom(
                name=f"{r.name}/extra",
                type=types[k % 5],
                pos=rng.uniform(-0.03, 0.03, 3).tolist(),
                quat=yaw_quat(rng.uniform(-3, 3), rng.normal(0, 1, 2)).tolist(),
                size=rng.uniform(0.01, 0.04, 3).tolist(),
                group=GROUP_BODY,
                contype=contype,
                conaffinity=0,
            )

    return edit


G_TYPES = ("SPHERE", "CAPSULE", "ELLIPSOID", "CYLINDER", "BOX")


@pytest.mark.parametrize("contype", [4, 0], ids=["colliding", "visual_only"])
def test_every_primitive_type_static_and_moving(contype):
    # Visual-only geoms on moving bodies are where mj_multiRay's per-body bounding sphere
    # (built from colliding geoms) skips geoms that mj_ray meets: reproduced, not fixed.
    sc = mixed("pillars", 6, 3, 7, n_pillars=2)
    sc["arena"]["size"] = [3.0, 3.0]
    s = Scene.of(sc, _extras(contype))
    pairs, found = mismatches(s, 60, seed=contype)
    assert pairs > 5000 and found == []


def test_ties_at_exact_tangency_block_as_in_mujoco():
    # A wall along x (faces at y = +-0.01, ends at x = +-0.5) and a pillar of radius 1/8
    # (binary fractions, so the tangent ray's discriminant is exactly 0).
    arena = {"kind": "open", "walls": [[-0.5, 0.0, 0.5, 0.0]], "pillars": [[0.0, 1.0, 0.125]]}
    sc = {"arena": arena, "robots": [{"kind": "epuck", "count": 6, "poses": [
        [-1.0, 0.5, 0.0], [1.0, 0.5, 0.0], [-1.0, 1.5, 0.0], [1.0, 1.5, 0.0],
        [0.5, -1.0, 0.0], [0.5, 1.6, 0.0],
    ]}]}  # fmt: skip
    s = Scene.of(sc)
    level = yaw_quat(0.0)
    s.place(0, (-1.0, 0.01, 0.0205), level)  # 0-1: along the wall's +y face
    s.place(1, (1.0, 0.01, 0.0205), level)
    s.place(2, (-1.0, 1.125, 0.0205), level)  # 2-3: tangent to the pillar's round side
    s.place(3, (1.0, 1.125, 0.0205), level)
    s.place(4, (0.5, -1.0, 0.0205), level)  # 4-5: across the wall's end edge at x = 0.5
    s.place(5, (0.5, 0.6, 0.0205), level)
    mask = np.zeros((6, 6), bool)
    mask[0, 1] = mask[2, 3] = mask[4, 5] = True
    ref, ana = s.both(mask)
    np.testing.assert_array_equal(ana, ref)
    # A graze is a hit: every one of these rays is blocked.
    assert not ana[0, 1] and not ana[2, 3] and not ana[4, 5]
    s.place(5, (0.5 + 1e-9, 0.6, 0.0205), level)  # just off the edge: no longer a tie
    s.place(4, (0.5 + 1e-9, -1.0, 0.0205), level)
    ref, ana = s.both(mask)
    assert ana[4, 5] and ref[4, 5]


def _mesh(spec, sc):
    verts = [0, 0, 0, 0.2, 0, 0, 0, 0.2, 0, 0, 0, 0.2]
    spec.add_mesh(name="tetra", uservert=verts, userface=[0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3])
    spec.worldbody.add_geom(
        name="rock", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="tetra", group=GROUP_STATIC
    )


def test_a_mesh_is_refused_by_name_and_the_mujoco_backend_used():
    sc = {**mixed("open", 2, 0, 1), "sensors": {"line_of_sight_backend": "mujoco"}}
    s = Scene.of(sc, _mesh)
    with pytest.raises(UnsupportedGeomError, match="'rock'.*mesh"):
        AnalyticCaster(s.model, s.team)
    with pytest.warns(UserWarning, match="'rock'.*mujoco backend is used"):
        caster = line_of_sight_caster(s.model, s.team, "analytic")
    assert isinstance(caster, RayCaster)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert isinstance(line_of_sight_caster(s.model, s.team, "mujoco"), RayCaster)


def test_backend_setting_is_read_validated_and_used(scene):
    sc = scene([[0, 0, 0], [1, 0, 1]])
    assert load_scenario(sc).sensors.line_of_sight_backend == "analytic"
    assert isinstance(World(sc).sensors.rays, AnalyticCaster)
    sc["sensors"] = {"line_of_sight_backend": "mujoco"}
    assert isinstance(World(sc).sensors.rays, RayCaster)
    sc["sensors"] = {"line_of_sight_backend": "raytrace"}
    with pytest.raises(ScenarioError, match=r"^sensors\.line_of_sight_backend: must be one of"):
        load_scenario(sc)


def test_recordings_are_byte_identical_with_either_backend(tmp_path):
    # The backend is how line of sight is computed, not part of the world: it is not written
    # to the resolved scenario, and the recordings match byte for byte.
    files = []
    for backend in ("mujoco", "analytic"):
        sc = load_scenario("mixed_team").to_dict()
        assert "line_of_sight_backend" not in sc["sensors"]
        sc["duration"] = 2.0
        sc["sensors"]["line_of_sight_backend"] = backend
        files.append(World(sc).run().save(tmp_path / backend).read_bytes())
    assert files[0] == files[1]


def test_rays_along_a_cylinder_axis_and_past_a_tall_pillar():
    # Vertical rays (quadrotors straight above e-pucks): parallel to the e-pucks' and the
    # pillar's axes, where the axis test cannot tell the distance and lets the exact test
    # decide; one passes the pillar within its bounding sphere, one is blocked by its top.
    arena = {"kind": "open", "pillars": [[0.0, 1.0, 0.125]]}
    robots = [
        {"kind": "epuck", "count": 3, "poses": [[0.3, 1.0, 0.0], [-1.0, 0.0, 0.0], [1, -1, 0]]},
        {"kind": "quadrotor", "count": 2, "altitude": 1.0},
    ]
    s = Scene.of({"arena": arena, "robots": robots})
    level = yaw_quat(0.0)
    s.place(0, (0.3, 1.0, 0.0205), level)
    s.place(1, (0.0, 1.0 - 0.2, 0.0205), level)  # under the pillar's bounding sphere
    s.place(2, (1.0, -1.0, 0.0205), yaw_quat(0.3))
    s.place(3, (0.3, 1.0, 1.5), level)  # straight above e-puck 0, beside the pillar
    s.place(4, (0.0, 1.0, 2.5), level)  # above the pillar's top
    mask = full_mask(s.team)
    ref, ana = s.both(mask)
    np.testing.assert_array_equal(ana, ref)
    assert ana[3, 0] and ana[0, 3] and not ana[4, 1]
