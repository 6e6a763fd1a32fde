"""The registry of experiments: each paper reproduction is a Monte Carlo sweep of seeded trials.

An :class:`Experiment` declares

* ``grid``: the parameter grid, a dict ``name -> list of values``; the sweep is the cartesian
  product of the lists, each grid point run ``trials`` times;
* ``trial(seed, **point) -> dict``: one independent trial, seeded only by ``seed`` (an int
  derived from the experiment name, the grid point and the trial index), returning a flat row
  of scalars (numbers, strings, bools);
* ``report(rows, out_dir) -> list[Path]``: tables (markdown/CSV) and PNG plots from all rows;
* ``paper`` (optional): the paper's own numbers, a :class:`PaperTable`, shown beside ours in
  ``teamloc experiment report``.

The paper reproductions live in :mod:`teamloc.experiments.papers`, one module per study; each
registers its experiments with :func:`register` at import time. :func:`get` and :func:`names`
import every module of that package once (lazily), so a new reproduction only has to live in
``experiments/papers/`` and call :func:`register`. The infrastructure (this registry, the
runner, the command line, the reporting and the helpers the studies share) sits beside it in
``teamloc.experiments`` and registers nothing.
"""

from __future__ import annotations

import hashlib
import importlib
import itertools
import pkgutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

Row = dict[str, Any]

_REGISTRY: dict[str, Experiment] = {}


@dataclass(frozen=True)
class PaperTable:
    """Numbers a paper reports for (some of) an experiment's grid points.

    Each row holds the parameter values it belongs to (keys of the experiment's grid or fixed
    parameters) and, under the same names as the trial's result columns, the paper's values:
    numbers, or text such as ``"0.12 ± 0.03"`` when the paper gives a spread. The report puts
    each such column beside our mean ± std for the matching grid points.
    """

    source: str
    rows: list[Row]


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    grid: dict[str, list[Any]]
    trial: Callable[..., Row]
    report: Callable[[list[Row], Path], list[Path]]
    trials: int = 100
    fixed: dict[str, Any] = field(default_factory=dict)
    paper: PaperTable | None = None

    def points(self, grid: dict[str, list[Any]] | None = None) -> Iterator[dict[str, Any]]:
        """Grid points in a deterministic order (the grid's key order, then list order)."""
        g = self.grid if grid is None else grid
        keys = list(g)
        for values in itertools.product(*(g[k] for k in keys)):
            yield {**self.fixed, **dict(zip(keys, values, strict=True))}


def trial_seed(name: str, point: dict[str, Any], index: int) -> int:
    """A seed from (experiment, grid point, trial index), independent of engine and order."""
    key = repr((name, sorted((k, repr(v)) for k, v in point.items()), index))
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")


def register(exp: Experiment) -> Experiment:
    if exp.name in _REGISTRY and _REGISTRY[exp.name] is not exp:
        raise ValueError(f"experiment {exp.name!r} registered twice")
    _REGISTRY[exp.name] = exp
    return exp


def _load_all() -> None:
    """Import every paper module once, so that their experiments are registered."""
    import teamloc.experiments.papers as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{pkg.__name__}.{info.name}")


def names() -> list[str]:
    _load_all()
    return sorted(_REGISTRY)


def get(name: str) -> Experiment:
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"unknown experiment {name!r}; known: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def run_serial(exp: Experiment, trials: int | None = None) -> list[Row]:
    """Run every trial in this process (reference engine; the runner adds pools and Ray)."""
    rows = []
    for point in exp.points():
        for k in range(exp.trials if trials is None else trials):
            row = exp.trial(trial_seed(exp.name, point, k), **point)
            rows.append({**point, "trial": k, **row})
    return rows
