"""Why a hold target stalls (``metrics.json`` ``pairs[k].diagnosis``): over the frames of the
hold window, which families of the frame QP's hard rows hold its step at their bounds, and
on which frames the objective's own step would have reduced a pair's writhe error while the
constrained step did not, with rows touching the partner at their bounds (``blocked``).

A row is *active* on a frame when the solved step Δq meets its bound (within
:data:`ACTIVE_TOLERANCE`): ``lower ≤ C Δq ≤ upper`` with C Δq at one side, a box bound of a
dof that can move. The families: robot–robot distance, self distance, σ (eq. 7), balance
(support polygon, angular momentum, ZMP), joint ranges and velocities (the box), and
contact (the frames on which the two robots of the pair touch, as the contact holds felt
them; none in kinematic mode).

The objective's own step is the minimiser of the frame's objective ½ Δqᵀ H Δq + gᵀ Δq with
the equalities kept (the feet, the coupled joints) and no inequality or box: what the
tasks alone ask. Both steps are compared on the pair's linearised writhe, Δw = ∇w · Δq
(∇w: the sum of the writhe matrix's Jacobian rows). A frame is *held back* when the
objective's step would reduce |w − w*| by more than :data:`MIN_REDUCTION`, the constrained
step reduces it by less than :data:`BLOCKED_RATIO` of that, and some hard row is active
(a step that removes a tenth of the error itself is never held back: the objective's own
step is then not solved for, which keeps the record cheap on the frames that progress);
*blocked* (by the partner's body) when, besides, robot–robot distance or σ rows are active.
A target held back on most frames with the writhe near zero, or on the other side of it,
asks the limb to wrap the other way round: the sign its path directions give is the other
one (docs/scenarios.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from topo_nao.compiled import njit

if TYPE_CHECKING:
    from topo_nao.control.controller import FrameResult, TopologyController

ACTIVE_TOLERANCE = 1e-6
"""A row whose C Δq is this close to its bound [m, rad] is active."""

BLOCKED_RATIO = 0.1
"""The constrained step reduces the writhe error by less than this share of the objective's own step: blocked."""

STEP_EVERY = 10
"""The objective's own step is solved on every this-many-th frame of the window (``held_back``
and ``blocked`` count those frames, ``sampled`` of them): the rest of the record is kept every
frame. Solving it on every frame cost 5 % of the median control frame, every 5th 2 % (``topo-nao bench``)."""

MIN_REDUCTION = 1e-5
"""Smallest writhe reduction per frame of the objective's own step that counts as 'would reduce'."""

ROW_FAMILIES = ("robot_distance", "self_distance", "sigma", "balance")
"""The families of the inequality rows (the controller's limit blocks)."""

FAMILIES = (*ROW_FAMILIES, "joint_box", "contact")
"""The families ``diagnosis.active_share`` names: the rows', the box's, and contact."""

FAMILY_WORDS = {"robot_distance": "robot–robot distance", "self_distance": "self distance", "sigma": "σ",
                "balance": "balance", "joint_box": "joint range and velocity", "contact": "contact"}
"""How the terminal line names each family."""

PARTNER_FAMILIES = ("robot_distance", "sigma")
"""The families of rows between the two robots (a blocked frame has one of them active)."""

PARTNER_MASK = sum(1 << ROW_FAMILIES.index(f) for f in PARTNER_FAMILIES)
"""PARTNER_FAMILIES as bits of :func:`_count_active`'s mask."""

_NO_BOUNDS = np.zeros(0)

STALLED_TREND = 0.02
"""|d|w − w*|/dt| [1/s] below which the writhe error has stalled (rather than still falling)."""


