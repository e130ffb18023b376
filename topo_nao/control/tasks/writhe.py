"""Writhe rows: the writhe task (eq. 8) and the σ bounds (eq. 7), over the shared writhe
state of a configuration (:class:`~topo_nao.control.tasks.tree_writhe.TreeWrithe`)."""

from __future__ import annotations

import mink
import numpy as np

from topo_nao.compiled import njit
from topo_nao.control.tasks.rows import DoubleSidedLimit, RowSlots, assign_slots, clear_rows
from topo_nao.control.tasks.tree_writhe import _NO_SIGNS, TreeWrithe, _entry_jacobian, _entry_row


class WritheTask(mink.Task):
    """Drive the writhe matrix of a path pair toward a desired matrix (paper eqs. 6, 8).

    Error e = [vec(T − T_d); ΣT − ΣT_d] (n1·n2 + 1,), Jacobian ∂e/∂q. With mink's
    convention the QP asks J Δq = −gain·e in the weighted least-squares sense, i.e. the
    slack δ of eq. 8 is penalised with weight ``cost``. The last row, the writhe itself
    (eq. 2), weighted by ``writhe_cost``, keeps the total twist driving the motion where
    the matrix's shape alone has a flat or local optimum (a limb resting on the other
    body).

    Args:
        tree_writhe: the shared per-configuration writhe state (updated on demand).
        robot1, path1, robot2, path2: the pair (rows of T belong to path1).
        cost: weight of each writhe-matrix entry's error.
        writhe_cost: weight of the total writhe's error.
        gain: fraction of the error removed per step, in (0, 1].
    """

    def __init__(self, tree_writhe: TreeWrithe, robot1: str, path1: str, robot2: str, path2: str,
                 cost: float = 1.0, gain: float = 1.0, writhe_cost: float = 0.0):
        self.tree_writhe = tree_writhe
        self.pair = (robot1, path1, robot2, path2)
        n1 = tree_writhe.skeleton.robots[robot1].tree.path(path1).num_segments
        n2 = tree_writhe.skeleton.robots[robot2].tree.path(path2).num_segments
        self.shape = (n1, n2)
        super().__init__(cost=np.append(np.full(n1 * n2, float(cost)), float(writhe_cost)), gain=gain)
        self.target: np.ndarray | None = None
        self._weighted: tuple[np.ndarray, np.ndarray] | None = None  # (W J, W e) buffers

    def set_target(self, writhe_target: np.ndarray) -> None:
        """Desired writhe matrix T_d, shape (n1, n2)."""
        writhe_target = np.asarray(writhe_target, dtype=float)
        if writhe_target.shape != self.shape:
            raise ValueError(f"target shape {writhe_target.shape} != writhe matrix shape {self.shape}")
        self.target = writhe_target

    def writhe_matrix(self, configuration: mink.Configuration) -> np.ndarray:
        """The pair's current writhe matrix T (n1, n2)."""
        self.tree_writhe.update(configuration.data)
        return self.tree_writhe.path_pair_matrix(*self.pair)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        if self.target is None:
            raise mink.TargetNotSet(self.__class__.__name__)
        diff = (self.writhe_matrix(configuration) - self.target).ravel()
        return np.append(diff, diff.sum())

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        self.tree_writhe.update(configuration.data)
        J = self.tree_writhe.path_pair_jacobian(*self.pair)
        return np.vstack([J, J.sum(axis=0)])

    def compute_qp_objective(self, configuration: mink.Configuration) -> mink.Objective:
        """mink's objective (H (nv, nv), c (nv,)) from :meth:`compute_error` and
        :meth:`compute_jacobian`, computed the same way, with one up-to-date check of the
        shared writhe state instead of one per part."""
        if self.lm_damping != 0.0:  # mink's Levenberg-Marquardt term: its generic assembly
            if self.target is None:
                raise mink.TargetNotSet(self.__class__.__name__)
            self.tree_writhe.update(configuration.data)
            return super().compute_qp_objective(configuration)
        WJ, we = self._weighted_rows(configuration, self.tree_writhe.model.nv)
        # as mink's generic assembly: H = (W J)ᵀ (W J), c = −(W e)ᵀ (W J), e weighted by −gain
        return mink.Objective(WJ.T @ WJ, -we @ WJ)

    def add_objective(self, configuration: mink.Configuration, H: np.ndarray, g: np.ndarray,
                      columns: tuple[int, int] | None = None) -> None:
        """H += the objective's H_t, g += its c_t over the dofs ``columns`` (first, end)
        (H (end − first, end − first), g (end − first,); None: every dof): the values of
        :meth:`compute_qp_objective` restricted to those dofs, formed over them alone. The
        columns must hold the moving robots' dofs (the tree writhe's ``moving_columns``)."""
        nv = self.tree_writhe.model.nv
        first, end = (0, nv) if columns is None else columns
        if self.lm_damping != 0.0 or (end - first != nv and tuple(self.tree_writhe.moving_columns) != (first, end)):
            Ht, gt = self.compute_qp_objective(configuration)
            H += Ht[first:end, first:end]
            g += gt[first:end]
            return
        WJ, we = self._weighted_rows(configuration, end - first)
        H += WJ.T @ WJ
        g += -we @ WJ

    def _weighted_rows(self, configuration: mink.Configuration, width: int) -> tuple[np.ndarray, np.ndarray]:
        """(W J (K+1, width), W e (K+1,)) of this frame (:func:`_weighted_writhe_rows`):
        over every dof (width nv) or over the tree writhe's moving columns alone."""
        if self.target is None:
            raise mink.TargetNotSet(self.__class__.__name__)
        tw = self.tree_writhe
        tw.update(configuration.data)
        l1, l2, signs, flat1, flat2, flat_signs, nodes = tw._pair_index(*self.pair)  # noqa: SLF001
        gli, grad, ready, swapped = tw._oriented(self.pair[0], self.pair[2])  # noqa: SLF001
        n = len(flat1)
        if self._weighted is None or self._weighted[0].shape != (n + 1, width):
            self._weighted = (np.empty((n + 1, width)), np.empty(n + 1))
        WJ, we = self._weighted
        _weighted_writhe_rows(gli, grad, ready, tw.skeleton.points, swapped, flat1, flat2, flat_signs[:, 0], nodes,
                              tw.skeleton.jacobians,
                              tw.moving_nodes, tw.moving_columns, self.target.reshape(-1), self.cost,
                              float(self.gain), WJ, we)
        return WJ, we

    def writhe_gradient(self) -> np.ndarray:
        """∇w (nv,): the gradient of the pair's total writhe (the column sums of ∂vec(T)/∂q)
        at the configuration of the latest objective, read from its weighted rows (zero
        outside the moving columns when those rows were formed over them alone); computed
        afresh when they are not at hand (no objective yet, a zero writhe_cost, mink's
        generic assembly)."""
        if self._weighted is not None and self.cost[-1] != 0.0 and self.lm_damping == 0.0:
            row = self._weighted[0][-1] / self.cost[-1]
            nv = self.tree_writhe.model.nv
            if len(row) == nv:
                return row
            first, end = self.tree_writhe.moving_columns
            full = np.zeros(nv)
            full[first:end] = row
            return full
        return self.tree_writhe.path_pair_jacobian(*self.pair).sum(axis=0)


