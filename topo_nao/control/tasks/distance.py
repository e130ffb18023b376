"""Distance rows: robot–robot and self clearances (mj_geomDistance), and contact holds
closing onto the partner.

A :class:`RobotDistanceLimit` writes its hard rows into the frame's problem and returns,
as :class:`ClearanceRows`, the soft rows that come from the same distances: the push-apart
of pairs already too close, and (with a
:class:`~topo_nao.control.tasks.contact_approach.ContactApproach`) the approach rows of a
hold. The controller weighs those into its objective; nothing is left on the objects.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mink
import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots.native import data_pointer, geom_distance, jac_body, model_pointer
from topo_nao.control.tasks.rows import DoubleSidedLimit, RowSlots, assign_slots, clear_rows


class SoftRows(NamedTuple):
    """Soft rows ``weight² ‖C Δq − wanted‖²`` of the objective (the weight is the caller's).

    Attributes:
        C: shape (k, nv). wanted: the displacement each row asks for [m], shape (k,).
    """

    C: np.ndarray
    wanted: np.ndarray


def no_soft_rows(nv: int) -> SoftRows:
    """Zero soft rows over nv dofs: the same read-only empty arrays for every call with nv
    (they hold nothing to change; built once instead of twice a limit a frame)."""
    rows = _NO_SOFT_ROWS.get(nv)
    if rows is None:
        C, wanted = np.zeros((0, nv)), np.zeros(0)
        C.flags.writeable = wanted.flags.writeable = False
        rows = _NO_SOFT_ROWS[nv] = SoftRows(C, wanted)
    return rows


_NO_SOFT_ROWS: dict[int, SoftRows] = {}
""":func:`no_soft_rows` by nv."""


class HoldDepth(NamedTuple):
    """How deep a contact hold plans its holding geoms into the partner this frame.

    Attributes:
        depth: δ [m], from the squeeze regulator (:mod:`topo_nao.control.squeeze`); below
            zero the holding geoms are planned that far off the partner's surface.
        slack: how much deeper than δ a holding geom may be planned [m] (0: touch only).
        yielding: the hold yields to a robot's balance this frame
            (:mod:`topo_nao.control.hold_yield`): a holding geom inside a clear body's
            clearance then moves out by one approach step a frame, not the whole gap.
    """

    depth: float
    slack: float
    yielding: bool = False


class ClearanceRows(NamedTuple):
    """What one frame of a :class:`RobotDistanceLimit` gives besides its hard rows.

    Attributes:
        separation: push-apart rows of the selected pairs closer than ``min_distance``.
        approach: a contact hold's approach rows (none without a hold, or before it closes).
        active: how many geom pairs got a row this frame.
    """

    separation: SoftRows
    approach: SoftRows
    active: int


def self_collision_pairs(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int],
                         clearance: float = 0.005, movers: set[int] | None = None) -> np.ndarray:
    """Geom pairs (k, 2) of one robot that may collide: on neither the same nor adjacent
    bodies, and at least ``clearance`` [m] apart in ``data`` (pairs that overlap at rest,
    around a joint, are left out). With ``movers`` (body ids), only pairs with at least one
    geom on those bodies (e.g. the arms and head: the limbs free to swing into the body)."""
    fromto = np.zeros(6)
    pairs = []
    for i, g1 in enumerate(geoms):
        for g2 in geoms[i + 1:]:
            b1, b2 = model.geom_bodyid[g1], model.geom_bodyid[g2]
            if b1 == b2 or model.body_parentid[b1] == b2 or model.body_parentid[b2] == b1:
                continue
            if movers is not None and b1 not in movers and b2 not in movers:
                continue
            if mujoco.mj_geomDistance(model, data, int(g1), int(g2), clearance, fromto) >= clearance:
                pairs.append((g1, g2))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


class RobotDistanceLimit(DoubleSidedLimit):
    """Distances between the geoms of two robots stay ≥ ``min_distance`` (linearised).

    For each of the ``num_rows`` closest geom pairs within ``detection_distance``
    (mj_geomDistance), with n the unit normal from geom 1 to geom 2 and p1, p2 the
    nearest points: n·(J_p2 − J_p1) Δq ≥ min(min_distance − d, 0). A pair already closer
    than ``min_distance`` may not get any closer; it is pushed apart by the soft rows that
    :meth:`fill_clearance_rows` returns (``separation``), so that Δq = 0 always satisfies
    the limit and the QP stays feasible even when a limb is pinched between two others.
    (mink's CollisionAvoidanceLimit divides its bound by dt, a velocity form; here Δq is
    a displacement, so the bound is a distance.)

    Args:
        geoms1, geoms2: every geom of the first set is paired with every geom of the second
            (two robots); ``pairs`` (k, 2) gives the pairs explicitly instead (see
            :meth:`within_robot`).
        moving: whether each side can move (a side with Δq = 0 needs no Jacobians).
        hold: the contact hold between the two robots (a
            :class:`~topo_nao.control.tasks.contact_approach.ContactApproach`), if they hold
            each other with contact.
    """

    def __init__(self, model: mujoco.MjModel, geoms1: list[int] = (), geoms2: list[int] = (),
                 min_distance: float = 0.005, detection_distance: float = 0.04,
                 num_rows: int = 24, recovery: float = 0.005, moving: tuple[bool, bool] = (True, True),
                 pairs: np.ndarray | None = None, hold=None):
        self.model = model
        self.moving = moving
        if pairs is None:
            pairs = [(g1, g2) for g1 in geoms1 for g2 in geoms2]
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.min_distance = float(min_distance)
        self.detection_distance = float(detection_distance)
        self.num_rows = num_rows
        self.recovery = float(recovery)
        rb = model.geom_rbound
        self._rsum = rb[self.pairs[:, 0]] + rb[self.pairs[:, 1]]
        self._rsum_built = self._rsum.copy()  # the radii sums as built (leave_out restores them)
        self._left_out = False
        self._near = np.zeros(len(self.pairs), dtype=np.int64)
        self._dist = np.zeros(len(self.pairs))  # work buffers of _distance_frame
        self._fromto = np.zeros((len(self.pairs), 6))
        self._selected = np.zeros(num_rows, dtype=np.int64)
        self._rows = np.zeros(num_rows, dtype=np.int64)
        self._jac = np.zeros((max(2 * num_rows, 1), 6, model.nv))
        self.slots = RowSlots(num_rows)
        self.hold = hold
        self._rank_offset = np.zeros(len(self.pairs))
        if hold is not None and hold.clearance > self.min_distance:
            # the pairs are ranked by their distance to their own bound: a pair kept clear, to the clearance
            clear = hold.clear[self.pairs[:, 0]] | hold.clear[self.pairs[:, 1]]
            self._rank_offset[clear] = hold.clearance - self.min_distance

    def leave_out(self, pairs: np.ndarray | None) -> None:
        """From this frame on, the pairs marked in ``pairs`` (bool (K,)) get no row — their
        bounding spheres never pass the pre-filter — until called again; None: every pair
        gets its row again. (A stepping Nao's held soles: :mod:`topo_nao.sim.footsteps`.)"""
        if pairs is None or not pairs.any():
            if self._left_out:
                self._rsum[:] = self._rsum_built
                self._left_out = False
            return
        self._rsum[:] = self._rsum_built
        self._rsum[pairs] = -np.inf
        self._left_out = True

    @classmethod
    def within_robot(cls, model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int],
                     clearance: float = 0.001, movers: set[int] | None = None, **kwargs) -> "RobotDistanceLimit":
        """Self-collision avoidance of one robot over :func:`self_collision_pairs` (``data``:
        the initial posture; pairs closer than ``clearance`` [m] there are left out, pairs
        closer than min_distance may not get closer)."""
        return cls(model, pairs=self_collision_pairs(model, data, geoms, clearance, movers), **kwargs)

    def nearby_pairs(self, data: mujoco.MjData) -> np.ndarray:
        """Indices (ascending) of geom pairs whose bounding spheres are within the detection
        distance (a compiled scan, :func:`_spheres_within`). A pre-filter only: the rows
        come from the exact ``mj_geomDistance`` of these pairs, which is never below the
        spheres' gap, so a pair at the threshold's last bit cannot change them."""
        n = _spheres_within(data.geom_xpos, self.pairs, self._rsum, self.detection_distance, self._near)
        return self._near[:n].copy()

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
        """The clearance rows of this frame, no hold closing (:meth:`fill_clearance_rows`);
        returns how many pairs got a row."""
        return self.fill_clearance_rows(configuration, dt, C, lower, upper).active

    def fill_clearance_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                            lower: np.ndarray, upper: np.ndarray, hold: HoldDepth | None = None) -> ClearanceRows:
        """The rows of this frame, in one compiled pass (:func:`_distance_frame`): the
        sphere pre-filter, ``mj_geomDistance`` of the nearby pairs, the ``num_rows`` closest
        (a stable sort), their rows (:class:`RowSlots`), one ``mj_jacBody`` per moving body
        and the rows themselves; then, with a contact hold closing to ``hold``'s depth, its
        relaxed rows. Returns the soft rows of the same distances (:class:`ClearanceRows`)."""
        model, data = self.model, configuration.data
        k = _distance_frame(model_pointer(model), data_pointer(data), self.pairs, self._rsum, self.detection_distance,
                            self.slots.slot_keys, data.geom_xpos, model.geom_bodyid, data.xpos,
                            self.moving[0], self.moving[1], self.min_distance, self._rank_offset, self._near, self._dist,
                            self._fromto,
                            self._selected, self._rows, self._jac, self.column_range(model.nv)[0], C, lower, upper)
        selected, rows = self._selected[:k], self._rows[:k].copy()
        distances = self._dist[:k].copy()
        keep, approach = _ALL_KEPT, no_soft_rows(C.shape[1])
        if self.hold is not None:
            keep, approach = self.hold.adjust(self.pairs[selected], distances, rows, C, lower, hold)
            onto = self.hold.approach_onto(data, self.moving, hold, self.column_range(model.nv))
            approach = onto if onto is not None else approach
        # the pairs a hold keeps clear of (a partner's head) push apart CLEAR_WEIGHT times harder
        clear = self.hold.clear if self.hold is not None and self.hold.clear_any else _NONE_CLEAR
        separation = SoftRows(*_separation_rows(distances, rows, keep, self.min_distance, self.recovery, C,
                                                self.pairs, selected, clear, CLEAR_WEIGHT))
        return ClearanceRows(separation, approach, min(k, self.num_rows))


