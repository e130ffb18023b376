"""QP building blocks of the topology controller, beside mink's own tasks and limits.

Every block returns plain matrices. Conventions (mink's): the QP variable is the
configuration displacement Δq (nv,) in MuJoCo's tangent space; a task's error e and
Jacobian J ask for J Δq = −gain·e; a limit returns rows of an inequality.

- :class:`TreeWrithe`: per configuration, the skeleton points and Jacobians of every robot
  and the all-segments GLI matrix (with gradients) between two robots' trees (paper §II.C).
  Writhe matrices of path pairs are signed sub-matrices of it.
- :class:`WritheTask` (a mink Task): drive a pair's writhe matrix T toward T_d (eq. 8).
- :class:`WritheBoundLimit` (a mink Limit): |T_ij + ΔT_ij| ≤ max(σ, |T_ij|) for the
  closest segment pairs between the two robots (eq. 7, extended to every close pair).
- :class:`SupportPolygonLimit`: a robot's CoM ground projection stays inside its feet's
  support polygon shrunk by a margin.
- :class:`AngularMomentumLimit`: bound on a robot's centroidal angular momentum.
- :class:`ZmpLimit`: a robot's cart-table ZMP, with the CoM acceleration that Δq implies,
  stays inside its support polygon (eq. 9's ZMP constraint).
- :class:`RobotDistanceLimit`: distances between two robots' geoms stay ≥ d_min.
- :func:`joint_box`: joint ranges and velocity limits as bounds on Δq.
- :func:`coupling_rows`: equal joints (Nao's HipYawPitch) as equality rows.

Double-sided limits implement ``compute_rows`` → :class:`Rows` (l ≤ C Δq ≤ u, used by the
controller's ProxQP); mink's one-sided ``compute_qp_inequalities`` is derived from it, so
every limit here also works with ``mink.solve_ik``.
"""

from __future__ import annotations

from typing import NamedTuple

import mink
import mujoco
import numpy as np
from numba import njit

from topo_nao import topology
from topo_nao.skeleton import SkeletonPoints


class Rows(NamedTuple):
    """Double-sided linear rows ``lower ≤ C Δq ≤ upper``; inactive rows have ±inf bounds.

    Attributes:
        C: shape (k, nv). lower, upper: shape (k,).
    """

    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class RowSlots:
    """Keeps each selected item (a geom pair, a segment pair) in the same QP row from frame
    to frame while it stays selected, so that a warm-started solver's multipliers still
    belong to the rows they were computed for; new items take the rows that came free."""

    def __init__(self, num_rows: int):
        self.keys: list[int | None] = [None] * num_rows

    def assign(self, keys: list[int]) -> list[int]:
        """Row of each key (keys: at most num_rows distinct items selected this frame)."""
        wanted = set(keys)
        slot_of = {k: i for i, k in enumerate(self.keys) if k in wanted}
        free = [i for i, k in enumerate(self.keys) if k not in slot_of]
        for k in keys:
            if k not in slot_of:
                slot = free.pop(0)
                slot_of[k] = slot
        self.keys = [None] * len(self.keys)
        for k, slot in slot_of.items():
            self.keys[slot] = k
        return [slot_of[k] for k in keys]


class DoubleSidedLimit(mink.Limit):
    """A mink Limit defined by double-sided rows (a fixed number k of them)."""

    num_rows: int

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        raise NotImplementedError

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """mink's form G Δq ≤ h: the rows ``[C; −C] Δq ≤ [upper; −lower]``."""
        C, lower, upper = self.compute_rows(configuration, dt)
        return mink.Constraint(G=np.vstack([C, -C]), h=np.concatenate([upper, -lower]))


# ----------------------------------------------------------------------------- writhe


