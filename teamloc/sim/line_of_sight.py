"""Line of sight by exact ray tests against the scene's primitives, compiled with numba.

The ``"analytic"`` line-of-sight backend: the same question as
:class:`teamloc.sim.sensing.RayCaster` (is the first geom a ray from an observer's eye meets
a geom of its target?), answered without ``mj_multiRay``.

* Geoms: those MuJoCo's ray casts would consider, fixed when the caster is built: geom groups
  :data:`teamloc.models.scene.RAY_GEOMGROUP` (static occluders and robot bodies), not fully
  transparent (``rgba`` alpha or the material's alpha 0), static ones included
  (``flg_static=1``). They must be spheres, capsules, ellipsoids, cylinders or boxes; a plane,
  height field, mesh or SDF among them is refused (:class:`UnsupportedGeomError`, naming the
  geom). Their poses are read from ``mjData.geom_xpos`` / ``geom_xmat`` at every cast, so the
  robots move with their bodies.
* Exact tests: each geom's test is MuJoCo's own (``mju_rayGeom``: the smallest non-negative
  ray parameter at which the ray meets the surface, so a ray starting inside a geom meets it
  where it leaves; the bounding-sphere pre-test of cylinders, capsules and boxes; the same
  ``1e-15`` thresholds) with the same arithmetic in the same order, on the same unit
  directions, so each distance is the one ``mj_multiRay`` computes.
* Semantics of ``mj_multiRay`` kept: the observer's own body is excluded (``bodyexclude``:
  geoms on that body, not on its children); geoms whose bounding sphere lies beyond the
  observer's cutoff (its longest ray + 5 cm) from the eye are dropped; a geom is skipped
  when the ray misses its body's bounding sphere (built by MuJoCo from the body's colliding
  geoms only, so this can skip a visual-only geom that ``mj_ray`` would meet); among equal
  distances the lowest geom id wins (MuJoCo keeps the first hit unless a later one is
  strictly closer, and visits geoms in id order). MuJoCo's angular cull (each geom's
  box seen from the eye) is not reproduced: it only skips geoms a ray cannot meet.
* Broad phase: the arena has a few occluders and the team a body each, so every geom is a
  candidate, rejected first by a conservative bounding-sphere test (the ray's segment up to
  the target's hit against the geom's ``geom_rbound`` sphere, widened by a relative 1e-9 so
  rounding never rejects a geom the exact test would meet), then for cylinders and capsules
  by the ray's line passing farther from the geom's axis than its radius (widened by 1 um
  and 1e-6 of the radius and of the eye's distance; lines within 1e-6 rad of the axis's
  direction pass). Only the geoms that pass get the exact test, and a ray stops at its
  first occluder. The target's own test skips the two bounding-sphere tests (the geom's and
  its body's) where the ray's aim point lies within half their radii: the ray then surely
  passes them, by far more than rounding.

Ties at exact tangency: a ray that grazes a curved surface (the quadratic's discriminant is
exactly 0) meets it; a ray through a box's edge or corner, a cylinder's rim or a cap's
border (a bound met with equality) meets it too; a ray that meets an occluder and its target
at the same distance is blocked when the occluder's geom id is lower. These are MuJoCo's
rules, reproduced with the same floating-point operations; they could only differ from
``mj_multiRay`` if a compiler fused a multiply-add in one and not the other (the last bit of
a distance, only for a ray that grazes a surface to within ~1e-16 m).

All loops are numba kernels; :meth:`AnalyticCaster.cast` has the signature of
:meth:`teamloc.sim.sensing.RayCaster.cast`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numba import njit

from teamloc.models.scene import RAY_GEOMGROUP

if TYPE_CHECKING:
    from teamloc.sim.sensing import TeamIndex

LINE_OF_SIGHT_BACKENDS = ("analytic", "mujoco")
DEFAULT_LINE_OF_SIGHT_BACKEND = "analytic"

_MINVAL = 1e-15  # mjMINVAL
_SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX = (
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
)
SUPPORTED_TYPES = (_SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX)
# The broad phase's bounding spheres are widened by this fraction (and the segment's ends
# moved out by as much): far above the rounding of a distance, far below any geom's size.
_WIDEN = 1e-9
# The axis test's radius is widened by 1 um and this fraction of the radius and of the eye's
# distance: far above the rounding of the cross products (the test is skipped where
# |u x axis|^2 <= 1e-12, which bounds that rounding by ~1e-9 per metre), far below any
# geom's size.
_AXIS_SLACK = 1e-6


class UnsupportedGeomError(ValueError):
    """A geom the rays see is of a type the analytic backend has no exact test for."""


def ray_geoms(model: mujoco.MjModel, geomgroup: np.ndarray = RAY_GEOMGROUP) -> np.ndarray:
    """Ids of the geoms ``mj_multiRay`` considers with ``geomgroup`` and ``flg_static=1``
    (before its per-ray exclusions), in id order.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled scene.
    geomgroup : numpy.ndarray
        (6,) uint8, the groups rays see (default the sensors' groups).

    Returns
    -------
    numpy.ndarray
        int64 geom ids: in a seen group (groups clamped to 0-5, as MuJoCo does) and not fully
        transparent (alpha 0 of the geom without material, or of its material).
    """
    group = np.clip(model.geom_group, 0, len(geomgroup) - 1)
    mat = model.geom_matid
    alpha = model.geom_rgba[:, 3].copy()
    alpha[mat >= 0] = model.mat_rgba[mat[mat >= 0], 3]
    return np.flatnonzero((geomgroup[group] != 0) & (alpha != 0)).astype(np.int64)


class AnalyticCaster:
    """Line of sight by exact ray tests in numba (the ``"analytic"`` backend).

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled scene.
    team : TeamIndex
        Where the robots and landmarks live in it (``body``, ``geom_target``).

    Raises
    ------
    UnsupportedGeomError
        A geom the rays see is a plane, height field, mesh or SDF (the message names it); use
        the ``"mujoco"`` backend for such scenes.
    """

    def __init__(self, model: mujoco.MjModel, team: TeamIndex) -> None:
        gid = ray_geoms(model)
        bad = [g for g in gid.tolist() if model.geom_type[g] not in SUPPORTED_TYPES]
        if bad:
            g = bad[0]
            kind = mujoco.mjtGeom(int(model.geom_type[g])).name.removeprefix("mjGEOM_").lower()
            raise UnsupportedGeomError(
                f"line of sight: geom {model.geom(g).name or g!r} (id {g}) is a {kind}; the "
                "analytic backend tests spheres, capsules, ellipsoids, cylinders and boxes "
                'only (use line_of_sight_backend = "mujoco")'
            )
        body = model.geom_bodyid[gid]
        target = team.geom_target[gid]
        # Per geom: id, type, body, target (-1: an occluder only).
        self.gint = np.column_stack([gid, model.geom_type[gid], body, target]).astype(np.int64)
        size, typ = model.geom_size[gid], model.geom_type[gid]
        self.gflt = np.column_stack(
            [size, model.geom_rbound[gid], _body_spheres(model)[body], _pretest(typ, size)]
        )
        # Each target's geoms (rows of gint), as CSR rows: the target's own hit is found
        # first and bounds the search for occluders.
        n_targets = team.n + len(team.landmark_geom)
        order = np.argsort(target, kind="stable")
        self.target_geoms = order[target[order] >= 0].astype(np.int64)
        counts = np.bincount(target[target >= 0], minlength=n_targets)
        self.target_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.observer_body = np.asarray(team.body, dtype=np.int64)

    def cast(
        self,
        data: mujoco.MjData,
        eye: np.ndarray,
        rel: np.ndarray,
        dist: np.ndarray,
        mask: np.ndarray,
    ) -> np.ndarray:
        """Which masked (observer, target) pairs see each other.

        A ray is clear when its first hit is a geom of its target, as for
        :meth:`teamloc.sim.sensing.RayCaster.cast`.

        Parameters
        ----------
        data : mujoco.MjData
            The state (kinematics up to date: ``geom_xpos``, ``geom_xmat``, ``xipos`` and
            ``ximat`` are read).
        eye : numpy.ndarray
            (N, 3) ray origins.
        rel : numpy.ndarray
            (N, N + L, 3) world vectors from each eye to each target point.
        dist : numpy.ndarray
            (N, N + L) their lengths.
        mask : numpy.ndarray
            (N, N + L) bool, the rays to cast.

        Returns
        -------
        numpy.ndarray
            (N, N + L) bool, True where a cast ray reached its target.
        """
        return _cast(
            np.ascontiguousarray(eye),
            rel,
            dist,
            mask,
            data.geom_xpos,
            data.geom_xmat,
            data.xipos,
            data.ximat,
            self.gint,
            self.gflt,
            self.target_start,
            self.target_geoms,
            self.observer_body,
        )


def _pretest(typ: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(k, 2) per geom: the squared radius of its own bounding-sphere test in mju_rayGeom
    (inf for spheres and ellipsoids, which have none) and the radius around its z axis
    that holds it (cylinders and capsules; -1 for the others)."""
    pre = np.full(len(typ), np.inf)
    box, cyl, cap = typ == _BOX, typ == _CYLINDER, typ == _CAPSULE
    pre[box] = (size[box] ** 2).sum(axis=1)
    pre[cyl] = size[cyl, 0] ** 2 + size[cyl, 1] ** 2
    pre[cap] = (size[cap, 0] + size[cap, 1]) ** 2
    axis = np.where(cyl | cap, size[:, 0], -1.0)
    return np.column_stack([pre, axis])


def _body_spheres(model: mujoco.MjModel) -> np.ndarray:
    """(nbody, 4) per body: the offset of its bounding box's centre from ``xipos`` (in the
    inertial frame) and the squared half diagonal (-1: no bounding volume), as
    mj_multiRay's per-body test uses them.

    MuJoCo builds a body's box from its colliding geoms only, and skips every geom of the
    body for a ray that misses the box's sphere: a ray-visible geom with ``contype`` and
    ``conaffinity`` 0 on a moving body is missed by ``mj_multiRay`` (though not by
    ``mj_ray``) where it sticks out of that sphere. Doing the same keeps the two backends
    equal on such models.
    """
    out = np.zeros((model.nbody, 4))
    out[:, 3] = -1.0
    has = model.body_bvhadr >= 0
    box = model.bvh_aabb[model.body_bvhadr[has]]
    out[has, :3] = box[:, :3]
    out[has, 3] = box[:, 3] * box[:, 3] + box[:, 4] * box[:, 4] + box[:, 5] * box[:, 5]
    return out


@njit(cache=True, error_model="numpy")
def _cast(eye, rel, dist, mask, xpos, xmat, xipos, ximat, gint, gflt, tstart, tgeom, obody):
    """(N, N + L) bool: the masked rays whose first hit is a geom of their own target.

    One function, the rays' loops written out: an inlined helper with loops and array
    arguments costs numba reference-count calls at each use (measured: ~2 us a tick per
    observer-level helper, ~15 us per ray-level one, on the 24-robot team)."""
    n, m = mask.shape
    k = gint.shape[0]
    seen = np.zeros((n, m), np.bool_)
    sphere = _body_tests(xpos, xipos, ximat, gint, gflt)
    scene, ids = _scene_columns(xpos, gint, gflt)
    owner = ids[1]
    # Per observer and geom, as columns so that the broad phase streams: the centre's
    # offset d from the eye (3), the widened bounding radius r, r^2 - |d|^2 (-inf for a
    # geom mj_multiRay drops for this observer) and the axis test's squared radius.
    geo = np.empty((6, k))
    dx, dy, dz, rad, gap = geo[0], geo[1], geo[2], geo[3], geo[4]
    near = np.empty(k, np.uint8)  # per ray: the geoms that pass the broad phase
    for i in range(n):
        longest = -1.0
        for j in range(m):
            if mask[i, j]:
                longest = max(longest, dist[i, j])
        if longest < 0.0:
            continue
        p = (eye[i, 0], eye[i, 1], eye[i, 2])
        _observer_geoms(p, longest + 0.05, obody[i], scene, ids[0], geo)
        for j in range(m):
            if not mask[i, j]:
                continue
            v = (rel[i, j, 0], rel[i, j, 1], rel[i, j, 2])
            r = dist[i, j]
            u = (v[0] / r, v[1] / r, v[2] / r)  # exactly as RayCaster hands it to MuJoCo
            # The target's own first hit (its lowest row among equals): an occluder must be
            # met before it, or at the same distance with a lower geom id, to block the ray.
            best, first = -1.0, -1
            for s in range(tstart[j], tstart[j + 1]):
                q = tgeom[s]
                if gap[q] > -np.inf:
                    t = _hit_through(q, p, u, v, xpos, xmat, gint, gflt, sphere, geo)
                    if t >= 0 and (best < 0 or t < best):
                        best, first = t, q
            if best < 0:
                continue
            # Broad phase: a point t u (0 <= t <= best) within distance r of the centre d
            # needs d.u in [-r, best + r] and |d|^2 - (d.u)^2 <= r^2 (r widened: never a
            # wrong skip). A pass of its own, without branches or exits, so that it runs in
            # SIMD lanes: nearly every geom fails it (about 0.6 of 32 pass per ray).
            passed = 0
            for c in range(k):
                proj = dx[c] * u[0] + dy[c] * u[1] + dz[c] * u[2]
                far = (proj < -rad[c]) | (proj > best + rad[c]) | (-proj * proj > gap[c])
                near[c] = not (far | (owner[c] == j))
                passed += near[c]
            clear = True
            for c in range(k if passed else 0):
                if near[c] and not _off_axis(c, u, geo, xmat, gint):
                    t = _hit(c, p, u, xpos, xmat, gint, gflt, sphere)
                    if t >= 0 and (t < best or (t == best and c < first)):
                        clear = False
                        break
            seen[i, j] = clear
    return seen


@njit(cache=True, inline="always", error_model="numpy")
def _body_tests(xpos, xipos, ximat, gint, gflt):
    """(k, 4) per geom: the centre of its body's bounding sphere, and 1.0 where a ray must
    pass that sphere's test before the geom's own (0.0 where the geom's bounding sphere lies
    inside the body's with a margin, so a ray meeting the geom surely passes)."""
    k = gint.shape[0]
    out = np.zeros((k, 4))
    for q in range(k):
        ssz = gflt[q, 7]
        if ssz < 0:
            continue
        g, b = gint[q, 0], gint[q, 2]
        o0, o1, o2, r = gflt[q, 4], gflt[q, 5], gflt[q, 6], ximat[b]
        c0 = r[0] * o0 + r[1] * o1 + r[2] * o2 + xipos[b, 0]
        c1 = r[3] * o0 + r[4] * o1 + r[5] * o2 + xipos[b, 1]
        c2 = r[6] * o0 + r[7] * o1 + r[8] * o2 + xipos[b, 2]
        out[q, 0], out[q, 1], out[q, 2] = c0, c1, c2
        d0, d1, d2 = xpos[g, 0] - c0, xpos[g, 1] - c1, xpos[g, 2] - c2
        inside = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + gflt[q, 3] <= np.sqrt(ssz) * (1 - 1e-6)
        out[q, 3] = 0.0 if inside else 1.0
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _scene_columns(xpos, gint, gflt):
    """Per geom, as contiguous columns (read once per observer): (5, k) its centre (3),
    bounding radius and axis-test radius; (2, k) int its body and target."""
    k = gint.shape[0]
    scene, ids = np.empty((5, k)), np.empty((2, k), np.int64)
    for q in range(k):
        g = gint[q, 0]
        scene[0, q], scene[1, q], scene[2, q] = xpos[g, 0], xpos[g, 1], xpos[g, 2]
        scene[3, q], scene[4, q] = gflt[q, 3], gflt[q, 9]
        ids[0, q], ids[1, q] = gint[q, 2], gint[q, 3]
    return scene, ids


@njit(cache=True, inline="always", error_model="numpy")
def _observer_geoms(p, cutoff, own_body, scene, body, geo):
    """Fill ``geo`` (see :func:`_cast`) for the observer with eye ``p``: mj_multiRay drops
    the geoms on its body and those whose bounding sphere lies beyond ``cutoff``."""
    cx, cy, cz, bound, axis = scene[0], scene[1], scene[2], scene[3], scene[4]
    dx, dy, dz, rad, gap, ax = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5]
    for q in range(body.shape[0]):
        rb = bound[q]
        d0, d1, d2 = cx[q] - p[0], cy[q] - p[1], cz[q] - p[2]
        far = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        kept = (body[q] != own_body) & ~((rb > 0) & (far > cutoff + rb))
        rr = rb + _WIDEN * (rb + far + cutoff)
        dx[q], dy[q], dz[q], rad[q] = d0, d1, d2, rr
        gap[q] = rr * rr + _WIDEN * far * far - far * far if kept else -np.inf
        ra = axis[q] + _AXIS_SLACK * (1 + axis[q] + far)
        ax[q] = ra * ra if axis[q] > 0 else -1.0