def fill_distance_rows(model: mujoco.MjModel, data: mujoco.MjData, pairs: np.ndarray, fromto: np.ndarray,
                       distances: np.ndarray, moving: tuple[bool, bool], rows: np.ndarray, min_distance: float,
                       C: np.ndarray, lower: np.ndarray, first_column: int = 0) -> None:
    """Fill C[rows[i]] = n·(J_p2 − J_p1) (the distance's derivative) and lower[rows[i]] =
    min(min_distance − d_i, 0) for geom pairs (k, 2) with their mj_geomDistance results
    (fromto (k, 6), distances (k,) [m]); ``moving``: whether each side's Δq can be non-zero;
    C's columns are the dofs from ``first_column`` on (C (·, nv) from 0: every dof)."""
    pairs = np.ascontiguousarray(pairs, dtype=np.int64)
    jac = np.empty((max(2 * len(pairs), 1), 6, model.nv))
    _fill_rows_kernel(model_pointer(model), data_pointer(data), pairs, np.ascontiguousarray(fromto, dtype=float),  # noqa: SLF001
                      np.ascontiguousarray(distances, dtype=float), data.geom_xpos, model.geom_bodyid, data.xpos,
                      moving[0], moving[1], np.asarray(rows, dtype=np.int64), float(min_distance), int(first_column), jac,
                      C, lower)


