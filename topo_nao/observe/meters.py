"""What a run is measured by, frame by frame: penetration, balance, neck holds.

Meters observe MjData after each control frame and never steer the run; the run's
:class:`~topo_nao.observe.observer.RunObserver` owns them and keeps what they measure in
its :class:`~topo_nao.observe.history.RunMetrics` record.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from topo_nao.control.hold_yield import BalanceReading
from topo_nao.control.tasks import GRAVITY
from topo_nao.observe.contact import FloorSupport, PairContact
from topo_nao.robots import index
from topo_nao.robots.index import robot_geoms
from topo_nao.robots.nao_limits import NAO_FEET, NAO_SOLE_GEOMS
from topo_nao.robots.native import contact_force, data_pointer, geom_distance, model_pointer
from topo_nao.control.tasks import point_polygon_margin

FALL_HEIGHT_FRACTION = 0.75
"""A robot has fallen when its torso is below this fraction of its initial height (25 %
below its start)..."""

FALL_TILT_RAD = 0.35
"""...or its torso's z axis is tilted more than this from the vertical [rad] (20°)."""

NECK_RADIUS_M = 0.12
"""A forearm is around a plain Nao's neck when its midpoint is within this horizontal
distance [m] of the neck axis. The neck itself is hidden between the chest box (half-width
0.065, corners 0.083 from the axis), the shoulder spheres (centres 0.098 out, radius 0.03)
and the head sphere (radius 0.058): a forearm (radius 0.025) against the neck lies
0.08–0.11 out; one resting on the outer half of a shoulder lies beyond 0.12 (the shoulder's
centre, 0.098, and 0.022 of the forearm's own thickness), one around the chest beyond 0.15.
For Naos of other sizes :class:`NeckHoldMeter` takes the partner's shoulder offset and the
holder's forearm radius from the model (:data:`NAO_SHOULDER_OFFSET_M`,
:data:`NAO_FOREARM_RADIUS_M`)."""

NAO_SHOULDER_OFFSET_M = 0.098
"""Horizontal distance [m] of a plain Nao's shoulder joints (its shoulder spheres' centres)
from its neck axis: the ``LShoulder`` and ``RShoulder`` bodies at y = ±0.098 in the torso
frame."""

NAO_FOREARM_RADIUS_M = 0.025
"""Radius [m] of a plain Nao's forearm capsules (``l_forearm``, ``r_forearm``)."""


class _Views:
    """The MjData arrays a meter reads each frame, fetched once per MjData (the bindings'
    arrays are views of its buffers, which live as long as it does) with its and the
    model's native addresses (:mod:`topo_nao.robots.native`)."""

    __slots__ = ("data", "arrays", "pointers")

    def __init__(self):
        self.data = None
        self.arrays: tuple = ()
        self.pointers: tuple[int, int] = (0, 0)

    def of(self, model: mujoco.MjModel, data: mujoco.MjData, names: tuple[str, ...]) -> tuple:
        """(model address, data address, *the named arrays of data)."""
        if data is not self.data:
            self.data = data
            self.pointers = (model_pointer(model), data_pointer(data))
            self.arrays = tuple(getattr(data, n) for n in names)
        return (*self.pointers, *self.arrays)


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
        self._views = _Views()

    def depths(self, data: mujoco.MjData) -> np.ndarray:
        """Penetration depth [m] ≥ 0 of each meter (G,) (a view, overwritten by the next call)."""
        if len(self.pairs):
            m, d, xpos, xmat = self._views.of(self.model, data, ("geom_xpos", "geom_xmat"))
            _penetration_depths(m, d, xpos, xmat, self.pairs, self._rsum, self._shapes, self._group, self._fromto,
                                self._depths)
        return self._depths


