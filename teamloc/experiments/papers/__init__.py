"""The paper reproductions and real-data evaluations, one module per study.

Each module registers its experiments with :func:`teamloc.experiments.registry.register` when
imported; the registry imports them all on first use. A study imports the adapters, the
estimators and the experiments' infrastructure (registry, reporting, shared helpers), never
another study.
"""