CLEAR_WEIGHT = 10.0
"""How much harder the push-apart rows of the pairs a contact hold keeps clear of
(:attr:`~topo_nao.control.tasks.contact_approach.ContactApproach.clear`) pull than the other push-apart rows."""


_ALL_KEPT = np.zeros(0, dtype=np.bool_)
"""``keep`` of :func:`_separation_rows` when no contact hold relaxes any pair."""

_NONE_CLEAR = np.zeros(0, dtype=np.bool_)
"""``clear`` of :func:`_separation_rows` when no pair is pushed apart harder."""


@njit(cache=True)
def _separation_rows(distances, rows, keep, min_distance, recovery, C, pairs, selected, clear,
                     clear_weight):  # pragma: no cover - compiled
    """The push-apart rows of :meth:`RobotDistanceLimit.fill_clearance_rows`: for each selected pair
    i (ascending) closer than ``min_distance`` (and ``keep[i]``, unless ``keep`` is empty),
    C[rows[i]] and min(min_distance − d_i, recovery) [m], in new arrays (n, nv), (n,); both
    times ``clear_weight`` for a pair (geoms ``pairs[selected[i]]``, pairs (K, 2)) with a
    geom marked in ``clear`` (bool (ngeom,); empty: none). (The NumPy form multiplied
    every row by 1.0 or the weight: the same bits.)"""
    n = 0
    for i in range(distances.shape[0]):
        if distances[i] < min_distance and (keep.shape[0] == 0 or keep[i]):
            n += 1
    out, wanted = np.empty((n, C.shape[1])), np.empty(n)
    j = 0
    for i in range(distances.shape[0]):
        if distances[i] < min_distance and (keep.shape[0] == 0 or keep[i]):
            heavier = clear.shape[0] > 0 and (clear[pairs[selected[i], 0]] or clear[pairs[selected[i], 1]])
            for v in range(C.shape[1]):  # element by element: no array assignment (cold-start compile)
                out[j, v] = C[rows[i], v] * clear_weight if heavier else C[rows[i], v]
            w = min_distance - distances[i]
            w = recovery if w > recovery else w  # np.minimum(w, recovery), NaN kept
            wanted[j] = w * clear_weight if heavier else w
            j += 1
    return out, wanted


