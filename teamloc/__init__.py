"""teamloc: a physics-simulated testbed for robot teams that localize themselves from relative
sensing.

Layers, from the bottom up (each imports only those below it):

* :mod:`teamloc.geometry` - angles, planar and 3-D rotations, quaternions;
* :mod:`teamloc.models` - MJCF robots and the MjSpec scene builder;
* :mod:`teamloc.sim` - scenarios, the MuJoCo world and its sensors, the
  :class:`~teamloc.sim.recording.Recording` data model, rerun logging, the MRCLAM loader;
* :mod:`teamloc.estimators` - estimators on plain arrays (no simulator, MuJoCo or rerun);
* :mod:`teamloc.adapters` - the one door from a ``Recording`` to estimator inputs;
* :mod:`teamloc.envs` and :mod:`teamloc.experiments` - gymnasium environments, paper
  reproductions and the sweep runner;
* :mod:`teamloc.cli` - the ``teamloc`` command line, on top.
"""

__version__ = "0.1.0"
