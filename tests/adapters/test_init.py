"""The package's public names: everything the single adapters module offered, and more."""

import teamloc.adapters as adapters

# The public names of the adapters before they became a package.
BEFORE = [
    "MutualBearings",
    "mutual_bearings",
    "EdgeRotations",
    "edge_rotations",
    "global_bearings",
    "global_bearings_3d",
    "relative_bearing_angles",
    "SubtendedAngles",
    "subtended_angles",
    "RangeOdometry",
    "range_odometry",
    "LandmarkAngles",
    "landmark_angles",
    "triangle_orientation",
    "heading_free_bearings",
]


def test_every_former_name_is_importable():
    for name in BEFORE:
        assert name in adapters.__all__ and callable(getattr(adapters, name))


def test_all_is_exactly_the_public_names():
    assert sorted(adapters.__all__) == sorted(set(adapters.__all__))
    for name in set(adapters.__all__) - {"MOTIONS"}:
        assert getattr(adapters, name).__module__.startswith("teamloc.adapters.")
    assert adapters.MOTIONS == ("none", "odometry", "heading", "true_heading")
