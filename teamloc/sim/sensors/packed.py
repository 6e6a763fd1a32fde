"""The pair sensors' compiled row kernels; a tick's rows in one call each, the generator packed.

:func:`teamloc.sim.sensors.base._angle_rows` and ``_distance_rows`` draw a tick's noise with
numpy in Python, then fill the rows in a compiled call: three to five calls into numpy and
numba per sensor and tick, about 6 us, as much as the rows themselves. Here the sensor's
fixed arguments (its listed pairs, the frame's arrays, its settings) and its
``numpy.random.Generator`` are packed once into a numba record (:class:`RowPack`), and one
call per tick draws and fills. numba's ``Generator`` methods run numpy's algorithms on the
same bit generator state, so the draws are the same numbers in the same order (and the
Python generator stands where numpy's draws would have left it).

The fill kernels (:func:`fill_angle_rows`, :func:`fill_distance_rows`, :func:`drop_pairs`)
are shared with the Python-drawing row makers of :mod:`teamloc.sim.sensors.base`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.experimental import structref

from teamloc.geometry import wrap_scalar

# RowPack.noise: no noise, normal (scale: the standard deviation), uniform in
# [-scale, scale) (the half width).
NO_NOISE, GAUSSIAN, UNIFORM = 0, 1, 2


@structref.register
class RowPackType(types.StructRef):
    """The numba type of :class:`RowPack` (its fields' types as given, literals widened)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class RowPack(structref.StructRefProxy):
    """A pair sensor's fixed row-making arguments and its generator, as one numba record
    (:func:`angle_pack`, :func:`distance_pack`). It holds views of the suite's arrays and
    the generator itself: it is never pickled (the suite builds its packs again)."""


_FIELDS = ["rng", "observers", "targets", "offset", "a", "b", "measured", "params"]
structref.define_proxy(RowPack, RowPackType, _FIELDS)


def noise_code(kind: str) -> int:
    """The :class:`RowPack` code of a noise kind (``"none"``, ``"gaussian"``, ``"uniform"``).

    Raises
    ------
    ValueError
        Another kind.
    """
    codes = {"none": NO_NOISE, "gaussian": GAUSSIAN, "uniform": UNIFORM}
    if kind not in codes:
        raise ValueError(f"noise kind must be one of {sorted(codes)}, got {kind!r}")
    return codes[kind]


@njit(cache=True)
def angle_pack(rng, observers, targets, offset, az, el, measured, noise, scale, dropout, rate):
    """The :class:`RowPack` of a bearing sensor: its generator, the suite's listed pairs and
    the first column of its target block, the frame's azimuths and elevations, the pairs
    whose elevation it measures, its noise (:func:`noise_code`, the scale in radians), its
    dropout and outlier rates."""
    params = np.array([float(noise), scale, dropout, rate])
    return RowPack(rng, observers, targets, offset, az, el, measured, params)


@njit(cache=True)
def distance_pack(rng, observers, targets, offset, dist, bias, noise_std, dropout):
    """The :class:`RowPack` of a ranging sensor: as :func:`angle_pack`, with the frame's
    distances, the bias, the noise's standard deviation and the dropout rate."""
    params = np.array([bias, noise_std, dropout])
    none = np.zeros((0, 0), np.bool_)
    return RowPack(rng, observers, targets, offset, dist, dist, none, params)


@njit(cache=True, error_model="numpy")
def packed_angle_rows(pack, rows, tick, time, k):
    """Fill ``rows`` (at least ``k``) with the bearing rows of the first ``k`` listed pairs,
    drawing as :func:`teamloc.sim.sensors.base._angle_rows` does: the dropout draws (when
    the rate is > 0), the azimuth then elevation noise, the outlier draws and values (when
    that rate is > 0). Returns the rows kept."""
    rng, i, j = pack.rng, pack.observers, pack.targets
    noise, scale, dropout, rate = pack.params[0], pack.params[1], pack.params[2], pack.params[3]
    if dropout > 0:
        k = drop_pairs(i, j, k, rng.random(k), dropout)
    both = u = outliers = np.empty(0)
    if noise == GAUSSIAN:
        both = rng.normal(0.0, scale, 2 * k)
    elif noise == UNIFORM:
        both = rng.uniform(-scale, scale, 2 * k)
    if rate > 0:
        u = rng.random(k)
        outliers = rng.uniform(-np.pi, np.pi, np.count_nonzero(u < rate))
    noisy = noise != NO_NOISE
    az_noise, el_noise = (both[:k], both[k:]) if noisy else (both, both)
    fill_angle_rows(
        rows[:k], tick, time, i, j, pack.offset, pack.a, pack.b, pack.measured,
        noisy, az_noise, el_noise, rate, u, outliers,
    )  # fmt: skip
    return k


@njit(cache=True, error_model="numpy")
def packed_distance_rows(pack, rows, tick, time, k):
    """Fill ``rows`` with the range rows of the first ``k`` listed pairs, drawing as
    :func:`teamloc.sim.sensors.base._distance_rows` does (dropout draws when its rate is
    > 0, then one standard normal per kept pair). Returns the rows kept."""
    rng, i, j = pack.rng, pack.observers, pack.targets
    bias, std, dropout = pack.params[0], pack.params[1], pack.params[2]
    if dropout > 0:
        k = drop_pairs(i, j, k, rng.random(k), dropout)
    z = rng.standard_normal(k)
    fill_distance_rows(rows[:k], tick, time, i, j, pack.offset, pack.a, bias, std, z)
    return k


@njit(cache=True)
def drop_pairs(i, j, k, u, dropout):
    """Keep the listed pairs whose draw ``u >= dropout``, compacted in place; their count."""
    kept = 0
    for q in range(k):
        if u[q] >= dropout:
            i[kept], j[kept] = i[q], j[q]
            kept += 1
    return kept


HALF_PI = np.pi / 2


@njit(cache=True, error_model="numpy")
def fill_angle_rows(
    rows, tick, time, i, j, offset, az, el, measures_el, noisy, az_noise, el_noise, rate, u, outl
):
    """Fill bearing rows: the frame's azimuth and elevation (block column ``offset + j``)
    plus noise, elevation 0 where not measured, an outlier's azimuth where ``u < rate`` (the
    ``outl`` values in turn), the azimuth wrapped, the elevation clipped to [-pi/2, pi/2]."""
    q = 0
    for k in range(rows.shape[0]):
        a, b = i[k], j[k]
        azimuth = az[a, offset + b]
        measured = measures_el[a, b]
        elevation = el[a, offset + b] if measured else 0.0
        if noisy:
            azimuth = azimuth + az_noise[k]
            elevation = elevation + el_noise[k] if measured else 0.0
        if rate > 0 and u[k] < rate:
            azimuth = outl[q]
            q += 1
        if elevation < -HALF_PI:
            elevation = -HALF_PI
        elif elevation > HALF_PI:
            elevation = HALF_PI
        r = rows[k]
        r[0], r[1], r[2], r[3] = tick, a, b, time
        r[4], r[5] = wrap_scalar(azimuth), elevation


@njit(cache=True, error_model="numpy")
def fill_distance_rows(rows, tick, time, i, j, offset, dist, bias, noise_std, z):
    """Fill range rows: the frame's distance (block column ``offset + j``) plus ``bias`` and
    ``noise_std`` times the standard normal ``z``, negative values (not NaN) set to 0."""
    for k in range(rows.shape[0]):
        a, b = i[k], j[k]
        value = dist[a, offset + b] + bias + noise_std * z[k]
        r = rows[k]
        r[0], r[1], r[2], r[3] = tick, a, b, time
        r[4] = value if (value >= 0.0 or np.isnan(value)) else 0.0
