"""True sensor frames: body rotations from the quaternions, eyes offset in the body frame."""

import numpy as np

from teamloc.sim.frames import eye_offsets, eye_positions, frames
from teamloc.sim.recording import Recording


def _rec(meta):
    yaw = np.array([[0.0, np.pi / 2], [np.pi, -np.pi / 2]])  # (T=2, N=2)
    truth = np.zeros((2, 2, 7))
    truth[..., 0] = [[1.0, 2.0], [3.0, 4.0]]
    truth[..., 2] = 0.5
    truth[..., 3], truth[..., 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    return Recording(
        times=[0.0, 1.0], kinds=["epuck", "epuck"], truth=truth, landmarks=[], meta=meta
    )


def test_eyes_are_offset_along_the_turned_body_axes():
    rec = _rec({"eye_offsets": [[0.1, 0.0, 0.0], [0.0, 0.2, 0.01]]})
    rot, eyes = frames(rec)
    np.testing.assert_allclose(rot[0, 1], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    # Robot 0 facing +x then -x: its eye 0.1 m ahead.
    np.testing.assert_allclose(eyes[0, 0], [1.1, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(eyes[1, 0], [2.9, 0.0, 0.5], atol=1e-12)
    # Robot 1 facing +y then -y: body +y (0.2 m left) points to world -x then +x.
    np.testing.assert_allclose(eyes[0, 1], [1.8, 0.0, 0.51], atol=1e-12)
    np.testing.assert_allclose(eyes[1, 1], [4.2, 0.0, 0.51], atol=1e-12)
    np.testing.assert_array_equal(eye_positions(rec), eyes)


def test_real_data_without_offsets_uses_the_body_origin():
    rec = _rec({})
    assert eye_offsets(rec).shape == (2, 3) and not eye_offsets(rec).any()
    np.testing.assert_allclose(eye_positions(rec), rec.truth[..., :3], atol=1e-15)
