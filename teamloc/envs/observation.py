"""Sensor rows as an environment observation, from the sensors' own declarations.

Every registered sensor (:data:`teamloc.sim.registry.SENSORS`) that the scenario enables and
that declares an observation contributes its arrays:

* a pair sensor (:class:`~teamloc.sim.sensors.base.PairObservation`) one float32 array per
  declared value, (N, N) for robot targets or (N, L) for landmarks (left out without
  landmarks), entry [i, j] being what robot i measured of target j at the last tick (0 where
  nothing was measured), and an int8 mask (1 where measured);
* a proprioceptive sensor (:class:`~teamloc.sim.sensors.base.RowObservation`) its fields in
  the declared columns of the robots' rows of an (N, width) float32 array, shared by the
  sensors that declare the same key (wheel and quadrotor odometry fill ``"odometry"``).

Nothing comes from the simulator's true state: only the rows the sensors reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import itemgetter

import numpy as np
from gymnasium import spaces
from numba import njit, types
from numba.extending import overload

from teamloc.envs.rewards import _component_count
from teamloc.sim.registry import SENSORS
from teamloc.sim.scenario import Scenario
from teamloc.sim.sensors.base import ROBOTS, PairObservation, RowObservation


@dataclass(frozen=True)
class _PairPart:
    """A pair sensor's arrays, with the per-value bounds as arrays (built once)."""

    stream: str
    spec: PairObservation
    ends: tuple[str, str]
    shape: tuple[int, int]
    fields: tuple[str, ...]
    keys: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    clip: np.ndarray
    positional: bool  # the stream's fields are tick, the ends, time, then these values

    @classmethod
    def of(
        cls,
        stream: str,
        spec: PairObservation,
        ends: tuple[str, str],
        shape: tuple,
        layout: tuple[str, ...] = (),
    ):
        """The part of ``spec`` on ``stream`` (``layout``: the stream's field names)."""
        if not 1 <= len(spec.values) <= 2:
            raise ValueError(f"observation {spec.mask!r}: one or two values per pair sensor")
        fields = tuple(v.field for v in spec.values)
        return cls(
            stream=stream,
            spec=spec,
            ends=ends,
            shape=shape,
            positional=layout[: 4 + len(fields)] == ("tick", *ends, "time", *fields),
            fields=fields,
            keys=tuple(v.key for v in spec.values),
            low=np.array([v.low for v in spec.values]),
            high=np.array([v.high for v in spec.values]),
            clip=np.array([v.clip for v in spec.values]),
        )


@dataclass
class _RowPart:
    """A row key's bounds and its sensors: stream, fields, their columns (an array; made
    once, since at every step they cost about as much as filling the rows) and whether the
    fields are the rows' trailing floats (see :func:`_reads_trailing`)."""

    high: np.ndarray
    sources: list[tuple[str, tuple[str, ...], np.ndarray, bool]]  # last: _reads_trailing


