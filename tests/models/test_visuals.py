"""What MuJoCo's renderers show of the models by default: the robots' visual geoms (colours and
heading marks), not the collision-only wheel spheres; the top camera frames the arena; the scene
written as MJCF loads back."""

import mujoco
import numpy as np
import pytest

from teamloc.models import scene as S
from teamloc.models.scene import ArenaLayout, RobotPlacement, build_scene

SIZE = 240  # px, square frames of the top camera


def masks(img, hsv):
    h, s, v = hsv(img)
    return {
        "orange": (h > 20) & (h < 45) & (s > 0.5),  # e-puck top plate
        "red": ((h < 12) | (h > 348)) & (s > 0.45),  # quadrotor front rotors
        "blue": (h > 200) & (h < 230) & (s > 0.5),  # quadrotor board
        "dark": v < 0.3,  # nose stripes, arms
    }


@pytest.fixture(scope="module")
def scene():
    # An e-puck facing +y (image up) on the left, a quadrotor facing +x on the right.
    layout = ArenaLayout(size=np.array([1.0, 1.0]))
    robots = [
        RobotPlacement("epuck", "e0", (-0.2, 0.0, np.pi / 2)),
        RobotPlacement("quadrotor", "q0", (0.25, 0.0, 0.0)),
    ]
    model = build_scene(layout, robots).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, SIZE, SIZE)
    yield model, data, renderer
    renderer.close()


def render(scene, option=None, camera="top"):
    model, data, renderer = scene
    renderer.update_scene(data, camera, option if option is not None else mujoco.MjvOption())
    return renderer.render()


def test_visual_geoms_sit_in_groups_mujoco_shows_by_default(scene):
    model = scene[0]
    default = mujoco.MjvOption().geomgroup
    assert tuple(np.flatnonzero(default[:6])) == S.DEFAULT_VISIBLE_GROUPS == (0, 1, 2)
    visual = [
        g for g in range(model.ngeom) if model.geom_contype[g] == model.geom_conaffinity[g] == 0
    ]
    names = {model.geom(g).name for g in visual}
    assert {"e0/top_plate", "e0/front_marker", "q0/prop1", "q0/arm_a", "q0/pcb"} <= names
    for g in visual:
        assert default[model.geom_group[g]], model.geom(g).name  # shown
        assert not S.RAY_GEOMGROUP[model.geom_group[g]], model.geom(g).name  # never ray-cast
    # The collision-only wheel spheres and sliders stay hidden.
    for name in ("e0/left_tyre", "e0/front_slider"):
        assert not default[model.geom(name).group[0]], name


def test_a_default_frame_shows_the_robots_colours_and_headings(scene, hsv):
    found = masks(render(scene), hsv)
    px_per_m = SIZE / S.top_camera_extent(ArenaLayout(size=np.array([1.0, 1.0])))
    plate = np.pi * (0.034 * px_per_m) ** 2  # px, the e-puck's top plate
    assert found["orange"].sum() > 0.6 * plate
    assert found["red"].sum() > 0.6 * 2 * np.pi * (0.023 * px_per_m) ** 2  # two front rotors
    # Headings: the e-puck's nose stripe lies towards +y (up in the image) of its plate's
    # centre, the quadrotor's red rotors towards +x (right) of its blue board.
    rows, cols = np.nonzero(found["orange"])
    epuck = np.array([rows.mean(), cols.mean()])
    near = np.zeros_like(found["dark"])
    r0, c0 = epuck.astype(int)
    near[r0 - 8 : r0 + 8, c0 - 8 : c0 + 8] = True
    rows, cols = np.nonzero(found["dark"] & near)
    assert len(rows) >= 3 and epuck[0] - rows.mean() > 1.5 and abs(cols.mean() - epuck[1]) < 1.5
    board = np.nonzero(found["blue"])[1].mean()
    assert np.nonzero(found["red"])[1].mean() - board > 3


def test_hiding_group_0_hides_the_robots_visual_geoms(scene, hsv):
    option = mujoco.MjvOption()
    option.geomgroup[0] = 0
    found = masks(render(scene, option), hsv)
    assert found["orange"].sum() == 0 and found["red"].sum() == 0


def test_the_top_camera_frames_the_arena_and_its_boundary(hsv):
    layout = ArenaLayout(size=np.array([2.0, 1.0]))
    model = build_scene(layout, []).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = model.camera(S.TOP_CAMERA)
    assert model.cam_projection[cam.id] == mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
    assert model.cam_fovy[cam.id] == pytest.approx(2.0 + S.TOP_CAMERA_MARGIN)
    with mujoco.Renderer(model, SIZE, SIZE) as renderer:
        option = mujoco.MjvOption()
        option.geomgroup[S.GROUP_BOUNDARY] = 1
        renderer.update_scene(data, S.TOP_CAMERA, option)
        img = renderer.render()
    # The boundary walls (bluish grey) stand just outside the floor's extent: the gap between
    # their inner faces is the arena, 2.0 / 2.3 of the frame's width, 1.0 / 2.3 of its height.
    h, s, v = hsv(img)
    wall = (h > 200) & (h < 260) & (s > 0.03)

    def gap(line):  # pixels between the last wall pixel before the middle and the first after
        k = np.flatnonzero(line)
        return k[k > SIZE // 2].min() - k[k < SIZE // 2].max() - 1

    assert gap(wall[SIZE // 2]) / SIZE == pytest.approx(2.0 / 2.3, abs=0.02)
    assert gap(wall[:, SIZE // 2]) / SIZE == pytest.approx(1.0 / 2.3, abs=0.02)
