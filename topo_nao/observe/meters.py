"""What a run is measured by, frame by frame: each Nao's balance (fall, tilt, foot slip, CoM
and ZMP margins), what bounds a holder's reach, and the balance of a contact hold's robots
that the hold's yield reads; penetration is measured in :mod:`topo_nao.observe.penetration`
and neck holds in :mod:`topo_nao.observe.neck`.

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

from topo_nao.compiled import njit
from topo_nao.control.hold_yield import BalanceReading
from topo_nao.control.tasks import GRAVITY, point_polygon_margin
from topo_nao.observe.contact import FloorSupport, PairContact
from topo_nao.robots import index
from topo_nao.robots.index import robot_geoms
from topo_nao.observe.neck import _neck_kernel
from topo_nao.observe.penetration import PenetrationMeter
from topo_nao.robots.nao_limits import NAO_FEET, NAO_SOLE_GEOMS
from topo_nao.robots.native import DataViews, contact_force, data_pointer, model_pointer

FALL_HEIGHT_FRACTION = 0.75
"""A robot has fallen when its torso is below this fraction of its initial height (25 %
below its start)..."""

FALL_TILT_RAD = 0.35
"""...or its torso's z axis is tilted more than this from the vertical [rad] (20°)."""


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
        self._views = DataViews()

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
        return self.sample(float(out[0]), float(out[1]), float(out[2]), float(out[3]), float(out[4]))

    def sample(self, height: float, tilt: float, slip: float, com: float, zmp: float) -> BalanceSample:
        """The frame's :class:`BalanceSample` of the kernel's values (height [m], tilt [rad],
        slip, CoM and ZMP margins [m]), this meter's extremes and fall updated with them."""
        if height < self.min_height:
            self.min_height = height
        if tilt > self.max_tilt:
            self.max_tilt = tilt
        if slip > self.max_slip:
            self.max_slip = slip
        fell = height < FALL_HEIGHT_FRACTION * self.initial_height or tilt > FALL_TILT_RAD
        self.fell |= fell
        return BalanceSample(height, tilt, slip, com, zmp, float(fell))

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


class NaoBalanceMeters:
    """Several Naos' :class:`NaoBalanceMeter` measured in one compiled call a frame
    (:func:`_balance_kernels`: each robot's :func:`_balance_kernel` in turn, the same
    numbers as each meter's own :meth:`NaoBalanceMeter.measure`, which this updates
    likewise: its lowest height, largest tilt and slip, and whether it fell).

    Args:
        meters: robot name → its meter (of one model), in the order of the samples.
    """

    def __init__(self, meters: Mapping[str, NaoBalanceMeter]):
        self.meters = dict(meters)
        group = list(self.meters.values())
        self.model = group[0].model if group else None
        ngeom = self.model.ngeom if group else 0
        self._kind = np.array([m._kind for m in group], dtype=np.int8).reshape(len(group), ngeom)
        self._torso = np.array([m.torso for m in group], dtype=np.int64)
        self._feet = np.array([m._feet for m in group], dtype=np.int64).reshape(len(group), 2)
        self._initial_feet = np.array([m.initial_feet for m in group], dtype=float).reshape(len(group), 2, 2)
        self._soles = np.array([m._soles for m in group], dtype=np.int64).reshape(len(group), 2)
        self._half = np.array([m._half for m in group], dtype=float).reshape(len(group), 2, 3)
        self._force = np.zeros(6)
        self._out = np.zeros((len(group), 5))
        self._views = DataViews()

    def measure(self, data: mujoco.MjData, dynamic: bool, contacts: tuple | None = None) -> dict[str, BalanceSample]:
        """Each robot's :meth:`NaoBalanceMeter.measure` of this frame (robot → sample), in one
        compiled call; ``contacts`` as there."""
        if not self.meters:
            return {}
        if contacts is None:
            c = data.contact
            contacts = (c.geom, c.frame, c.pos)
        m, d, xpos, xmat, site_xpos, subtree_com, geom_xpos, geom_xmat = self._views.of(self.model, data, _BALANCE_ARRAYS)
        _balance_kernels(m, d, data.ncon if dynamic else 0, *contacts, self._kind, xpos, xmat, site_xpos, subtree_com,
                         geom_xpos, geom_xmat, self._torso, self._feet, self._initial_feet, self._soles, self._half,
                         self._force, self._out)
        return {robot: meter.sample(*values) for (robot, meter), values in zip(self.meters.items(), self._out.tolist())}

    def set_reference(self, robot: str, feet_xy: np.ndarray) -> None:
        """Measure the robot's foot slip from ``feet_xy`` (2, 2) [m] (its l_sole and r_sole
        sites' ground positions) from now on, not from where the feet started: a stepping
        Nao's planned footholds (a swinging foot's own position: it counts no slip)."""
        k = list(self.meters).index(robot)
        self._initial_feet[k] = feet_xy
        self.meters[robot].initial_feet[:] = feet_xy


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