class StallDiagnosis:
    """Collects the diagnosis over the hold window's frames of one run (:meth:`add` each
    frame in the window, :meth:`summary` at the end).

    Args:
        controller: the run's controller (its row blocks, pairs and writhe state).
    """

    def __init__(self, controller: TopologyController):
        self.controller = controller
        ineq = controller.inequalities
        kinds = ([ROW_FAMILIES.index("sigma")] * len(ineq.bound_limits)
                 + [ROW_FAMILIES.index("balance")] * len(ineq.balance_limits)
                 + [ROW_FAMILIES.index("robot_distance")] * len(ineq.robot_distance_limits)
                 + [ROW_FAMILIES.index("self_distance")] * len(ineq.self_distance_limits))
        self.row_family = np.zeros(ineq.num_rows, dtype=np.int64)
        """Index in ROW_FAMILIES of each inequality row."""
        for kind, (a, b) in zip(kinds, ineq.blocks):
            self.row_family[a:b] = kind
        self.active_dofs = np.asarray(controller.active_dofs, dtype=np.int64)
        self.columns = tuple(controller.columns)
        """(first, end): the dofs the frame problems' columns are (``FrameProblem.columns``)."""
        self._local_active = self.active_dofs - self.columns[0]
        self._step = np.zeros(self.columns[1] - self.columns[0])
        self.pairs = [(pair.name, task, pair.paths[0].robot, pair.paths[1].robot)
                      for pair, task in zip(controller.pairs, controller.objective.writhe_tasks)]
        self.frames = 0
        self.sampled = 0
        self.unsolved = 0
        self.row_counts = np.zeros(len(ROW_FAMILIES) + 1, dtype=np.int64)
        """Frames on which each of ROW_FAMILIES, then the joint box, had a row at its bound."""
        self.contact = dict.fromkeys((name for name, *_ in self.pairs), 0)
        self.held = dict.fromkeys(self.contact, 0)
        self.blocked = dict.fromkeys(self.contact, 0)
        self.errors: dict[str, list[tuple[float, float, float]]] = {name: [] for name in self.contact}

    def add(self, t: float, result: FrameResult, touching: Mapping[tuple[str, str], bool]) -> None:
        """One frame of the window, right after the controller's :meth:`solve` gave
        ``result`` (its problem is the controller's ``last_problem``); ``touching``: robot
        pair (scene order) → whether they touch this frame."""
        self.frames += 1
        for state in result.pairs:
            self.errors[state.name].append((t, float(state.actual.writhe), float(state.target.writhe)))
        problem = self.controller.last_problem
        if problem is None or not result.solved:
            self.unsolved += 1
            return
        dq = result.delta_q
        first, end = self.columns
        dq_columns = dq[first:end]  # the problem's columns (Δq is 0 outside them)
        C = _NO_ROWS(len(dq_columns)) if problem.C is None else problem.C
        lower = _NO_BOUNDS if problem.C is None else problem.lower
        upper = _NO_BOUNDS if problem.C is None else problem.upper
        mask = _count_active(C, lower, upper, problem.box_lower, problem.box_upper, dq_columns, self._local_active,
                             self.row_family, self.row_counts)
        sample = (self.frames - 1) % STEP_EVERY == 0
        self.sampled += sample
        free = None
        for (name, task, holder, partner), state in zip(self.pairs, result.pairs):
            if touching.get((holder, partner)) or touching.get((partner, holder)):
                self.contact[name] += 1
            if not (sample and mask):
                continue
            error = float(state.actual.writhe - state.target.writhe)
            if error == 0.0:
                continue
            gradient = task.writhe_gradient()
            toward = -1.0 if error > 0 else 1.0  # the direction that reduces |w − w*|
            taken = toward * float(gradient @ dq)
            if taken >= BLOCKED_RATIO * abs(error):
                continue  # the step itself removes a tenth of the error: not held back
            if free is None:
                free = objective_step(problem.H, problem.g, problem.A, problem.b, self._local_active, self._step)
            own = toward * float(gradient[first:end] @ free)
            if own > MIN_REDUCTION and taken < BLOCKED_RATIO * own:
                self.held[name] += 1
                if mask & PARTNER_MASK:
                    self.blocked[name] += 1

    def summary(self) -> dict[str, dict]:
        """Pair name → its diagnosis over the frames added (metrics.json form)."""
        out = {}
        n, sampled = max(1, self.frames), max(1, self.sampled)
        for name, _, holder, partner in self.pairs:
            series = np.array(self.errors[name]).reshape(-1, 3)
            t, w, target = series.T
            error = np.abs(w - target)
            trend = float(np.polyfit(t, error, 1)[0]) if len(t) >= 2 and np.ptp(t) > 0 else None
            out[name] = {
                "holder": holder,
                "partner": partner,
                "frames": self.frames,
                "active_share": {**{f: int(c) / n for f, c in zip(FAMILIES, self.row_counts)},
                                 "contact": self.contact[name] / n},
                "writhe": float(w[-1]) if len(w) else None,
                "target_writhe": float(target[-1]) if len(target) else None,
                "writhe_error_trend_per_s": trend,
                "sampled_frames": self.sampled,
                "held_back": self.held[name],
                "held_back_share": self.held[name] / sampled,
                "blocked": self.blocked[name],
                "blocked_share": self.blocked[name] / sampled,
                "unsolved_frames": self.unsolved,
            }
        return out