class BalanceSample(NamedTuple):
    """One frame of a Nao's balance (:meth:`NaoBalanceMeter.measure`).

    Attributes:
        torso_height_m: torso height [m]. tilt_rad: torso tilt from the vertical [rad].
        foot_slip_m: the larger foot's horizontal displacement since the start [m].
        com_margin_m, zmp_margin_m: signed distances of the CoM's ground projection and of
            the ZMP to the support polygon's edge [m] (positive inside; ZMP NaN without
            floor contact or in kinematic mode). fell: 1.0 if fallen this frame, else 0.0.
    """

    torso_height_m: float
    tilt_rad: float
    foot_slip_m: float
    com_margin_m: float
    zmp_margin_m: float
    fell: float


BALANCE_SERIES_KEYS = (*BalanceSample._fields, "self_penetration_m")
"""Per-Nao columns of timeseries.csv (``<robot>/<key>``): a :class:`BalanceSample`'s fields,
then the robot's self-penetration depth [m] (its own :class:`PenetrationMeter`)."""


_BALANCE_ARRAYS = ("xpos", "xmat", "site_xpos", "subtree_com", "geom_xpos", "geom_xmat")


class NaoBalanceMeter:
    """Torso height and tilt, foot slip, CoM and ZMP margins of one Nao.

    Args:
        model: scene model. robot: robot name. data: MjData at the initial state.
    """

    def __init__(self, model: mujoco.MjModel, robot: str, data: mujoco.MjData):
        self.model = model
        self.robot = robot
        self.torso = index.body_id(model, robot, "torso")
        self.feet = [index.site_id(model, robot, s) for s in NAO_FEET]
        self.soles = [index.geom_id(model, robot, g) for g in NAO_SOLE_GEOMS]
        self.geoms = set(robot_geoms(model, robot).tolist())
        self.initial_height = float(data.xpos[self.torso, 2])
        self.initial_feet = data.site_xpos[self.feet, :2].copy()
        self.min_height = math.inf
        self.max_tilt = 0.0
        self.max_slip = 0.0
        self.fell = False
        self._force = np.zeros(6)
        self._kind = np.zeros(model.ngeom, dtype=np.int8)  # 1: this robot's geom, 2: a world-body geom
        self._kind[model.geom_bodyid == 0] = 2
        self._kind[list(self.geoms)] = 1
        self._half = model.geom_size[self.soles].copy()
        self._feet = np.array(self.feet, dtype=np.int64)
        self._soles = np.array(self.soles, dtype=np.int64)
        self._out = np.zeros(5)
        self._views = _Views()

    def measure(self, data: mujoco.MjData, dynamic: bool, contacts: tuple | None = None) -> BalanceSample:
        """Observe one frame; returns the frame's torso height, tilt, foot slip, CoM and ZMP
        margins (the ZMP's only in ``dynamic`` mode) and whether the robot fell.
        ``contacts``: (``data.contact.geom``, ``.frame``, ``.pos``) when the caller already
        holds them (read here otherwise).

        One compiled kernel (:func:`_balance_kernel`): the support polygon and both margins
        are the same hull and half-planes as :func:`~topo_nao.control.tasks.support_polygon`
        and :func:`~topo_nao.control.tasks.point_polygon_margin`, the ZMP that of
        :meth:`zmp_point`."""
        if contacts is None:
            c = data.contact
            contacts = (c.geom, c.frame, c.pos)
        out = self._out
        m, d, xpos, xmat, site_xpos, subtree_com, geom_xpos, geom_xmat = self._views.of(self.model, data, _BALANCE_ARRAYS)
        _balance_kernel(m, d, data.ncon if dynamic else 0, *contacts, self._kind, xpos, xmat, site_xpos, subtree_com,
                        geom_xpos, geom_xmat, self.torso, self._feet, self.initial_feet, self._soles, self._half,
                        self._force, out)
        height, tilt, slip = float(out[0]), float(out[1]), float(out[2])
        if height < self.min_height:
            self.min_height = height
        if tilt > self.max_tilt:
            self.max_tilt = tilt
        if slip > self.max_slip:
            self.max_slip = slip
        fell = height < FALL_HEIGHT_FRACTION * self.initial_height or tilt > FALL_TILT_RAD
        self.fell |= fell
        return BalanceSample(height, tilt, slip, float(out[3]), float(out[4]), float(fell))

    def zmp_point(self, data: mujoco.MjData) -> np.ndarray | None:
        """The ZMP [m] (2,): centre of pressure of the robot's floor contact forces (from
        mj_contactForce, the contacts of the robot's geoms with world-body geoms); None
        without floor contact."""
        n = data.ncon
        if n == 0:
            return None
        c = data.contact
        zmp = np.empty(2)
        if not _floor_pressure_centre(model_pointer(self.model), data_pointer(data), n, c.geom, c.frame, c.pos,
                                      self._kind, self._force, zmp):
            return None
        return zmp

    def zmp_margin(self, data: mujoco.MjData, hull: np.ndarray) -> float:
        """Signed distance [m] of the ZMP (centre of pressure of the robot's floor contact
        forces, from mj_contactForce) to the support polygon edge; NaN without floor contact."""
        zmp = self.zmp_point(data)
        return math.nan if zmp is None else point_polygon_margin(zmp, hull)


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


