"""The simulated sensors, one module each (see :mod:`teamloc.sim.sensors.base` for the
interface); :mod:`teamloc.sim.registry` lists them."""
