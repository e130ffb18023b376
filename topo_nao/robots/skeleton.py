"""Robot skeletons as trees of line segments between model sites, and their paths.

Each robot's skeleton (paper §II.C, Fig. 6) is a tree whose nodes are skeleton sites of
the MJCF model and whose edges are straight segments. A *path* joins two end effectors
through the tree. Path names are ``"<from>-<to>"`` with end-effector names, e.g.
``l_hand-r_hand`` (left hand tip → right hand tip, through both arms and the neck) or
``head-l_foot``; the order gives the direction of the path (reversing it flips the sign of
its writhe). A Nao has 5 end effectors (head, l_hand, r_hand, l_foot, r_foot) and so the
10 paths of Fig. 6, each in two directions; a strand has one path, ``base-tip``.

The trees and their paths are plain data in :mod:`topo_nao.robots.trees` (re-exported
here); :class:`SkeletonPoints` reads the node positions of every robot and their position
Jacobians from MjData in one batched pass per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots.native import data_pointer, jac_site, model_pointer
from topo_nao.errors import ModelError
from topo_nao.robots import index
from topo_nao.robots.trees import (  # noqa: F401 - the trees live there, re-exported here
    MAX_SUBDIVIDE, NAO_TREE, STRAND_LINKS, STRAND_TREE, TREES, PathInTree, SkeletonTree, subdivided_tree,
)


@dataclass(frozen=True)
class RobotSkeleton:
    """Where one robot's tree sits in the global node and edge arrays of SkeletonPoints.

    Attributes:
        name: robot prefix (``a``).
        tree: its SkeletonTree.
        node_offset: index of its first node in ``SkeletonPoints.points``.
        edge_offset: index of its first edge in ``SkeletonPoints.edge_starts``.
    """

    name: str
    tree: SkeletonTree
    node_offset: int
    edge_offset: int

    def node_index(self, site: str) -> int:
        """Global node index of one of this robot's sites (``l_hand_tip``)."""
        return self.node_offset + self.tree.nodes.index(site)


class SkeletonPoints:
    """Node positions and position Jacobians of every robot's skeleton, read from MjData.

    Args:
        model: the scene's MjModel; each robot's sites are named ``"<robot>/<node>"``.
        robots: robot name → model kind (``{"a": "nao", "b": "nao"}``) or its SkeletonTree
            (:func:`subdivided_tree`; interpolated nodes are computed from their sites).

    After :meth:`update`, ``points`` (N, 3) [m] holds all nodes of all robots, robot by
    robot in tree order, and ``jacobians`` (N, 3, nv) their position Jacobians ∂p/∂v
    (MuJoCo's tangent-space velocities). ``edge_starts``/``edge_ends`` (E,) index the
    nodes of every segment (parent → child).
    """

    def __init__(self, model: mujoco.MjModel, robots: dict[str, str]):
        self.model = model
        self.robots: dict[str, RobotSkeleton] = {}
        site_ids: list[int] = []
        starts: list[int] = []
        ends: list[int] = []
        site_nodes: list[int] = []
        interp: list[tuple[int, int, int, float]] = []
        for name, kind in robots.items():
            tree = kind if isinstance(kind, SkeletonTree) else TREES[kind]
            kind = tree.kind
            rs = RobotSkeleton(name, tree, len(site_ids), len(starts))
            self.robots[name] = rs
            virtual = {v: (a, b, t) for v, a, b, t in tree.interpolated}
            for k, node in enumerate(tree.nodes):
                if k in virtual:
                    a, b, t = virtual[k]
                    interp.append((rs.node_offset + k, rs.node_offset + a, rs.node_offset + b, t))
                    site_ids.append(site_ids[rs.node_offset + a])  # placeholder, overwritten
                    continue
                sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, index.scoped(name, node))
                if sid < 0:
                    raise ModelError(f"the model has no skeleton site '{index.scoped(name, node)}' (robot {name}, kind {kind})")
                site_ids.append(sid)
                site_nodes.append(rs.node_offset + k)
            for parent, child in tree.edges:
                starts.append(rs.node_offset + parent)
                ends.append(rs.node_offset + child)
        self.site_ids = np.array(site_ids, dtype=np.int64)
        self.edge_starts = np.array(starts, dtype=np.int64)
        self.edge_ends = np.array(ends, dtype=np.int64)
        self.points = np.zeros((len(site_ids), 3))
        self.jacobians = np.zeros((len(site_ids), 3, model.nv))
        self._site_node = np.zeros(len(site_ids), dtype=bool)
        self._site_node[site_nodes] = True
        self._interp_nodes = np.array([v for v, _, _, _ in interp], dtype=np.int64)
        self._interp_from = np.array([a for _, a, _, _ in interp], dtype=np.int64)
        self._interp_to = np.array([b for _, _, b, _ in interp], dtype=np.int64)
        self._interp_t = np.array([t for _, _, _, t in interp], dtype=float)
        self._jacobian_nodes: dict[tuple[str, ...] | None, np.ndarray] = {}

    @property
    def num_nodes(self) -> int:
        return len(self.site_ids)

    def update(self, data: mujoco.MjData, jacobians: bool = True,
               robots: tuple[str, ...] | None = None) -> None:
        """Read node positions (and Jacobians) from ``data``.

        ``data`` must have current kinematics (mj_kinematics and mj_comPos, as after
        mj_forward or mink's Configuration.update). ``robots`` restricts the Jacobians to
        those robots (the others' rows keep their previous values; use it for robots
        whose Δq is fixed to zero).
        """
        iv, t = self._interp_nodes, self._interp_t
        _gather_points(data.site_xpos, self.site_ids, iv, self._interp_from, self._interp_to, t, self.points)
        if not jacobians:
            return
        key = None if robots is None else tuple(robots)
        nodes = self._jacobian_nodes.get(key)
        if nodes is None:  # the site nodes of the robots asked for
            nodes = np.array([rs.node_offset + k for name, rs in self.robots.items()
                              if robots is None or name in robots for k in range(len(rs.tree.nodes))
                              if self._site_node[rs.node_offset + k]], dtype=np.int64)
            self._jacobian_nodes[key] = nodes
        _site_jacobians(model_pointer(self.model), data_pointer(data), self.site_ids, nodes, self.jacobians)  # noqa: SLF001
        if len(iv):
            _interpolate_rows(self.jacobians, iv, self._interp_from, self._interp_to, t)

    def path_nodes(self, robot: str, path: str) -> np.ndarray:
        """Global node indices along a path of a robot, shape (n+1,)."""
        rs = self.robots[robot]
        return rs.node_offset + np.array(rs.tree.path(path).nodes, dtype=np.int64)

    def path_points(self, robot: str, path: str) -> np.ndarray:
        """Points of a path (n+1, 3) [m] as of the last update."""
        return self.points[self.path_nodes(robot, path)]

    def path_jacobians(self, robot: str, path: str) -> np.ndarray:
        """Position Jacobians of a path's points (n+1, 3, nv) as of the last update."""
        return self.jacobians[self.path_nodes(robot, path)]

    def robot_edges(self, robot: str) -> np.ndarray:
        """Global edge indices of one robot's segments, shape (E_robot,)."""
        rs = self.robots[robot]
        return rs.edge_offset + np.arange(len(rs.tree.edges))

    def path_edges(self, robot: str, path: str) -> tuple[np.ndarray, np.ndarray]:
        """(global edge indices (n,), orientation signs (n,)) of a robot's path."""
        rs = self.robots[robot]
        p = rs.tree.path(path)
        return rs.edge_offset + np.array(p.edges, dtype=np.int64), np.array(p.signs, dtype=float)