@njit(cache=True, inline="always", error_model="numpy")
def _off_axis(q, u, geo, xmat, gint):
    """Whether the ray's line surely passes farther from geom row ``q``'s z axis than the
    widened radius ``sqrt(geo[5, q])`` (a cylinder or capsule lies within its radius of
    the axis; -1: no such test). Lines within 1e-6 rad of parallel to the axis pass."""
    bound = geo[5, q]
    if bound < 0:
        return False
    m = xmat[gint[q, 0]]
    a0, a1, a2 = m[2], m[5], m[8]
    w0 = u[1] * a2 - u[2] * a1  # u x axis: the line-to-axis distance is |d.w| / |w|
    w1 = u[2] * a0 - u[0] * a2
    w2 = u[0] * a1 - u[1] * a0
    ww = w0 * w0 + w1 * w1 + w2 * w2
    s = geo[0, q] * w0 + geo[1, q] * w1 + geo[2, q] * w2
    return ww > 1e-12 and s * s > bound * ww


@njit(cache=True, inline="always", error_model="numpy")
def _hit_through(q, p, u, v, xpos, xmat, gint, gflt, sphere, geo):
    """:func:`_hit` for a ray aimed at the point ``p + v``: where that point lies within
    half the radius of both the geom's own bounding sphere and its body's, the ray surely
    passes both spheres' tests (by far more than rounding), and they are skipped."""
    e0, e1, e2 = v[0] - geo[0, q], v[1] - geo[1, q], v[2] - geo[2, q]  # point - centre
    deep = e0 * e0 + e1 * e1 + e2 * e2 < 0.25 * gflt[q, 8]
    if deep and sphere[q, 3] > 0:
        b0 = v[0] - (sphere[q, 0] - p[0])
        b1 = v[1] - (sphere[q, 1] - p[1])
        b2 = v[2] - (sphere[q, 2] - p[2])
        deep = b0 * b0 + b1 * b1 + b2 * b2 < 0.25 * gflt[q, 7]
    if not deep:
        return _hit(q, p, u, xpos, xmat, gint, gflt, sphere)
    g = gint[q, 0]
    pos = (xpos[g, 0], xpos[g, 1], xpos[g, 2])
    m = xmat[g]
    mat = (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8])
    return _ray_surface(gint[q, 1], pos, mat, (gflt[q, 0], gflt[q, 1], gflt[q, 2]), p, u)