class WritheBoundLimit(DoubleSidedLimit):
    """|T_ij + ΔT_ij| ≤ max(σ, |T_ij|) for the segment pairs between two robots closest
    to a pass-through (paper eq. 7).

    The paper bounds the controlled pair's entries; here every segment pair of the two
    trees is a candidate, so no limb passes through any other. GLI grows continuously
    toward ±½ as one segment approaches passing through another, so the ``num_rows``
    entries of largest |T| (above ``activation``·σ) are the ones that can reach the bound;
    the other rows are inactive. Bounding by max(σ, |T_ij|) keeps the QP feasible when an
    entry already exceeds σ (docs/topology-math.md §5).

    With ``entries`` (bool (E_robot1, E_robot2)), only those segment pairs are candidates:
    :meth:`for_pairs` gives eq. 7 as the paper writes it, the entries of the controlled
    pairs' writhe matrices.
    """

    def __init__(self, tree_writhe: TreeWrithe, robot1: str, robot2: str, sigma: float = 0.2,
                 num_rows: int = 24, activation: float = 0.25, entries: np.ndarray | None = None):
        self.tree_writhe = tree_writhe
        self.robots = (robot1, robot2)
        self.sigma = float(sigma)
        self.num_rows = int(num_rows)
        self.activation = float(activation)
        self.slots = RowSlots(self.num_rows)
        self.entries = None if entries is None else np.asarray(entries, dtype=bool).ravel()
        self._entries = np.zeros(0, dtype=bool) if self.entries is None else self.entries

    @classmethod
    def for_pairs(cls, tree_writhe: TreeWrithe, pairs: list[tuple[str, str, str, str]],
                  sigma: float = 0.2, activation: float = 0.25) -> list["WritheBoundLimit"]:
        """Eq. 7 as written: |T_ij + ΔT_ij| ≤ max(σ, |T_ij|) for every entry (i, j) of each
        path pair's writhe matrix, pairs given as (robot1, path1, robot2, path2); one limit
        per robot pair, one row per distinct segment pair (a segment shared by two paths,
        or a pair listed twice, is bounded once)."""
        masks: dict[tuple[str, str], np.ndarray] = {}
        for r1, p1, r2, p2 in pairs:
            l1, l2, *_ = tree_writhe._pair_index(r1, p1, r2, p2)
            if (r2, r1) in masks and r1 != r2:  # orient as the first pair of these robots
                r1, r2, l1, l2 = r2, r1, l2, l1
            n1, n2 = len(tree_writhe._edges[r1]), len(tree_writhe._edges[r2])
            mask = masks.setdefault((r1, r2), np.zeros((n1, n2), dtype=bool))
            mask[np.ix_(l1, l2)] = True
        return [cls(tree_writhe, r1, r2, sigma=sigma, num_rows=int(mask.sum()), activation=activation, entries=mask)
                for (r1, r2), mask in masks.items()]

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
        """The rows of this frame in one compiled pass (:func:`_writhe_bound_rows`); returns
        how many are active (the candidates near the bound)."""
        tw = self.tree_writhe
        tw.update(configuration.data)
        r1, r2 = self.robots
        gli, grad, ready, swapped = tw._oriented(r1, r2)  # noqa: SLF001
        return _writhe_bound_rows(
            gli, grad, ready, tw.skeleton.points, swapped, self._entries, self.activation * self.sigma, self.sigma,
            self.slots.slot_keys, tw._edge_nodes[r1], tw._edge_nodes[r2], tw.skeleton.jacobians, tw.moving_nodes,
            tw.moving_columns, C, lower, upper)  # noqa: SLF001


