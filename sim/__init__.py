"""teamloc.sim: scenario config, MuJoCo world, sensors, recordings, rerun logging, CLI.

``load_scenario``, ``World`` and ``simulate`` are imported lazily so that reading a
``Recording`` (e.g. in estimator adapters) does not load MuJoCo.
"""

from teamloc.sim.geometry import wrap_angle
from teamloc.sim.recording import Recording

__all__ = ["Recording", "World", "load_scenario", "simulate", "wrap_angle"]


def __getattr__(name: str):
    if name == "load_scenario":
        from teamloc.sim.scenario import load_scenario

        return load_scenario
    if name in ("World", "simulate"):
        from teamloc.sim import world

        return getattr(world, name)
    raise AttributeError(f"module 'teamloc.sim' has no attribute {name!r}")