@njit(cache=True, inline="always", error_model="numpy")
def _hit(q, p, u, xpos, xmat, gint, gflt, sphere):
    """Distance along the ray to geom row ``q`` as mj_multiRay finds it (-1: none): its
    body's bounding-sphere test where it can matter, then the geom's exact test."""
    if sphere[q, 3] > 0:
        centre = (sphere[q, 0], sphere[q, 1], sphere[q, 2])
        if _sphere(centre, gflt[q, 7], p, u) < 0:
            return -1.0
    g = gint[q, 0]
    pos = (xpos[g, 0], xpos[g, 1], xpos[g, 2])
    m = xmat[g]
    mat = (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8])
    return _ray_geom(gint[q, 1], pos, mat, (gflt[q, 0], gflt[q, 1], gflt[q, 2]), p, u)


# --- MuJoCo's ray-geom tests (mju_rayGeom), same operations in the same order ---------------
# Points, directions, rotations and sizes come as tuples of floats (no array views).
@njit(cache=True, inline="always", error_model="numpy")
def _ray_map(pos, mat, p, u):
    """The ray in the geom's frame: mat' (p - pos), mat' u."""
    d0, d1, d2 = p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]
    lp = (
        mat[0] * d0 + mat[3] * d1 + mat[6] * d2,
        mat[1] * d0 + mat[4] * d1 + mat[7] * d2,
        mat[2] * d0 + mat[5] * d1 + mat[8] * d2,
    )
    lv = (
        mat[0] * u[0] + mat[3] * u[1] + mat[6] * u[2],
        mat[1] * u[0] + mat[4] * u[1] + mat[7] * u[2],
        mat[2] * u[0] + mat[5] * u[1] + mat[8] * u[2],
    )
    return lp, lv