class SensorObservation:
    """The observation arrays of a scenario's enabled sensors.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its sensors' settings, arena and team).

    Raises
    ------
    ValueError
        Two sensors declare the same row key with different bounds or widths.

    Examples
    --------
    >>> from teamloc.sim.scenario import load_scenario
    >>> sc = load_scenario({"robots": [{"kind": "epuck", "count": 3}]})
    >>> sorted(SensorObservation(sc).spaces())  # doctest: +NORMALIZE_WHITESPACE
    ['azimuth', 'bearing_mask', 'elevation', 'odometry', 'range', 'range_mask']
    """

    def __init__(self, scenario: Scenario) -> None:
        n, n_lm = len(scenario.robots), len(scenario.layout.landmarks)
        self.n = n
        self._pairs: list[_PairPart] = []
        self._rows: dict[str, _RowPart] = {}
        for cls in SENSORS:
            cfg = scenario.sensors[cls.section]
            spec = cls.observation(cfg, scenario.layout) if cfg.enabled else None
            if isinstance(spec, PairObservation):
                width = n if cls.targets == ROBOTS else n_lm
                if width:
                    layout = tuple(name for name, _ in cls.stream.fields)
                    part = _PairPart.of(cls.stream.name, spec, cls.stream.ends, (n, width), layout)
                    self._pairs.append(part)
            elif isinstance(spec, RowObservation):
                self._add_rows(cls.stream.name, spec, cls.stream.fields)
        # Flat tuples of what observe needs per part: at every step, looking the same things
        # up on the parts cost about as much as filling the arrays.
        # The part whose mask gives the mutual-bearing graph (see observe's graph).
        self._graph_mask = self.mask_of("bearings")
        self._pair_plans = [_pair_plan(p, p.spec.mask == self._graph_mask) for p in self._pairs]
        self._row_plans = [_row_plan(k, part) for k, part in self._rows.items()]

    def mask_of(self, stream: str) -> str | None:
        """The key of the mask of ``stream``'s pair part if it is 1 exactly at the rows'
        [first end, second end] (the part is not mirrored), else ``None``."""
        for part in self._pairs:
            if part.stream == stream and not part.spec.symmetric:
                return part.spec.mask
        return None

    def _add_rows(self, stream: str, spec: RowObservation, layout: tuple) -> None:
        high = np.broadcast_to(np.array(spec.high, dtype=np.float32), (self.n, len(spec.high)))
        fields, cols = zip(*spec.columns, strict=True)
        source = (stream, fields, np.array(cols), _reads_trailing(layout, fields))
        part = self._rows.get(spec.key)
        if part is None:
            self._rows[spec.key] = _RowPart(high.copy(), [source])
        elif part.high.shape != high.shape or not np.array_equal(part.high, high):
            raise ValueError(f"observation {spec.key!r}: sensors declare different bounds")
        else:
            part.sources.append(source)

    def spaces(self) -> dict[str, spaces.Space]:
        """Key -> space: ``Box`` (float32) per value, ``MultiBinary`` per mask."""
        out: dict[str, spaces.Space] = {}
        for part in self._pairs:
            for v in part.spec.values:
                out[v.key] = spaces.Box(
                    np.float32(v.low), np.float32(v.high), part.shape, np.float32
                )
            out[part.spec.mask] = spaces.MultiBinary(part.shape)
        for key, rows in self._rows.items():
            out[key] = spaces.Box(-rows.high, rows.high, rows.high.shape, np.float32)
        return out

    def observe(
        self, measurement: dict[str, np.ndarray], graph: MutualBearingGraph | None = None
    ) -> dict[str, np.ndarray]:
        """The arrays of one tick's rows (``World.last_measurement``); fresh arrays each call.

        Parameters
        ----------
        measurement : dict
            Stream name -> rows of the tick.
        graph : MutualBearingGraph, optional
            Updated from the bearing mask (:meth:`mask_of` ``("bearings")``, where the
            observation has one), in the same compiled call as the mask where the rows allow.

        Returns
        -------
        dict
            Key -> array, in the order of :meth:`spaces`.
        """
        # Called at every env step: each part is a few field views and one compiled call,
        # with everything else looked up once in the plans (see _pair_plan, _row_plan).
        obs: dict[str, np.ndarray] = {}
        for plan in self._pair_plans:
            stream, e0, e1, f0, f1, keys, mask_key, shape, bounds, symmetric, records, mutual = plan
            rows = measurement[stream]
            values = np.zeros(shape, np.float32)  # (F, rows, cols)
            mask = np.zeros(shape[1:], np.int8)
            if records is None:
                _densify(values, mask, rows[e0], rows[e1], rows[f0], rows[f1], bounds, symmetric)
                if mutual and graph is not None:
                    graph.update_from_mask(mask)
            elif mutual and graph is not None:  # the graph in the same call: one call less
                graph.counts = mutual(values, mask, rows, bounds, symmetric, graph.buffer)
            else:  # the rows themselves: four field views cost as much as the fill
                records(values, mask, rows, bounds, symmetric)
            for f, key in enumerate(keys):
                obs[key] = values[f]
            obs[mask_key] = mask
        for key, shape, high, sources in self._row_plans:
            out = np.zeros(shape, np.float32)
            for stream, views_of, chunks in sources:
                rows = measurement[stream]
                if not len(rows):
                    continue
                if views_of is None:  # the rows themselves: no field views (see _row_plan)
                    _fill_trailing(out, rows, chunks, high)
                    continue
                views = views_of(rows)  # robot, then each field once
                for (a, b, c, d), cols in chunks:
                    _fill_columns(out, views[0], views[a], views[b], views[c], views[d], cols, high)
            obs[key] = out
        return obs


