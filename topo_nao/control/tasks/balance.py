"""Balance rows: the CoM inside the support polygon, the centroidal angular momentum, the ZMP."""

from __future__ import annotations

import math

import mink
import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.control.tasks.rows import DoubleSidedLimit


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


@njit(cache=True)
def _support_halfplanes(geom_xpos, geom_xmat, geom_size, soles, margin, key, size, normals, offsets):  # pragma: no cover
    """:func:`support_polygon` and :func:`polygon_halfplanes` in one compiled pass, into
    ``normals`` (≥ 8k, 2) and ``offsets`` (≥ 8k,) for the k sole box geoms ``soles``;
    returns the number of edges m (−1: degenerate corners, use the Python functions).
    The feet rarely move: while no sole centre moved more than 1e-5 m from ``key``
    (k, 3), the last half-planes (``size[0]`` of them) stand; otherwise ``key`` and
    ``size`` are updated. Corners: x + R (±h_x, ±h_y, −h_z), rounded to 1e-12 as
    :func:`_convex_hull_2d` does."""
    moved = False
    for i in range(soles.shape[0]):
        for a in range(3):
            d = abs(geom_xpos[soles[i], a] - key[i, a])
            if not d <= 1e-5:  # NaN key: never computed
                moved = True
    if not moved:
        return size[0]
    k = 4 * soles.shape[0]
    corners = np.empty((k, 2))
    n = 0
    for i in range(soles.shape[0]):
        g = soles[i]
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                local0, local1, local2 = sx * geom_size[g, 0], sy * geom_size[g, 1], -geom_size[g, 2]
                for r in range(2):
                    corners[n, r] = geom_xpos[g, r] + (local0 * geom_xmat[g, 3 * r] + local1 * geom_xmat[g, 3 * r + 1]
                                                       + local2 * geom_xmat[g, 3 * r + 2])
                n += 1
    pts = np.empty((k, 2))
    np.round(corners, 12, pts)
    hull = np.empty((2 * k, 2))
    m = _hull_kernel(pts, hull)
    if m == 0:
        return -1
    for e in range(m):
        nxt = (e + 1) % m
        n0, n1 = hull[nxt, 1] - hull[e, 1], -(hull[nxt, 0] - hull[e, 0])
        norm = math.sqrt(n0 * n0 + n1 * n1)
        n0, n1 = n0 / norm, n1 / norm
        normals[e, 0], normals[e, 1] = n0, n1
        offsets[e] = (n0 * hull[e, 0] + n1 * hull[e, 1]) - margin
    for i in range(soles.shape[0]):
        for a in range(3):
            key[i, a] = geom_xpos[soles[i], a]
    size[0] = m
    return m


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