@njit(cache=True, inline="always", error_model="numpy")
def _quad(a, b, c):
    """Both roots of a x^2 + 2 b x + c = 0 (-1, -1 when none) and the smallest >= 0 (or -1)."""
    det = b * b - a * c
    if det < 0 or a < _MINVAL:
        return -1.0, -1.0, -1.0
    det = np.sqrt(det)
    x0 = (-b - det) / a
    x1 = (-b + det) / a
    if x0 >= 0:
        return x0, x0, x1
    if x1 >= 0:
        return x1, x0, x1
    return -1.0, x0, x1


@njit(cache=True, inline="always", error_model="numpy")
def _first_root(a, b, c):
    """:func:`_quad`'s smallest root >= 0 (or -1), the larger root divided out only when
    the smaller is negative."""
    det = b * b - a * c
    if det < 0 or a < _MINVAL:
        return -1.0
    det = np.sqrt(det)
    x0 = (-b - det) / a
    if x0 >= 0:
        return x0
    x1 = (-b + det) / a
    return x1 if x1 >= 0 else -1.0


@njit(cache=True, inline="always", error_model="numpy")
def _sphere(pos, dist_sqr, p, u):
    """ray_sphere: centre ``pos``, squared radius ``dist_sqr`` (world frame)."""
    d0, d1, d2 = p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]
    a = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    b = u[0] * d0 + u[1] * d1 + u[2] * d2
    c = d0 * d0 + d1 * d1 + d2 * d2 - dist_sqr
    return _first_root(a, b, c)


