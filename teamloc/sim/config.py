"""Reading scenario tables: typed keys with defaults and validation, and declared settings.

A scenario file is TOML; every table of it is read through a :class:`Table`, which checks each
key's type and range as it is read and rejects keys nobody asked for. Every error is a
:class:`ScenarioError` (a ``ValueError``) whose message starts with the dotted key, e.g.
``sensors.bearing.max_range: must be > 0, got -1.0``.

A sensor declares its ``[sensors.<name>]`` table once, as a frozen dataclass whose fields are
made with :func:`setting` (default and check); :func:`read_settings` reads a table into it,
so the keys, their defaults and their validation live in one place.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from functools import partial
from typing import Any

import numpy as np

Check = Callable[[Any, str], Any]


class ScenarioError(ValueError):
    """A scenario key is missing, unknown, of the wrong type or out of range."""


REQUIRED = object()


class Table:
    """One TOML table, read key by key with checks; unknown keys are errors.

    Parameters
    ----------
    data : Any
        The parsed table (a dict; anything else is an error).
    path : str
        Its dotted key (``""`` for the top level), used in every error message.

    Raises
    ------
    ScenarioError
        When ``data`` is not a table.

    Examples
    --------
    >>> t = Table({"max_range": 2.0}, "sensors.bearing")
    >>> t.get("max_range", positive, 1.0), t.get("dropout", probability, 0.0)
    (2.0, 0.0)
    >>> t.done()
    """

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'}: must be a table, got {type_name(data)}")
        self.data, self.path, self.used = data, path, set()

    def key(self, name: str) -> str:
        """The dotted key of ``name`` in this table (a name that is not a plain one-line
        string, e.g. ``"a\\nb"`` or the integer key of a Python dict, in quotes)."""
        if not isinstance(name, str) or not name.isprintable():
            name = _shown(name)
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, check: Check, default: Any = REQUIRED) -> Any:
        """The checked value of key ``name``, or ``default`` when it is absent.

        Parameters
        ----------
        name : str
            The key.
        check : callable
            ``check(value, dotted_key)`` returns the converted value or raises
            :class:`ScenarioError`.
        default : Any, optional
            Returned (unchecked) when the key is absent; without it the key is required.

        Returns
        -------
        Any
            The converted value.

        Raises
        ------
        ScenarioError
            A required key is missing, or ``check`` rejects the value.
        """
        self.used.add(name)
        if name not in self.data:
            if default is REQUIRED:
                raise ScenarioError(f"{self.key(name)}: required key is missing")
            return default
        return check(self.data[name], self.key(name))

    def has(self, name: str) -> bool:
        """Whether key ``name`` is present."""
        return name in self.data

    def table(self, name: str) -> Table:
        """The sub-table ``name`` (empty when absent)."""
        self.used.add(name)
        return Table(self.data.get(name, {}), self.key(name))

    def done(self) -> None:
        """Reject the keys that no :meth:`get` or :meth:`table` asked for.

        Raises
        ------
        ScenarioError
            Naming the first unknown key (sorted).
        """
        # Sorted as text: a Python dict may mix str and int keys (sorted() of both raised).
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise ScenarioError(f"{self.key(unknown[0])}: unknown key")


def type_name(v: Any) -> str:
    """The type name of ``v`` for error messages."""
    return type(v).__name__


_FLOAT_MAX = int(sys.float_info.max)


def _shown(v: Any) -> str:
    """``repr(v)`` for an error message, cut to 60 characters (a value may be a 400-digit
    integer or a whole table)."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


