"""Headless offscreen rendering for the model tests; must be set before MuJoCo is first
imported (CI sets it too)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
