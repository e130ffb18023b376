"""The writhe state of one configuration (:class:`TreeWrithe`): the skeleton points and
Jacobians of every robot, the all-segments GLI matrices between two robots' trees (paper
§II.C) and, entry by entry on demand, their Jacobians (:func:`_entry_row`). The writhe
task and the σ bounds (:mod:`topo_nao.control.tasks.writhe`) and the observer read it."""

from __future__ import annotations

import mujoco
import numpy as np

from topo_nao import topology
from topo_nao.compiled import njit
from topo_nao.robots import index
from topo_nao.robots.index import robot_pairs
from topo_nao.robots.skeleton import SkeletonPoints
from topo_nao.topology import tree_pair_gradient


class TreeWrithe:
    """Skeleton points, point Jacobians and all-segments GLI matrices of one configuration.

    Args:
        model: the scene's MjModel.
        robots: robot name → model kind or SkeletonTree (see SkeletonPoints).
        moving: robots whose Δq may be non-zero (their point Jacobians are computed);
            default all.
        self_pairs: robots whose own tree is also paired with itself (for path pairs
            within one robot, e.g. an arm around its own leg).
        gradients: keep :attr:`gli_grad` (False: the values alone: an observer that never
            takes Jacobians).
        only_paths: path pairs (robot1, path1, robot2, path2): each update computes only
            their segment pairs' GLIs (the same entries, bit for bit, as the whole
            matrices'), for a reader of :meth:`path_pair_matrix` alone (no
            :meth:`robot_pair_matrix`, no gradients). Default: every segment pair.

    For every pair of different robots (r1, r2) in ``robots`` order (and every self pair), :attr:`gli` holds the matrix
    (E_r1, E_r2) of GLIs of every segment of r1 with every segment of r2 and
    :attr:`gli_grad` (E_r1, E_r2, 4, 3) its gradients with respect to the segments'
    endpoints (start, end of r1's segment, start, end of r2's). The values are computed for
    every segment pair at each update (:func:`topology.tree_gli_matrix_into`), a gradient
    only when a row first asks for it (:func:`_entry_row`, :func:`topology.tree_pair_gradient`:
    the bits of :func:`topology.gli_matrix_and_gradient`'s): the rows use a few dozen of
    the hundreds of entries. :attr:`gli_grad_ready` (E_r1, E_r2) bool says which entries
    of :attr:`gli_grad` are current.
    """

    def __init__(self, model: mujoco.MjModel, robots: dict, moving: tuple[str, ...] | None = None,
                 self_pairs: tuple[str, ...] = (), gradients: bool = True,
                 only_paths: tuple[tuple[str, str, str, str], ...] | None = None):
        if only_paths is not None and gradients:
            raise ValueError("only_paths computes GLI values alone: pass gradients=False")
        self.model = model
        self.gradients = gradients  # False: GLI values only (an observer), gli_grad is empty
        self.skeleton = SkeletonPoints(model, robots)
        self.moving = tuple(robots) if moving is None else tuple(moving)
        names = list(robots)
        self.robot_pairs = robot_pairs(names)
        self.robot_pairs += [(r, r) for r in self_pairs]
        self.gli: dict[tuple[str, str], np.ndarray] = {}
        self.gli_grad: dict[tuple[str, str], np.ndarray] = {}
        self.gli_grad_ready: dict[tuple[str, str], np.ndarray] = {}
        self._edges = {r: self.skeleton.robot_edges(r) for r in robots}
        # (E_r, 2) start and end point of each of a robot's tree edges (local index)
        self._edge_nodes = {r: np.ascontiguousarray(np.stack([self.skeleton.edge_starts[e], self.skeleton.edge_ends[e]],
                                                             axis=1), dtype=np.int64)
                            for r, e in self._edges.items()}
        if gradients:  # buffers, filled on demand (gli_grad_ready)
            for r1, r2 in self.robot_pairs:
                n1, n2 = len(self._edges[r1]), len(self._edges[r2])
                self.gli_grad[(r1, r2)] = np.zeros((n1, n2, 4, 3))
                self.gli_grad_ready[(r1, r2)] = np.zeros((n1, n2), dtype=bool)
        self._pair_cache: dict = {}
        self._matrix_index: dict = {}  # path pair → flat indices (n1, n2) into its stored GLI matrix
        self.moving_nodes = np.zeros(self.skeleton.num_nodes, dtype=bool)
        """Whether each skeleton point belongs to a moving robot (its Jacobian is computed)."""
        for r in self.moving:
            rs = self.skeleton.robots[r]
            self.moving_nodes[rs.node_offset:rs.node_offset + len(rs.tree.nodes)] = True
        dofs = [d for d in range(model.nv) if index.robot_of(model.joint(int(model.dof_jntid[d])).name) in self.moving]
        self.moving_columns = (min(dofs), max(dofs) + 1) if dofs else (0, 0)
        """[first, end) of the dofs the moving robots' points depend on: the other columns of
        the entry Jacobians are zero."""
        self._qpos: bytes | None = None  # the qpos of the last update, as bytes
        self.only_paths = None if only_paths is None else tuple(only_paths)
        self._path_gli: dict = {}
        """With ``only_paths``: path pair → (its segments' start and end nodes as stored,
        (n, 2) twice: robot2's first when the robots are stored the other way round, its
        GLI buffer, whether swapped)."""
        stored = set(self.robot_pairs)
        for r1, p1, r2, p2 in self.only_paths or ():
            l1, l2, *_ = self._pair_index(r1, p1, r2, p2)
            swapped = (r1, r2) not in stored
            if swapped and (r2, r1) not in stored:
                raise ValueError(f"only_paths: no matrix of robots {r1!r} and {r2!r} (a self pair needs self_pairs)")
            first, second = (self._edge_nodes[r2][l2], self._edge_nodes[r1][l1]) if swapped else \
                (self._edge_nodes[r1][l1], self._edge_nodes[r2][l2])
            first, second = np.ascontiguousarray(first), np.ascontiguousarray(second)
            self._path_gli[(r1, p1, r2, p2)] = (first, second, np.empty((len(first), len(second))), swapped)

    def update(self, data: mujoco.MjData, force: bool = False) -> None:
        """Recompute for the kinematics in ``data`` (skipped when its qpos has not changed).

        ``data`` needs current kinematics (mj_kinematics and mj_comPos, as after
        mj_forward, mj_step or mink's Configuration.update).
        """
        q = data.qpos.tobytes()  # the bits: cheaper to compare than np.array_equal
        if not force and q == self._qpos:
            return
        self._qpos = q
        sk = self.skeleton
        sk.update(data, jacobians=bool(self.moving), robots=self.moving)
        pts = sk.points
        if self.only_paths is not None:  # the listed path pairs' entries alone
            for first, second, G, _ in self._path_gli.values():
                topology.tree_gli_matrix_into(pts, first, second, G)
            return
        for r1, r2 in self.robot_pairs:
            en1, en2 = self._edge_nodes[r1], self._edge_nodes[r2]
            G = np.empty((len(en1), len(en2)))  # a new matrix each update: callers may keep the last
            topology.tree_gli_matrix_into(pts, en1, en2, G)
            self.gli[(r1, r2)] = G
            if self.gradients:
                self.gli_grad_ready[(r1, r2)].fill(False)

    def _oriented(self, r1: str, r2: str) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, bool]:
        """(GLI matrix, gradient buffer, its ready mask, swapped) as stored for the robots."""
        key, swapped = ((r1, r2), False) if (r1, r2) in self.gli else ((r2, r1), True)
        return self.gli[key], self.gli_grad.get(key), self.gli_grad_ready.get(key), swapped

    def robot_pair_matrix(self, robot1: str, robot2: str) -> np.ndarray:
        """All-segments GLI matrix (E_robot1, E_robot2), tree edges oriented parent → child."""
        if self.only_paths is not None:
            raise RuntimeError("this TreeWrithe computes only its path pairs (only_paths): no robot-pair matrix")
        G, _, _, swapped = self._oriented(robot1, robot2)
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
        key = (robot1, path1, robot2, path2)
        if self.only_paths is not None:
            _, _, G, swapped = self._path_gli[key]
            return signs * (G.T if swapped else G)
        G, _, _, swapped = self._oriented(robot1, robot2)
        flat = self._matrix_index.get(key)
        if flat is None:  # where each entry lies in the stored matrix, flattened: G[ix_(l1, l2)]
            flat = l2[None, :] * G.shape[1] + l1[:, None] if swapped else l1[:, None] * G.shape[1] + l2[None, :]
            self._matrix_index[key] = flat
        return signs * G.take(flat)  # np.take's method, without its Python layer

    def entry_jacobian(self, robot1: str, robot2: str, local1: np.ndarray, local2: np.ndarray,
                       nodes: np.ndarray | None = None) -> np.ndarray:
        """∂GLI/∂q (K, nv) of the entries (local1[k], local2[k]) of the (robot1, robot2) matrix.

        local1, local2: segment indices within each robot's tree, shape (K,). nodes: their
        skeleton points (K, 4), if already known (a path pair's are cached).
        """
        _, grad, ready, swapped = self._oriented(robot1, robot2)
        if nodes is None:  # (K, 4): start, end of robot1's segment, start, end of robot2's
            nodes = np.concatenate([self._edge_nodes[robot1][local1], self._edge_nodes[robot2][local2]], axis=1)
        out = np.empty((len(local1), self.model.nv))
        _entry_jacobian(grad, ready, self.skeleton.points, np.asarray(local1, dtype=np.int64),
                        np.asarray(local2, dtype=np.int64), swapped, nodes, self.skeleton.jacobians,
                        self.moving_nodes, self.moving_columns, _NO_SIGNS, out)
        return out

    def path_pair_jacobian(self, robot1: str, path1: str, robot2: str, path2: str) -> np.ndarray:
        """∂vec(T)/∂q (n1·n2, nv) of a path pair's writhe matrix (row-major vec)."""
        *_, flat1, flat2, flat_signs, nodes = self._pair_index(robot1, path1, robot2, path2)
        _, grad, ready, swapped = self._oriented(robot1, robot2)
        out = np.empty((len(flat1), self.model.nv))
        _entry_jacobian(grad, ready, self.skeleton.points, flat1, flat2, swapped, nodes, self.skeleton.jacobians,
                        self.moving_nodes, self.moving_columns, flat_signs[:, 0], out)
        return out


