"""The MJCF models carry the real robots' numbers, and the scene keeps contacts cheap."""

import mujoco
import numpy as np
import pytest

from teamloc.models import scene as S
from teamloc.models.scene import ArenaLayout, RobotPlacement, build_scene


@pytest.fixture(scope="module")
def model():
    layout = ArenaLayout(
        size=np.array([3.0, 3.0]),
        walls=np.array([[-1.0, 0.0, 1.0, 0.0]]),
        pillars=np.array([[0.8, 0.8, 0.1]]),
        landmarks=np.array([[0.0, 1.2, 0.028]]),
    )
    robots = [
        RobotPlacement("epuck", "e0", (0.0, -0.5, 0.0)),
        RobotPlacement("quadrotor", "q0", (-0.8, 0.8, 0.0)),
    ]
    return build_scene(layout, robots).compile()


def subtree_mass(m, name):
    return m.body_subtreemass[m.body(name).id]


def test_epuck_mass_and_geometry(model):
    assert subtree_mass(model, "e0/epuck") == pytest.approx(0.150, abs=0.005)
    chassis = model.geom("e0/chassis")
    assert chassis.size[0] * 2 == pytest.approx(0.070)
    assert chassis.size[1] * 2 == pytest.approx(0.050)
    assert model.geom("e0/left_tyre").size[0] == pytest.approx(S.EPUCK_WHEEL_RADIUS)
    ly = model.body("e0/left_wheel").pos[1]
    ry = model.body("e0/right_wheel").pos[1]
    assert ly - ry == pytest.approx(S.EPUCK_WHEEL_SEPARATION)
    for act in ("e0/left_motor", "e0/right_motor"):
        np.testing.assert_allclose(
            model.actuator(act).ctrlrange,
            [-S.EPUCK_MAX_WHEEL_SPEED, S.EPUCK_MAX_WHEEL_SPEED],
            rtol=1e-4,
        )
    # 1000 steps/s of a 1000-step stepper on a 20.5 mm wheel is about 0.129 m/s.
    assert S.EPUCK_MAX_WHEEL_SPEED * S.EPUCK_WHEEL_RADIUS == pytest.approx(0.129, abs=0.001)


def test_quadrotor_numbers(model):
    body = model.body("q0/quadrotor")
    assert body.mass[0] == pytest.approx(0.027)
    np.testing.assert_allclose(body.inertia, [1.4e-5, 1.4e-5, 2.2e-5])
    total = sum(model.actuator(f"q0/thrust{k}").ctrlrange[1] for k in range(1, 5))
    assert total / (0.027 * 9.81) == pytest.approx(2.25, rel=0.01)
    sites = np.array([model.site(f"q0/m{k}").pos for k in range(1, 5)])
    diag = np.linalg.norm(sites[0] - sites[2])
    assert diag == pytest.approx(0.092, abs=0.001)
    gears = np.array([model.actuator(f"q0/thrust{k}").gear for k in range(1, 5)])
    np.testing.assert_allclose(gears[:, 5], S.QUAD_YAW_SIGNS * 7.94e-12 / 3.16e-10, rtol=1e-3)
    assert gears[:, 5].sum() == pytest.approx(0.0)


def _collides(m, a, b):
    return bool(
        (m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a])
    )


def test_contact_filtering(model):
    m = model
    floor = m.geom("floor").id
    chassis = m.geom("e0/chassis").id
    tyre = m.geom("e0/left_tyre").id
    hull = m.geom("q0/hull").id
    wall, pillar = m.geom("wall0").id, m.geom("pillar0").id
    assert _collides(m, floor, tyre) and not _collides(m, floor, chassis)
    assert _collides(m, chassis, wall) and _collides(m, chassis, pillar)
    assert not _collides(m, tyre, wall)
    assert _collides(m, hull, floor) and _collides(m, hull, wall) and _collides(m, hull, chassis)
    visual = [g for g in range(m.ngeom) if m.geom_group[g] == S.GROUP_VISUAL and g != floor]
    assert visual and all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in visual)


def test_ray_groups_exclude_wheels(model):
    m = model
    for g in range(m.ngeom):
        seen = bool(S.RAY_GEOMGROUP[m.geom_group[g]]) if m.geom_group[g] < 6 else False
        name = m.geom(g).name
        if "tyre" in name or "slider" in name or name == "floor":
            assert not seen, name
        if name.endswith(("chassis", "hull")) or name.startswith(("wall", "pillar", "landmark")):
            assert seen, name


def test_epuck_rests_on_three_contacts_or_fewer():
    layout = ArenaLayout(size=np.array([2.0, 2.0]))
    m = build_scene(layout, [RobotPlacement("epuck", "e", (0, 0, 0))]).compile()
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 500)
    assert d.ncon <= 3
    assert d.qpos[2] == pytest.approx(S.EPUCK_REST_HEIGHT, abs=5e-4)
    upright = d.xmat[m.body("e/epuck").id].reshape(3, 3)[2, 2]
    assert upright > np.cos(np.deg2rad(3))


def test_duplicate_robot_names_rejected():
    layout = ArenaLayout(size=np.array([2.0, 2.0]))
    with pytest.raises(ValueError, match="unique"):
        build_scene(
            layout,
            [RobotPlacement("epuck", "a", (0, 0, 0)), RobotPlacement("epuck", "a", (0.5, 0, 0))],
        )
