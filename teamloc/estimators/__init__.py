"""teamloc.estimators: pure numpy/scipy estimators (no MuJoCo, no rerun, no simulator).

Modules, one per problem: ``graphs`` (sensing-graph utilities), ``orientation`` (mutual
bearings, Piovan), ``bearing`` (bearing localization and rigid components, Kennedy et al.),
``landmarks`` and ``relpose`` (Shames et al.), ``metrics`` (alignment, errors).
"""
