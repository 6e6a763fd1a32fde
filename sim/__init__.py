"""teamloc.sim: scenario config, MuJoCo world, sensors, recordings, rerun logging, CLI."""

from teamloc.sim.recording import Recording, wrap_angle

__all__ = ["Recording", "wrap_angle"]