class TreeWrithe:
    """Skeleton points, point Jacobians and all-segments GLI matrices of one configuration.

    Args:
        model: the scene's MjModel.
        robots: robot name → model kind or SkeletonTree (see SkeletonPoints).
        moving: robots whose Δq may be non-zero (their point Jacobians are computed);
            default all.
        self_pairs: robots whose own tree is also paired with itself (for path pairs
            within one robot, e.g. an arm around its own leg).
        gradients: compute :attr:`gli_grad` (False: the values alone, with the value
            kernel, :func:`topology.gli_matrix`: an observer that never takes Jacobians).

    For every pair of different robots (r1, r2) in ``robots`` order (and every self pair), :attr:`gli` holds the matrix
    (E_r1, E_r2) of GLIs of every segment of r1 with every segment of r2 and
    :attr:`gli_grad` (E_r1, E_r2, 4, 3) its gradients with respect to the segments'
    endpoints (start, end of r1's segment, start, end of r2's).
    """

    def __init__(self, model: mujoco.MjModel, robots: dict, moving: tuple[str, ...] | None = None,
                 self_pairs: tuple[str, ...] = (), gradients: bool = True):
        self.model = model
        self.gradients = gradients  # False: GLI values only (an observer), gli_grad is empty
        self.skeleton = SkeletonPoints(model, robots)
        self.moving = tuple(robots) if moving is None else tuple(moving)
        names = list(robots)
        self.robot_pairs = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
        self.robot_pairs += [(r, r) for r in self_pairs]
        self.gli: dict[tuple[str, str], np.ndarray] = {}
        self.gli_grad: dict[tuple[str, str], np.ndarray] = {}
        self._edges = {r: self.skeleton.robot_edges(r) for r in robots}
        # (E_r, 2) start and end point of each of a robot's tree edges (local index)
        self._edge_nodes = {r: np.stack([self.skeleton.edge_starts[e], self.skeleton.edge_ends[e]], axis=1)
                            for r, e in self._edges.items()}
        self._pair_cache: dict = {}
        self._qpos: np.ndarray | None = None

    def update(self, data: mujoco.MjData, force: bool = False) -> None:
        """Recompute for the kinematics in ``data`` (skipped when its qpos has not changed).

        ``data`` needs current kinematics (mj_kinematics and mj_comPos, as after
        mj_forward, mj_step or mink's Configuration.update).
        """
        q = data.qpos
        if not force and self._qpos is not None and np.array_equal(q, self._qpos):
            return
        self._qpos = q.copy()
        sk = self.skeleton
        sk.update(data, jacobians=bool(self.moving), robots=self.moving)
        pts = sk.points
        for r1, r2 in self.robot_pairs:
            e1, e2 = self._edges[r1], self._edges[r2]
            if not self.gradients:
                self.gli[(r1, r2)] = topology.gli_matrix(
                    pts[sk.edge_starts[e1]], pts[sk.edge_ends[e1]],
                    pts[sk.edge_starts[e2]], pts[sk.edge_ends[e2]],
                )
                continue
            T, grad = topology.gli_matrix_and_gradient(
                pts[sk.edge_starts[e1]], pts[sk.edge_ends[e1]],
                pts[sk.edge_starts[e2]], pts[sk.edge_ends[e2]],
            )
            self.gli[(r1, r2)] = T
            self.gli_grad[(r1, r2)] = grad

    def _oriented(self, r1: str, r2: str) -> tuple[np.ndarray, np.ndarray | None, bool]:
        if (r1, r2) in self.gli:
            return self.gli[(r1, r2)], self.gli_grad.get((r1, r2)), False
        return self.gli[(r2, r1)], self.gli_grad.get((r2, r1)), True

    def robot_pair_matrix(self, robot1: str, robot2: str) -> np.ndarray:
        """All-segments GLI matrix (E_robot1, E_robot2), tree edges oriented parent → child."""
        G, _, swapped = self._oriented(robot1, robot2)
        return G.T if swapped else G

    def _pair_index(self, robot1: str, path1: str, robot2: str, path2: str):
        """Cached index arrays of a path pair: local edge indices (n1,), (n2,), the
        outer product of orientation signs (n1, n2) and its flattened entry lists."""
        key = (robot1, path1, robot2, path2)
        found = self._pair_cache.get(key)
        if found is None:
            e1, s1 = self.skeleton.path_edges(robot1, path1)
            e2, s2 = self.skeleton.path_edges(robot2, path2)
            l1, l2 = e1 - self._edges[robot1][0], e2 - self._edges[robot2][0]
            signs = np.outer(s1, s2)
            flat1, flat2 = np.repeat(l1, len(l2)), np.tile(l2, len(l1))
            nodes = np.concatenate([self._edge_nodes[robot1][flat1], self._edge_nodes[robot2][flat2]], axis=1)
            found = (l1, l2, signs, flat1, flat2, signs.ravel()[:, None], nodes)
            self._pair_cache[key] = found
        return found

    def path_pair_matrix(self, robot1: str, path1: str, robot2: str, path2: str) -> np.ndarray:
        """Writhe matrix (n1, n2) of path1 of robot1 (rows) against path2 of robot2.

        A path segment traversed against its tree edge contributes with flipped sign:
        T_ij = s_i s_j GLI(edge_i, edge_j) (reversing a segment negates its GLI).
        """
        l1, l2, signs, *_ = self._pair_index(robot1, path1, robot2, path2)
        G, _, swapped = self._oriented(robot1, robot2)
        block = G[np.ix_(l2, l1)].T if swapped else G[np.ix_(l1, l2)]
        return signs * block

    def entry_jacobian(self, robot1: str, robot2: str, local1: np.ndarray, local2: np.ndarray,
                       nodes: np.ndarray | None = None) -> np.ndarray:
        """∂GLI/∂q (K, nv) of the entries (local1[k], local2[k]) of the (robot1, robot2) matrix.

        local1, local2: segment indices within each robot's tree, shape (K,). nodes: their
        skeleton points (K, 4), if already known (a path pair's are cached).
        """
        sk = self.skeleton
        G, grad, swapped = self._oriented(robot1, robot2)
        if swapped:  # stored as (robot2, robot1): swap the endpoint blocks back
            g = grad[local2, local1][:, [2, 3, 0, 1]]
        else:
            g = grad[local1, local2]
        if nodes is None:  # (K, 4): start, end of robot1's segment, start, end of robot2's
            nodes = np.concatenate([self._edge_nodes[robot1][local1], self._edge_nodes[robot2][local2]], axis=1)
        J = sk.jacobians[nodes]  # (K, 4, 3, nv)
        K = len(local1)
        return np.matmul(g.reshape(K, 1, 12), J.reshape(K, 12, -1))[:, 0, :]

    def path_pair_jacobian(self, robot1: str, path1: str, robot2: str, path2: str) -> np.ndarray:
        """∂vec(T)/∂q (n1·n2, nv) of a path pair's writhe matrix (row-major vec)."""
        *_, flat1, flat2, flat_signs, nodes = self._pair_index(robot1, path1, robot2, path2)
        return flat_signs * self.entry_jacobian(robot1, robot2, flat1, flat2, nodes)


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
        if self.target is None:
            raise mink.TargetNotSet(self.__class__.__name__)
        tw = self.tree_writhe
        tw.update(configuration.data)
        diff = (tw.path_pair_matrix(*self.pair) - self.target).ravel()
        J = tw.path_pair_jacobian(*self.pair)
        return self._assemble_qp(np.append(diff, diff.sum()), np.vstack([J, J.sum(axis=0)]), configuration._eye_nv)  # noqa: SLF001