def _pair_plan(part: _PairPart, graph: bool) -> tuple:
    """What :meth:`SensorObservation.observe` needs of a pair part, as one flat tuple:
    stream, the two end fields, the first and last value fields, the value keys, the mask key,
    the (F, rows, cols) shape, (F, 3) float64 bounds (low, high, clip flag), symmetry, the
    kernel that reads the fields from the rows by position (``None``: another layout) and,
    where the mutual-bearing graph comes from this part's mask (``graph``), ``True`` or the
    kernel that also fills the graph (for positional rows)."""
    bounds = np.column_stack([part.low, part.high, part.clip]).astype(float)
    records = mutual = None
    if part.positional:
        one = len(part.fields) == 1
        records = _densify_records if one else _densify_records2
        mutual = _densify_records_mutual if one else _densify_records2_mutual
    return (
        part.stream,
        *part.ends,
        part.fields[0],
        part.fields[-1],
        part.keys,
        part.spec.mask,
        (len(part.fields), *part.shape),
        bounds,
        bool(part.spec.symmetric),
        records,
        (mutual or True) if graph else None,
    )


def _row_plan(key: str, part: _RowPart) -> tuple:
    """A row key's plan: key, shape, bounds and per source its stream and either ``None`` and
    the fields' columns (an int64 array), where the fields are the rows' trailing floats
    (:func:`_fill_trailing` reads them from the rows), or the getter of the views it needs
    (``robot`` and each field once) and its fields in chunks of four as positions in those
    views (the compiled fill takes four value arrays; a shorter chunk repeats its last field
    and column, which writes the same entry twice)."""
    high = np.ascontiguousarray(part.high)
    sources = []
    for stream, fields, cols, trailing in part.sources:
        if trailing:
            sources.append((stream, None, np.array(cols, np.int64)))
            continue
        names = list(dict.fromkeys(fields))
        chunks = []
        for s in range(0, len(fields), 4):
            at = [1 + names.index(f) for f in fields[s : s + 4]]
            columns = list(cols[s : s + 4])
            at += [at[-1]] * (4 - len(at))
            columns += [columns[-1]] * (4 - len(columns))
            chunks.append((tuple(at), np.array(columns, np.int64)))
        sources.append((stream, itemgetter("robot", *names), tuple(chunks)))
    return key, high.shape, high, tuple(sources)


_MAX_TRAILING = 4  # trailing float fields _trailing_floats gives


def _reads_trailing(layout: tuple, fields: tuple[str, ...]) -> bool:
    """Whether a row stream's ``fields`` are, in order, the trailing floating-point fields of
    its ``layout`` ((name, type) pairs) and its second field is ``robot``: then
    :func:`_fill_trailing` reads them from the rows themselves (:func:`_trailing_floats`
    finds the same fields in the rows' record type)."""
    names = [name for name, _ in layout]
    trailing: list[str] = []
    for name, kind in reversed(layout):
        if not np.issubdtype(kind, np.floating):
            break
        trailing.insert(0, name)
    return (
        len(names) > 1
        and names[1] == "robot"
        and tuple(trailing) == tuple(fields)
        and 1 <= len(fields) <= _MAX_TRAILING
    )


@njit(cache=True)
def _fill_trailing(out, rows, cols, high):
    """:func:`_fill_columns` of rows whose observed fields are their trailing floats (see
    :func:`_reads_trailing`), read from the rows themselves: field views of the rows cost
    about as much as the fill."""
    for k in range(rows.shape[0]):
        r = rows[k]
        i = r[1]
        values = _trailing_floats(r)
        for f in range(len(values)):
            c = cols[f]
            out[i, c] = min(max(values[f], -high[i, c]), high[i, c])


def _trailing_floats(row):
    """A record's trailing floating-point fields, as a tuple (compiled code only)."""
    raise NotImplementedError("compiled code only (see _trailing_floats_kernel)")


