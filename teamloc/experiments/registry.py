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

    Attributes
    ----------
    source : str
        Where the numbers come from (paper, table or figure).
    rows : list of dict
        Parameter values and the paper's values, one dict per reported grid point.
    """

    source: str
    rows: list[Row]


@dataclass(frozen=True)
class Experiment:
    """A registered experiment: a Monte Carlo sweep of seeded trials (module docstring).

    Attributes
    ----------
    name : str
        Unique name (``teamloc experiment run NAME``).
    description : str
        What it reproduces; the first line is the one ``list`` shows.
    grid : dict
        ``parameter -> list of values``; the sweep is their cartesian product.
    trial : callable
        ``trial(seed, **point) -> dict`` of scalars.
    report : callable
        ``report(rows, out_dir) -> list of Path`` (tables and figures).
    trials : int, default 100
        Trials per grid point.
    fixed : dict
        Parameters every trial gets (overridable with ``--set``).
    paper : PaperTable, optional
        The paper's own numbers.
    """

    name: str
    description: str
    grid: dict[str, list[Any]]
    trial: Callable[..., Row]
    report: Callable[[list[Row], Path], list[Path]]
    trials: int = 100
    fixed: dict[str, Any] = field(default_factory=dict)
    paper: PaperTable | None = None

    def points(self, grid: dict[str, list[Any]] | None = None) -> Iterator[dict[str, Any]]:
        """Grid points in a deterministic order (the grid's key order, then list order).

        Parameters
        ----------
        grid : dict, optional
            Another grid to expand (default the experiment's own).

        Returns
        -------
        iterator of dict
            Every point with the fixed parameters, as the trial's keyword arguments.

        Examples
        --------
        >>> exp = Experiment("e", "", {"a": [1, 2], "b": ["x"]}, print, print, fixed={"c": 0})
        >>> list(exp.points())
        [{'c': 0, 'a': 1, 'b': 'x'}, {'c': 0, 'a': 2, 'b': 'x'}]
        """
        g = self.grid if grid is None else grid
        keys = list(g)
        for values in itertools.product(*(g[k] for k in keys)):
            yield {**self.fixed, **dict(zip(keys, values, strict=True))}


def trial_seed(name: str, point: dict[str, Any], index: int) -> int:
    """A seed from (experiment, grid point, trial index), independent of engine and order.

    Parameters
    ----------
    name : str
        The experiment.
    point : dict
        All the trial's parameters (their order does not matter).
    index : int
        The trial's index at the point.

    Returns
    -------
    int
        A 64-bit seed (SHA-256 of the three).

    Examples
    --------
    >>> trial_seed("e", {"a": 1, "b": 2}, 0) == trial_seed("e", {"b": 2, "a": 1}, 0)
    True
    """
    key = repr((name, sorted((k, repr(v)) for k, v in point.items()), index))
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")


def register(exp: Experiment) -> Experiment:
    """Add an experiment to the registry (paper modules do this at import time).

    Parameters
    ----------
    exp : Experiment
        The experiment.

    Returns
    -------
    Experiment
        ``exp`` (registering the same object again is a no-op).

    Raises
    ------
    ValueError
        If another experiment has the same name.

    Examples
    --------
    >>> exp = register(Experiment("_doc_example", "", {}, print, print))
    >>> get("_doc_example") is exp
    True
    """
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
    """The names of every registered experiment.

    Returns
    -------
    list of str
        Sorted names (the paper modules are imported first).

    Examples
    --------
    >>> "kennedy_table1" in names()
    True
    """
    _load_all()
    return sorted(_REGISTRY)


def get(name: str) -> Experiment:
    """A registered experiment by name.

    Parameters
    ----------
    name : str
        Its name.

    Returns
    -------
    Experiment
        The experiment.

    Raises
    ------
    ValueError
        If no experiment has that name (the message lists the known ones).

    Examples
    --------
    >>> get("kennedy_fig5").trials
    1
    """
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"unknown experiment {name!r}; known: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def run_serial(exp: Experiment, trials: int | None = None) -> list[Row]:
    """Run every trial in this process (the reference engine; the runner adds pools and Ray).

    Parameters
    ----------
    exp : Experiment
        The experiment.
    trials : int, optional
        Trials per grid point (default the experiment's).

    Returns
    -------
    list of dict
        One row per trial: its parameters, ``trial`` (the index) and the trial's results.

    Examples
    --------
    >>> len(run_serial(get("shames_sensitivity"), trials=1))  # doctest: +SKIP
    3
    """
    rows = []
    for point in exp.points():
        for k in range(exp.trials if trials is None else trials):
            row = exp.trial(trial_seed(exp.name, point, k), **point)
            rows.append({**point, "trial": k, **row})
    return rows