def warm_up() -> None:
    """Compile (or load from numba's cache) the point and Jacobian kernels of
    :meth:`SkeletonPoints.update` with its argument types (the site Jacobians apart: they
    need a model)."""
    ints, t = np.zeros(1, dtype=np.int64), np.full(1, 0.5)
    _gather_points(np.zeros((1, 3)), ints, ints, ints, ints, t, np.zeros((1, 3)))
    _interpolate_rows(np.zeros((1, 3, 1)), ints, ints, ints, t)


@njit(cache=True)
def _gather_points(site_xpos, site_ids, nodes, start, end, t, points):  # pragma: no cover - compiled
    """points[k] = site_xpos[site_ids[k]] (N, 3) [m], then each interpolated node
    points[nodes[i]] = (1 − t[i]) points[start[i]] + t[i] points[end[i]] (in order)."""
    for k in range(site_ids.shape[0]):
        for ax in range(3):
            points[k, ax] = site_xpos[site_ids[k], ax]
    _interpolate_points(points, nodes, start, end, t)


@njit(cache=True)
def _interpolate_points(points, nodes, start, end, t):  # pragma: no cover - compiled
    """points[nodes[i]] = (1 − t[i]) points[start[i]] + t[i] points[end[i]] (N, 3), every
    right-hand side read before any node is written (as numpy's fancy assignment)."""
    n = nodes.shape[0]
    new = np.empty((n, 3))
    for i in range(n):
        w0, w1 = 1.0 - t[i], t[i]
        for ax in range(3):
            new[i, ax] = w0 * points[start[i], ax] + w1 * points[end[i], ax]
    for i in range(n):
        for ax in range(3):
            points[nodes[i], ax] = new[i, ax]


@njit(cache=True)
def _interpolate_rows(jacobians, nodes, start, end, t):  # pragma: no cover - compiled
    """jacobians[nodes[i]] = (1 − t[i]) jacobians[start[i]] + t[i] jacobians[end[i]]
    (N, 3, nv), every right-hand side read before any node is written."""
    n, nv = nodes.shape[0], jacobians.shape[2]
    new = np.empty((n, 3, nv))
    for i in range(n):
        w0, w1 = 1.0 - t[i], t[i]
        for ax in range(3):
            for v in range(nv):
                new[i, ax, v] = w0 * jacobians[start[i], ax, v] + w1 * jacobians[end[i], ax, v]
    for i in range(n):
        for ax in range(3):
            for v in range(nv):
                jacobians[nodes[i], ax, v] = new[i, ax, v]


@njit(cache=True)
def _site_jacobians(m, d, site_ids, nodes, jacobians):  # pragma: no cover - compiled
    """mj_jacSite's position Jacobian (3, nv) of the site of each node in ``nodes`` into
    ``jacobians[node]`` (m, d: the mjModel* and mjData* addresses)."""
    for i in range(nodes.shape[0]):
        node = nodes[i]
        jac_site(m, d, jacobians[node].ctypes.data, 0, site_ids[node])