@njit(cache=True, inline="always")  # one compiled caller (_balance_kernels): no library of its own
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
def _balance_kernels(m, d, n, geom, frame, pos, kind, xpos, xmat, site_xpos, subtree_com, geom_xpos, geom_xmat,
                     torso, feet, initial_feet, soles, half, force, out):  # pragma: no cover - compiled
    """:func:`_balance_kernel` of R robots in turn, into ``out`` (R, 5): ``kind`` (R, ngeom),
    ``torso`` (R,), ``feet`` (R, 2), ``initial_feet`` (R, 2, 2), ``soles`` (R, 2), ``half``
    (R, 2, 3) each robot's; the rest shared."""
    for r in range(out.shape[0]):
        _balance_kernel(m, d, n, geom, frame, pos, kind[r], xpos, xmat, site_xpos, subtree_com, geom_xpos, geom_xmat,
                        torso[r], feet[r], initial_feet[r], soles[r], half[r], force, out[r])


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
    CoM at the support polygon's margin (``constraints.com_margin``), its hold yielding
    to balance, and its hold's squeeze at its full depth (``contact.max_depth``);
    :meth:`shares` gives each one's share of the frames observed.

    Args:
        model: the scene. robot: the holder. tilt_max, com_margin: the scenario's bounds;
            tilt_max None where the controller has no tilt rows (``controller.hold_yield:
            false``): ``torso_at_tilt_bound`` is then None, not a share of a bound that
            is not enforced.
    """

    def __init__(self, model: mujoco.MjModel, robot: str, tilt_max: float | None, com_margin: float):
        from topo_nao.robots.nao_limits import NAO_ARM_JOINTS

        joints = sorted(NAO_ARM_JOINTS)
        ids = [index.joint_id(model, robot, j) for j in joints]
        self.joints = joints
        self._adr = np.array([model.jnt_qposadr[j] for j in ids], dtype=np.int64)
        self._range = np.array([model.jnt_range[j] for j in ids])
        self.tilt_max = None if tilt_max is None else float(tilt_max)
        self.com_margin = float(com_margin)
        self.frames = 0
        self._arm = np.zeros(len(ids))
        self._low = self._range[:, 0] + ARM_RANGE_TOL_RAD  # at its range: q ≤ low or q ≥ high
        self._high = self._range[:, 1] - ARM_RANGE_TOL_RAD
        self._tilt = self._com = self._yield = self._cap = 0

    def measure(self, data: mujoco.MjData, balance: BalanceSample, yielding: float,
                squeeze_at_cap: bool = False) -> None:
        """Count one frame: the holder's balance (NaoBalanceMeter.measure), its holds'
        largest yield level, and whether a hold's squeeze plans its full depth."""
        _count_at_range(data.qpos, self._adr, self._low, self._high, self._arm)
        if self.tilt_max is not None:
            self._tilt += balance.tilt_rad >= 0.9 * self.tilt_max
        self._com += balance.com_margin_m <= self.com_margin + 0.003
        self._yield += yielding >= 0.5
        self._cap += bool(squeeze_at_cap)
        self.frames += 1

    def shares(self) -> dict:
        """``arm_joints_at_range`` (joint → share, those of at least 5 %), ``torso_at_tilt_bound``,
        ``com_at_margin``, ``hold_yielding``, ``squeeze_at_max_depth``: shares of the frames counted
        (``torso_at_tilt_bound`` None without a tilt bound: not applicable)."""
        n = max(self.frames, 1)
        arms = {j: round(float(c / n), 3) for j, c in zip(self.joints, self._arm) if c / n >= 0.05}
        tilt = None if self.tilt_max is None else round(self._tilt / n, 3)
        return {"arm_joints_at_range": arms, "torso_at_tilt_bound": tilt,
                "com_at_margin": round(self._com / n, 3), "hold_yielding": round(self._yield / n, 3),
                "squeeze_at_max_depth": round(self._cap / n, 3)}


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
    with the argument types the observer passes. ``NaoBalanceMeter.measure`` and
    ``zmp_point``, which a run does not call (its observer measures every Nao in one
    :class:`NaoBalanceMeters` call), compile on first use: :func:`_balance_kernel` is inlined
    into :func:`_balance_kernels` and has no library of its own in a run."""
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
    meter._force, meter._out, meter._views = np.zeros(6), np.zeros(5), DataViews()
    NaoBalanceMeters({"a": meter}).measure(data, True)
    _count_at_range(data.qpos, np.zeros(1, dtype=np.int64), np.zeros(1), np.ones(1), np.zeros(1))