@njit(cache=True)
def _writhe_bound_rows(gli, grad, ready, points, swapped, entries, threshold, sigma, slot_keys, edge_nodes1,
                       edge_nodes2, jacobians, moves, columns, C, lower, upper):  # pragma: no cover - compiled
    """One frame of :meth:`WritheBoundLimit.fill_rows`. The robot pair's GLI matrix G
    (E1, E2) is ``gli`` (or its transpose, stored (E2, E1), when ``swapped``); ``entries``
    (E1·E2,) bool, or empty for all. Candidates: the num_rows entries of largest |G_ij|
    (ties: the lower flat index) among ``entries``, kept where |G_ij| ≥ ``threshold``, in
    ascending flat index; each gets a row (:func:`assign_slots` on ``slot_keys``) with
    its Jacobian and −max(σ, |G_ij|) − G_ij ≤ row·Δq ≤ max(σ, |G_ij|) − G_ij; every other
    row is zero with infinite bounds. Returns the number of candidates."""
    num_rows = C.shape[0]
    e1 = gli.shape[1] if swapped else gli.shape[0]
    e2 = gli.shape[0] if swapped else gli.shape[1]
    size = e1 * e2
    value = np.empty(size)
    # The entries at or above the threshold, ascending: every one of them ranks above every
    # entry below it, so the num_rows largest of all, kept where ≥ threshold, are these
    # (all of them when there are at most num_rows) or their num_rows largest: the scan
    # below runs over them alone, not over every entry (the same keys). A NaN entry makes
    # the scan over all entries pick differently (no value compares above a NaN best), so
    # with one the scan runs over every entry as it did.
    above = np.empty(size, dtype=np.int64)
    n_above = 0
    has_nan = False
    for i in range(e1):
        for j in range(e2):
            f = i * e2 + j
            value[f] = abs(gli[j, i] if swapped else gli[i, j])
            if entries.shape[0] and not entries[f]:
                value[f] = -1.0  # never a candidate
            if value[f] >= threshold:
                above[n_above] = f
                n_above += 1
            elif value[f] != value[f]:
                has_nan = True
    if has_nan:
        n_above = size
        for f in range(size):
            above[f] = f
    chosen = np.empty(size, dtype=np.bool_)
    for f in range(size):
        chosen[f] = False
    for _ in range(n_above if n_above < num_rows else num_rows):  # min(num_rows, candidates)
        best = -1
        for a in range(n_above):
            f = above[a]
            if not chosen[f] and (best < 0 or value[f] > value[best]):
                best = f
        chosen[best] = True
    keys = np.empty(num_rows, dtype=np.int64)
    k = 0
    for a in range(n_above):
        f = above[a]
        if chosen[f] and value[f] >= threshold:
            keys[k] = f
            k += 1
    rows = np.empty(k, dtype=np.int64)
    assign_slots(slot_keys, keys[:k], rows)
    clear_rows(C, lower, upper)
    nodes = np.empty(4, dtype=np.int64)
    for n in range(k):
        i, j = keys[n] // e2, keys[n] % e2
        t = gli[j, i] if swapped else gli[i, j]
        size_t = abs(t)
        bound = size_t if size_t > sigma else sigma  # max(sigma, abs(t))
        nodes[0], nodes[1] = edge_nodes1[i, 0], edge_nodes1[i, 1]
        nodes[2], nodes[3] = edge_nodes2[j, 0], edge_nodes2[j, 1]
        _entry_row(grad, ready, points, i, j, swapped, nodes, jacobians, moves, columns, 1.0, C[rows[n]])
        lower[rows[n]] = -bound - t
        upper[rows[n]] = bound - t
    return k