@njit(cache=True)
def _floor_pressure_centre(m, d, n, geom, frame, pos, kind, force, out):  # pragma: no cover - compiled
    """The centre of pressure (2,) [m] into ``out`` of a robot's floor contacts among the
    first n contacts (geom (n, 2), frame (n, 9), pos (n, 3); ``kind`` (ngeom,): 1 the
    robot's geom, 2 a world-body geom, 0 any other): Σ |n_z f_n| p / Σ |n_z f_n| with f_n
    from ``mj_contactForce`` (m, d: mjModel*, mjData*; force (6,) scratch). Returns False
    (out untouched) without floor contact or under 1e-6 N in total."""
    total, mx, my = 0.0, 0.0, 0.0
    found = False
    for i in range(n):
        if kind[geom[i, 0]] * kind[geom[i, 1]] != 2:  # one geom the robot's, the other the world body's
            continue
        found = True
        contact_force(m, d, i, force.ctypes.data)
        fz = abs(frame[i, 2] * force[0])
        total += fz
        mx += fz * pos[i, 0]
        my += fz * pos[i, 1]
    if not found or total < 1e-6:
        return False
    out[0] = mx / total
    out[1] = my / total
    return True


@njit(cache=True)
def _balance_kernel(m, d, n, geom, frame, pos, kind, xpos, xmat, site_xpos, subtree_com, geom_xpos, geom_xmat,
                    torso, feet, initial_feet, soles, half, force, out):  # pragma: no cover - compiled
    """One frame of NaoBalanceMeter.measure into ``out`` (5,): torso height [m], tilt
    [rad], foot slip [m], CoM margin [m], ZMP margin [m] (NaN without a ZMP: no floor
    contact among the first n contacts, n = 0 in kinematic mode). ``torso`` body,
    ``feet`` (2,) sites with their start (2, 2), ``soles`` (2,) box geoms of half sizes
    (2, 3); the contact arguments as :func:`_floor_pressure_centre`'s."""
    out[0] = xpos[torso, 2]
    c = xmat[torso, 8]
    c = c if c < 1.0 else 1.0  # max(-1.0, min(1.0, c)) as Python's min and max give it
    c = c if c > -1.0 else -1.0
    out[1] = math.acos(c)
    fx0, fy0 = site_xpos[feet[0], 0] - initial_feet[0, 0], site_xpos[feet[0], 1] - initial_feet[0, 1]
    fx1, fy1 = site_xpos[feet[1], 0] - initial_feet[1, 0], site_xpos[feet[1], 1] - initial_feet[1, 1]
    s0, s1 = math.sqrt(fx0 * fx0 + fy0 * fy0), math.sqrt(fx1 * fx1 + fy1 * fy1)
    out[2] = s1 if s1 > s0 else s0
    points = np.empty((2, 2))
    points[0, 0], points[0, 1] = subtree_com[torso, 0], subtree_com[torso, 1]
    zmp = np.empty(2)
    k = 1
    if n > 0 and _floor_pressure_centre(m, d, n, geom, frame, pos, kind, force, zmp):
        points[1, 0], points[1, 1] = zmp[0], zmp[1]
        k = 2
    sole_xpos, sole_xmat = np.empty((2, 3)), np.empty((2, 9))
    for g in range(2):
        for ax in range(3):
            sole_xpos[g, ax] = geom_xpos[soles[g], ax]
        for ax in range(9):
            sole_xmat[g, ax] = geom_xmat[soles[g], ax]
    margins = _support_margins(sole_xpos, sole_xmat, half, points[:k])
    out[3] = margins[0]
    out[4] = margins[1] if k == 2 else math.nan