@overload(_trailing_floats)
def _trailing_floats_kernel(row):
    fields = sorted(row.fields.items(), key=lambda item: item[1].offset)
    names: list[str] = []
    for name, field in reversed(fields):
        if not isinstance(field.type, types.Float):
            break
        names.insert(0, name)
    # The names are constants of each implementation: numba reads record fields by constant.
    if len(names) == 1:
        (a,) = names
        return lambda row: (row[a],)
    if len(names) == 2:
        a, b = names
        return lambda row: (row[a], row[b])
    if len(names) == 3:
        a, b, c = names
        return lambda row: (row[a], row[b], row[c])
    if len(names) == 4:
        a, b, c, d = names
        return lambda row: (row[a], row[b], row[c], row[d])
    return None  # more than _MAX_TRAILING: _reads_trailing keeps such rows out


@njit(cache=True)
def _fill_columns(out, robot, v0, v1, v2, v3, cols, high):
    """``out[robot[k], cols[f]] = vf[k]`` for the four value arrays ``v0..v3``, clipped to
    ``[-high, high]`` of that entry (the entries left at 0 are within their bounds already)."""
    for k in range(robot.shape[0]):
        r = robot[k]
        for f in range(4):
            v = v0[k] if f == 0 else v1[k] if f == 1 else v2[k] if f == 2 else v3[k]
            c = cols[f]
            out[r, c] = min(max(v, -high[r, c]), high[r, c])


@njit(cache=True)
def _densify(out, mask, observer, target, first, second, bounds, symmetric):
    """Fill ``out`` (F, rows, cols), F being 1 or 2, with the values ``first`` (and ``second``)
    at [observer, target] (clipped to [low, high] = ``bounds[f, :2]`` where ``bounds[f, 2]``;
    mirrored when ``symmetric``) and ``mask`` with 1 there."""
    for k in range(observer.shape[0]):
        _put(out, mask, observer[k], target[k], first[k], second[k], bounds, symmetric)


@njit(cache=True)
def _densify_records(out, mask, rows, bounds, symmetric):
    """:func:`_densify` of rows whose fields are tick, the two ends, time, the value."""
    for k in range(rows.shape[0]):
        r = rows[k]
        _put(out, mask, r[1], r[2], r[4], r[4], bounds, symmetric)


@njit(cache=True)
def _densify_records2(out, mask, rows, bounds, symmetric):
    """:func:`_densify` of rows whose fields are tick, the two ends, time, the two values."""
    for k in range(rows.shape[0]):
        r = rows[k]
        _put(out, mask, r[1], r[2], r[4], r[5], bounds, symmetric)


@njit(cache=True)
def _densify_records_mutual(out, mask, rows, bounds, symmetric, edges):
    """:func:`_densify_records`, then the mutual pairs of ``mask`` into ``edges`` (see
    :func:`_mutual_graph_of_mask`); returns their count and the component count."""
    _densify_records(out, mask, rows, bounds, symmetric)
    return _mutual_graph_of_mask(mask, edges)


@njit(cache=True)
def _densify_records2_mutual(out, mask, rows, bounds, symmetric, edges):
    """:func:`_densify_records2`, then the graph as :func:`_densify_records_mutual`."""
    _densify_records2(out, mask, rows, bounds, symmetric)
    return _mutual_graph_of_mask(mask, edges)


@njit(cache=True, inline="always")
def _put(out, mask, i, j, first, second, bounds, symmetric):
    """One pair of :func:`_densify`."""
    for f in range(out.shape[0]):
        v = first if f == 0 else second
        if bounds[f, 2]:
            v = min(max(v, bounds[f, 0]), bounds[f, 1])
        out[f, i, j] = v
        if symmetric:
            out[f, j, i] = v
    mask[i, j] = 1
    if symmetric:
        mask[j, i] = 1


def mutual_bearing_edges(n: int, bearings: np.ndarray) -> np.ndarray:
    """(m, 2) robot pairs ``i < j`` (row-major order) where both measured the other's bearing.

    Parameters
    ----------
    n : int
        Number of robots.
    bearings : numpy.ndarray
        One tick's bearing rows.

    Returns
    -------
    numpy.ndarray
        int64 edges.
    """
    return _mutual_edges(n, bearings["observer"], bearings["target"])