@njit(cache=True)
def _pairwise_block(a, start, n):  # pragma: no cover - compiled
    """NumPy's pairwise sum of a block a[start:start + n], n ≤ 128: 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[start + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[start + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, start, n):  # pragma: no cover - compiled
    """NumPy's pairwise summation of a[start:start + n] (``np.add.reduce`` on a contiguous
    float64 vector: blocks of at most 128 elements, halves above, the halves' sums added),
    so that a compiled sum has the bits of ``a.sum()``. Iterative (an explicit stack):
    numba's cache cannot load recursive functions."""
    if n <= 128:
        return _pairwise_block(a, start, n)
    starts = np.empty(64, dtype=np.int64)
    sizes = np.empty(64, dtype=np.int64)
    states = np.empty(64, dtype=np.int64)
    for i in range(64):
        states[i] = 0
    values = np.empty(64)
    depth, count = 1, 0
    starts[0], sizes[0], states[0] = start, n, 0
    while depth:
        top = depth - 1
        m = sizes[top]
        if m <= 128:
            values[count] = _pairwise_block(a, starts[top], m)
            count += 1
            depth -= 1
            continue
        half = m // 2
        half -= half % 8
        if states[top] == 0:  # the first half
            states[top] = 1
            starts[depth], sizes[depth], states[depth] = starts[top], half, 0
            depth += 1
        elif states[top] == 1:  # the second half
            states[top] = 2
            starts[depth], sizes[depth], states[depth] = starts[top] + half, m - half, 0
            depth += 1
        else:  # both done: their sum
            count -= 1
            values[count - 1] = values[count - 1] + values[count]
            depth -= 1
    return values[0]


