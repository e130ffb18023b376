"""What a run is judged by: penetration, balance, topology errors, timings, criteria.

Meters observe MjData after each control frame and never steer the run; the run's
:class:`~topo_nao.observer.RunObserver` owns them. The :class:`RunMetrics` accumulator
keeps the per-frame observations and summarises them (the observer's ``RunSummary``,
``metrics.json``'s keys in DESIGN.md); :func:`evaluate_criteria` judges the scenario's
success criteria.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
from numba import njit

from topo_nao import criteria
from topo_nao.robots import robot_geoms
from topo_nao.tasks import point_polygon_margin
from topo_nao.topology import TopologyCoordinates

FALL_HEIGHT_FRACTION = 0.75
"""A robot has fallen when its torso is below this fraction of its initial height (25 %
below its start)..."""

FALL_TILT_RAD = 0.35
"""...or its torso's z axis is tilted more than this from the vertical [rad] (20°)."""

NECK_RADIUS_M = 0.12
"""A forearm is around a Nao's neck when its midpoint is within this horizontal distance
[m] of the neck axis. The neck itself is hidden between the chest box (half-width 0.065,
corners 0.083 from the axis), the shoulder spheres (centres 0.098 out, radius 0.03) and
the head sphere (radius 0.058): a forearm (radius 0.025) against the neck lies 0.08–0.11
out; one resting on the outer half of a shoulder lies beyond 0.12, one around the chest
beyond 0.15."""

WRITHE_JUMP = 0.5
"""A per-frame |Δw| above this is the signature of a limb passing through another."""


class PenetrationMeter:
    """Deepest penetration [m] (≥ 0) over geom pairs: all pairs of two robots, or given pairs
    (one robot's :func:`~topo_nao.tasks.self_collision_pairs`).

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
        self._candidates = np.zeros(len(self.pairs), dtype=np.int64)
        self._pair_tuples = [(int(a), int(b)) for a, b in self.pairs]

    def measure(self, data: mujoco.MjData) -> tuple[float, float]:
        """(penetration depth [m] ≥ 0, minimum signed distance [m] capped at 0.05)."""
        closest, _ = self.closest_pair(data)
        return max(0.0, -closest), closest

    def depth(self, data: mujoco.MjData) -> float:
        """Penetration depth [m] ≥ 0: the same number as ``measure(data)[0]``, cheaper.

        A geom lies inside its bounding sphere (``geom_rbound``), so only pairs whose
        spheres overlap (gap < 0) can intersect; ``mj_geomDistance`` is called on those
        alone (``measure`` also scans pairs up to 5 cm apart, for the capped distance).
        """
        if len(self.pairs) == 0:
            return 0.0
        n = _overlapping_spheres(data.geom_xpos, self.pairs, self._rsum, self._candidates)
        closest = 0.05
        for g1, g2 in self._pairs_list(n):
            dist = mujoco.mj_geomDistance(self.model, data, g1, g2, 0.05, self._fromto)
            if dist < closest:
                closest = dist
        return max(0.0, -closest)

    def _pairs_list(self, n: int) -> list[tuple[int, int]]:
        return [self._pair_tuples[k] for k in self._candidates[:n].tolist()]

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


BALANCE_SERIES_KEYS = ("torso_height_m", "tilt_rad", "foot_slip_m", "com_margin_m", "zmp_margin_m", "fell",
                       "self_penetration_m")
"""Per-Nao columns of timeseries.csv (``<robot>/<key>``): :meth:`NaoBalanceMeter.measure`'s
keys, then the robot's self-penetration depth [m]."""