# --- checks: (value, dotted key) -> converted value ------------------------------------------
def number(v: Any, key: str) -> float:
    """A finite number (not a bool), as float."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{key}: expected a number, got {type_name(v)} {_shown(v)}")
    # An integer beyond the float range (TOML integers are unbounded in Python) is not
    # finite either; float() of it would raise OverflowError.
    if isinstance(v, int) and abs(v) > _FLOAT_MAX or not math.isfinite(v):
        raise ScenarioError(f"{key}: must be finite, got {_shown(v)}")
    return float(v)


def positive(v: Any, key: str) -> float:
    """A number > 0."""
    x = number(v, key)
    if x <= 0:
        raise ScenarioError(f"{key}: must be > 0, got {_shown(v)}")
    return x


def nonnegative(v: Any, key: str) -> float:
    """A number >= 0."""
    x = number(v, key)
    if x < 0:
        raise ScenarioError(f"{key}: must be >= 0, got {_shown(v)}")
    return x


def probability(v: Any, key: str) -> float:
    """A number in [0, 1)."""
    x = number(v, key)
    if not 0.0 <= x < 1.0:
        raise ScenarioError(f"{key}: must be in [0, 1), got {_shown(v)}")
    return x


def integer(v: Any, key: str) -> int:
    """An integer (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{key}: expected an integer, got {type_name(v)} {_shown(v)}")
    return v


def positive_int(v: Any, key: str) -> int:
    """An integer >= 1."""
    x = integer(v, key)
    if x < 1:
        raise ScenarioError(f"{key}: must be >= 1, got {_shown(v)}")
    return x


def boolean(v: Any, key: str) -> bool:
    """``true`` or ``false``."""
    if not isinstance(v, bool):
        raise ScenarioError(f"{key}: expected true or false, got {type_name(v)} {_shown(v)}")
    return v


def string(v: Any, key: str) -> str:
    """A string."""
    if not isinstance(v, str):
        raise ScenarioError(f"{key}: expected a string, got {type_name(v)} {_shown(v)}")
    return v


def fov(v: Any, key: str) -> float:
    """A field of view in degrees, in (0, 360]."""
    x = positive(v, key)
    if x > 360.0:
        raise ScenarioError(f"{key}: must be in (0, 360], got {_shown(v)}")
    return x


def choice(options: tuple[str, ...]) -> Check:
    """A check accepting one of the strings ``options``."""

    def check(v: Any, key: str) -> str:
        s = string(v, key)
        if s not in options:
            raise ScenarioError(f"{key}: must be one of {', '.join(options)}; got {_shown(s)}")
        return s

    return check


def rows(widths: tuple[int, ...]) -> Check:
    """A check accepting a list of number rows, each of one of the allowed ``widths``; the
    result is a float array padded with NaN to the largest width."""

    def check(v: Any, key: str) -> np.ndarray:
        if not isinstance(v, list):
            raise ScenarioError(f"{key}: expected a list of rows, got {type_name(v)}")
        out = np.zeros((len(v), max(widths)))
        for k, row in enumerate(v):
            if not isinstance(row, list) or len(row) not in widths:
                want = " or ".join(str(w) for w in widths)
                raise ScenarioError(
                    f"{key}[{k}]: expected a list of {want} numbers, got {_shown(row)}"
                )
            out[k, : len(row)] = [number(x, f"{key}[{k}]") for x in row]
            if len(row) < max(widths):
                out[k, len(row) :] = np.nan
        return out

    return check


def vector(n: int, check: Check = number) -> Check:
    """A check accepting a list of exactly ``n`` values, each passing ``check``; a tuple."""

    def check_vector(v: Any, key: str) -> tuple:
        if not isinstance(v, list) or len(v) != n:
            raise ScenarioError(f"{key}: expected a list of {n} numbers, got {_shown(v)}")
        return tuple(check(x, key) for x in v)

    return check_vector


# --- angular noise -------------------------------------------------------------------------
@dataclass(frozen=True)
class NoiseConfig:
    """Angular noise: ``gaussian`` (``std_deg``), ``uniform`` (``half_width_deg``) or ``none``.

    Examples
    --------
    >>> NoiseConfig("uniform", half_width_deg=1.0).std_rad  # doctest: +ELLIPSIS
    0.0100...
    """

    kind: str = "gaussian"
    std_deg: float = 0.5
    half_width_deg: float = 0.0

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` noise draws [rad] from ``rng`` (none are drawn for kind ``none``)."""
        draw = self.sampler(rng)
        return np.zeros(n) if draw is None else draw(n)

    def sampler(self, rng: np.random.Generator) -> Callable[[int], np.ndarray] | None:
        """``draw(n)``: ``n`` noise draws [rad] from ``rng``, the same numbers as
        :meth:`sample`; ``None`` for kind ``none`` (nothing is drawn).

        Built once per sensor: the scale is converted to radians here, not at every tick.
        The sampler holds ``rng`` as an argument (not a bound method of it), so that a copy
        of a sensor (``copy.deepcopy``, ``pickle``) draws from the copy's generator.

        Examples
        --------
        >>> draw = NoiseConfig("gaussian", std_deg=1.0).sampler(np.random.default_rng(0))
        >>> draw(3).shape
        (3,)
        """
        if self.kind == "gaussian":
            return partial(_gaussian, rng, np.deg2rad(self.std_deg))
        if self.kind == "uniform":
            return partial(_uniform, rng, np.deg2rad(self.half_width_deg))
        return None

    @property
    def std_rad(self) -> float:
        """Standard deviation of one draw [rad]."""
        if self.kind == "gaussian":
            return float(np.deg2rad(self.std_deg))
        if self.kind == "uniform":
            return float(np.deg2rad(self.half_width_deg) / np.sqrt(3.0))
        return 0.0


def _gaussian(rng: np.random.Generator, std: float, n: int) -> np.ndarray:
    """``n`` normal draws of standard deviation ``std``."""
    return rng.normal(0.0, std, n)


def _uniform(rng: np.random.Generator, half_width: float, n: int) -> np.ndarray:
    """``n`` uniform draws in [-half_width, half_width)."""
    return rng.uniform(-half_width, half_width, n)


def noise(v: Any, key: str) -> NoiseConfig:
    """A noise table ``{kind = "gaussian", std_deg = ...}``, ``{kind = "uniform",
    half_width_deg = ...}`` or ``{kind = "none"}``."""
    t = Table(v, key)
    kind = t.get("kind", choice(("gaussian", "uniform", "none")))
    std = t.get("std_deg", nonnegative, 0.0)
    half = t.get("half_width_deg", nonnegative, 0.0)
    if kind == "gaussian" and not t.has("std_deg"):
        raise ScenarioError(f"{t.key('std_deg')}: required for gaussian noise")
    if kind == "uniform" and not t.has("half_width_deg"):
        raise ScenarioError(f"{t.key('half_width_deg')}: required for uniform noise")
    t.done()
    return NoiseConfig(kind, std, half)


# --- declared settings -----------------------------------------------------------------------
def setting(default: Any, check: Check) -> Any:
    """A dataclass field that is one key of a settings table: its default and its check.

    Parameters
    ----------
    default : Any
        The value when the key is absent (immutable: numbers, strings, frozen records).
    check : callable
        ``check(value, dotted_key)``, as for :meth:`Table.get`.

    Returns
    -------
    dataclasses.Field
        To be assigned to a field of a frozen dataclass read by :func:`read_settings`.
    """
    return field(default=default, metadata={"check": check})


def read_settings(cls: type, t: Table) -> Any:
    """Read table ``t`` into the settings dataclass ``cls`` (fields made with :func:`setting`).

    Keys are read in field order (the first bad one is reported) and unknown keys rejected.

    Parameters
    ----------
    cls : type
        A dataclass whose every field carries a ``check`` (see :func:`setting`).
    t : Table
        The table, e.g. ``sensors.range``.

    Returns
    -------
    object
        ``cls(**values)``.

    Raises
    ------
    ScenarioError
        Naming the offending key.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Reach:
    ...     max_range: float = setting(2.0, positive)
    >>> read_settings(Reach, Table({}, "sensors.reach"))
    Reach(max_range=2.0)
    """
    values = {f.name: t.get(f.name, f.metadata["check"], f.default) for f in fields(cls)}
    t.done()
    return cls(**values)