COM_RECOVERY_M = 0.001
"""How far [m] a CoM outside its shrunk support polygon is asked back in, per frame."""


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
        self._soles = np.array(self.sole_geoms, dtype=np.int64)
        # the sole positions the half-planes were computed for (NaN: never), and those
        self._hull_key = np.full((len(self._soles), 3), np.nan)
        # room for every edge the hull kernel can return (2 × the corners: a hull of
        # non-finite corners pops nothing), so that no input writes past them
        self._normals = np.zeros((8 * len(self._soles), 2))
        self._offsets = np.zeros(8 * len(self._soles))
        self._hull_size = np.zeros(1, dtype=np.int64)

    def set_soles(self, sole_geoms: list[int], margin: float) -> None:
        """The polygon of these sole geoms (one repeated: a single foot's) shrunk by
        ``margin`` [m] from the next frame (a stepping Nao on its stance foot)."""
        soles = np.array(sole_geoms, dtype=np.int64)
        if soles.shape != self._soles.shape:
            raise ValueError(f"{len(soles)} sole geoms; this limit has {len(self._soles)}")
        if not np.array_equal(soles, self._soles) or float(margin) != self.margin:
            self._soles = soles
            self.sole_geoms = soles.tolist()
            self._hull_key[:] = np.nan
            self.margin = float(margin)

    @property
    def halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        """The shrunk support polygon of the last frame: outward unit normals (m, 2) and
        offsets (m,) [m] (see :func:`polygon_halfplanes`)."""
        m = int(self._hull_size[0])
        return self._normals[:m], self._offsets[:m]

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
        data = configuration.data
        model = self.model
        m = _support_halfplanes(data.geom_xpos, data.geom_xmat, model.geom_size, self._soles, self.margin,
                                self._hull_key, self._hull_size, self._normals, self._offsets)
        if m < 0:  # the corners are degenerate (all equal): the Python hull's answer
            normals, offsets = polygon_halfplanes(support_polygon(model, data, self.sole_geoms), self.margin)
        else:
            normals, offsets = self._normals[:m], self._offsets[:m]
        mujoco.mj_jacSubtreeCom(self.model, data, self._jac, self.root_body)
        com = data.subtree_com[self.root_body, :2]
        m = min(len(normals), self.num_rows)
        first, end = self.column_range(model.nv)
        C[m:] = 0.0
        lower[:] = -np.inf
        upper[m:] = np.inf
        C[:m] = normals[:m] @ self._jac[:2, first:end]
        # If the CoM is already outside an edge, ask it back in by at most COM_RECOVERY_M a
        # frame: "no further out" alone lets a steady pull creep out by the rows'
        # linearisation error, a fraction of a millimetre a frame (tests/control).
        upper[:m] = np.maximum(offsets[:m] - normals[:m] @ com, -COM_RECOVERY_M)
        return self.num_rows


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
        self._angmom = np.zeros((3, model.nv))

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
        first, end = self.column_range(self.model.nv)
        if end - first == self.model.nv:
            mujoco.mj_angmomMat(self.model, configuration.data, C, self.root_body)
        else:  # MuJoCo writes every dof's column: the moving ones are kept
            mujoco.mj_angmomMat(self.model, configuration.data, self._angmom, self.root_body)
            C[:] = self._angmom[:, first:end]
        bound = self.limit * dt
        lower[:] = -bound
        upper[:] = bound
        return self.num_rows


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
        """∂p/∂Δq (2, nv) of the last :meth:`fill_rows` call's configuration."""
        alpha = self.height / (GRAVITY * dt * dt)
        M = alpha * self._jac[:2]
        if self.angular_momentum:
            M = M + np.array([self._angmom[1], -self._angmom[0]]) / (self.mass * GRAVITY * dt * dt)
        return -M

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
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
        first, end = self.column_range(model.nv)
        C[m:] = 0.0
        lower[:] = -np.inf
        upper[m:] = np.inf
        C[:m] = normals[:m] @ self.zmp_matrix(dt)[:, first:end]
        upper[:m] = np.maximum(offsets[:m] - normals[:m] @ predicted, 0.0)
        return self.num_rows


class TiltLimit(DoubleSidedLimit):
    """A robot's trunk stays within ``max_tilt`` of the vertical: the horizontal components
    of its torso's z axis z (world frame) after the step, rotated by the body's rotation
    θ = J_ω Δq (``mj_jacBody``, rotational rows), stay within ±sin(max_tilt):

        z' = z + θ × z:   z'_x = z_x + z_z θ_y − z_y θ_z,   z'_y = z_y + z_x θ_z − z_z θ_x

    (a square inside the cone of half-angle ``max_tilt``, exact to first order). A holder
    that leans to follow its partner moves its ZMP to its toes and leans on the partner
    (docs/holding.md); this bounds the lean, and the arms do the reaching. Beyond the
    bound (after a push) a row asks only not to tilt further (Δq = 0 stays feasible).

    Args:
        body: the torso body id. max_tilt: [rad].
    """

    num_rows = 2

    def __init__(self, model: mujoco.MjModel, body: int, max_tilt: float):
        self.model = model
        self.body = int(body)
        self.bound = float(np.sin(max_tilt))
        self._jacr = np.zeros((3, model.nv))

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> None:
        data = configuration.data
        mujoco.mj_jacBody(self.model, data, None, self._jacr, self.body)  # the rotational rows alone (same values)
        zx, zy, zz = data.xmat[self.body, 2::3].tolist()  # the z axis: R[2], R[5], R[8] (as floats, same values)
        first, end = self.column_range(self.model.nv)
        J = self._jacr[:, first:end]
        C[0] = zz * J[1] - zy * J[2]
        C[1] = zx * J[2] - zz * J[0]
        s = self.bound
        for k, z in enumerate((zx, zy)):
            lower[k] = min(-s - z, 0.0)
            upper[k] = max(s - z, 0.0)
