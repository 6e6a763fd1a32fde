"""teamloc.sim: scenario config, MuJoCo world, sensors, recordings, rerun logging, MRCLAM loader."""

from teamloc.sim.recording import Recording
from teamloc.sim.scenario import load_scenario
from teamloc.sim.world import World, simulate

__all__ = ["Recording", "World", "load_scenario", "simulate"]