@njit(cache=True)
def _weighted_writhe_rows(gli, grad, ready, points, swapped, flat1, flat2, signs, nodes, jacobians, moves, columns,
                          target, cost, gain, WJ, we):  # pragma: no cover - compiled
    """A path pair's weighted writhe rows, as mink's ``_weighted_residual`` of
    :meth:`WritheTask.compute_error` and :meth:`WritheTask.compute_jacobian` (same bits):
    e = [vec(T − T_d); Σ vec(T − T_d)] with T_k = s_k G[flat1[k], flat2[k]], J = [∂vec(T)/∂q;
    Σ_k ∂T_k/∂q] (summed row after row), then we = cost·(−gain·e) (K+1,) and
    WJ = cost[:, None]·J (K+1, nv)."""
    n = flat1.shape[0]
    nv = WJ.shape[1]
    diff = np.empty(n)
    for k in range(n):
        t = gli[flat2[k], flat1[k]] if swapped else gli[flat1[k], flat2[k]]
        diff[k] = signs[k] * t - target[k]
        _entry_row(grad, ready, points, flat1[k], flat2[k], swapped, nodes[k], jacobians, moves, columns, signs[k],
                   WJ[k])
    for v in range(nv):  # the column sums, row after row (each column's terms in row order)
        WJ[n, v] = 0.0
    for k in range(n):
        for v in range(nv):
            WJ[n, v] += WJ[k, v]
    for k in range(n + 1):
        e = diff[k] if k < n else _pairwise_sum(diff, np.int64(0), n)  # not a literal 0: one specialisation
        we[k] = cost[k] * (-gain * e)
        for v in range(nv):
            WJ[k, v] = cost[k] * WJ[k, v]


def warm_up_writhe(nv: int) -> None:
    """Run the writhe kernels once with the controller's argument types (compiles them or
    loads them from numba's cache)."""
    grad, gli, ready = np.zeros((2, 2, 4, 3)), np.zeros((2, 2)), np.zeros((2, 2), dtype=bool)
    points = np.arange(6.0).reshape(2, 3)
    nodes = np.zeros((4, 4), dtype=np.int64)
    flat = np.array([0, 0, 1, 1], dtype=np.int64)
    jac, moves, columns = np.zeros((2, 3, nv)), np.ones(2, dtype=bool), (0, nv)
    signs = np.ones((4, 1))
    for s in (_NO_SIGNS, signs[:, 0]):
        _entry_jacobian(grad, ready, points, flat, flat, False, nodes, jac, moves, columns, s, np.empty((4, nv)))
    edges = np.zeros((2, 2), dtype=np.int64)
    for entries in (np.zeros(0, dtype=bool), np.ones(4, dtype=bool)):
        C = np.empty((6, nv))
        _writhe_bound_rows(gli, grad, ready, points, False, entries, 0.05, 0.2, np.full(3, -1, dtype=np.int64), edges,
                           edges, jac, moves, columns, C[:3], np.empty(3), np.empty(3))
    _weighted_writhe_rows(gli, grad, ready, points, False, flat, flat, signs[:, 0], nodes, jac, moves, columns,
                          np.zeros(4), np.ones(5), 1.0, np.empty((5, nv)), np.empty(5))