@njit(cache=True, inline="always", error_model="numpy")
def _capsule(pos, mat, size, p, u):
    """ray_capsule: its bounding-sphere test, then :func:`_capsule_surface`."""
    ssz = size[0] + size[1]
    if _sphere(pos, ssz * ssz, p, u) < 0:
        return -1.0
    return _capsule_surface(pos, mat, size, p, u)


@njit(cache=True, inline="always", error_model="numpy")
def _capsule_surface(pos, mat, size, p, u):
    """ray_capsule after its bounding-sphere test: round side between the flat ends, then
    the two half-sphere caps."""
    lp, lv = _ray_map(pos, mat, p, u)
    x = -1.0
    a = lv[0] * lv[0] + lv[1] * lv[1]
    b = lv[0] * lp[0] + lv[1] * lp[1]
    c = lp[0] * lp[0] + lp[1] * lp[1] - size[0] * size[0]
    sol = _first_root(a, b, c)
    if sol >= 0 and abs(lp[2] + sol * lv[2]) <= size[1]:
        x = sol
    a = lv[0] * lv[0] + lv[1] * lv[1] + lv[2] * lv[2]
    x = _cap(lp, lv, a, lp[2] - size[1], size, 1.0, x)  # top cap
    return _cap(lp, lv, a, lp[2] + size[1], size, -1.0, x)  # bottom cap