class WritheBoundLimit(DoubleSidedLimit):
    """|T_ij + ΔT_ij| ≤ max(σ, |T_ij|) for the segment pairs between two robots closest
    to a pass-through (paper eq. 7).

    The paper bounds the controlled pair's entries; here every segment pair of the two
    trees is a candidate, so no limb passes through any other. GLI grows continuously
    toward ±½ as one segment approaches passing through another, so the ``num_rows``
    entries of largest |T| (above ``activation``·σ) are the ones that can reach the bound;
    the other rows are inactive. Bounding by max(σ, |T_ij|) keeps the QP feasible when an
    entry already exceeds σ (reference §5).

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
        self.active_count = 0
        self.slots = RowSlots(self.num_rows)
        self.entries = None if entries is None else np.asarray(entries, dtype=bool).ravel()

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

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        tw = self.tree_writhe
        tw.update(configuration.data)
        r1, r2 = self.robots
        G = tw.robot_pair_matrix(r1, r2)
        nv = tw.model.nv
        C = np.zeros((self.num_rows, nv))
        lower = np.full(self.num_rows, -np.inf)
        upper = np.full(self.num_rows, np.inf)
        flat = np.abs(G).ravel()
        if self.entries is not None:
            flat = np.where(self.entries, flat, -1.0)  # never a candidate
        k = min(self.num_rows, flat.size)
        candidates = np.argpartition(-flat, k - 1)[:k] if k < flat.size else np.arange(flat.size)
        candidates = candidates[flat[candidates] >= self.activation * self.sigma]
        self.active_count = len(candidates)
        rows = self.slots.assign(candidates.tolist())
        if len(candidates):
            i1, i2 = np.unravel_index(candidates, G.shape)
            t = G[i1, i2]
            bound = np.maximum(self.sigma, np.abs(t))
            C[rows] = tw.entry_jacobian(r1, r2, i1, i2)
            lower[rows] = -bound - t
            upper[rows] = bound - t
        return Rows(C, lower, upper)


# ----------------------------------------------------------------------------- balance


def _convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (k, 2) points: the
    compiled :func:`_hull_kernel` on the points rounded to 1e-12 (the hull's vertices are
    input points, chosen by the same comparisons as :func:`_convex_hull_2d_py`)."""
    pts = np.round(np.asarray(points, dtype=float), 12)
    if len(pts) <= 2:
        return _convex_hull_2d_py(points)
    out = np.empty((2 * len(pts), 2))
    m = _hull_kernel(np.ascontiguousarray(pts), out)
    return out[:m].copy() if m else _convex_hull_2d_py(points)  # all points equal: as before


@njit(cache=True)
def _hull_kernel(pts, out):  # pragma: no cover - compiled
    """Andrew's monotone chain over (k, 2) points (k ≥ 3), as :func:`_convex_hull_2d_py`:
    lexicographic sort (stable), then the lower and upper chains, popping on cross ≤ 0.
    Writes the counter-clockwise hull's vertices into ``out`` (≥ 2k rows); returns how many."""
    k = pts.shape[0]
    p = pts.copy()
    for i in range(1, k):  # stable insertion sort by (x, y)
        x, y = p[i, 0], p[i, 1]
        j = i - 1
        while j >= 0 and (p[j, 0] > x or (p[j, 0] == x and p[j, 1] > y)):
            p[j + 1, 0], p[j + 1, 1] = p[j, 0], p[j, 1]
            j -= 1
        p[j + 1, 0], p[j + 1, 1] = x, y
    chain = np.empty((k, 2))
    m = 0
    for half in range(2):
        h = 0
        for step in range(k):
            i = step if half == 0 else k - 1 - step
            while h >= 2 and ((chain[h - 1, 0] - chain[h - 2, 0]) * (p[i, 1] - chain[h - 2, 1])
                              - (chain[h - 1, 1] - chain[h - 2, 1]) * (p[i, 0] - chain[h - 2, 0])) <= 0:
                h -= 1
            chain[h, 0], chain[h, 1] = p[i, 0], p[i, 1]
            h += 1
        for r in range(h - 1):  # each chain without its last point
            out[m, 0], out[m, 1] = chain[r, 0], chain[r, 1]
            m += 1
    return m