_NO_SIGNS = np.zeros(0)


@njit(cache=True)
def _entry_row(grad, ready, points, l1, l2, swapped, nodes, jacobians, moves, columns, sign,
               row):  # pragma: no cover - compiled
    """row (nv,) = sign · Σ_{a, c} ∂GLI/∂x_{a,c} J[nodes[a], c] for the entry (l1, l2) of a
    robot pair's GLI matrix: ``grad`` (E1, E2, 4, 3) (stored as (robot2, robot1) when
    ``swapped``: the endpoint blocks are swapped back), computed here from the skeleton
    ``points`` (N, 3) where ``ready`` (E1, E2) is still False; ``nodes`` (4,) its
    segments' skeleton points, ``jacobians`` (N, 3, nv), ``moves`` (N,) whether a point's
    robot moves (the others' zero Jacobians are skipped: the same sum), ``columns``
    (first, end) the only dofs those Jacobians depend on (the rest of the row is zero).
    ``row`` is over every dof (nv,) or over those columns alone (end − first,): the same
    values. Summed endpoint by endpoint, axis by axis (each element's terms in that order;
    the three axes of an endpoint in one pass over the row)."""
    lo, hi = columns
    base = 0 if row.shape[0] == jacobians.shape[2] else lo  # the dof of row[0]
    s1, s2 = (l2, l1) if swapped else (l1, l2)
    if not ready[s1, s2]:  # the stored pair's first segment: robot2's when swapped
        if swapped:
            tree_pair_gradient(points, nodes[2], nodes[3], nodes[0], nodes[1], grad[s1, s2])
        else:
            tree_pair_gradient(points, nodes[0], nodes[1], nodes[2], nodes[3], grad[s1, s2])
        ready[s1, s2] = True
    for v in range(row.shape[0]):
        row[v] = 0.0
    for a in range(4):
        node = nodes[a]
        if not moves[node]:  # a robot whose Δq is 0: its Jacobians are zero, never computed
            continue
        if swapped:
            w0, w1, w2 = grad[l2, l1, (a + 2) % 4, 0], grad[l2, l1, (a + 2) % 4, 1], grad[l2, l1, (a + 2) % 4, 2]
        else:
            w0, w1, w2 = grad[l1, l2, a, 0], grad[l1, l2, a, 1], grad[l1, l2, a, 2]
        jx, jy, jz = jacobians[node, 0], jacobians[node, 1], jacobians[node, 2]
        for v in range(lo, hi):
            row[v - base] = ((row[v - base] + w0 * jx[v]) + w1 * jy[v]) + w2 * jz[v]
    if sign != 1.0:
        for v in range(lo, hi):
            row[v - base] *= sign


@njit(cache=True)
def _entry_jacobian(grad, ready, points, local1, local2, swapped, nodes, jacobians, moves, columns, signs,
                    out):  # pragma: no cover - compiled
    """out[k] (K, nv): :func:`_entry_row` of the entries (local1[k], local2[k]) with their
    nodes (K, 4) and signs (K,) (empty: all +1)."""
    for k in range(local1.shape[0]):
        _entry_row(grad, ready, points, local1[k], local2[k], swapped, nodes[k], jacobians, moves, columns,
                   signs[k] if signs.shape[0] else 1.0, out[k])