@njit(cache=True)
def _support_margins(xpos, xmat, half, points):  # pragma: no cover - compiled
    """Signed distances [m] (k,) of 2-D points (k, 2) to the edge of the support polygon
    (positive inside): the convex hull of the bottom corners of two box soles (centres
    xpos (2, 3), orientations xmat (2, 9), half sizes half (2, 3)). The same computation
    as ``point_polygon_margin(p, support_polygon(...))``: corners rounded to 1e-12 m,
    sorted, Andrew's monotone chain, then min over edges of b_k − n_k·p."""
    pts = np.empty((8, 2))
    c = 0
    for g in range(2):
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                l0, l1, l2 = sx * half[g, 0], sy * half[g, 1], -half[g, 2]
                for ax in range(2):
                    pts[c, ax] = np.round(xpos[g, ax] + (l0 * xmat[g, 3 * ax] + l1 * xmat[g, 3 * ax + 1]
                                                         + l2 * xmat[g, 3 * ax + 2]), 12)
                c += 1
    for i in range(1, 8):  # lexicographic insertion sort
        x, y = pts[i, 0], pts[i, 1]
        j = i - 1
        while j >= 0 and (pts[j, 0] > x or (pts[j, 0] == x and pts[j, 1] > y)):
            pts[j + 1, 0], pts[j + 1, 1] = pts[j, 0], pts[j, 1]
            j -= 1
        pts[j + 1, 0], pts[j + 1, 1] = x, y
    hull = np.empty((17, 2))
    h = 0
    for i in range(8):  # lower chain
        while h >= 2 and ((hull[h - 1, 0] - hull[h - 2, 0]) * (pts[i, 1] - hull[h - 2, 1])
                          - (hull[h - 1, 1] - hull[h - 2, 1]) * (pts[i, 0] - hull[h - 2, 0])) <= 0:
            h -= 1
        hull[h, 0], hull[h, 1] = pts[i, 0], pts[i, 1]
        h += 1
    lower = h - 1
    h2 = 0
    up = np.empty((8, 2))
    for i in range(7, -1, -1):
        while h2 >= 2 and ((up[h2 - 1, 0] - up[h2 - 2, 0]) * (pts[i, 1] - up[h2 - 2, 1])
                           - (up[h2 - 1, 1] - up[h2 - 2, 1]) * (pts[i, 0] - up[h2 - 2, 0])) <= 0:
            h2 -= 1
        up[h2, 0], up[h2, 1] = pts[i, 0], pts[i, 1]
        h2 += 1
    m = lower + h2 - 1
    poly = np.empty((m, 2))
    for k in range(lower):  # element by element: no array assignment (cold-start compile)
        poly[k, 0], poly[k, 1] = hull[k, 0], hull[k, 1]
    for k in range(h2 - 1):
        poly[lower + k, 0], poly[lower + k, 1] = up[k, 0], up[k, 1]
    out = np.empty(points.shape[0])
    for p in range(points.shape[0]):
        out[p] = np.inf
    for k in range(m):
        k1 = (k + 1) % m
        ex, ey = poly[k1, 0] - poly[k, 0], poly[k1, 1] - poly[k, 1]
        norm = math.sqrt(ey * ey + ex * ex)
        nx, ny = ey / norm, -ex / norm
        offset = nx * poly[k, 0] + ny * poly[k, 1]
        for p in range(points.shape[0]):
            margin = offset - (nx * points[p, 0] + ny * points[p, 1])
            out[p] = margin if margin < out[p] else out[p]  # min(out[p], margin)
    return out


