"""Visibility backends: registration, layouts with room for bodies, checks of the results."""

import numpy as np
import pytest

from teamloc.experiments import visibility as vis


def test_geometry_backends_differ_only_by_the_bodies():
    lay = vis.make_layout("3", np.random.default_rng(2), 20, 4.0, 1.5, bodies=True)
    points = vis.visible(lay, "geometry")
    bodies = vis.visible(lay, "geometry_bodies")
    assert points.shape == (20, 20) and np.array_equal(points, points.T)
    # A body can only hide a line of sight: every pair the bodies allow, points allow too.
    assert np.all(points | ~bodies) and bodies.sum() <= points.sum()


@pytest.mark.parametrize("model", ["1.5", "walls", "pillars"])
def test_body_layouts_leave_room_for_epucks(model):
    from teamloc.models.scene import EPUCK_RADIUS

    assert vis.BODY_RADIUS == EPUCK_RADIUS
    lay = vis.make_layout(model, np.random.default_rng(1), 20, 4.0, 1.5, bodies=True)
    gap = np.linalg.norm(lay.positions[:, None] - lay.positions[None], axis=2)
    assert gap[np.triu_indices(20, 1)].min() >= vis.BODY_SEPARATION
    assert lay.wall_thickness == vis.BODY_WALL_THICKNESS
    points = vis.make_layout(model, np.random.default_rng(1), 20, 4.0, 1.5)
    assert points.wall_thickness == 0.0  # the paper's zero-thickness walls


def test_body_room_and_has_bodies():
    assert vis.body_room(False) == {}
    assert vis.body_room(True)["clearance"] == vis.BODY_CLEARANCE
    assert vis.has_bodies("mujoco") and vis.has_bodies("geometry_bodies")
    assert not vis.has_bodies("geometry")


def test_registration_and_errors():
    def everyone(layout):
        n = len(layout.positions)
        return ~np.eye(n, dtype=bool)

    vis.register_visibility_backend("test-everyone", everyone, bodies=True)
    vis.register_visibility_backend("test-everyone", everyone, bodies=True)  # idempotent
    assert vis.has_bodies("test-everyone")
    lay = vis.make_layout("2", np.random.default_rng(0), 6, 4.0, 1.5)
    assert vis.visible(lay, "test-everyone").sum() == 30
    with pytest.raises(ValueError, match="registered twice"):
        vis.register_visibility_backend("test-everyone", lambda lay: everyone(lay))
    vis.register_visibility_backend("test-wrong-shape", lambda lay: np.zeros((2, 2), bool))
    with pytest.raises(ValueError, match="shape"):
        vis.visible(lay, "test-wrong-shape")
    with pytest.raises(ValueError, match="unknown visibility_backend 'nope'; known: .*mujoco"):
        vis.visible(lay, "nope")
    with pytest.raises(ValueError, match="visibility must be a range"):
        vis.make_layout("fog", np.random.default_rng(0), 6, 4.0, 1.5)
