"""Test-session set-up shared by every test directory."""

import os
import sys

# MuJoCo picks its OpenGL backend when it is first imported, which may be through teamloc.sim
# in any test module: headless rendering (EGL) must be chosen before that.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402  (after the MuJoCo backend is chosen)
import pytest  # noqa: E402


def _hsv(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue [deg], saturation and value of an (H, W, 3) uint8 image."""
    a = img.astype(float) / 255.0
    mx, mn = a.max(-1), a.min(-1)
    span = np.maximum(mx - mn, 1e-9)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    hue = np.where(
        mx == r, ((g - b) / span) % 6, np.where(mx == g, (b - r) / span + 2, (r - g) / span + 4)
    )
    return 60 * hue, np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0), mx


@pytest.fixture(scope="session")
def hsv():
    """The image colour test of the rendering tests: ``hsv(img) -> (hue, saturation, value)``."""
    return _hsv