def rows_at_bound(C: np.ndarray | None, lower: np.ndarray, upper: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Which rows of ``lower ≤ C Δq ≤ upper`` (C None: the identity, a box) the step ``dq``
    meets at a finite bound (within :data:`ACTIVE_TOLERANCE`), bool (rows,)."""
    row = dq if C is None else C @ dq
    return ((np.isfinite(upper) & (row >= upper - ACTIVE_TOLERANCE))
            | (np.isfinite(lower) & (row <= lower + ACTIVE_TOLERANCE)))


def objective_step(H: np.ndarray, g: np.ndarray, A: np.ndarray | None, b: np.ndarray | None,
                   active: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """argmin ½ Δqᵀ H Δq + gᵀ Δq s.t. A Δq = b over the dofs ``active`` (the others 0), (nv,)
    (into ``out`` when given). Compiled (:func:`_equality_step`: H's Cholesky factor and the
    Schur complement A H⁻¹ Aᵀ); where that fails (H not positive definite on the active
    dofs, redundant equality rows) the KKT system [[H, Aᵀ], [A, 0]] in the least-squares
    sense."""
    active = np.asarray(active, dtype=np.int64)
    A = _NO_ROWS(len(g)) if A is None else A
    b = np.zeros(0) if b is None else b
    out = np.zeros(len(g)) if out is None else out
    if _equality_step(H, g, A, b, active, out):
        return out
    n, m = len(active), A.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n], K[:n, n:], K[n:, :n] = H[np.ix_(active, active)], A[:, active].T, A[:, active]
    x = np.linalg.lstsq(K, np.concatenate([-g[active], b]), rcond=None)[0]
    out[:] = 0.0
    out[active] = x[:n]
    return out


def _NO_ROWS(nv: int) -> np.ndarray:
    return np.zeros((0, nv))


@njit(cache=True)
def _count_active(C, lower, upper, box_lower, box_upper, dq, active, row_family, counts):  # pragma: no cover - compiled
    """The families with a row at a finite bound this frame (rows_at_bound: row i of
    lower ≤ C Δq ≤ upper, in family row_family[i]; then the box of the dofs ``active``, bit
    len(counts) − 1), as a bit mask; counts[f] += 1 for each. Inactive rows (both bounds
    infinite) and rows of a family already found are skipped."""
    box = counts.shape[0] - 1
    mask = 0
    for i in range(C.shape[0]):
        bit = 1 << row_family[i]
        if mask & bit or not (np.isfinite(upper[i]) or np.isfinite(lower[i])):
            continue
        value = 0.0
        for j in range(C.shape[1]):
            value += C[i, j] * dq[j]
        if (np.isfinite(upper[i]) and value >= upper[i] - ACTIVE_TOLERANCE) or \
                (np.isfinite(lower[i]) and value <= lower[i] + ACTIVE_TOLERANCE):
            mask |= bit
    for k in range(active.shape[0]):
        j = active[k]
        if (np.isfinite(box_upper[j]) and dq[j] >= box_upper[j] - ACTIVE_TOLERANCE) or \
                (np.isfinite(box_lower[j]) and dq[j] <= box_lower[j] + ACTIVE_TOLERANCE):
            mask |= 1 << box
            break
    for f in range(counts.shape[0]):
        if mask & (1 << f):
            counts[f] += 1
    return mask


@njit(cache=True)
def _cholesky(M, n):  # pragma: no cover - compiled
    """M[:n, :n] ← its lower Cholesky factor L (M = L Lᵀ) in place; False if M is not
    positive definite."""
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        if not d > 1e-300:
            return False
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            v = M[i, j]
            for k in range(j):
                v -= M[i, k] * M[j, k]
            M[i, j] = v / d
    return True


@njit(cache=True)
def _equality_step(H, g, A, b, active, out):  # pragma: no cover - compiled
    """out (nv,) = argmin ½ xᵀHx + gᵀx s.t. Ax = b over ``active`` (0 elsewhere), by
    H_aa = L Lᵀ, Z = L⁻¹ A_aᵀ, (Zᵀ Z) λ = −Zᵀ L⁻¹ g_a − b, x_a = −L⁻ᵀ (L⁻¹ g_a + Z λ);
    False (out untouched) if H_aa or Zᵀ Z is not positive definite."""
    n, m = active.shape[0], A.shape[0]
    L = np.empty((n, n))
    for r in range(n):
        for c in range(r + 1):
            L[r, c] = H[active[r], active[c]]
    if not _cholesky(L, n):
        return False
    Z = np.empty((n, m))  # forward substitution L Z = A_aᵀ
    u = np.empty(n)  # L u = g_a
    for r in range(n):
        for e in range(m):
            v = A[e, active[r]]
            for k in range(r):
                v -= L[r, k] * Z[k, e]
            Z[r, e] = v / L[r, r]
        v = g[active[r]]
        for k in range(r):
            v -= L[r, k] * u[k]
        u[r] = v / L[r, r]
    lam = np.empty(m)
    for r in range(m):
        lam[r] = 0.0
    if m > 0:
        S = np.empty((m, m))
        rhs = np.empty(m)
        for e in range(m):
            for f in range(e + 1):
                v = 0.0
                for k in range(n):
                    v += Z[k, e] * Z[k, f]
                S[e, f] = v
            v = -b[e]
            for k in range(n):
                v -= Z[k, e] * u[k]
            rhs[e] = v
        if not _cholesky(S, m):
            return False
        for e in range(m):  # S λ = rhs: L_S y = rhs, L_Sᵀ λ = y
            v = rhs[e]
            for f in range(e):
                v -= S[e, f] * lam[f]
            lam[e] = v / S[e, e]
        for e in range(m - 1, -1, -1):
            v = lam[e]
            for f in range(e + 1, m):
                v -= S[f, e] * lam[f]
            lam[e] = v / S[e, e]
    y = np.empty(n)
    for r in range(n):
        v = -u[r]
        for e in range(m):
            v -= Z[r, e] * lam[e]
        y[r] = v
    for r in range(n - 1, -1, -1):  # Lᵀ x = y
        v = y[r]
        for k in range(r + 1, n):
            v -= L[k, r] * y[k]
        y[r] = v / L[r, r]
    out[:] = 0.0
    for r in range(n):
        out[active[r]] = y[r]
    return True


def warm_up() -> None:
    """Compile (or load from numba's cache) this module's kernels with the argument types a
    run passes, so that no frame of a hold window pays for it."""
    C, dq, bound = np.zeros((1, 2)), np.zeros(2), np.zeros(1)
    _count_active(C, bound, bound, dq, dq, dq, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
                  np.zeros(len(ROW_FAMILIES) + 1, dtype=np.int64))
    _equality_step(np.eye(2), dq, np.ones((1, 2)), np.zeros(1), np.arange(2, dtype=np.int64), np.zeros(2))
