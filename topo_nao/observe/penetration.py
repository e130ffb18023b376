"""Penetration, as a run measures it after each control frame: how deep two robots' geoms, or
one robot's limbs into its own body, are inside each other (``mj_geomDistance`` of the geom
pairs whose bounding shapes can touch, in one compiled pass).

Meters observe MjData and never steer the run; the run's
:class:`~topo_nao.observe.observer.RunObserver` owns them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots.index import robot_geoms
from topo_nao.robots.native import DataViews, data_pointer, geom_distance, model_pointer


class PenetrationMeter:
    """Deepest penetration [m] (≥ 0) over geom pairs: all pairs of two robots, or given pairs
    (one robot's :func:`~topo_nao.control.tasks.self_collision_pairs`).

    Uses ``mj_geomDistance`` (signed distance, negative inside) on the pairs whose bounding
    spheres overlap; needs current geom poses (mj_kinematics).
    """

    def __init__(self, model: mujoco.MjModel, robot1: str = "", robot2: str = "",
                 pairs: np.ndarray | None = None):
        self.model = model
        if pairs is None:
            g1, g2 = robot_geoms(model, robot1), robot_geoms(model, robot2)
            pairs = [(a, b) for a in g1 for b in g2]
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self._rsum = model.geom_rbound[self.pairs[:, 0]] + model.geom_rbound[self.pairs[:, 1]]
        self._fromto = np.zeros(6)
        self._group = np.zeros(len(self.pairs), dtype=np.int64)
        self._depth = np.zeros(1)
        self._shapes = bounding_shapes(model, self.pairs.ravel()).reshape(-1, 12)  # (K, 12): both geoms' shapes

    def measure(self, data: mujoco.MjData) -> tuple[float, float]:
        """(penetration depth [m] ≥ 0, minimum signed distance [m] capped at 0.05)."""
        closest, _ = self.closest_pair(data)
        return max(0.0, -closest), closest

    def depth(self, data: mujoco.MjData) -> float:
        """Penetration depth [m] ≥ 0: the same number as ``measure(data)[0]``, cheaper.

        A geom lies inside its bounding sphere (``geom_rbound``) and its bounding shapes
        (:func:`bounding_shapes`), so only pairs whose spheres overlap and whose shapes
        lie within :data:`BOUND_MARGIN_M` can intersect; ``mj_geomDistance`` is called on
        those alone (``measure`` also scans pairs up to 5 cm apart, for the capped
        distance), all in one compiled pass (:func:`_penetration_depths`).
        """
        if len(self.pairs) == 0:
            return 0.0
        _penetration_depths(model_pointer(self.model), data_pointer(data), data.geom_xpos, data.geom_xmat, self.pairs,
                            self._rsum, self._shapes, self._group, self._fromto, self._depth)
        return float(self._depth[0])

    def closest_pair(self, data: mujoco.MjData) -> tuple[float, tuple[int, int] | None]:
        """(minimum signed distance [m] capped at 0.05, its geom pair or None)."""
        if len(self.pairs) == 0:
            return 0.05, None
        diff = data.geom_xpos[self.pairs[:, 0]] - data.geom_xpos[self.pairs[:, 1]]
        gap = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - self._rsum
        closest, pair = 0.05, None
        for k in np.flatnonzero(gap < 0.05):
            g1, g2 = self.pairs[k]
            dist = mujoco.mj_geomDistance(self.model, data, int(g1), int(g2), 0.05, self._fromto)
            if dist < closest:
                closest, pair = dist, (int(g1), int(g2))
        return closest, pair


class PenetrationGroups:
    """Several :class:`PenetrationMeter`'s depths in one compiled pass: per meter, the
    number its ``depth`` gives.

    Args:
        meters: the meters (of one model), in the order of :meth:`depths`.
    """

    def __init__(self, meters: Sequence[PenetrationMeter]):
        self.model = meters[0].model if meters else None
        self.pairs = np.concatenate([m.pairs for m in meters]) if meters else np.zeros((0, 2), dtype=np.int64)
        self._rsum = np.concatenate([m._rsum for m in meters]) if meters else np.zeros(0)
        self._shapes = np.concatenate([m._shapes for m in meters]) if meters else np.zeros((0, 12))
        self._group = np.concatenate([np.full(len(m.pairs), g, dtype=np.int64) for g, m in enumerate(meters)]) \
            if meters else np.zeros(0, dtype=np.int64)
        self._fromto = np.zeros(6)
        self._depths = np.zeros(len(meters))
        self._views = DataViews()

    def depths(self, data: mujoco.MjData) -> np.ndarray:
        """Penetration depth [m] ≥ 0 of each meter (G,) (a view, overwritten by the next call)."""
        if len(self.pairs):
            m, d, xpos, xmat = self._views.of(self.model, data, ("geom_xpos", "geom_xmat"))
            _penetration_depths(m, d, xpos, xmat, self.pairs, self._rsum, self._shapes, self._group, self._fromto,
                                self._depths)
        return self._depths


BOUND_MARGIN_M = 1e-3
"""A geom pair is handed to ``mj_geomDistance`` when its bounding shapes
(:func:`bounding_shapes`) are closer than this [m]: a margin far above the rounding of
the bound and the tolerance of MuJoCo's convex collision, so that every pair that
penetrates is measured exactly as before (the others cannot change the depth)."""


def bounding_shapes(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    """Per geom (G,), (round, half length [m], radius [m], box half sizes (3,) [m]) (G, 6)
    of two shapes in its frame that contain it: a capsule along its z axis (a capsule and a
    cylinder their own half length and radius, a sphere (0, radius), any other geom its
    bounding sphere (0, ``geom_rbound``)), and a box (a box its own, a capsule (r, r,
    h + r), a cylinder (r, r, h), a sphere (r, r, r), any other its bounding sphere's).
    ``round`` is 1.0 where the capsule is the geom itself or tighter than the box (capsule,
    cylinder, sphere), else 0.0."""
    out = np.zeros((len(geoms), 6))
    for k, g in enumerate(np.asarray(geoms, dtype=np.int64)):
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        if kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            out[k] = (1.0, size[1], size[0], size[0], size[0], size[1] + size[0])
        elif kind == int(mujoco.mjtGeom.mjGEOM_CYLINDER):
            out[k] = (1.0, size[1], size[0], size[0], size[0], size[1])
        elif kind == int(mujoco.mjtGeom.mjGEOM_SPHERE):
            out[k] = (1.0, 0.0, size[0], size[0], size[0], size[0])
        elif kind == int(mujoco.mjtGeom.mjGEOM_BOX):
            out[k] = (0.0, 0.0, model.geom_rbound[g], size[0], size[1], size[2])
        else:
            r = model.geom_rbound[g]
            out[k] = (0.0, 0.0, r, r, r, r)
    return out


@njit(cache=True)
def _box_gap(xpos, xmat, a, b, ea, eb, enough=np.inf):  # pragma: no cover - compiled
    """A lower bound [m] on the distance between two oriented boxes (half sizes ea, eb (3,)
    about geoms a and b: centres xpos, orientations xmat (row-major)): the largest gap of
    their projections on the 15 separating axes (each face normal, each cross product of
    edges; a projection on a unit axis never exceeds the distance), or the first gap of at
    least ``enough`` [m] found. Negative: no axis separates them."""
    tx, ty, tz = xpos[b, 0] - xpos[a, 0], xpos[b, 1] - xpos[a, 1], xpos[b, 2] - xpos[a, 2]
    best = -np.inf
    for k in range(15):
        if k < 3:
            lx, ly, lz = xmat[a, k], xmat[a, 3 + k], xmat[a, 6 + k]
        elif k < 6:
            lx, ly, lz = xmat[b, k - 3], xmat[b, k], xmat[b, k + 3]
        else:
            i, j = (k - 6) // 3, (k - 6) % 3
            ux, uy, uz = xmat[a, i], xmat[a, 3 + i], xmat[a, 6 + i]
            vx, vy, vz = xmat[b, j], xmat[b, 3 + j], xmat[b, 6 + j]
            lx, ly, lz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            norm = math.sqrt(lx * lx + ly * ly + lz * lz)
            if norm < 1e-6:  # parallel edges: a face axis covers it
                continue
            lx, ly, lz = lx / norm, ly / norm, lz / norm
        reach = 0.0
        for i in range(3):
            reach += ea[i] * abs(xmat[a, i] * lx + xmat[a, 3 + i] * ly + xmat[a, 6 + i] * lz)
            reach += eb[i] * abs(xmat[b, i] * lx + xmat[b, 3 + i] * ly + xmat[b, 6 + i] * lz)
        gap = abs(tx * lx + ty * ly + tz * lz) - reach
        if gap > best:
            best = gap
            if best >= enough:  # far enough apart: the other axes cannot lower the bound
                return best
    return best


@njit(cache=True, inline="always")
def _clamp(x, h):  # pragma: no cover - compiled
    """x clamped to [−h, h]."""
    return -h if x < -h else (h if x > h else x)


@njit(cache=True)
def _segment_distance(ax, ay, az, ux, uy, uz, h1, bx, by, bz, vx, vy, vz, h2):  # pragma: no cover - compiled
    """Distance [m] between the segments a + s u, s in [−h1, h1], and b + t v, t in
    [−h2, h2] (u, v unit vectors): the clamped closest points (Ericson, Real-Time
    Collision Detection, §5.1.9)."""
    rx, ry, rz = ax - bx, ay - by, az - bz
    b_ = ux * vx + uy * vy + uz * vz
    c = ux * rx + uy * ry + uz * rz
    f = vx * rx + vy * ry + vz * rz
    denom = 1.0 - b_ * b_
    s = 0.0
    if denom > 1e-12:
        s = _clamp((b_ * f - c) / denom, h1)
    t = b_ * s + f
    if t < -h2 or t > h2:
        t = _clamp(t, h2)
        s = _clamp(b_ * t - c, h1)
    dx = rx + s * ux - t * vx
    dy = ry + s * uy - t * vy
    dz = rz + s * uz - t * vz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _penetration_depths(m, d, xpos, xmat, pairs, rsum, shapes, group, fromto, out):  # pragma: no cover - compiled
    """Deepest penetration [m] ≥ 0 per group into ``out`` (G,) over the geom pairs (K, 2)
    (``group`` (K,): each pair's group, in 0..G−1): ``mj_geomDistance`` (m, d: the
    mjModel* and mjData* addresses; fromto (6,) scratch) on the pairs whose bounding
    spheres overlap (xpos (ngeom, 3) [m], rsum (K,) [m]) and whose bounding shapes
    (``shapes`` (K, 12): each geom's :func:`bounding_shapes`; their capsules when both
    are round, else their boxes; orientations xmat (ngeom, 9)) lie within
    :data:`BOUND_MARGIN_M`; capped at 0.05 m (pairs not measured cannot penetrate)."""
    for g in range(out.shape[0]):
        out[g] = 0.05
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = xpos[a, 0] - xpos[b, 0], xpos[a, 1] - xpos[b, 1], xpos[a, 2] - xpos[b, 2]
        if math.sqrt(dx * dx + dy * dy + dz * dz) - rsum[k] >= 0.0:
            continue
        if shapes[k, 0] > 0.0 and shapes[k, 6] > 0.0:  # both round: their capsules
            gap = _segment_distance(xpos[a, 0], xpos[a, 1], xpos[a, 2], xmat[a, 2], xmat[a, 5], xmat[a, 8], shapes[k, 1],
                                    xpos[b, 0], xpos[b, 1], xpos[b, 2], xmat[b, 2], xmat[b, 5], xmat[b, 8],
                                    shapes[k, 7]) - shapes[k, 2] - shapes[k, 8]
        else:
            gap = _box_gap(xpos, xmat, a, b, shapes[k, 3:6], shapes[k, 9:12], BOUND_MARGIN_M)
        if gap >= BOUND_MARGIN_M:
            continue
        dist = geom_distance(m, d, a, b, 0.05, fromto.ctypes.data)
        if dist < out[group[k]]:
            out[group[k]] = dist
    for g in range(out.shape[0]):
        v = -out[g]
        out[g] = v if v > 0.0 else 0.0  # max(0.0, v) as Python's max gives it (+0.0 when v is -0.0)
