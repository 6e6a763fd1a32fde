"""Test-session set-up shared by every test directory."""

import os
import sys

# MuJoCo picks its OpenGL backend when it is first imported, which may be through teamloc.sim
# in any test module: headless rendering (EGL) must be chosen before that.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")