class NaoBalanceMeter:
    """Torso height and tilt, foot slip, CoM and ZMP margins of one Nao.

    Args:
        model: scene model. robot: robot name. data: MjData at the initial state.
    """

    def __init__(self, model: mujoco.MjModel, robot: str, data: mujoco.MjData):
        self.model = model
        self.robot = robot
        self.torso = model.body(f"{robot}/torso").id
        self.feet = [model.site(f"{robot}/{s}").id for s in ("l_sole", "r_sole")]
        self.soles = [model.geom(f"{robot}/{g}").id for g in ("l_sole", "r_sole")]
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
        self._points = np.zeros((2, 2))

    def measure(self, data: mujoco.MjData, dynamic: bool) -> dict[str, float]:
        """Observe one frame; returns the frame's torso height, tilt, CoM and ZMP margins.

        The support polygon and both margins come from one compiled kernel
        (:func:`_support_margins`, the same hull and half-planes as
        :func:`~topo_nao.tasks.support_polygon` and :func:`~topo_nao.tasks.point_polygon_margin`)."""
        height = float(data.xpos[self.torso, 2])
        tilt = float(math.acos(max(-1.0, min(1.0, data.xmat[self.torso, 8]))))
        feet = data.site_xpos[self.feet, :2] - self.initial_feet
        slip = max(math.sqrt(feet[0, 0] * feet[0, 0] + feet[0, 1] * feet[0, 1]),
                   math.sqrt(feet[1, 0] * feet[1, 0] + feet[1, 1] * feet[1, 1]))
        self.min_height = min(self.min_height, height)
        self.max_tilt = max(self.max_tilt, tilt)
        self.max_slip = max(self.max_slip, slip)
        fell = height < FALL_HEIGHT_FRACTION * self.initial_height or tilt > FALL_TILT_RAD
        self.fell |= fell
        zmp = self.zmp_point(data) if dynamic else None
        self._points[0] = data.subtree_com[self.torso, :2]
        if zmp is not None:
            self._points[1] = zmp
        margins = _support_margins(data.geom_xpos[self.soles], data.geom_xmat[self.soles], self._half,
                                   self._points[: 1 if zmp is None else 2])
        com_margin = float(margins[0])
        zmp_margin = float(margins[1]) if zmp is not None else math.nan
        return {"torso_height_m": height, "tilt_rad": tilt, "foot_slip_m": slip,
                "com_margin_m": com_margin, "zmp_margin_m": zmp_margin, "fell": float(fell)}

    def zmp_point(self, data: mujoco.MjData) -> np.ndarray | None:
        """The ZMP [m] (2,): centre of pressure of the robot's floor contact forces (from
        mj_contactForce, the contacts of the robot's geoms with world-body geoms); None
        without floor contact."""
        n = data.ncon
        if n == 0:
            return None
        # one geom the robot's, the other the world body's: kinds 1 · 2 (2 · 2: world-world, 1 · 1: self)
        floor = np.flatnonzero(self._kind[data.contact.geom1[:n]] * self._kind[data.contact.geom2[:n]] == 2)
        if not len(floor):
            return None
        frame_z = data.contact.frame[floor, 2].tolist()
        pos = data.contact.pos[floor, :2].tolist()
        total, mx, my = 0.0, 0.0, 0.0
        force = self._force
        for i, nz, (px, py) in zip(floor.tolist(), frame_z, pos):
            mujoco.mj_contactForce(self.model, data, i, force)
            fz = abs(nz * float(force[0]))
            total += fz
            mx += fz * px
            my += fz * py
        if total < 1e-6:
            return None
        return np.array([mx / total, my / total])

    def zmp_margin(self, data: mujoco.MjData, hull: np.ndarray) -> float:
        """Signed distance [m] of the ZMP (centre of pressure of the robot's floor contact
        forces, from mj_contactForce) to the support polygon edge; NaN without floor contact."""
        zmp = self.zmp_point(data)
        return math.nan if zmp is None else point_polygon_margin(zmp, hull)


