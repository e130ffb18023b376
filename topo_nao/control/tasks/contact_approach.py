"""Contact holds as distance rows: a :class:`ContactApproach` turns the clearance rows of a
:class:`~topo_nao.control.tasks.distance.RobotDistanceLimit` between a holder's chosen
geoms and its partner into an approach (the holding geoms close onto the partner and press
into it by the squeeze's depth), and keeps them clear of the partner's ``clear`` bodies."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.control.tasks.distance import (HoldDepth, SoftRows, _pair_distances, fill_distance_rows,
                                             no_soft_rows)
from topo_nao.robots.native import data_pointer, model_pointer


class ContactApproach:
    """Turns the clearance of chosen geom pairs of a :class:`RobotDistanceLimit` into an
    approach: a holder's geoms close onto the partner and press into it by a depth δ.

    While the hold closes (a :class:`HoldDepth` δ [m], from a
    :class:`~topo_nao.control.squeeze.SqueezeRegulator`, given to each frame), for every
    selected pair with a holding geom (on either side: in a mutual hold both robots hold):

    - the clearance row becomes n·(J_p2 − J_p1) Δq ≥ min(−δ_a − d, 0) with
      δ_a = min(δ + slack, δ_max): the planned configuration may reach up to δ_a into the
      partner (the physics stops the arm at the surface; the servo error is the squeeze),
      so a falling δ pulls every holding geom back out; such pairs get no push-apart
      unless deeper than δ_a;
    - per limb of the holder (the bodies below one child of its root), the closest such
      pair gets a soft row asking d + n·(J_p2 − J_p1) Δq = −δ, at most ``step`` [m] per
      frame: the approach rows (:class:`SoftRows`), weighed by the controller.

    With ``onto`` (holding geom, partner geom) pairs, the approach rows close each limb onto
    the closest of those instead (e.g. a neck hold closes onto the head's underside), from
    up to ``reach`` [m] away. Every other pair keeps its clearance; a pair with a ``clear``
    geom (a partner body the hold never touches, such as the head) closer than
    ``clearance`` must move out of it within the frame (not by one ``step``: the partner
    moves too, a Nao's head up to 3 mm a frame as it rises from a crouch and lifts its nod)
    — but by one ``step`` while the hold yields to a robot's balance (a hand jumping off a
    partner near its edge can drop it) —, and its push-apart row weighs
    :data:`CLEAR_WEIGHT` times more. Before the hold closes (no :class:`HoldDepth`) nothing
    changes.

    Args:
        model: the scene's MjModel. holding_geoms: the holder's geoms that may touch.
        max_depth: δ_max [m]. step: largest approach per frame [m].
        slack: how much deeper than δ [m] a holding geom may be planned while the squeeze
            regulates (:meth:`depth`; a hold that only touches plans with none).
        clear: the partner's geoms no holding geom may touch.
        clearance: how far [m] the holding geoms keep from the ``clear`` geoms: no closer
            than it, and inside it they move out of it within the frame (0: the limit's
            own ``min_distance``, inside which they move away by a step).
    """

    def __init__(self, model: mujoco.MjModel, holding_geoms, max_depth: float, step: float = 0.002,
                 slack: float = 0.002, onto: np.ndarray | None = None, reach: float = 0.25, clear=(),
                 clearance: float = 0.0):
        self.model = model
        self.clearance = float(clearance)
        self.onto = None if onto is None else np.array(onto, dtype=np.int64).reshape(-1, 2)
        self.reach = float(reach)
        self.holding = np.zeros(model.ngeom, dtype=bool)
        self.holding[np.asarray(list(holding_geoms), dtype=np.int64)] = True
        self.clear = np.zeros(model.ngeom, dtype=bool)
        self.clear[np.asarray(list(clear), dtype=np.int64)] = True
        self.clear_any = bool(self.clear.any())
        self.limb = np.full(model.ngeom, -1, dtype=np.int64)
        for g in np.flatnonzero(self.holding):
            b = int(model.geom_bodyid[g])
            root = int(model.body_rootid[b])
            while int(model.body_parentid[b]) != root and b != root:
                b = int(model.body_parentid[b])
            self.limb[g] = b
        self.max_depth = float(max_depth)
        self.step = float(step)
        self.slack = float(slack)

    def depth(self, depth: float, touch_only: bool = False, yielding: bool = False) -> HoldDepth:
        """This frame's :class:`HoldDepth` for a planned depth δ [m]; ``touch_only`` (no
        force to feel, kinematic synthesis): plan with no slack, touch and do not press;
        ``yielding``: the hold yields to a robot's balance this frame."""
        return HoldDepth(float(depth), 0.0 if touch_only else self.slack, bool(yielding))

    def adjust(self, pairs: np.ndarray, distances: np.ndarray, rows: np.ndarray,
               C: np.ndarray, lower: np.ndarray, hold: HoldDepth | None) -> tuple[np.ndarray, SoftRows]:
        """Relax the holding pairs' rows in place; returns which selected pairs keep the
        push-apart (bool (k,)) and the approach rows. pairs (k, 2) geom ids, distances (k,)
        [m], rows (k,); ``hold`` None: the hold has not closed, nothing changes. One compiled
        pass (:func:`_relax_holding_rows`)."""
        k = len(distances)
        keep = np.empty(k, dtype=bool)
        keep.fill(True)  # np.ones' values, without its Python layer
        if hold is None:
            return keep, no_soft_rows(C.shape[1])
        allowed = min(hold.depth + hold.slack, self.max_depth)
        picked, limbs = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
        approach_rows, wanted = np.empty((k, C.shape[1])), np.empty(k)
        escape = self.step if hold.yielding else math.inf
        n = _relax_holding_rows(pairs, distances, rows, self.holding, self.clear, self.limb, allowed, hold.depth,
                                self.step, escape, self.clearance, C, lower, keep, picked, limbs, approach_rows, wanted)
        approach = SoftRows(approach_rows[:n], wanted[:n]) if self.onto is None else no_soft_rows(C.shape[1])
        return keep, approach

    def approach_onto(self, data: mujoco.MjData, moving: tuple[bool, bool], hold: HoldDepth | None,
                      columns: tuple[int, int] | None = None) -> SoftRows | None:
        """With explicit ``onto`` pairs (holding geom, partner geom) (k, 2): the approach
        rows that close each limb onto its closest ``onto`` geom, wherever it is within
        ``reach`` [m] (not only among the distance rows' closest pairs), over the dofs
        ``columns`` (first, end) (None: every dof); None without ``onto`` pairs or before
        the hold closes (``hold`` None)."""
        if self.onto is None or hold is None or not len(self.onto):
            return None
        model = self.model
        fromto = np.zeros((len(self.onto), 6))
        dist = np.zeros(len(self.onto))
        _pair_distances(model_pointer(model), data_pointer(data), self.onto, self.reach, dist, fromto)  # noqa: SLF001
        best: dict[int, int] = {}
        for i in np.argsort(dist).tolist():
            limb = int(self.limb[self.onto[i, 0]] if self.holding[self.onto[i, 0]] else self.limb[self.onto[i, 1]])
            if dist[i] < self.reach and limb not in best:
                best[limb] = i
        picked = np.array(list(best.values()), dtype=np.int64)
        first, end = (0, model.nv) if columns is None else columns
        C = np.zeros((len(picked), end - first))
        if len(picked):
            fill_distance_rows(model, data, self.onto[picked], fromto[picked], dist[picked], moving,
                               np.arange(len(picked)), 0.0, C, np.zeros(len(picked)), first)
        wanted = np.clip(-hold.depth - dist[picked], -self.step, self.step)
        return SoftRows(C, wanted)


