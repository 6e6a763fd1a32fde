"""teamloc.sim: scenario config, MuJoCo world, sensors, recordings, rerun logging, CLI."""

from teamloc.sim.geometry import wrap_angle
from teamloc.sim.recording import Recording

__all__ = ["Recording", "wrap_angle"]