@njit(cache=True)
def _overlapping_spheres(xpos, pairs, rsum, out):  # pragma: no cover - compiled
    """Write into ``out`` the indices k of the geom pairs (K, 2) whose bounding spheres
    overlap (|x_a − x_b| − (r_a + r_b) < 0; xpos (ngeom, 3) [m], rsum (K,) [m]); returns
    how many."""
    n = 0
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = xpos[a, 0] - xpos[b, 0], xpos[a, 1] - xpos[b, 1], xpos[a, 2] - xpos[b, 2]
        if np.sqrt(dx * dx + dy * dy + dz * dz) - rsum[k] < 0.0:
            out[n] = k
            n += 1
    return n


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
            pts[j + 1] = pts[j]
            j -= 1
        pts[j + 1, 0], pts[j + 1, 1] = x, y
    hull = np.empty((17, 2))
    h = 0
    for i in range(8):  # lower chain
        while h >= 2 and ((hull[h - 1, 0] - hull[h - 2, 0]) * (pts[i, 1] - hull[h - 2, 1])
                          - (hull[h - 1, 1] - hull[h - 2, 1]) * (pts[i, 0] - hull[h - 2, 0])) <= 0:
            h -= 1
        hull[h] = pts[i]
        h += 1
    lower = h - 1
    h2 = 0
    up = np.empty((8, 2))
    for i in range(7, -1, -1):
        while h2 >= 2 and ((up[h2 - 1, 0] - up[h2 - 2, 0]) * (pts[i, 1] - up[h2 - 2, 1])
                           - (up[h2 - 1, 1] - up[h2 - 2, 1]) * (pts[i, 0] - up[h2 - 2, 0])) <= 0:
            h2 -= 1
        up[h2] = pts[i]
        h2 += 1
    m = lower + h2 - 1
    poly = np.empty((m, 2))
    poly[:lower] = hull[:lower]
    poly[lower:] = up[: h2 - 1]
    out = np.full(points.shape[0], np.inf)
    for k in range(m):
        k1 = (k + 1) % m
        ex, ey = poly[k1, 0] - poly[k, 0], poly[k1, 1] - poly[k, 1]
        norm = np.sqrt(ey * ey + ex * ex)
        nx, ny = ey / norm, -ex / norm
        offset = nx * poly[k, 0] + ny * poly[k, 1]
        for p in range(points.shape[0]):
            out[p] = min(out[p], offset - (nx * points[p, 0] + ny * points[p, 1]))
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) this module's kernel before anything is timed."""
    _overlapping_spheres(np.zeros((2, 3)), np.array([[0, 1]], dtype=np.int64), np.ones(1), np.zeros(1, dtype=np.int64))
    _neck_kernel(np.zeros((8, 3)), np.tile(np.eye(3).ravel(), (2, 1)), np.zeros((2, 3)), 0, 0,
                 np.arange(1, 7, dtype=np.int64), 1, np.zeros(3), np.zeros(7))
    eye = np.tile(np.eye(3).ravel(), (2, 1))
    _support_margins(np.array([[0.0, 0.05, 0.0], [0.0, -0.05, 0.0]]), eye, np.full((2, 3), 0.02), np.zeros((2, 2)))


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
    within :data:`NECK_RADIUS_M` of the neck axis and no higher than the head's centre
    (``head_height_m`` above the shoulder line): around the neck, not over the head.
    """

    def __init__(self, model: mujoco.MjModel, holder: str, partner: str):
        site = lambda r, n: model.site(f"{r}/{n}").id  # noqa: E731
        self.torso = model.body(f"{partner}/torso").id
        self.neck = site(partner, "neck")
        self.shoulders = [site(partner, "l_shoulder"), site(partner, "r_shoulder")]
        self.head = model.body(f"{partner}/Head").id
        self.elbows = [site(holder, "l_elbow"), site(holder, "r_elbow")]
        self.wrists = [site(holder, "l_wrist"), site(holder, "r_wrist")]
        head_geom = model.geom(f"{partner}/head").id
        self._head_offset = model.geom_pos[head_geom].copy()
        self._site_index = np.array(self.shoulders + self.elbows + self.wrists, dtype=np.int64)

    def measure(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Per arm (left, right) of the holder: wrist_height_m, forearm_radius_m,
        forearm_height_m, each shape (2,) [m]; and head_height_m (scalar) [m].

        One compiled kernel (:func:`_neck_kernel`), the computation of :meth:`measure_numpy`."""
        out = np.empty(7)
        _neck_kernel(data.site_xpos, data.xmat, data.xpos, self.torso, self.neck, self._site_index,
                     self.head, self._head_offset, out)
        return {"wrist_height_m": out[0:2], "forearm_radius_m": out[2:4], "forearm_height_m": out[4:6],
                "head_height_m": float(out[6])}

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
                "head_height_m": float(z @ head) - level}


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
        out[2 + arm] = np.sqrt(qx * qx + qy * qy + qz * qz)
        out[4 + arm] = mx * zx + my * zy + mz * zz - level
    hz = 0.0
    for r in range(3):
        c = xpos[head, r] + (xmat[head, 3 * r] * head_offset[0] + xmat[head, 3 * r + 1] * head_offset[1]
                             + xmat[head, 3 * r + 2] * head_offset[2])
        hz += (zx, zy, zz)[r] * c
    out[6] = hz - level