def _convex_hull_2d_py(points: np.ndarray) -> np.ndarray:
    """:func:`_convex_hull_2d` in Python (the reference the kernel is tested against)."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(model: mujoco.MjModel, data: mujoco.MjData, sole_geoms: list[int]) -> np.ndarray:
    """Convex hull (m, 2) [m], counter-clockwise, of the bottom corners of box sole geoms."""
    corners = []
    signs = np.array([[sx, sy, -1.0] for sx in (-1, 1) for sy in (-1, 1)])
    for g in sole_geoms:
        half = model.geom_size[g]
        local = signs * half
        world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
        corners.append(world[:, :2])
    return _convex_hull_2d(np.vstack(corners))


def polygon_halfplanes(hull: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes n_k·p ≤ b_k (outward unit normals (m, 2), offsets (m,)) of a CCW
    polygon shrunk by ``margin`` [m]."""
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, hull) - margin
    return normals, offsets


def point_polygon_margin(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance [m] from a 2-D point to the edge of a CCW convex polygon
    (positive inside): min over edges of b_k − n_k·p."""
    normals, offsets = polygon_halfplanes(hull, 0.0)
    return float(np.min(offsets - normals @ point))


class SupportPolygonLimit(DoubleSidedLimit):
    """A robot's CoM ground projection stays inside its support polygon shrunk by a margin.

    Linearised with ``mj_jacSubtreeCom`` on the robot's root body (mink's ComTask follows
    only the first robot of a model): n_k·(c + J_c Δq)_xy ≤ b_k − margin for each edge k
    of the convex hull of the sole boxes' bottom corners. Quasi-static motions: this is
    the ZMP condition with negligible accelerations.

    Args:
        root_body: the robot's root body id. sole_geoms: its sole box geom ids.
        margin: [m]. num_rows: fixed row count (hull edges beyond it are dropped;
            two rectangles give at most 8).
    """

    def __init__(self, model: mujoco.MjModel, root_body: int, sole_geoms: list[int],
                 margin: float = 0.01, num_rows: int = 8):
        self.model = model
        self.root_body = root_body
        self.sole_geoms = list(sole_geoms)
        self.margin = float(margin)
        self.num_rows = num_rows
        self._jac = np.zeros((3, model.nv))
        self._hull_key: np.ndarray | None = None
        self._halfplanes: tuple[np.ndarray, np.ndarray] | None = None

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        data = configuration.data
        soles = data.geom_xpos[self.sole_geoms].ravel()
        if self._hull_key is None or np.max(np.abs(soles - self._hull_key)) > 1e-5:
            # the feet rarely move: recompute the hull only when a sole did
            hull = support_polygon(self.model, data, self.sole_geoms)
            self._halfplanes = polygon_halfplanes(hull, self.margin)
            self._hull_key = soles.copy()
        normals, offsets = self._halfplanes
        mujoco.mj_jacSubtreeCom(self.model, data, self._jac, self.root_body)
        com = data.subtree_com[self.root_body, :2]
        m = min(len(normals), self.num_rows)
        C = np.zeros((self.num_rows, self.model.nv))
        lower = np.full(self.num_rows, -np.inf)
        upper = np.full(self.num_rows, np.inf)
        C[:m] = normals[:m] @ self._jac[:2]
        # If the CoM is already outside an edge, only ask it not to move further out.
        upper[:m] = np.maximum(offsets[:m] - normals[:m] @ com, 0.0)
        return Rows(C, lower, upper)


class AngularMomentumLimit(DoubleSidedLimit):
    """|L_k| ≤ L_max about the robot's CoM, L = A_G(q) Δq / dt (resolved momentum control,
    Kajita et al. 2003), A_G from ``mj_angmomMat`` on the robot's root body (3, nv).

    Args:
        root_body: robot root body id. limit: L_max [kg m²/s] per axis.
    """

    num_rows = 3

    def __init__(self, model: mujoco.MjModel, root_body: int, limit: float):
        self.model = model
        self.root_body = root_body
        self.limit = float(limit)
        self._mat = np.zeros((3, model.nv))

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        mujoco.mj_angmomMat(self.model, configuration.data, self._mat, self.root_body)
        bound = np.full(3, self.limit * dt)
        return Rows(self._mat.copy(), -bound, bound)


GRAVITY = 9.81
"""[m/s²]."""


class ZmpLimit(DoubleSidedLimit):
    r"""Eq. 9's ZMP condition: a robot's zero-moment point stays inside its support
    polygon shrunk by a margin, for the CoM acceleration and the rate of change of the
    centroidal angular momentum that Δq implies.

    Derivation. With the CoM c at height z_c above the sole plane, no vertical CoM
    acceleration, total mass m and centroidal angular momentum L, the horizontal moment
    balance about a floor point p gives the ZMP (Kajita et al., the cart-table model with
    the angular-momentum term)

        p_x = c_x − (z_c / g) c̈_x − L̇_y / (m g),    p_y = c_y − (z_c / g) c̈_y + L̇_x / (m g),

    i.e. p = c_xy − (z_c / g) c̈_xy − S L̇ / (m g) with S = [[0, 1, 0], [−1, 0, 0]].
    The controller's frames k−1, k, k+1 are dt apart. This limit keeps the previous
    frame's configuration q_{k−1} (the one it was last called with), so that

        v_k = c_k − c_{k−1}                  (CoM displacement of the last frame [m])
        L_k = A_G(q_k) (q_k ⊖ q_{k−1}) / dt  (angular momentum of the last frame)
        c_{k+1} ≈ c_k + J_c Δq,   L_{k+1} = A_G(q_k) Δq / dt

    with J_c from ``mj_jacSubtreeCom`` (rows x, y) and A_G from ``mj_angmomMat``. Central
    and backward differences c̈_k = (J_c Δq − v_k)/dt², L̇_k = (L_{k+1} − L_k)/dt make the
    ZMP linear in Δq:

        p_k = c_k + α v_k + S L_k / (m g dt)  −  (α J_c + S A_G / (m g dt²)) Δq,
        α = z_c / (g dt²)   (≈ 66 for a Nao at 50 Hz).

    For each edge of the support polygon (outward unit normal n, offset b, shrunk by
    ``margin``) the row is n·p_k ≤ b:

        −n·(α J_c + S A_G / (m g dt²)) Δq ≤ b − n·(c_k + α v_k + S L_k / (m g dt)).

    The coefficients are large: the rows bound how much the CoM's per-frame displacement
    and the momentum may change from one frame to the next, i.e. the accelerations, to
    what the feet can resist. When the ZMP of "stop now" is already outside an edge
    (after a push), that row asks only not to move it further out (upper = max(·, 0)),
    so that Δq = 0 stays feasible. Vertical CoM acceleration is neglected (the feet rows
    keep the robot's height nearly constant).

    Args:
        root_body: the robot's root body id. sole_geoms: its sole box geom ids.
        margin: [m]. num_rows: fixed row count (two rectangles give at most 8 edges).
        angular_momentum: include the L̇ term (False: the cart-table model alone).
    """

    def __init__(self, model: mujoco.MjModel, root_body: int, sole_geoms: list[int],
                 margin: float = 0.005, num_rows: int = 8, angular_momentum: bool = True):
        self.model = model
        self.root_body = root_body
        self.sole_geoms = list(sole_geoms)
        self.margin = float(margin)
        self.num_rows = num_rows
        self.angular_momentum = angular_momentum
        self.mass = float(model.body_subtreemass[root_body])
        self._jac = np.zeros((3, model.nv))
        self._angmom = np.zeros((3, model.nv))
        self._velocity = np.zeros(model.nv)
        self.previous_qpos: np.ndarray | None = None
        self.previous_com: np.ndarray | None = None
        self.predicted: np.ndarray | None = None  # ZMP (2,) [m] of Δq = 0 this frame
        self.height = 0.0  # z_c [m] this frame

    def zmp_matrix(self, dt: float) -> np.ndarray:
        """∂p/∂Δq (2, nv) of the last :meth:`compute_rows` call's configuration."""
        alpha = self.height / (GRAVITY * dt * dt)
        M = alpha * self._jac[:2]
        if self.angular_momentum:
            M = M + np.array([self._angmom[1], -self._angmom[0]]) / (self.mass * GRAVITY * dt * dt)
        return -M

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        model, data = self.model, configuration.data
        hull = support_polygon(model, data, self.sole_geoms)
        normals, offsets = polygon_halfplanes(hull, self.margin)
        mujoco.mj_jacSubtreeCom(model, data, self._jac, self.root_body)
        com = data.subtree_com[self.root_body].copy()
        sole_z = float(np.mean(data.geom_xpos[self.sole_geoms, 2] - model.geom_size[self.sole_geoms, 2]))
        self.height = max(float(com[2]) - sole_z, 1e-3)
        alpha = self.height / (GRAVITY * dt * dt)
        q = np.asarray(configuration.q)
        v = np.zeros(2) if self.previous_com is None else com[:2] - self.previous_com
        predicted = com[:2] + alpha * v
        if self.angular_momentum:
            mujoco.mj_angmomMat(model, data, self._angmom, self.root_body)
            if self.previous_qpos is not None:
                mujoco.mj_differentiatePos(model, self._velocity, dt, self.previous_qpos, q)
                L = self._angmom @ self._velocity
                predicted = predicted + np.array([L[1], -L[0]]) / (self.mass * GRAVITY * dt)
        self.previous_com = com[:2].copy()
        self.previous_qpos = q.copy()
        self.predicted = predicted
        m = min(len(normals), self.num_rows)
        C = np.zeros((self.num_rows, model.nv))
        lower = np.full(self.num_rows, -np.inf)
        upper = np.full(self.num_rows, np.inf)
        C[:m] = normals[:m] @ self.zmp_matrix(dt)
        upper[:m] = np.maximum(offsets[:m] - normals[:m] @ predicted, 0.0)
        return Rows(C, lower, upper)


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
    than ``min_distance`` may not get any closer; it is pushed apart by the soft rows of
    :attr:`separation` (C, wanted displacement [m]), so that Δq = 0 always satisfies the
    limit and the QP stays feasible even when a limb is pinched between two others.
    (mink's CollisionAvoidanceLimit divides its bound by dt, a velocity form; here Δq is
    a displacement, so the bound is a distance.)

    Args:
        geoms1, geoms2: every geom of the first set is paired with every geom of the second
            (two robots); ``pairs`` (k, 2) gives the pairs explicitly instead (see
            :meth:`within_robot`).
        moving: whether each side can move (a side with Δq = 0 needs no Jacobians).
    """

    def __init__(self, model: mujoco.MjModel, geoms1: list[int] = (), geoms2: list[int] = (),
                 min_distance: float = 0.005, detection_distance: float = 0.04,
                 num_rows: int = 24, recovery: float = 0.005, moving: tuple[bool, bool] = (True, True),
                 pairs: np.ndarray | None = None):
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
        self._near = np.zeros(len(self.pairs), dtype=np.int64)
        self.distances = np.zeros(0)
        self.separation: tuple[np.ndarray, np.ndarray] = (np.zeros((0, model.nv)), np.zeros(0))
        self.slots = RowSlots(num_rows)
        self.contact: ContactApproach | None = None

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

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        model, data = self.model, configuration.data
        C = np.zeros((self.num_rows, model.nv))
        lower = np.full(self.num_rows, -np.inf)
        upper = np.full(self.num_rows, np.inf)
        near = self.nearby_pairs(data)
        dist = np.empty(len(near))
        fromto = np.empty((len(near), 6))
        for k, (g1, g2) in enumerate(self.pairs[near].tolist()):
            dist[k] = mujoco.mj_geomDistance(model, data, g1, g2, self.detection_distance, fromto[k])
        order = np.argsort(dist)
        order = order[dist[order] < self.detection_distance][: self.num_rows]
        self.distances = dist[order]
        k = len(order)
        rows = np.array(self.slots.assign(near[order].tolist()), dtype=np.int64)
        if k:
            fill_distance_rows(model, data, self.pairs[near[order]], fromto[order], self.distances, self.moving,
                               rows, self.min_distance, C, lower)
        close = self.distances < self.min_distance
        if self.contact is not None:
            close &= self.contact.adjust(self.pairs[near[order]], self.distances, rows, C, lower)
            self.contact.approach_onto(data, self.moving)
        close = np.flatnonzero(close)
        wanted = np.minimum(self.min_distance - self.distances[close], self.recovery)
        self.separation = (C[rows[close]].copy(), wanted)
        return Rows(C, lower, upper)


def fill_distance_rows(model: mujoco.MjModel, data: mujoco.MjData, pairs: np.ndarray, fromto: np.ndarray,
                       distances: np.ndarray, moving: tuple[bool, bool], rows: np.ndarray, min_distance: float,
                       C: np.ndarray, lower: np.ndarray) -> None:
    """Fill C[rows[i]] = n·(J_p2 − J_p1) (the distance's derivative) and lower[rows[i]] =
    min(min_distance − d_i, 0) for geom pairs (k, 2) with their mj_geomDistance results
    (fromto (k, 6), distances (k,) [m]); ``moving``: whether each side's Δq can be non-zero."""
    k = len(pairs)
    g1, g2 = pairs[:, 0], pairs[:, 1]
    b1, b2 = model.geom_bodyid[g1], model.geom_bodyid[g2]
    # one mj_jacBody per distinct body that moves (slot of each pair's body in ``jac``)
    sides = [b for b, moves in ((b1, moving[0]), (b2, moving[1])) if moves]
    bodies, inverse = np.unique(np.concatenate(sides), return_inverse=True) if sides else (np.zeros(0, np.int64), None)
    slot1 = inverse[:k] if moving[0] else np.zeros(k, dtype=np.int64)
    slot2 = (inverse[k:] if moving[0] else inverse[:k]) if moving[1] else np.zeros(k, dtype=np.int64)
    jac = np.zeros((max(len(bodies), 1), 6, model.nv))
    for i, b in enumerate(bodies.tolist()):
        mujoco.mj_jacBody(model, data, jac[i, :3], jac[i, 3:], b)
    _distance_rows(fromto, distances, data.geom_xpos[g1], data.geom_xpos[g2], data.xpos[b1], data.xpos[b2],
                   jac, slot1.astype(np.int64, copy=False), slot2.astype(np.int64, copy=False),
                   moving[0], moving[1], rows, min_distance, C, lower)


class ContactApproach:
    """Turns the clearance of chosen geom pairs of a :class:`RobotDistanceLimit` into an
    approach: a holder's geoms close onto the partner and press into it by a depth δ.

    While :attr:`depth` is set (δ ≥ 0 [m], from a
    :class:`~topo_nao.contact.SqueezeRegulator`), for every selected pair with a holding
    geom (on either side: in a mutual hold both robots hold):

    - the clearance row becomes n·(J_p2 − J_p1) Δq ≥ min(−δ_a − d, 0) with
      δ_a = min(δ + slack, δ_max): the planned configuration may reach up to δ_a into the
      partner (the physics stops the arm at the surface; the servo error is the squeeze),
      so a falling δ pulls every holding geom back out; such pairs get no push-apart
      unless deeper than δ_a;
    - per limb of the holder (the bodies below one child of its root), the closest such
      pair gets a soft row asking d + n·(J_p2 − J_p1) Δq = −δ, at most ``step`` [m] per
      frame: :attr:`approach` (C (k, nv), wanted (k,)), weighed by the controller.

    With ``onto`` (holding geom, partner geom) pairs, the approach rows close each limb onto
    the closest of those instead (e.g. a neck hold closes onto the head's underside), from
    up to ``reach`` [m] away. Every other pair keeps its clearance. With :attr:`depth` None
    (before the hold closes) nothing changes.

    Args:
        model: the scene's MjModel. holding_geoms: the holder's geoms that may touch.
        max_depth: δ_max [m]. step: largest approach per frame [m].
        slack: how much deeper than δ [m] a holding geom may be planned.
    """

    def __init__(self, model: mujoco.MjModel, holding_geoms, max_depth: float, step: float = 0.002,
                 slack: float = 0.002, onto: np.ndarray | None = None, reach: float = 0.25):
        self.model = model
        self.onto = None if onto is None else np.array(onto, dtype=np.int64).reshape(-1, 2)
        self.reach = float(reach)
        self.holding = np.zeros(model.ngeom, dtype=bool)
        self.holding[np.asarray(list(holding_geoms), dtype=np.int64)] = True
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
        self.depth: float | None = None
        self.approach: tuple[np.ndarray, np.ndarray] = (np.zeros((0, model.nv)), np.zeros(0))
        self.closest: dict[int, float] = {}

    def adjust(self, pairs: np.ndarray, distances: np.ndarray, rows: np.ndarray,
               C: np.ndarray, lower: np.ndarray) -> np.ndarray:
        """Relax the holding pairs' rows in place; returns which selected pairs keep the
        push-apart (bool (k,)). pairs (k, 2) geom ids, distances (k,) [m], rows (k,)."""
        self.approach = (np.zeros((0, C.shape[1])), np.zeros(0))
        self.closest = {}
        keep = np.ones(len(distances), dtype=bool)
        if self.depth is None:
            return keep
        first = self.holding[pairs[:, 0]]
        holding = first | self.holding[pairs[:, 1]]
        if not holding.any():
            return keep
        sel = np.flatnonzero(holding)
        allowed = min(self.depth + self.slack, self.max_depth)
        lower[rows[sel]] = np.minimum(-allowed - distances[sel], 0.0)
        keep[sel] = distances[sel] < -allowed
        # distances are sorted: the first of a limb is its closest (limbs in order of first appearance)
        limbs = np.where(first[sel], self.limb[pairs[sel, 0]], self.limb[pairs[sel, 1]])
        firsts = np.sort(np.unique(limbs, return_index=True)[1])
        picked = sel[firsts].astype(np.int64)
        self.closest = {int(limb): float(d) for limb, d in zip(limbs[firsts].tolist(), distances[picked].tolist())}
        if self.onto is None:
            wanted = np.clip(-self.depth - distances[picked], -self.step, self.step)
            self.approach = (C[rows[picked]].copy(), wanted)
        return keep

    def approach_onto(self, data: mujoco.MjData, moving: tuple[bool, bool]) -> None:
        """With explicit ``onto`` pairs (holding geom, partner geom) (k, 2): the approach
        rows close each limb onto its closest ``onto`` geom, wherever it is within
        ``reach`` [m] (not only among the distance rows' closest pairs)."""
        if self.onto is None or self.depth is None or not len(self.onto):
            return
        model = self.model
        fromto = np.zeros((len(self.onto), 6))
        dist = np.array([mujoco.mj_geomDistance(model, data, int(g1), int(g2), self.reach, fromto[i])
                         for i, (g1, g2) in enumerate(self.onto.tolist())])
        best: dict[int, int] = {}
        for i in np.argsort(dist).tolist():
            limb = int(self.limb[self.onto[i, 0]] if self.holding[self.onto[i, 0]] else self.limb[self.onto[i, 1]])
            if dist[i] < self.reach and limb not in best:
                best[limb] = i
        picked = np.array(list(best.values()), dtype=np.int64)
        C = np.zeros((len(picked), model.nv))
        if len(picked):
            fill_distance_rows(model, data, self.onto[picked], fromto[picked], dist[picked], moving,
                               np.arange(len(picked)), 0.0, C, np.zeros(len(picked)))
        wanted = np.clip(-self.depth - dist[picked], -self.step, self.step)
        self.approach = (C, wanted)
        self.closest = {limb: float(dist[i]) for limb, i in best.items()}


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels of this module, so that the first
    control frame is not the one paying for it."""
    z = np.zeros((1, 3))
    _hull_kernel(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros((6, 2)))
    _spheres_within(np.zeros((2, 3)), np.array([[0, 1]], dtype=np.int64), np.ones(1), 0.04, np.zeros(1, np.int64))
    _distance_rows(np.zeros((1, 6)), np.ones(1), z, z, z, z, np.zeros((1, 6, 1)), np.zeros(1, np.int64),
                   np.zeros(1, np.int64), True, True, np.zeros(1, np.int64), 0.005, np.zeros((1, 1)), np.zeros(1))


@njit(cache=True)
def _spheres_within(xpos, pairs, rsum, threshold, out):  # pragma: no cover - compiled
    """Write into ``out`` the indices k (ascending) of the geom pairs (K, 2) whose bounding
    spheres are closer than ``threshold`` [m]: |x_a − x_b| − (r_a + r_b) < threshold
    (xpos (ngeom, 3) [m], rsum (K,) [m]); returns how many."""
    n = 0
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = xpos[a, 0] - xpos[b, 0], xpos[a, 1] - xpos[b, 1], xpos[a, 2] - xpos[b, 2]
        if np.sqrt(dx * dx + dy * dy + dz * dz) - rsum[k] < threshold:
            out[n] = k
            n += 1
    return n


@njit(cache=True)
def _distance_rows(fromto, dist, geom1_pos, geom2_pos, body1_pos, body2_pos, jac, jac1, jac2,
                   move1, move2, rows, min_distance, C, lower):  # pragma: no cover - compiled
    """Fill C[rows[i]] = n·(J_p2 − J_p1) and lower[rows[i]] = min(d_min − d, 0) for the k
    selected pairs. n: unit normal from nearest point p1 to p2 (geom centres when they
    touch; flipped when penetrating). With body Jacobians (J_v, J_ω) at the body origin x,
    n·J_p = n·J_v + ((p − x) × n)·J_ω. jac (m, 6, nv), jac1/jac2 (k,): body rows of jac."""
    nv = C.shape[1]
    for i in range(fromto.shape[0]):
        n = fromto[i, 3:6] - fromto[i, 0:3]
        norm = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if norm < 1e-9:
            n = geom2_pos[i] - geom1_pos[i]
            norm = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        n = n / max(norm, 1e-12)
        if dist[i] < 0:
            n = -n
        row = np.zeros(nv)
        for side in range(2):
            if side == 0 and not move2 or side == 1 and not move1:
                continue
            sign = 1.0 if side == 0 else -1.0
            p = fromto[i, 3:6] if side == 0 else fromto[i, 0:3]
            r = p - (body2_pos[i] if side == 0 else body1_pos[i])
            b = jac2[i] if side == 0 else jac1[i]
            c = np.empty(6)
            c[0:3] = n
            c[3] = r[1] * n[2] - r[2] * n[1]
            c[4] = r[2] * n[0] - r[0] * n[2]
            c[5] = r[0] * n[1] - r[1] * n[0]
            for a in range(6):
                coefficient = sign * c[a]
                for v in range(nv):
                    row[v] += coefficient * jac[b, a, v]
        C[rows[i]] = row
        lower[rows[i]] = min(min_distance - dist[i], 0.0)


# ----------------------------------------------------------------------------- joints


def joint_box(model: mujoco.MjModel, q: np.ndarray, dt: float, vmax_by_dof: np.ndarray,
              dof_limited: np.ndarray, dof_range: np.ndarray, frozen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on Δq (nv,) from joint ranges and velocity limits.

    Args:
        q: configuration (nq,). dt: step [s].
        vmax_by_dof: velocity limit per dof [rad/s] (inf where none).
        dof_limited: bool (nv,), the dof's joint has a range; dof_range: (nv, 2) [rad].
        frozen: bool (nv,), dofs that must not move (Δq = 0).

    Returns:
        (lower, upper), each (nv,): max(q_min − q, −vmax dt) ≤ Δq ≤ min(q_max − q, vmax dt);
        a joint already outside its range may move back but not further out.
    """
    lower = -vmax_by_dof * dt
    upper = vmax_by_dof * dt
    qd = q[model.jnt_qposadr[model.dof_jntid]]
    lim = dof_limited
    lower[lim] = np.maximum(lower[lim], np.minimum(dof_range[lim, 0] - qd[lim], 0.0))
    upper[lim] = np.minimum(upper[lim], np.maximum(dof_range[lim, 1] - qd[lim], 0.0))
    lower[frozen] = 0.0
    upper[frozen] = 0.0
    return lower, upper


def coupling_rows(model: mujoco.MjModel, q: np.ndarray, joint_pairs: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows A Δq = b making joint j2 follow joint j1 (q_j2 = q_j1), also
    correcting any present mismatch. joint_pairs: (j1, j2) joint ids; returns A (k, nv), b (k,)."""
    A = np.zeros((len(joint_pairs), model.nv))
    b = np.zeros(len(joint_pairs))
    for k, (j1, j2) in enumerate(joint_pairs):
        A[k, model.jnt_dofadr[j2]] = 1.0
        A[k, model.jnt_dofadr[j1]] = -1.0
        b[k] = q[model.jnt_qposadr[j1]] - q[model.jnt_qposadr[j2]]
    return A, b