class MutualBearingGraph:
    """The mutual-bearing graph of each tick, in buffers of its own (for the env step: one
    compiled call, no arrays allocated).

    Parameters
    ----------
    n : int
        Number of robots.

    Attributes
    ----------
    buffer : numpy.ndarray
        (n (n - 1) / 2, 2) int64: the last update's edges in its first ``m`` rows.
    counts : tuple of int
        ``(m, components)`` of the last update (:meth:`update`, :meth:`update_from_mask` or
        :meth:`SensorObservation.observe`).

    Examples
    --------
    >>> rows = np.zeros(2, [("observer", "i2"), ("target", "i2")])
    >>> rows["observer"], rows["target"] = [0, 1], [1, 0]
    >>> edges, components = MutualBearingGraph(3).update(rows)
    >>> edges.tolist(), components
    ([[0, 1]], 2)
    """

    def __init__(self, n: int) -> None:
        self._seen = np.zeros((n, n), np.bool_)
        self.buffer = np.zeros((n * (n - 1) // 2, 2), np.int64)  # edges: the first m rows
        self.counts = (0, n)  # (m, components) of the last update

    def update(self, bearings: np.ndarray) -> tuple[np.ndarray, int]:
        """The graph of one tick's bearing rows.

        Parameters
        ----------
        bearings : numpy.ndarray
            One tick's bearing rows.

        Returns
        -------
        edges : numpy.ndarray
            (m, 2) int64 pairs ``i < j``, as :func:`mutual_bearing_edges` (a view of the
            buffer: valid until the next update).
        components : int
            Its connected components, isolated robots counted (as
            :func:`teamloc.envs.rewards.connected_component_count`).
        """
        m, components = self.counts = _mutual_graph(
            self._seen, self.buffer, bearings["observer"], bearings["target"]
        )
        return self.buffer[:m], components

    def update_from_mask(self, mask: np.ndarray) -> tuple[int, int]:
        """The graph of one tick's bearing mask, without views of the rows or of the edges
        (for the env step: its observation has the mask already).

        Parameters
        ----------
        mask : numpy.ndarray
            (n, n) 1 where robot i measured robot j's bearing (the observation's
            ``bearing_mask``; see :meth:`SensorObservation.mask_of`).

        Returns
        -------
        m : int
            The number of edges, the same as :meth:`update` of the tick's rows gives (they
            are :meth:`edges`).
        components : int
            Its connected components, isolated robots counted.
        """
        self.counts = _mutual_graph_of_mask(mask, self.buffer)
        return self.counts

    def edges(self) -> np.ndarray:
        """(m, 2) the edges of the last update (a view of the buffer: valid until the next
        update)."""
        return self.buffer[: self.counts[0]]


@njit(cache=True)
def _mutual_graph(seen, edges, observer, target):
    """Fill ``edges`` with the mutual pairs (``seen``: (n, n) scratch); returns their count
    and the component count."""
    m = _fill_mutual(seen, edges, observer, target)
    return m, _component_count(seen.shape[0], edges[:m])


@njit(cache=True)
def _mutual_graph_of_mask(mask, edges):
    """Fill ``edges`` with the pairs ``i < j`` where ``mask[i, j]`` and ``mask[j, i]``; returns
    their count and the component count."""
    m = _mask_pairs(mask, edges)
    return m, _component_count(mask.shape[0], edges[:m])


@njit(cache=True)
def _mutual_edges(n, observer, target):
    edges = np.empty((n * (n - 1) // 2, 2), np.int64)
    m = _fill_mutual(np.zeros((n, n), np.bool_), edges, observer, target)
    return edges[:m].copy()


@njit(cache=True)
def _fill_mutual(seen, edges, observer, target):
    """The pairs ``i < j`` that see each other into ``edges`` (``seen``: (n, n) scratch);
    returns their count."""
    seen[:] = False
    for k in range(observer.shape[0]):
        seen[observer[k], target[k]] = True
    return _mask_pairs(seen, edges)


@njit(cache=True)
def _mask_pairs(mask, edges):
    """The pairs ``i < j`` with ``mask[i, j]`` and ``mask[j, i]`` into ``edges``, in row-major
    order; returns their count."""
    n = mask.shape[0]
    m = 0
    for i in range(n):
        for j in range(i + 1, n):
            if mask[i, j] and mask[j, i]:
                edges[m, 0], edges[m, 1] = i, j
                m += 1
    return m