@njit(cache=True, inline="always", error_model="numpy")
def _cap(lp, lv, a, l2, size, side, x):
    """One half-sphere cap of ray_capsule (``l2``: the ray origin's height over its centre;
    ``side``: 1 top, -1 bottom): ``x`` or a closer hit on it."""
    b = lv[0] * lp[0] + lv[1] * lp[1] + lv[2] * l2
    c = lp[0] * lp[0] + lp[1] * lp[1] + l2 * l2 - size[0] * size[0]
    _, x0, x1 = _quad(a, b, c)
    for xx in (x0, x1):
        z = lp[2] + xx * lv[2]
        on_cap = z >= size[1] if side > 0 else z <= -size[1]
        if xx >= 0 and on_cap and (x < 0 or xx < x):
            x = xx
    return x


@njit(cache=True, inline="always", error_model="numpy")
def _ellipsoid(pos, mat, size, p, u):
    """ray_ellipsoid: the unit sphere of the axes scaled by 1 / size."""
    lp, lv = _ray_map(pos, mat, p, u)
    s0 = 1 / (size[0] * size[0])
    s1 = 1 / (size[1] * size[1])
    s2 = 1 / (size[2] * size[2])
    a = s0 * lv[0] * lv[0] + s1 * lv[1] * lv[1] + s2 * lv[2] * lv[2]
    b = s0 * lv[0] * lp[0] + s1 * lv[1] * lp[1] + s2 * lv[2] * lp[2]
    c = s0 * lp[0] * lp[0] + s1 * lp[1] * lp[1] + s2 * lp[2] * lp[2] - 1
    return _first_root(a, b, c)


@njit(cache=True, inline="always", error_model="numpy")
def _cylinder(pos, mat, size, p, u):
    """ray_cylinder: its bounding-sphere test, then :func:`_cylinder_surface`."""
    ssz = size[0] * size[0] + size[1] * size[1]
    if _sphere(pos, ssz, p, u) < 0:
        return -1.0
    return _cylinder_surface(pos, mat, size, p, u)