@njit(cache=True)
def _relax_holding_rows(pairs, distances, rows, holding, clear, limb, allowed, depth, step, escape, clearance, C,
                        lower, keep, picked, limbs, approach_rows, wanted):  # pragma: no cover
    """:meth:`ContactApproach.adjust`'s rows: for each selected pair i (pairs (k, 2), sorted
    by distance) with a holding geom and no ``clear`` geom, lower[rows[i]] = min(−allowed − d_i, 0) and keep[i]
    (the push-apart) only deeper than ``allowed`` [m]; the first pair of each limb (its
    closest, limbs in order of first appearance) into ``picked`` and its limb into
    ``limbs``, with its approach row C[rows[i]] into ``approach_rows`` and the wanted
    change clip(−depth − d_i, −step, step) into ``wanted``; returns how many limbs. A pair
    with a ``clear`` geom gets lower[rows[i]] = min(clearance − d_i, escape) (out of the
    clearance by up to ``escape`` [m] a frame), or one ``step`` inside the limit's own
    distance when ``clearance`` is 0."""
    n = 0
    for i in range(distances.shape[0]):
        first = holding[pairs[i, 0]]
        if clear[pairs[i, 0]] or clear[pairs[i, 1]]:
            if clearance > 0.0:  # no closer than the clearance; inside it, out of it by up to `escape` a frame
                gap = clearance - distances[i]
                lower[rows[i]] = gap if gap < escape else escape
            elif lower[rows[i]] == 0.0:  # closer than the clearance: move away, up to a step a frame
                lower[rows[i]] = step
            continue
        if not (first or holding[pairs[i, 1]]):
            continue
        lower[rows[i]] = min(-allowed - distances[i], 0.0)
        keep[i] = distances[i] < -allowed
        this = limb[pairs[i, 0]] if first else limb[pairs[i, 1]]
        new = True
        for j in range(n):
            if limbs[j] == this:
                new = False
                break
        if new:
            picked[n], limbs[n] = i, this
            for v in range(C.shape[1]):
                approach_rows[n, v] = C[rows[i], v]
            x = -depth - distances[i]
            x = x if (x > -step or x != x) else -step  # np.clip's maximum, then minimum
            wanted[n] = x if (x < step or x != x) else step
            n += 1
    return n
