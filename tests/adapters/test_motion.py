"""The geometry of carrying a sighting to another instant."""

import numpy as np
import pytest

from teamloc.adapters.motion import compensate, relative_motion
from teamloc.geometry import wrap_angle


def _bearing(p_obs: np.ndarray, p_tgt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and range of the target in the observer's frame (poses x, y, theta)."""
    d = p_tgt[:, :2] - p_obs[:, :2]
    return wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - p_obs[:, 2]), np.linalg.norm(d, axis=1)


def test_compensation_is_exact_for_known_motion():
    rng = np.random.default_rng(0)
    k = 50
    obs_t, tgt_t = rng.uniform(-2, 2, (k, 3)), rng.uniform(-2, 2, (k, 3))
    # Both robots move (up to 10 cm and 0.5 rad) between the sighting and t_ref.
    obs_ref = obs_t + rng.uniform(-0.1, 0.1, (k, 3)) * [1, 1, 5]
    tgt_ref = tgt_t + rng.uniform(-0.1, 0.1, (k, 3)) * [1, 1, 5]
    az, dist = _bearing(obs_t, tgt_t)
    want, _ = _bearing(obs_ref, tgt_ref)
    phi = wrap_angle(tgt_ref[:, 2] - obs_ref[:, 2])
    got = compensate(
        az, dist, relative_motion(obs_t, obs_ref), relative_motion(tgt_t, tgt_ref), phi
    )
    np.testing.assert_allclose(wrap_angle(got - want), 0, atol=1e-12)
    # Observer-only compensation leaves the target's displacement (a few degrees here).
    part = compensate(az, dist, relative_motion(obs_t, obs_ref))
    assert np.abs(wrap_angle(part - want)).max() > 1e-3
    with pytest.raises(ValueError, match="phi"):
        compensate(az, dist, relative_motion(obs_t, obs_ref), relative_motion(tgt_t, tgt_ref))


def test_relative_motion_composes_back():
    rng = np.random.default_rng(1)
    pose, ref = rng.uniform(-3, 3, (20, 3)), rng.uniform(-3, 3, (20, 3))
    rel = relative_motion(pose, ref)
    c, s = np.cos(ref[:, 2]), np.sin(ref[:, 2])
    back = ref[:, :2] + np.column_stack(
        [c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]
    )
    np.testing.assert_allclose(back, pose[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(ref[:, 2] + rel[:, 2] - pose[:, 2]), 0, atol=1e-12)
    np.testing.assert_array_equal(relative_motion(pose, pose), np.zeros((20, 3)))