@njit(cache=True)
def _spheres_within(xpos, pairs, rsum, threshold, out):  # pragma: no cover - compiled
    """Write into ``out`` the indices k (ascending) of the geom pairs (K, 2) whose bounding
    spheres are closer than ``threshold`` [m]: |x_a − x_b| − (r_a + r_b) < threshold
    (xpos (ngeom, 3) [m], rsum (K,) [m]); returns how many."""
    n = 0
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = xpos[a, 0] - xpos[b, 0], xpos[a, 1] - xpos[b, 1], xpos[a, 2] - xpos[b, 2]
        if math.sqrt(dx * dx + dy * dy + dz * dz) - rsum[k] < threshold:
            out[n] = k
            n += 1
    return n


@njit(cache=True, inline="always")  # one caller (_fill_rows_kernel): its copy only, no library of its own
def _distance_rows(fromto, dist, geom1_pos, geom2_pos, body1_pos, body2_pos, jac, jac1, jac2,
                   move1, move2, rows, min_distance, base, C, lower):  # pragma: no cover - compiled
    """Fill C[rows[i]] = n·(J_p2 − J_p1) and lower[rows[i]] = min(d_min − d, 0) for the k
    selected pairs. n: unit normal from nearest point p1 to p2 (geom centres when they
    touch; flipped when penetrating). With body Jacobians (J_v, J_ω) at the body origin x,
    n·J_p = n·J_v + ((p − x) × n)·J_ω. jac (m, 6, nv), jac1/jac2 (k,): body rows of jac;
    C's columns are the dofs base, base + 1, … (C (num_rows, w): the moving dofs alone)."""
    nv = C.shape[1]
    row, c = np.empty(nv), np.empty(6)
    for i in range(fromto.shape[0]):  # scalar by scalar: no array expressions (cold-start compile)
        n0, n1, n2 = fromto[i, 3] - fromto[i, 0], fromto[i, 4] - fromto[i, 1], fromto[i, 5] - fromto[i, 2]
        norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if norm < 1e-9:
            n0, n1, n2 = geom2_pos[i, 0] - geom1_pos[i, 0], geom2_pos[i, 1] - geom1_pos[i, 1], geom2_pos[i, 2] - geom1_pos[i, 2]
            norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        scale = 1e-12 if 1e-12 > norm else norm  # max(norm, 1e-12)
        n0, n1, n2 = n0 / scale, n1 / scale, n2 / scale
        if dist[i] < 0:
            n0, n1, n2 = -n0, -n1, -n2
        for v in range(nv):
            row[v] = 0.0
        for side in range(2):
            if side == 0 and not move2 or side == 1 and not move1:
                continue
            sign = 1.0 if side == 0 else -1.0
            if side == 0:
                r0, r1, r2 = fromto[i, 3] - body2_pos[i, 0], fromto[i, 4] - body2_pos[i, 1], fromto[i, 5] - body2_pos[i, 2]
            else:
                r0, r1, r2 = fromto[i, 0] - body1_pos[i, 0], fromto[i, 1] - body1_pos[i, 1], fromto[i, 2] - body1_pos[i, 2]
            b = jac2[i] if side == 0 else jac1[i]
            c[0], c[1], c[2] = n0, n1, n2
            c[3] = r1 * n2 - r2 * n1
            c[4] = r2 * n0 - r0 * n2
            c[5] = r0 * n1 - r1 * n0
            for a in range(6):
                coefficient = sign * c[a]
                for v in range(nv):
                    row[v] += coefficient * jac[b, a, base + v]
        for v in range(nv):
            C[rows[i], v] = row[v]
        gap = min_distance - dist[i]
        lower[rows[i]] = 0.0 if 0.0 < gap else gap  # min(gap, 0.0)


@njit(cache=True)
def _pair_distances(m, d, pairs, distmax, dist, fromto):  # pragma: no cover - compiled
    """dist[k] = mj_geomDistance(m, d, pairs[k, 0], pairs[k, 1], distmax, fromto[k]) for the
    (K, 2) geom pairs (m, d: the mjModel* and mjData* addresses)."""
    for k in range(pairs.shape[0]):
        dist[k] = geom_distance(m, d, pairs[k, 0], pairs[k, 1], distmax, fromto[k].ctypes.data)