ARM_RANGE_TOL_RAD = 0.03
"""An arm joint this close [rad] to an end of its range counts as at its range."""

REACH_SHARE = 0.2
"""A limit active on at least this share of the hold window's frames is named as what
limited a holder's reach."""


class ReachMeter:
    """What bounds a holder Nao's reach, frame by frame: its arm joints at the ends of
    their ranges, its torso at the tilt bound of the holds (``constraints.tilt_max``), its
    CoM at the support polygon's margin (``constraints.com_margin``), and its hold yielding
    to balance; :meth:`shares` gives each one's share of the frames observed.

    Args:
        model: the scene. robot: the holder. tilt_max, com_margin: the scenario's bounds.
    """

    def __init__(self, model: mujoco.MjModel, robot: str, tilt_max: float, com_margin: float):
        from topo_nao.robots.nao_limits import NAO_ARM_JOINTS

        joints = sorted(NAO_ARM_JOINTS)
        ids = [index.joint_id(model, robot, j) for j in joints]
        self.joints = joints
        self._adr = np.array([model.jnt_qposadr[j] for j in ids], dtype=np.int64)
        self._range = np.array([model.jnt_range[j] for j in ids])
        self.tilt_max, self.com_margin = float(tilt_max), float(com_margin)
        self.frames = 0
        self._arm = np.zeros(len(ids))
        self._low = self._range[:, 0] + ARM_RANGE_TOL_RAD  # at its range: q ≤ low or q ≥ high
        self._high = self._range[:, 1] - ARM_RANGE_TOL_RAD
        self._tilt = self._com = self._yield = 0

    def measure(self, data: mujoco.MjData, balance: BalanceSample, yielding: float) -> None:
        """Count one frame: the holder's balance (NaoBalanceMeter.measure) and its holds'
        largest yield level."""
        _count_at_range(data.qpos, self._adr, self._low, self._high, self._arm)
        self._tilt += balance.tilt_rad >= 0.9 * self.tilt_max
        self._com += balance.com_margin_m <= self.com_margin + 0.003
        self._yield += yielding >= 0.5
        self.frames += 1

    def shares(self) -> dict:
        """``arm_joints_at_range`` (joint → share, those of at least 5 %), ``torso_at_tilt_bound``,
        ``com_at_margin``, ``hold_yielding``: shares of the frames counted."""
        n = max(self.frames, 1)
        arms = {j: round(float(c / n), 3) for j, c in zip(self.joints, self._arm) if c / n >= 0.05}
        return {"arm_joints_at_range": arms, "torso_at_tilt_bound": round(self._tilt / n, 3),
                "com_at_margin": round(self._com / n, 3), "hold_yielding": round(self._yield / n, 3)}


@njit(cache=True)
def _count_at_range(qpos, adr, low, high, counts):  # pragma: no cover - compiled
    """counts[k] += 1 where qpos[adr[k]] ≤ low[k] or ≥ high[k] [rad]."""
    for k in range(adr.shape[0]):
        q = qpos[adr[k]]
        if q <= low[k] or q >= high[k]:
            counts[k] += 1.0


