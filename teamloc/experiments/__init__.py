"""teamloc.experiments: paper reproductions, real-data evaluations and the sweep runner.

The infrastructure is here: :mod:`~teamloc.experiments.registry` (experiments and seeds),
:mod:`~teamloc.experiments.runner` (local pools, Ray, run folders),
:mod:`~teamloc.experiments.cli` (``teamloc experiment``),
:mod:`~teamloc.experiments.reporting` (tables, number formats, figures, the run report) and the
helpers the studies share (:mod:`~teamloc.experiments.datasets`,
:mod:`~teamloc.experiments.visibility` with its MuJoCo backend
:mod:`~teamloc.experiments.sim_visibility`, :mod:`~teamloc.experiments.rings`,
:mod:`~teamloc.experiments.relpose_setup`, :mod:`~teamloc.experiments.stats`). The studies
themselves are in :mod:`teamloc.experiments.papers`.
"""
