"""teamloc.estimators: pure numpy/scipy estimators (no MuJoCo, no rerun, no simulator).

Modules, one per problem: ``graphs`` (sensing-graph utilities and the one edge/weight check),
``orientation`` (mutual bearings, Piovan), ``bearing`` (bearing localization and rigid
components, Kennedy et al.), ``rigidity`` (the pebble game behind them), ``landmarks`` and
``relpose`` (Shames et al.), ``visibility`` (geometric visibility graphs for Monte Carlo runs),
``metrics`` (alignment, errors).
"""