def support_margins(xpos: np.ndarray, xmat: np.ndarray, half: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distances [m] (k,) of 2-D points (k, 2) to the edge of the support polygon of
    two box soles (centres xpos (2, 3), orientations xmat (2, 9), half sizes (2, 3)),
    positive inside (the compiled :func:`_support_margins`)."""
    return _support_margins(xpos, xmat, half, points)


class HoldBalance:
    """Reads the balance of the Naos of a scene's contact holds, each frame, for their
    yield (:mod:`topo_nao.control.hold_yield`): each one's ZMP (the centre of pressure of
    its floor contacts over the frame's physics steps), its margin to the support polygon,
    and the ZMP it would have without the partner's contact (the same motion, the same
    floor), from the measured contact wrench (force F and moment M about the world
    origin) and the measured vertical floor force R_z; by the moment balance about the y
    and x axes,

        p_x^free = (p_x R_z − M_y) / (m g),     p_y^free = (p_y R_z + M_x) / (m g).

    Args:
        model: the scene. robots: robot name → (root body id, sole box geom ids).
    """

    def __init__(self, model: mujoco.MjModel, robots: Mapping[str, tuple[int, Sequence[int]]]):
        self.model = model
        self.robots = {name: (int(root), np.asarray(soles, dtype=np.int64)) for name, (root, soles) in robots.items()}
        self.mass = {name: float(model.body_subtreemass[root]) for name, (root, _) in self.robots.items()}
        self._half = {name: model.geom_size[soles].copy() for name, (_, soles) in self.robots.items()}
        self._points = np.zeros((2, 2))

    def read(self, data: mujoco.MjData, floor: Mapping[str, FloorSupport],
             contacts: Mapping[tuple[str, str], PairContact]) -> dict[str, BalanceReading]:
        """Each robot's :class:`BalanceReading` from the frame's floor supports and robot
        pair contacts (the force of a pair is the one on its second robot)."""
        out = {}
        for name, (_, soles) in self.robots.items():
            support = floor.get(name)
            if support is None or support.cop is None:
                nan2 = np.full(2, math.nan)
                out[name] = BalanceReading(-math.inf, -math.inf, 0.0, nan2, nan2)
                continue
            moment_x = moment_y = 0.0  # of the contact forces on this robot (the x and y the ZMP needs)
            for (a, b), c in contacts.items():
                sign = 1.0 if b == name else -1.0 if a == name else 0.0
                moment_x += sign * c.moment[0]
                moment_y += sign * c.moment[1]
            mg = self.mass[name] * GRAVITY
            p = support.cop
            rz = support.vertical_n
            free = np.array([(p[0] * rz - moment_y) / mg, (p[1] * rz + moment_x) / mg])
            self._points[0], self._points[1] = p, free
            margins = _support_margins(data.geom_xpos[soles], data.geom_xmat[soles], self._half[name], self._points)
            margin, free_margin = float(margins[0]), float(margins[1])
            out[name] = BalanceReading(margin, free_margin, free_margin - margin, p.copy(), free)
        return out


_WARM_UP_MODEL = """<mujoco><worldbody>
  <geom name="floor" type="plane" size="1 1 .1"/>
  <body pos="0 0 .009"><freejoint/><geom name="box" type="box" size=".05 .05 .01"/><site name="s"/></body>
  <body pos="0 0 .028"><joint type="hinge"/><geom name="capsule" type="capsule" size=".01 .05"/></body>