def _stats(values: Sequence[float]) -> dict[str, float]:
    if not len(values):
        return {"median": math.nan, "p95": math.nan, "max": math.nan}
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(np.max(a))}


def coordinates_dict(c: TopologyCoordinates) -> dict[str, float | list[float]]:
    return {"writhe": float(c.writhe), "center": [float(c.center[0]), float(c.center[1])],
            "density": float(c.density)}


class RunMetrics:
    """Accumulates per-frame observations and summarises a run.

    Args:
        pair_names: controlled pairs. robots: robot names. timing keys are free-form.
    """

    def __init__(self, pair_names: Sequence[str], robots: Sequence[str]):
        self.pair_names = list(pair_names)
        self.robots = list(robots)
        self.frames = 0
        self.times: list[float] = []
        self.actual: dict[str, list[TopologyCoordinates]] = {p: [] for p in pair_names}
        self.target: dict[str, list[TopologyCoordinates]] = {p: [] for p in pair_names}
        self.penetration: list[float] = []
        self.timings: dict[str, list[float]] = {}
        self.fallback_times: list[float] = []
        self.solved = 0
        self.fallback = 0
        self.zmp_margins: dict[str, list[float]] = {r: [] for r in robots}
        self.com_margins: dict[str, list[float]] = {r: [] for r in robots}
        self._last_tangles: dict[str, np.ndarray] = {}
        self.max_tangle_jump = 0.0
        self.pass_through_frames = 0
        self.contacts: dict[str, list[tuple[int, float]]] = {}
        self.necks: dict[str, list[dict[str, np.ndarray]]] = {}
        self.fell_at: dict[str, float] = {}

    def observe(self, time: float, actual: Mapping[str, TopologyCoordinates],
                target: Mapping[str, TopologyCoordinates], penetration: float,
                timings_ms: Mapping[str, float], solved: bool,
                balance: Mapping[str, Mapping[str, float]] | None = None,
                contacts: Mapping[str, tuple[int, float]] | None = None,
                necks: Mapping[str, Mapping[str, np.ndarray]] | None = None) -> None:
        """Record one control frame. contacts: robot pair ``"a-b"`` → (contact count, total
        normal force [N]); necks: pair name → :meth:`NeckHoldMeter.measure`."""
        for key, value in (contacts or {}).items():
            self.contacts.setdefault(key, []).append(value)
        for key, value in (necks or {}).items():
            self.necks.setdefault(key, []).append(value)
        for r, b in (balance or {}).items():
            if r not in self.fell_at and b.get("fell"):
                self.fell_at[r] = time
        self.frames += 1
        self.times.append(time)
        for p in self.pair_names:
            self.actual[p].append(actual[p])
            self.target[p].append(target[p])
        self.penetration.append(penetration)
        for k, v in timings_ms.items():
            self.timings.setdefault(k, []).append(v)
        if solved:
            self.solved += 1
        else:
            self.fallback += 1
            self.fallback_times.append(time)
        for r, b in (balance or {}).items():
            self.zmp_margins[r].append(b["zmp_margin_m"])
            self.com_margins[r].append(b["com_margin_m"])

    def observe_tangles(self, tangles: Mapping[str, np.ndarray]) -> None:
        """Record one frame's writhe of every path pair of every robot pair (P1, P2) and
        track the largest per-frame jump (a pass-through jumps by ≈ 1)."""
        jump = 0.0
        for key, w in tangles.items():
            last = self._last_tangles.get(key)
            if last is not None:
                jump = max(jump, float(np.max(np.abs(w - last))))
            self._last_tangles[key] = w.copy()
        self.max_tangle_jump = max(self.max_tangle_jump, jump)
        self.pass_through_frames += int(jump > WRITHE_JUMP)

    def writhe_series(self, pair: str) -> np.ndarray:
        return np.array([c.writhe for c in self.actual[pair]])

    def pair_summary(self, pair: str) -> dict:
        """Final and target coordinates, errors and the largest per-frame writhe jump."""
        if not self.actual[pair]:
            return {"name": pair}
        final, target = self.actual[pair][-1], self.target[pair][-1]
        w = self.writhe_series(pair)
        tw = np.array([c.writhe for c in self.target[pair]])
        return {
            "name": pair,
            "target": coordinates_dict(target),
            "final": coordinates_dict(final),
            "writhe_error": float(abs(final.writhe - target.writhe)),
            "center_error": float(max(abs(final.center[0] - target.center[0]),
                                      abs(final.center[1] - target.center[1]))),
            "density_error": float(abs(final.density - target.density)),
            "max_writhe_jump": float(np.max(np.abs(np.diff(w)))) if len(w) > 1 else 0.0,
            "max_abs_writhe": float(np.max(np.abs(w))),
            "writhe_error_series_max": float(np.max(np.abs(w - tw))),
        }

    def window(self, t0: float, t1: float = math.inf) -> np.ndarray:
        """Frame indices with t0 ≤ time ≤ t1 [s]; the last frame if none is."""
        t = np.array(self.times)
        sel = np.flatnonzero((t >= t0 - 1e-9) & (t <= t1 + 1e-9))
        return sel if len(sel) or not len(t) else np.array([len(t) - 1])

    def window_errors(self, pair: str, t0: float, t1: float = math.inf) -> dict[str, float]:
        """Largest coordinate errors of a pair over the frames of [t0, t1] [s], and the
        smallest |w| there: writhe_error_max, center_error_max (max of both components),
        density_error_max [rad], min_abs_writhe, and the window [t0, t1]."""
        sel = self.window(t0, t1)
        if not len(sel):
            return {}
        act = [self.actual[pair][i] for i in sel]
        tgt = [self.target[pair][i] for i in sel]
        w = np.array([c.writhe for c in act])
        center = np.array([c.center for c in act])
        density = np.array([c.density for c in act])
        tw = np.array([c.writhe for c in tgt])
        tc = np.array([c.center for c in tgt])
        td = np.array([c.density for c in tgt])
        return {"window_s": [float(self.times[sel[0]]), float(self.times[sel[-1]])],
                "writhe_error_max": float(np.max(np.abs(w - tw))),
                "center_error_max": float(np.max(np.abs(center - tc))),
                "density_error_max": float(np.max(np.abs(density - td))),
                "min_abs_writhe": float(np.min(np.abs(w)))}

    def contact_summary(self, key: str, t0: float, t1: float = math.inf) -> dict[str, float]:
        """Contact between a robot pair ``"a-b"`` over [t0, t1] [s]: ``fraction`` of frames
        with at least one contact, ``mean_force_n``, ``p95_force_n`` and ``max_force_n`` of
        the total normal force [N] (frames without contact count as 0 N; the force is
        sampled once per control frame, so a new contact's one-step impulse can show in the
        maximum)."""
        series = self.contacts.get(key)
        if not series:
            return {"fraction": 0.0, "mean_force_n": 0.0, "p95_force_n": 0.0, "max_force_n": 0.0}
        sel = self.window(t0, t1)
        count = np.array([series[i][0] for i in sel])
        force = np.array([series[i][1] for i in sel])
        return {"fraction": float(np.mean(count > 0)), "mean_force_n": float(np.mean(force)),
                "p95_force_n": float(np.percentile(force, 95)), "max_force_n": float(np.max(force))}

    def neck_summary(self, pair: str, t0: float, t1: float = math.inf) -> dict[str, float] | None:
        """The worst frame of [t0, t1] for a neck hold (see NeckHoldMeter): the lowest wrist
        above the partner's shoulder line [m], the farthest forearm midpoint from its neck
        axis [m], the highest forearm midpoint and the head centre's height [m]; ``held``:
        every frame of the window is a neck hold."""
        series = self.necks.get(pair)
        if not series:
            return None
        sel = self.window(t0, t1)
        wrist = np.array([series[i]["wrist_height_m"] for i in sel])
        radius = np.array([series[i]["forearm_radius_m"] for i in sel])
        height = np.array([series[i]["forearm_height_m"] for i in sel])
        head = np.array([series[i]["head_height_m"] for i in sel])
        held = (wrist.min(axis=1) >= 0.0) & (radius.max(axis=1) <= NECK_RADIUS_M) & (height.max(axis=1) <= head)
        return {"min_wrist_height_m": float(wrist.min()), "max_forearm_radius_m": float(radius.max()),
                "max_forearm_height_m": float(height.max()), "head_height_m": float(head.min()),
                "neck_radius_m": NECK_RADIUS_M, "held_fraction": float(np.mean(held)), "held": bool(held.all())}

    def tracking_error_max(self, pair: str, start: float) -> float:
        """Largest |w − w_target| [crossings] at frames with time ≥ start."""
        t = np.array(self.times)
        w = self.writhe_series(pair)
        tw = np.array([c.writhe for c in self.target[pair]])
        sel = t >= start - 1e-9
        return float(np.max(np.abs(w[sel] - tw[sel]))) if np.any(sel) else math.nan

    def summary(self) -> dict:
        """The metrics that do not depend on the robots' meters (merged by the caller)."""
        pen = np.asarray(self.penetration) if self.penetration else np.zeros(1)
        return {
            "frames": self.frames,
            "pairs": [self.pair_summary(p) for p in self.pair_names],
            "max_penetration_m": float(np.max(pen)),
            "penetration_frames": int(np.sum(pen > 1e-3)),
            "max_tangle_jump": self.max_tangle_jump,
            "pass_through_frames": self.pass_through_frames,
            "timing_ms": {k: _stats(v) for k, v in self.timings.items()},
            "qp": {"solved": self.solved, "fallback": self.fallback,
                   "last_fallback_time_s": self.fallback_times[-1] if self.fallback_times else None},
        }


def evaluate_criteria(success: Mapping[str, float | bool], metrics: Mapping, run,
                      contact_keys: Sequence[str] = ()) -> dict[str, dict]:
    """Evaluate a scenario's success criteria on a run's metrics (the registry of
    :mod:`topo_nao.criteria`). ``run``: what the per-frame criteria read besides the
    metrics, ``pair_names`` and ``tracking_error_max(pair, start)`` (a
    :class:`~topo_nao.observer.RunSummary`, or the :class:`RunMetrics` record itself).

    The coordinate criteria judge the hold window (``metrics["pairs"][k]["window"]``), the
    contact criteria ``metrics["contact"]`` of the robot pairs in ``contact_keys`` (those of
    the pairs with a contact block; every robot pair if none has one).

    Returns:
        name → {"value", "threshold", "passed"} for every criterion the scenario sets.
    """
    return criteria.evaluate(success, criteria.Judged(metrics, success, run, tuple(contact_keys)))