@njit(cache=True)
def _fill_rows_kernel(m, d, pairs, fromto, dist, geom_xpos, geom_body, body_xpos, move1, move2, rows,
                      min_distance, base, jac, C, lower):  # pragma: no cover - compiled
    """:func:`fill_distance_rows` compiled: one mj_jacBody per distinct moving body (into
    ``jac`` (≥ 2k, 6, nv)), then :func:`_distance_rows` over the k pairs."""
    k = pairs.shape[0]
    slot_of_body = np.empty(body_xpos.shape[0], dtype=np.int64)
    for b in range(body_xpos.shape[0]):
        slot_of_body[b] = -1
    slot1, slot2 = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
    for i in range(k):
        slot1[i], slot2[i] = 0, 0
    g1pos, g2pos = np.empty((k, 3)), np.empty((k, 3))
    b1pos, b2pos = np.empty((k, 3)), np.empty((k, 3))
    used = 0
    for i in range(k):
        for side in range(2):
            g = pairs[i, side]
            b = geom_body[g]
            for a in range(3):
                if side == 0:
                    g1pos[i, a], b1pos[i, a] = geom_xpos[g, a], body_xpos[b, a]
                else:
                    g2pos[i, a], b2pos[i, a] = geom_xpos[g, a], body_xpos[b, a]
            if not (move1 if side == 0 else move2):
                continue
            if slot_of_body[b] < 0:
                slot_of_body[b] = used
                jac_body(m, d, jac[used].ctypes.data, jac[used, 3:].ctypes.data, b)
                used += 1
            if side == 0:
                slot1[i] = slot_of_body[b]
            else:
                slot2[i] = slot_of_body[b]
    _distance_rows(fromto, dist, g1pos, g2pos, b1pos, b2pos, jac, slot1, slot2, move1, move2, rows,
                   min_distance, base, C, lower)


@njit(cache=True)
def _distance_frame(m, d, pairs, rsum, detection, slot_keys, geom_xpos, geom_body, body_xpos, move1, move2,
                    min_distance, rank_offset, near, dist, fromto, selected, rows, jac, base, C, lower,
                    upper):  # pragma: no cover
    """One frame of :meth:`RobotDistanceLimit.fill_rows`: C (num_rows, nv) zeroed, lower −inf,
    upper +inf; the geom pairs (K, 2) whose bounding spheres are within ``detection``
    [m] (:func:`_spheres_within`, into ``near``), their mj_geomDistance (into ``dist``,
    ``fromto``), the num_rows closest below ``detection``, ascending (a stable insertion
    sort), as pair indices into ``selected`` and their distances into ``dist[:k]``; their
    rows (:func:`assign_slots` on ``slot_keys``) into ``rows``; then the rows
    (:func:`_fill_rows_kernel`, C's columns the dofs from ``base`` on). Returns k, the
    number of selected pairs."""
    num_rows = C.shape[0]
    clear_rows(C, lower, upper)
    n = _spheres_within(geom_xpos, pairs, rsum, detection, near)
    for i in range(n):
        p = near[i]
        dist[i] = geom_distance(m, d, pairs[p, 0], pairs[p, 1], detection, fromto[i].ctypes.data)
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[i] = i
    key = np.empty(n)
    for i in range(n):
        key[i] = dist[i] - rank_offset[near[i]]
    for i in range(1, n):  # stable insertion sort of order by distance to the pair's bound
        j, o = i - 1, order[i]
        while j >= 0 and key[order[j]] > key[o]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = o
    k = 0
    for i in range(n):
        if k < num_rows and dist[order[i]] < detection:
            order[k] = order[i]
            k += 1
    sel_fromto = np.empty((k, 6))
    sel_dist = np.empty(k)
    sel_pairs = np.empty((k, 2), dtype=np.int64)
    for i in range(k):
        selected[i] = near[order[i]]
        sel_dist[i] = dist[order[i]]
        for a in range(6):
            sel_fromto[i, a] = fromto[order[i], a]
        sel_pairs[i, 0], sel_pairs[i, 1] = pairs[selected[i], 0], pairs[selected[i], 1]
    for i in range(k):
        dist[i] = sel_dist[i]
    assign_slots(slot_keys, selected[:k], rows[:k])
    if k:
        _fill_rows_kernel(m, d, sel_pairs, sel_fromto, sel_dist, geom_xpos, geom_body, body_xpos, move1, move2,
                          rows[:k], min_distance, base, jac, C, lower)
    return k