</worldbody></mujoco>"""
"""A box resting on a floor (four contacts) under a capsule: enough to run every kernel of
this module once with the argument types of a run (MjData's contact arrays are strided)."""


def warm_up() -> None:
    """Compile (or load from numba's cache) this module's kernels before anything is timed,
    with the argument types the observer passes."""
    _neck_kernel(np.zeros((8, 3)), np.tile(np.eye(3).ravel(), (2, 1)), np.zeros((2, 3)), 0, 0,
                 np.arange(1, 7, dtype=np.int64), 1, np.zeros(3), np.zeros(7))
    eye = np.tile(np.eye(3).ravel(), (2, 1))
    _support_margins(np.array([[0.0, 0.05, 0.0], [0.0, -0.05, 0.0]]), eye, np.full((2, 3), 0.02), np.zeros((2, 2)))
    model = mujoco.MjModel.from_xml_string(_WARM_UP_MODEL)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    PenetrationMeter(model, pairs=[(1, 2)]).depth(data)
    meter = object.__new__(NaoBalanceMeter)  # the kernel's arguments, on this model's box as both soles
    meter.model, meter.torso, meter.initial_height, meter.initial_feet = model, 1, 0.01, np.zeros((2, 2))
    meter.min_height, meter.max_tilt, meter.max_slip, meter.fell = math.inf, 0.0, 0.0, False
    meter._kind = np.array([2, 1, 0], dtype=np.int8)
    meter._half, meter._feet, meter._soles = model.geom_size[[1, 1]].copy(), np.zeros(2, dtype=np.int64), \
        np.ones(2, dtype=np.int64)
    meter._force, meter._out, meter._views = np.zeros(6), np.zeros(5), _Views()
    meter.measure(data, True)
    meter.zmp_point(data)
    _count_at_range(data.qpos, np.zeros(1, dtype=np.int64), np.zeros(1), np.ones(1), np.zeros(1))


class NeckHoldMeter:
    """Where a holder Nao's forearms are relative to a partner Nao's neck.

    In the partner's torso frame (z up the trunk), the neck axis is the line along z
    through its ``neck`` site and the shoulder line is at the height of its shoulder sites'
    midpoint. Per arm of the holder (left, right), each frame:

    - ``wrist_height_m``: the wrist site's height above the shoulder line [m];
    - ``forearm_radius_m``: the horizontal distance [m] of the forearm's midpoint (between
      the elbow and wrist sites) from the neck axis;
    - ``forearm_height_m``: that midpoint's height above the shoulder line [m].

    A neck hold has both wrists at or above the shoulder line, both forearm midpoints
    within ``radius_m`` of the neck axis and no higher than the head's centre
    (``head_height_m`` above the shoulder line): around the neck, not over the head.
    ``radius_m`` = the partner's shoulder offset from its neck axis + 0.022 m × the
    holder's forearm radius / 0.025 m (:data:`NECK_RADIUS_M` for two plain Naos): the
    shoulders are the partner's, the forearm's thickness the holder's.
    """

    def __init__(self, model: mujoco.MjModel, holder: str, partner: str):
        site = lambda r, n: index.site_id(model, r, n)  # noqa: E731
        self.torso = index.body_id(model, partner, "torso")
        self.neck = site(partner, "neck")
        self.shoulders = [site(partner, "l_shoulder"), site(partner, "r_shoulder")]
        self.head = index.body_id(model, partner, "Head")
        self.elbows = [site(holder, "l_elbow"), site(holder, "r_elbow")]
        self.wrists = [site(holder, "l_wrist"), site(holder, "r_wrist")]
        head_geom = index.geom_id(model, partner, "head")
        self._head_offset = model.geom_pos[head_geom].copy()
        self._site_index = np.array(self.shoulders + self.elbows + self.wrists, dtype=np.int64)
        self.model = model
        self._views = _Views()
        self.shoulder_offset_m = _shoulder_offset(model, self.torso, self.neck, self.shoulders)
        forearm = float(model.geom_size[index.geom_id(model, holder, "l_forearm"), 0])
        # o_partner + 0.022 m · r_forearm / 0.025 m, written so that plain Naos give 0.12 exactly
        self.radius_m = (NECK_RADIUS_M + (self.shoulder_offset_m - NAO_SHOULDER_OFFSET_M)
                         + (NECK_RADIUS_M - NAO_SHOULDER_OFFSET_M) * (forearm / NAO_FOREARM_RADIUS_M - 1.0))

    def measure(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Per arm (left, right) of the holder: wrist_height_m, forearm_radius_m,
        forearm_height_m, each shape (2,) [m]; and head_height_m (scalar) [m].

        One compiled kernel (:func:`_neck_kernel`), the computation of :meth:`measure_numpy`."""
        out = np.empty(7)
        _, _, site_xpos, xmat, xpos = self._views.of(self.model, data, ("site_xpos", "xmat", "xpos"))
        _neck_kernel(site_xpos, xmat, xpos, self.torso, self.neck, self._site_index, self.head, self._head_offset, out)
        return {"wrist_height_m": out[0:2], "forearm_radius_m": out[2:4], "forearm_height_m": out[4:6],
                "head_height_m": float(out[6]), "neck_radius_m": self.radius_m}

    def measure_numpy(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """:meth:`measure` in numpy (the reference the kernel is tested against)."""
        R = data.xmat[self.torso].reshape(3, 3)  # partner torso frame → world
        neck = data.site_xpos[self.neck]
        shoulder = data.site_xpos[self.shoulders].mean(axis=0)
        z = R[:, 2]
        level = float(z @ shoulder)
        head = data.xpos[self.head] + data.xmat[self.head].reshape(3, 3) @ self._head_offset
        mid = 0.5 * (data.site_xpos[self.elbows] + data.site_xpos[self.wrists])
        rel = mid - neck
        radial = rel - np.outer(rel @ z, z)
        return {"wrist_height_m": data.site_xpos[self.wrists] @ z - level,
                "forearm_radius_m": np.linalg.norm(radial, axis=1),
                "forearm_height_m": mid @ z - level,
                "head_height_m": float(z @ head) - level, "neck_radius_m": self.radius_m}


def _shoulder_offset(model: mujoco.MjModel, torso: int, neck: int, shoulders: Sequence[int]) -> float:
    """Mean horizontal distance [m] of a Nao's two shoulder sites from its neck axis, in its
    torso frame at the model's reference configuration (the sites sit on the shoulder
    joints' axes and the neck site on the head joints', so no joint angle moves them in
    that frame)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R = data.xmat[torso].reshape(3, 3)
    rel = (data.site_xpos[list(shoulders)] - data.site_xpos[neck]) @ R  # rows in the torso frame
    return float(np.mean(np.hypot(rel[:, 0], rel[:, 1])))


@njit(cache=True)
def _neck_kernel(site_xpos, xmat, xpos, torso, neck, sites, head, head_offset, out):  # pragma: no cover - compiled
    """NeckHoldMeter.measure into ``out`` (7,): wrist heights (2), forearm radii (2),
    forearm heights (2) [m], head height [m]. ``sites``: the partner's two shoulder sites,
    the holder's two elbow and two wrist sites."""
    zx, zy, zz = xmat[torso, 2], xmat[torso, 5], xmat[torso, 8]  # the torso's z axis
    s1, s2 = sites[0], sites[1]
    shx = (site_xpos[s1, 0] + site_xpos[s2, 0]) / 2.0
    shy = (site_xpos[s1, 1] + site_xpos[s2, 1]) / 2.0
    shz = (site_xpos[s1, 2] + site_xpos[s2, 2]) / 2.0
    level = zx * shx + zy * shy + zz * shz
    for arm in range(2):
        e, w = sites[2 + arm], sites[4 + arm]
        mx = 0.5 * (site_xpos[e, 0] + site_xpos[w, 0])
        my = 0.5 * (site_xpos[e, 1] + site_xpos[w, 1])
        mz = 0.5 * (site_xpos[e, 2] + site_xpos[w, 2])
        rx, ry, rz = mx - site_xpos[neck, 0], my - site_xpos[neck, 1], mz - site_xpos[neck, 2]
        along = rx * zx + ry * zy + rz * zz
        qx, qy, qz = rx - along * zx, ry - along * zy, rz - along * zz
        out[arm] = site_xpos[w, 0] * zx + site_xpos[w, 1] * zy + site_xpos[w, 2] * zz - level
        out[2 + arm] = math.sqrt(qx * qx + qy * qy + qz * qz)
        out[4 + arm] = mx * zx + my * zy + mz * zz - level
    hz = 0.0
    for r in range(3):
        c = xpos[head, r] + (xmat[head, 3 * r] * head_offset[0] + xmat[head, 3 * r + 1] * head_offset[1]
                             + xmat[head, 3 * r + 2] * head_offset[2])
        hz += (zx, zy, zz)[r] * c
    out[6] = hz - level