@njit(cache=True, inline="always", error_model="numpy")
def _cylinder_surface(pos, mat, size, p, u):
    """ray_cylinder after its bounding-sphere test: the two flat faces (within the
    radius), then the round side (between the faces)."""
    lp, lv = _ray_map(pos, mat, p, u)
    x = -1.0
    if abs(lv[2]) > _MINVAL:
        for side in (-1.0, 1.0):
            sol = (side * size[1] - lp[2]) / lv[2]
            if sol >= 0:
                p0 = lp[0] + sol * lv[0]
                p1 = lp[1] + sol * lv[1]
                if p0 * p0 + p1 * p1 <= size[0] * size[0]:
                    if x < 0 or sol < x:
                        x = sol
    a = lv[0] * lv[0] + lv[1] * lv[1]
    b = lv[0] * lp[0] + lv[1] * lp[1]
    c = lp[0] * lp[0] + lp[1] * lp[1] - size[0] * size[0]
    sol = _first_root(a, b, c)
    if sol >= 0 and abs(lp[2] + sol * lv[2]) <= size[1]:
        if x < 0 or sol < x:
            x = sol
    return x


@njit(cache=True, inline="always", error_model="numpy")
def _box(pos, mat, size, p, u):
    """ray_box: its bounding-sphere test, then :func:`_box_surface`."""
    ssz = size[0] * size[0] + size[1] * size[1] + size[2] * size[2]
    if _sphere(pos, ssz, p, u) < 0:
        return -1.0
    return _box_surface(pos, mat, size, p, u)


@njit(cache=True, inline="always", error_model="numpy")
def _box_surface(pos, mat, size, p, u):
    """ray_box after its bounding-sphere test: each of the six faces, within its rectangle
    (axes in MuJoCo's order)."""
    lp, lv = _ray_map(pos, mat, p, u)
    x = _faces(lp[0], lv[0], size[0], lp[1], lv[1], size[1], lp[2], lv[2], size[2], -1.0)
    x = _faces(lp[1], lv[1], size[1], lp[0], lv[0], size[0], lp[2], lv[2], size[2], x)
    return _faces(lp[2], lv[2], size[2], lp[0], lv[0], size[0], lp[1], lv[1], size[1], x)


@njit(cache=True, inline="always", error_model="numpy")
def _faces(li, vi, si, la, va, sa, lb, vb, sb, x):
    """The two faces of ray_box normal to one axis (i; a, b the others): ``x`` or a
    closer hit on them."""
    if abs(vi) > _MINVAL:
        for side in (-1.0, 1.0):
            sol = (side * si - li) / vi
            if sol >= 0:
                p0 = la + sol * va
                p1 = lb + sol * vb
                if abs(p0) <= sa and abs(p1) <= sb:
                    if x < 0 or sol < x:
                        x = sol
    return x


@njit(cache=True, inline="always", error_model="numpy")
def _ray_geom(typ, pos, mat, size, p, u):
    """mju_rayGeom: distance along the unit ray (p, u) to the geom's surface, -1 if none."""
    if typ == _BOX:
        return _box(pos, mat, size, p, u)
    if typ == _CYLINDER:
        return _cylinder(pos, mat, size, p, u)
    if typ == _SPHERE:
        return _sphere(pos, size[0] * size[0], p, u)
    if typ == _CAPSULE:
        return _capsule(pos, mat, size, p, u)
    if typ == _ELLIPSOID:
        return _ellipsoid(pos, mat, size, p, u)
    return -1.0


@njit(cache=True, inline="always", error_model="numpy")
def _ray_surface(typ, pos, mat, size, p, u):
    """:func:`_ray_geom` without the bounding-sphere tests of cylinders, capsules and boxes
    (for a ray known to pass them)."""
    if typ == _BOX:
        return _box_surface(pos, mat, size, p, u)
    if typ == _CYLINDER:
        return _cylinder_surface(pos, mat, size, p, u)
    if typ == _SPHERE:
        return _sphere(pos, size[0] * size[0], p, u)
    if typ == _CAPSULE:
        return _capsule_surface(pos, mat, size, p, u)
    if typ == _ELLIPSOID:
        return _ellipsoid(pos, mat, size, p, u)
    return -1.0
