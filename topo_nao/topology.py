r"""Topology coordinates: Gauss linking integrals, writhe matrices, (w, c, d).

Pure mathematics on arrays (imports numpy, numba and the standard library only).
Every formula is the one of ``reference/topology-math.md`` (cited below as "ref §n"),
which reads Ho, Komura, Ramamoorthy & Vijayakumar, "Controlling Humanoid Robots in
Topology Coordinates", IROS 2010, section II.

Conventions
-----------
* Points are float64 arrays ``(..., 3)`` in any length unit (results are dimensionless and
  invariant to rigid motions and uniform scaling).
* ``GLI(seg1, seg2)`` is paper eq. (1),
  ``1/(4π) ∫∫ (dγ1 × dγ2) · (γ1 − γ2) / |γ1 − γ2|³``, the standard Gauss linking-number
  sign: for two closed polygons it sums to the number of times γ2 passes through a disk
  spanning γ1 along γ1's right-hand normal (counted −1 against it).
  Reversing either segment negates it; swapping the two segments leaves it unchanged.
* The writhe matrix of chains ``P (n1+1, 3)`` and ``Q (n2+1, 3)`` is
  ``T[i, j] = GLI(P_i→P_{i+1}, Q_j→Q_{j+1})``, shape ``(n1, n2)``, rows = chain P
  (paper eq. 2); the writhe is ``w = T.sum()``.

Two implementations are kept: :func:`gli` / :func:`gli_gradient` are vectorised numpy
(broadcasting) and serve as the reference; the matrix functions (:func:`gli_matrix`,
:func:`writhe_matrix`, ...) run numba kernels (``@njit(cache=True, fastmath=False)``)
that the tests compare against the reference to ~1e-13. Call :func:`warm_up` once at
start-up so that compilation (or loading the on-disk cache) never lands in a control frame.

References: Van Oosterom & Strackee, IEEE TBME 30 (1983) 125 (solid angle of a triangle);
Klenin & Langowski, Biopolymers 54 (2000) 307 (GLI of two segments); Ho & Komura,
"Character motion synthesis by topology coordinates", CGF 28(2), 2009 (topology
coordinates; its equations for center and density were not available, see ref §3).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

__all__ = [
    "DEGENERACY_TOLERANCE",
    "INTERACTION_MASS_EPS",
    "TOUCH_TOLERANCE",
    "DesiredWrithe",
    "TopologyCoordinates",
    "accumulate_point_gradient",
    "accumulate_segment_gradient",
    "desired_writhe_matrix",
    "desired_writhe_matrix_info",
    "gli",
    "gli_gradient",
    "gli_matrix",
    "gli_matrix_and_gradient",
    "interaction_mass",
    "interpolate_coordinates",
    "path_writhe_matrix",
    "path_writhe_matrix_and_gradient",
    "topology_coordinates",
    "warm_up",
    "writhe_matrix",
    "writhe_matrix_and_gradient",
]

#: Relative tolerance of the degeneracy test of ref §1.2: a segment pair is degenerate
#: (coplanar: GLI := 0) when |(r34 × r12)·r13| <= tol · |r12||r34||r13|. A degenerate pair
#: keeps its true, generally nonzero gradient unless it is also singular (it intersects
#: or touches, see :data:`TOUCH_TOLERANCE`).
DEGENERACY_TOLERANCE = 1e-12

#: Relative tolerance of the touching test of a degenerate (coplanar) pair: the pair
#: intersects or touches, and its gradient is undefined (returned as 0), when the origin
#: lies in the closed parallelogram a, b, c, d of ref §1.1, i.e. when either of its two
#: triangles has a Van Oosterom–Strackee denominator D <= tol · |x||y||z| (D / (|x||y||z|)
#: = 4 cos((α+β)/2) cos(α/2) cos(β/2) > 0 for an origin outside the triangle in its plane,
#: 0 on its boundary, < 0 inside). 1e-9 sits far above the rounding of D (~1e-15 relative)
#: and far below any gap the robots' segments have.
TOUCH_TOLERANCE = 1e-9

#: Below this interaction mass Σ|T_ij| the center and density are undefined (ref §3):
#: :func:`topology_coordinates` then reports center (½, ½) and density 0.
INTERACTION_MASS_EPS = 1e-12

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi
_QUARTER_PI = 0.25 * math.pi
_HALF_PI = 0.5 * math.pi


# --------------------------------------------------------------------------------------
# numpy reference (broadcasting)
# --------------------------------------------------------------------------------------


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", x, y)


def _norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(x, x))


def _broadcast_points(*points) -> list[np.ndarray]:
    arrays = [np.asarray(p, dtype=np.float64) for p in points]
    for k, a in enumerate(arrays):
        if a.ndim < 1 or a.shape[-1] != 3:
            raise ValueError(f"point p{k + 1} must have shape (..., 3), got {a.shape}")
    return list(np.broadcast_arrays(*arrays))


def _degenerate_mask(p1, p2, p3, p4) -> np.ndarray:
    """Ref §1.2: True where |(r34 × r12)·r13| <= ε |r12||r34||r13|, r_ij = p_j − p_i."""
    r12, r34, r13 = p2 - p1, p4 - p3, p3 - p1
    volume = _dot(np.cross(r34, r12), r13)
    scale = _norm(r12) * _norm(r34) * _norm(r13)
    return np.abs(volume) <= DEGENERACY_TOLERANCE * scale


def _corners(p1, p2, p3, p4):
    """Corners of the parallelogram swept by γ1(s) − γ2(t) (ref §1.1)."""
    return p1 - p3, p1 - p4, p2 - p4, p2 - p3


def _triangle_denominator(x, y, z):
    """(D, |x||y||z|) of Van Oosterom & Strackee's Ω(x, y, z) = 2 atan2(N, D) (ref §1.1)."""
    lx, ly, lz = _norm(x), _norm(y), _norm(z)
    d = lx * ly * lz + _dot(x, y) * lz + _dot(y, z) * lx + _dot(z, x) * ly
    return d, lx * ly * lz


def _singular_mask(p1, p2, p3, p4) -> np.ndarray:
    """True where the segments intersect or touch: the only pairs without a gradient.

    A pair is singular when it is degenerate (coplanar, :func:`_degenerate_mask`) and the
    origin lies in the closed parallelogram a, b, c, d = the segments share a point. In the
    plane this is the sign of D of the triangles (a, b, c) and (a, c, d) that split it
    (see :data:`TOUCH_TOLERANCE`). Parallel, coplanar non-crossing, collinear disjoint and
    zero-length pairs that do not touch are not singular: GLI is smooth there (the
    integrand of eq. 1 is), with value 0 and a generally nonzero gradient.
    """
    a, b, c, d = _corners(p1, p2, p3, p4)
    d1, s1 = _triangle_denominator(a, b, c)
    d2, s2 = _triangle_denominator(a, c, d)
    touching = (d1 <= TOUCH_TOLERANCE * s1) | (d2 <= TOUCH_TOLERANCE * s2)
    return _degenerate_mask(p1, p2, p3, p4) & touching


def gli(p1, p2, p3, p4) -> np.ndarray:
    r"""Gauss linking integral of segment p1→p2 with segment p3→p4 (paper eq. 1).

    Closed form of ref §1.1: the signed solid angle (Van Oosterom & Strackee 1983) that
    the parallelogram with corners a = p1−p3, b = p1−p4, c = p2−p4, d = p2−p3 subtends
    at the origin, ``GLI = [Ω(a,b,c) + Ω(a,c,d)] / 4π`` with
    ``Ω(x,y,z) = 2 atan2(x·(y×z), |x||y||z| + (x·y)|z| + (y·z)|x| + (z·x)|y|)``.
    Equal to Klenin & Langowski (2000) method 1a *with* its sign factor
    ``sign((r34 × r12)·r13)``.

    Args:
        p1, p2, p3, p4: points, arrays broadcasting to shape (..., 3), any length unit.

    Returns:
        GLI, shape (...), dimensionless, |GLI| < 1/2 (ref §1.2). Exactly 0 for the
        degenerate pairs of ref §1.2 (parallel, coplanar, shared endpoint, collinear,
        zero length), detected with relative tolerance :data:`DEGENERACY_TOLERANCE`.
        Never NaN for finite input. This is the numpy reference implementation.
    """
    p1, p2, p3, p4 = _broadcast_points(p1, p2, p3, p4)
    a, b, c, d = _corners(p1, p2, p3, p4)
    la, lb, lc, ld = _norm(a), _norm(b), _norm(c), _norm(d)
    n1 = _dot(a, np.cross(b, c))
    n2 = _dot(a, np.cross(c, d))
    d1 = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
    d2 = la * lc * ld + _dot(a, c) * ld + _dot(c, d) * la + _dot(d, a) * lc
    value = (np.arctan2(n1, d1) + np.arctan2(n2, d2)) / _TWO_PI
    return np.where(_degenerate_mask(p1, p2, p3, p4), 0.0, value)


def _triangle_gradient_np(x, y, z):
    """∂Ω/∂x, ∂Ω/∂y, ∂Ω/∂z of Ω(x, y, z) = 2 atan2(N, D), ref §1.3 (each (..., 3))."""
    lx, ly, lz = _norm(x), _norm(y), _norm(z)
    xy, yz, zx = _dot(x, y), _dot(y, z), _dot(z, x)
    yxz = np.cross(y, z)
    n = _dot(x, yxz)
    d = lx * ly * lz + xy * lz + yz * lx + zx * ly
    den = n * n + d * d
    k = 2.0 / np.where(den > 0.0, den, 1.0)
    # unit vectors; a zero corner vector only occurs in singular (touching) pairs, masked
    ux = x / np.where(lx > 0.0, lx, 1.0)[..., None]
    uy = y / np.where(ly > 0.0, ly, 1.0)[..., None]
    uz = z / np.where(lz > 0.0, lz, 1.0)[..., None]
    dd_x = ux * (ly * lz + yz)[..., None] + y * lz[..., None] + z * ly[..., None]
    dd_y = uy * (lz * lx + zx)[..., None] + z * lx[..., None] + x * lz[..., None]
    dd_z = uz * (lx * ly + xy)[..., None] + x * ly[..., None] + y * lx[..., None]
    kd, kn = (k * d)[..., None], (k * n)[..., None]
    g_x = kd * yxz - kn * dd_x
    g_y = kd * np.cross(z, x) - kn * dd_y
    g_z = kd * np.cross(x, y) - kn * dd_z
    return g_x, g_y, g_z


def gli_gradient(p1, p2, p3, p4) -> np.ndarray:
    r"""Analytic gradient of :func:`gli` with respect to the four endpoints (ref §1.3).

    With Ω = 2 atan2(N, D) per triangle, ∂Ω/∂v = 2 (D ∂N/∂v − N ∂D/∂v) / (N² + D²);
    summing the triangles (a,b,c) and (a,c,d) into G_a..G_d:
    ∂/∂p1 = (G_a+G_b)/4π, ∂/∂p2 = (G_c+G_d)/4π, ∂/∂p3 = −(G_a+G_d)/4π,
    ∂/∂p4 = −(G_b+G_c)/4π.

    Args:
        p1, p2, p3, p4: points, arrays broadcasting to shape (..., 3).

    The formula needs N² + D² > 0 only, so it stays exact on the degenerate set of
    ref §1.2 where GLI = 0 (N = 0 for both triangles): there ∂Ω/∂v = 2 ∂N/∂v / D, the
    derivative of the solid angle across the plane of the four points, which is defined
    (D > 0) whenever the origin lies outside the parallelogram a, b, c, d, i.e. whenever the
    segments do not share a point. So parallel, coplanar non-crossing, collinear disjoint
    and zero-length pairs get their true gradient (checked against central finite
    differences in tests/test_topology.py); only intersecting or touching pairs
    (:data:`TOUCH_TOLERANCE`), where GLI jumps by ±1, are singular.

    Returns:
        shape (..., 4, 3): ``[..., k, :] = ∂GLI/∂p_{k+1}`` [1/length unit]. Zero for
        singular pairs (the segments intersect or touch), the exact gradient everywhere
        else, degenerate pairs included. The numpy reference implementation.
    """
    p1, p2, p3, p4 = _broadcast_points(p1, p2, p3, p4)
    a, b, c, d = _corners(p1, p2, p3, p4)
    ga1, gb, gc1 = _triangle_gradient_np(a, b, c)
    ga2, gc2, gd = _triangle_gradient_np(a, c, d)
    ga, gc = ga1 + ga2, gc1 + gc2
    grad = np.stack([ga + gb, gc + gd, -(ga + gd), -(gb + gc)], axis=-2) / _FOUR_PI
    singular = _singular_mask(p1, p2, p3, p4)
    return np.where(singular[..., None, None], 0.0, grad)


# --------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------

_jit = numba.njit(cache=True, fastmath=False)


@_jit
def _is_degenerate(p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z):
    r12x, r12y, r12z = p2x - p1x, p2y - p1y, p2z - p1z
    r34x, r34y, r34z = p4x - p3x, p4y - p3y, p4z - p3z
    r13x, r13y, r13z = p3x - p1x, p3y - p1y, p3z - p1z
    volume = (
        (r34y * r12z - r34z * r12y) * r13x
        + (r34z * r12x - r34x * r12z) * r13y
        + (r34x * r12y - r34y * r12x) * r13z
    )
    scale = (
        math.sqrt(r12x * r12x + r12y * r12y + r12z * r12z)
        * math.sqrt(r34x * r34x + r34y * r34y + r34z * r34z)
        * math.sqrt(r13x * r13x + r13y * r13y + r13z * r13z)
    )
    return abs(volume) <= DEGENERACY_TOLERANCE * scale


@_jit
def _pair_gli(p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z):
    """GLI of one segment pair (ref §1.1), scalar version of :func:`gli`."""
    if _is_degenerate(p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z):
        return 0.0
    ax, ay, az = p1x - p3x, p1y - p3y, p1z - p3z
    bx, by, bz = p1x - p4x, p1y - p4y, p1z - p4z
    cx, cy, cz = p2x - p4x, p2y - p4y, p2z - p4z
    dx, dy, dz = p2x - p3x, p2y - p3y, p2z - p3z
    la = math.sqrt(ax * ax + ay * ay + az * az)
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    lc = math.sqrt(cx * cx + cy * cy + cz * cz)
    ld = math.sqrt(dx * dx + dy * dy + dz * dz)
    ab = ax * bx + ay * by + az * bz
    bc = bx * cx + by * cy + bz * cz
    ca = cx * ax + cy * ay + cz * az
    cd = cx * dx + cy * dy + cz * dz
    da = dx * ax + dy * ay + dz * az
    n1 = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    n2 = ax * (cy * dz - cz * dy) + ay * (cz * dx - cx * dz) + az * (cx * dy - cy * dx)
    d1 = la * lb * lc + ab * lc + bc * la + ca * lb
    d2 = la * lc * ld + ca * ld + cd * la + da * lc
    return (math.atan2(n1, d1) + math.atan2(n2, d2)) / _TWO_PI


@_jit
def _triangle_gradient(xx, xy, xz, yx, yy, yz, zx, zy, zz):
    """(∂Ω/∂x, ∂Ω/∂y, ∂Ω/∂z) of Ω(x,y,z) = 2 atan2(N, D) (ref §1.3), 9 floats, then N, D
    and |x||y||z| (for the value and the touching test)."""
    lx = math.sqrt(xx * xx + xy * xy + xz * xz)
    ly = math.sqrt(yx * yx + yy * yy + yz * yz)
    lz = math.sqrt(zx * zx + zy * zy + zz * zz)
    dxy = xx * yx + xy * yy + xz * yz
    dyz = yx * zx + yy * zy + yz * zz
    dzx = zx * xx + zy * xy + zz * xz
    # cross products y×z, z×x, x×y
    ux, uy, uz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    vx, vy, vz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    wx, wy, wz = xy * yz - xz * yy, xz * yx - xx * yz, xx * yy - xy * yx
    n = xx * ux + xy * uy + xz * uz
    d = lx * ly * lz + dxy * lz + dyz * lx + dzx * ly
    den = n * n + d * d
    k = 2.0 / den if den > 0.0 else 0.0
    kd = k * d
    kn = k * n
    # ∂D/∂x = x̂ (|y||z| + y·z) + y|z| + z|y|, cyclic for y and z
    sx = kn * (ly * lz + dyz) / lx if lx > 0.0 else 0.0
    sy = kn * (lz * lx + dzx) / ly if ly > 0.0 else 0.0
    sz = kn * (lx * ly + dxy) / lz if lz > 0.0 else 0.0
    gxx = kd * ux - sx * xx - kn * (yx * lz + zx * ly)
    gxy = kd * uy - sx * xy - kn * (yy * lz + zy * ly)
    gxz = kd * uz - sx * xz - kn * (yz * lz + zz * ly)
    gyx = kd * vx - sy * yx - kn * (zx * lx + xx * lz)
    gyy = kd * vy - sy * yy - kn * (zy * lx + xy * lz)
    gyz = kd * vz - sy * yz - kn * (zz * lx + xz * lz)
    gzx = kd * wx - sz * zx - kn * (xx * ly + yx * lx)
    gzy = kd * wy - sz * zy - kn * (xy * ly + yy * lx)
    gzz = kd * wz - sz * zz - kn * (xz * ly + yz * lx)
    return gxx, gxy, gxz, gyx, gyy, gyz, gzx, gzy, gzz, n, d, lx * ly * lz


@_jit
def _pair_gli_gradient(p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z, out):
    """GLI of one pair (returned, as :func:`_pair_gli`) and ∂GLI/∂(p1, p2, p3, p4) written
    into ``out`` (4, 3) (ref §1.3), in one pass: the value reuses the triangles' N and D.

    Zeros for a singular pair only (intersecting or touching, :func:`_singular_mask`);
    degenerate pairs (value 0) get their true gradient, see :func:`gli_gradient`.
    """
    degenerate = _is_degenerate(p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z)
    ax, ay, az = p1x - p3x, p1y - p3y, p1z - p3z
    bx, by, bz = p1x - p4x, p1y - p4y, p1z - p4z
    cx, cy, cz = p2x - p4x, p2y - p4y, p2z - p4z
    dx, dy, dz = p2x - p3x, p2y - p3y, p2z - p3z
    a1x, a1y, a1z, gbx, gby, gbz, c1x, c1y, c1z, n1, d1, s1 = _triangle_gradient(
        ax, ay, az, bx, by, bz, cx, cy, cz
    )
    a2x, a2y, a2z, c2x, c2y, c2z, gdx, gdy, gdz, n2, d2, s2 = _triangle_gradient(
        ax, ay, az, cx, cy, cz, dx, dy, dz
    )
    if degenerate:
        if d1 <= TOUCH_TOLERANCE * s1 or d2 <= TOUCH_TOLERANCE * s2:  # singular
            for k in range(4):
                out[k, 0] = 0.0
                out[k, 1] = 0.0
                out[k, 2] = 0.0
            return 0.0
        value = 0.0
    else:
        value = (math.atan2(n1, d1) + math.atan2(n2, d2)) / _TWO_PI
    s = 1.0 / _FOUR_PI
    gax, gay, gaz = (a1x + a2x) * s, (a1y + a2y) * s, (a1z + a2z) * s
    gcx, gcy, gcz = (c1x + c2x) * s, (c1y + c2y) * s, (c1z + c2z) * s
    gbx, gby, gbz = gbx * s, gby * s, gbz * s
    gdx, gdy, gdz = gdx * s, gdy * s, gdz * s
    out[0, 0], out[0, 1], out[0, 2] = gax + gbx, gay + gby, gaz + gbz
    out[1, 0], out[1, 1], out[1, 2] = gcx + gdx, gcy + gdy, gcz + gdz
    out[2, 0], out[2, 1], out[2, 2] = -(gax + gdx), -(gay + gdy), -(gaz + gdz)
    out[3, 0], out[3, 1], out[3, 2] = -(gbx + gcx), -(gby + gcy), -(gbz + gcz)
    return value


@_jit
def _gli_matrix_kernel(sa, ea, sb, eb):
    na, nb = sa.shape[0], sb.shape[0]
    out = np.empty((na, nb))
    for i in range(na):
        p1x, p1y, p1z = sa[i, 0], sa[i, 1], sa[i, 2]
        p2x, p2y, p2z = ea[i, 0], ea[i, 1], ea[i, 2]
        for j in range(nb):
            out[i, j] = _pair_gli(
                p1x, p1y, p1z, p2x, p2y, p2z,
                sb[j, 0], sb[j, 1], sb[j, 2], eb[j, 0], eb[j, 1], eb[j, 2],
            )  # fmt: skip
    return out


@_jit
def _gli_matrix_gradient_kernel(sa, ea, sb, eb):
    na, nb = sa.shape[0], sb.shape[0]
    out = np.empty((na, nb))
    grad = np.empty((na, nb, 4, 3))
    for i in range(na):
        p1x, p1y, p1z = sa[i, 0], sa[i, 1], sa[i, 2]
        p2x, p2y, p2z = ea[i, 0], ea[i, 1], ea[i, 2]
        for j in range(nb):
            p3x, p3y, p3z = sb[j, 0], sb[j, 1], sb[j, 2]
            p4x, p4y, p4z = eb[j, 0], eb[j, 1], eb[j, 2]
            out[i, j] = _pair_gli_gradient(
                p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z, grad[i, j]
            )
    return out, grad


@_jit
def _writhe_kernel(points_a, points_b):
    n1, n2 = points_a.shape[0] - 1, points_b.shape[0] - 1
    out = np.empty((n1, n2))
    for i in range(n1):
        p1x, p1y, p1z = points_a[i, 0], points_a[i, 1], points_a[i, 2]
        p2x, p2y, p2z = points_a[i + 1, 0], points_a[i + 1, 1], points_a[i + 1, 2]
        for j in range(n2):
            out[i, j] = _pair_gli(
                p1x, p1y, p1z, p2x, p2y, p2z,
                points_b[j, 0], points_b[j, 1], points_b[j, 2],
                points_b[j + 1, 0], points_b[j + 1, 1], points_b[j + 1, 2],
            )  # fmt: skip
    return out


@_jit
def _writhe_gradient_kernel(points_a, points_b):
    n1, n2 = points_a.shape[0] - 1, points_b.shape[0] - 1
    out = np.empty((n1, n2))
    grad_a = np.empty((n1, n2, 2, 3))
    grad_b = np.empty((n1, n2, 2, 3))
    g = np.empty((4, 3))
    for i in range(n1):
        p1x, p1y, p1z = points_a[i, 0], points_a[i, 1], points_a[i, 2]
        p2x, p2y, p2z = points_a[i + 1, 0], points_a[i + 1, 1], points_a[i + 1, 2]
        for j in range(n2):
            p3x, p3y, p3z = points_b[j, 0], points_b[j, 1], points_b[j, 2]
            p4x, p4y, p4z = points_b[j + 1, 0], points_b[j + 1, 1], points_b[j + 1, 2]
            out[i, j] = _pair_gli_gradient(
                p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, p4x, p4y, p4z, g
            )
            for k in range(3):
                grad_a[i, j, 0, k] = g[0, k]
                grad_a[i, j, 1, k] = g[1, k]
                grad_b[i, j, 0, k] = g[2, k]
                grad_b[i, j, 1, k] = g[3, k]
    return out, grad_a, grad_b


@_jit
def _accumulate_point_kernel(weights, grad_a, grad_b):
    n1, n2 = weights.shape
    g_a = np.zeros((n1 + 1, 3))
    g_b = np.zeros((n2 + 1, 3))
    for i in range(n1):
        for j in range(n2):
            w = weights[i, j]
            if w == 0.0:
                continue
            for k in range(3):
                g_a[i, k] += w * grad_a[i, j, 0, k]
                g_a[i + 1, k] += w * grad_a[i, j, 1, k]
                g_b[j, k] += w * grad_b[i, j, 0, k]
                g_b[j + 1, k] += w * grad_b[i, j, 1, k]
    return g_a, g_b


# --------------------------------------------------------------------------------------
# matrix wrappers
# --------------------------------------------------------------------------------------


def _as_points(x, name: str, min_rows: int = 1) -> np.ndarray:
    """float64 C-contiguous (n, 3) array; no copy when ``x`` already is one."""
    if not (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.ndim == 2
        and x.flags.c_contiguous
    ):
        x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] < min_rows:
        raise ValueError(f"{name} must have shape (n, 3) with n >= {min_rows}, got {x.shape}")
    return x


def _check_segments(starts, ends, name: str) -> tuple[np.ndarray, np.ndarray]:
    starts = _as_points(starts, f"starts_{name}")
    ends = _as_points(ends, f"ends_{name}")
    if starts.shape != ends.shape:
        raise ValueError(
            f"starts_{name} and ends_{name} must have the same shape, "
            f"got {starts.shape} and {ends.shape}"
        )
    return starts, ends


def gli_matrix(starts_a, ends_a, starts_b, ends_b) -> np.ndarray:
    """GLI of every segment of set a against every segment of set b (numba kernel).

    The whole-tree kernel: with a robot's skeleton tree as segments
    ``starts[k] → ends[k]``, one call gives the all-segments matrix between two robots;
    path-pair writhe matrices are then sub-matrices (:func:`path_writhe_matrix`).

    Args:
        starts_a, ends_a: shape (na, 3), segments ``starts_a[i] → ends_a[i]``.
        starts_b, ends_b: shape (nb, 3).

    Returns:
        shape (na, nb): ``T[i, j] = GLI(starts_a[i]→ends_a[i], starts_b[j]→ends_b[j])``
        (paper eq. 1, sign convention of :func:`gli`).
    """
    sa, ea = _check_segments(starts_a, ends_a, "a")
    sb, eb = _check_segments(starts_b, ends_b, "b")
    return _gli_matrix_kernel(sa, ea, sb, eb)


def gli_matrix_and_gradient(starts_a, ends_a, starts_b, ends_b):
    """:func:`gli_matrix` and its analytic gradient (ref §1.3, numba kernel).

    Returns:
        ``(T, grad)``: T shape (na, nb); grad shape (na, nb, 4, 3) with ``grad[i, j]`` =
        ∂T_ij/∂(starts_a[i], ends_a[i], starts_b[j], ends_b[j]) [1/length unit].
        See :func:`accumulate_segment_gradient` for the gradient of Σ W_ij T_ij.
    """
    sa, ea = _check_segments(starts_a, ends_a, "a")
    sb, eb = _check_segments(starts_b, ends_b, "b")
    return _gli_matrix_gradient_kernel(sa, ea, sb, eb)


def writhe_matrix(points_a, points_b) -> np.ndarray:
    """Writhe matrix of two polylines (paper eq. 2, ref §2; numba kernel).

    Args:
        points_a: chain 1 ``P``, shape (n1+1, 3), n1 >= 1 segments ``P_i → P_{i+1}``.
        points_b: chain 2 ``Q``, shape (n2+1, 3).

    Returns:
        T, shape (n1, n2), ``T[i, j] = GLI(P_i→P_{i+1}, Q_j→Q_{j+1})``; rows belong to
        chain 1; the writhe is ``T.sum()``.
    """
    p = _as_points(points_a, "points_a", 2)
    q = _as_points(points_b, "points_b", 2)
    return _writhe_kernel(p, q)


def writhe_matrix_and_gradient(points_a, points_b):
    """Writhe matrix and its gradient with respect to the chain points (ref §1.3).

    Returns:
        ``(T, dT_dP, dT_dQ)``: T shape (n1, n2); dT_dP shape (n1, n2, 2, 3) with
        ``dT_dP[i, j, 0] = ∂T_ij/∂P_i`` and ``dT_dP[i, j, 1] = ∂T_ij/∂P_{i+1}``;
        dT_dQ shape (n1, n2, 2, 3) with ``dT_dQ[i, j, 0] = ∂T_ij/∂Q_j``,
        ``dT_dQ[i, j, 1] = ∂T_ij/∂Q_{j+1}`` [1/length unit].

    With MuJoCo point Jacobians J(x) (3, nv), ∂T_ij/∂q = dT_dP[i,j,0] J(P_i) +
    dT_dP[i,j,1] J(P_{i+1}) + dT_dQ[i,j,0] J(Q_j) + dT_dQ[i,j,1] J(Q_{j+1}); for a scalar
    objective use :func:`accumulate_point_gradient` and multiply once per point.
    """
    p = _as_points(points_a, "points_a", 2)
    q = _as_points(points_b, "points_b", 2)
    return _writhe_gradient_kernel(p, q)


def accumulate_point_gradient(weights, dT_dP, dT_dQ):
    """Gradient of the scalar ``Σ_ij weights_ij T_ij`` with respect to every chain point.

    Scatters the per-pair gradients of :func:`writhe_matrix_and_gradient` onto the
    points: ``gP[i] += Σ_j W_ij dT_dP[i,j,0]``, ``gP[i+1] += Σ_j W_ij dT_dP[i,j,1]``, and
    likewise for Q with the column index. E.g. ``weights = ones`` gives ∂w/∂points;
    ``weights = T − T_d`` gives the gradient of ½‖T − T_d‖². Then
    ``∂/∂q = Σ_k gP[k] @ J(P_k) + Σ_l gQ[l] @ J(Q_l)`` (ref §1.3, last paragraph).

    Args:
        weights: shape (n1, n2).
        dT_dP, dT_dQ: shape (n1, n2, 2, 3), as returned by
            :func:`writhe_matrix_and_gradient` or :func:`path_writhe_matrix_and_gradient`.

    Returns:
        ``(gP, gQ)``: shapes (n1+1, 3) and (n2+1, 3) [1/length unit × weight unit].
    """
    w = np.ascontiguousarray(weights, dtype=np.float64)
    ga = np.ascontiguousarray(dT_dP, dtype=np.float64)
    gb = np.ascontiguousarray(dT_dQ, dtype=np.float64)
    if w.ndim != 2 or ga.shape != (*w.shape, 2, 3) or gb.shape != (*w.shape, 2, 3):
        raise ValueError(
            "weights must have shape (n1, n2) and dT_dP, dT_dQ shape (n1, n2, 2, 3); "
            f"got {w.shape}, {ga.shape}, {gb.shape}"
        )
    return _accumulate_point_kernel(w, ga, gb)


def accumulate_segment_gradient(weights, grad):
    """Gradient of ``Σ_ij weights_ij T_ij`` per segment endpoint, for :func:`gli_matrix`.

    Args:
        weights: shape (na, nb).
        grad: shape (na, nb, 4, 3) from :func:`gli_matrix_and_gradient`.

    Returns:
        ``(g_starts_a, g_ends_a, g_starts_b, g_ends_b)``, shapes (na, 3), (na, 3),
        (nb, 3), (nb, 3). A tree point shared by several segments receives the sum of the
        entries of all segments that start or end there.
    """
    w = np.asarray(weights, dtype=np.float64)
    g = np.asarray(grad, dtype=np.float64)
    if w.ndim != 2 or g.shape != (*w.shape, 4, 3):
        raise ValueError(
            f"weights must have shape (na, nb) and grad (na, nb, 4, 3); got {w.shape}, {g.shape}"
        )
    rows = np.einsum("ij,ijkx->ikx", w, g[:, :, :2])
    cols = np.einsum("ij,ijkx->jkx", w, g[:, :, 2:])
    return rows[:, 0], rows[:, 1], cols[:, 0], cols[:, 1]


def _check_path(rows, signs, n_segments: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(rows, dtype=np.intp)
    signs = np.asarray(signs, dtype=np.float64)
    if rows.ndim != 1 or rows.shape != signs.shape or rows.size == 0:
        raise ValueError(
            f"rows_{name} and signs_{name} must be non-empty 1-d arrays of equal length, "
            f"got shapes {rows.shape} and {signs.shape}"
        )
    if np.any((rows < 0) | (rows >= n_segments)):
        raise ValueError(f"rows_{name} must lie in [0, {n_segments - 1}], got {rows.tolist()}")
    if not np.all(np.abs(signs) == 1.0):
        raise ValueError(f"signs_{name} must be +1 or -1, got {signs.tolist()}")
    return rows, signs


def path_writhe_matrix(T_all, rows_a, signs_a, rows_b, signs_b) -> np.ndarray:
    """Writhe matrix of one path pair, cut out of a tree-vs-tree GLI matrix (paper §II.C).

    A path through a skeleton tree is a sequence of tree segments; ``signs[k] = +1`` when
    the path traverses segment ``rows[k]`` from its start to its end, −1 when reversed.
    Reversing a segment negates its GLI, so
    ``T_path[i, j] = signs_a[i] · signs_b[j] · T_all[rows_a[i], rows_b[j]]``.

    Args:
        T_all: shape (na, nb), from :func:`gli_matrix` between the two trees' segments.
        rows_a, signs_a: shape (n1,), path 1's segment indices into T_all's rows, ±1.
        rows_b, signs_b: shape (n2,), path 2's segment indices into T_all's columns, ±1.

    Returns:
        shape (n1, n2), equal to :func:`writhe_matrix` of the two paths' point sequences.
    """
    T_all = np.asarray(T_all, dtype=np.float64)
    if T_all.ndim != 2:
        raise ValueError(f"T_all must have shape (na, nb), got {T_all.shape}")
    ra, sa = _check_path(rows_a, signs_a, T_all.shape[0], "a")
    rb, sb = _check_path(rows_b, signs_b, T_all.shape[1], "b")
    return T_all[np.ix_(ra, rb)] * np.multiply.outer(sa, sb)


def path_writhe_matrix_and_gradient(T_all, grad_all, rows_a, signs_a, rows_b, signs_b):
    """:func:`path_writhe_matrix` plus its gradient in polyline (path-point) form.

    Path point k of path 1 is the start of its k-th segment, i.e. ``starts_a[rows_a[k]]``
    if ``signs_a[k] = +1`` else ``ends_a[rows_a[k]]`` (and point k+1 the other end).

    Args:
        T_all: shape (na, nb); grad_all: shape (na, nb, 4, 3), both from
            :func:`gli_matrix_and_gradient`.
        rows_a, signs_a, rows_b, signs_b: as in :func:`path_writhe_matrix`.

    Returns:
        ``(T, dT_dP, dT_dQ)`` with the shapes and meaning of
        :func:`writhe_matrix_and_gradient` for the two paths' point sequences, so that
        :func:`accumulate_point_gradient` applies unchanged.
    """
    T_all = np.asarray(T_all, dtype=np.float64)
    grad_all = np.asarray(grad_all, dtype=np.float64)
    if T_all.ndim != 2 or grad_all.shape != (*T_all.shape, 4, 3):
        raise ValueError(
            "T_all must have shape (na, nb) and grad_all (na, nb, 4, 3); "
            f"got {T_all.shape}, {grad_all.shape}"
        )
    ra, sa = _check_path(rows_a, signs_a, T_all.shape[0], "a")
    rb, sb = _check_path(rows_b, signs_b, T_all.shape[1], "b")
    sign = np.multiply.outer(sa, sb)
    T = T_all[np.ix_(ra, rb)] * sign
    # endpoint slots of the tree gradient that play path point k (slot 0) and k+1 (slot 1)
    first_a = np.where(sa > 0, 0, 1)[:, None]
    first_b = np.where(sb > 0, 2, 3)[None, :]
    ia, ib = ra[:, None], rb[None, :]
    dT_dP = np.stack(
        [grad_all[ia, ib, first_a], grad_all[ia, ib, 1 - first_a]], axis=2
    ) * sign[:, :, None, None]
    dT_dQ = np.stack(
        [grad_all[ia, ib, first_b], grad_all[ia, ib, 5 - first_b]], axis=2
    ) * sign[:, :, None, None]
    return T, dT_dP, dT_dQ


# --------------------------------------------------------------------------------------
# topology coordinates (w, c, d)  -- ref §3, [definition]
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TopologyCoordinates:
    """Topology coordinates of a writhe matrix (paper §II.A, ref §3).

    Attributes:
        writhe: w = Σ T_ij, dimensionless: how much the chains twist around each other
            (±1 per full wrap of one chain around the other, ≈ k/2 for k half-turns).
        center: (c1, c2) in [0, 1]², the |T|-weighted mean of the normalised cell
            coordinates; (½, ½) = middle of both chains.
        density: d [rad] in (−π/2, π/2]; +π/4 = a single column (chain 1 wraps one place
            of chain 2), 0 = main diagonal (even mutual twist), −π/4 = a single row.
    """

    writhe: float
    center: tuple[float, float]
    density: float

    def __post_init__(self) -> None:
        center = tuple(float(c) for c in self.center)
        if len(center) != 2:
            raise ValueError(f"center must be a pair (c1, c2), got {self.center!r}")
        object.__setattr__(self, "writhe", float(self.writhe))
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "density", float(self.density))


@_jit
def _fold_density(d):
    """Fold an angle [rad] into (−π/2, π/2] (the density is defined modulo π)."""
    d = d - math.pi * math.floor(d / math.pi + 0.5)  # [−π/2, π/2)
    if d <= -_HALF_PI:
        d += math.pi
    return d


@_jit
def _measure_kernel(T):
    """(w, M, c1, c2, d) of a writhe matrix T (n1, n2), ref §3."""
    n1, n2 = T.shape
    w = 0.0
    mass = 0.0
    su = 0.0
    sv = 0.0
    for i in range(n1):
        u = (i + 0.5) / n1
        for j in range(n2):
            t = T[i, j]
            m = abs(t)
            w += t
            mass += m
            su += m * u
            sv += m * ((j + 0.5) / n2)
    if not mass > INTERACTION_MASS_EPS:
        return w, mass, 0.5, 0.5, 0.0
    c1 = su / mass
    c2 = sv / mass
    cuu = 0.0
    cvv = 0.0
    cuv = 0.0
    for i in range(n1):
        du = (i + 0.5) / n1 - c1
        for j in range(n2):
            m = abs(T[i, j])
            dv = (j + 0.5) / n2 - c2
            cuu += m * du * du
            cvv += m * dv * dv
            cuv += m * du * dv
    phi = 0.5 * math.atan2(2.0 * cuv, cuu - cvv)
    d = _QUARTER_PI - phi  # in [−π/4, 3π/4)
    if d > _HALF_PI:
        d -= math.pi
    return w, mass, c1, c2, d


def _as_matrix(T) -> np.ndarray:
    if not (type(T) is np.ndarray and T.dtype == np.float64 and T.flags.c_contiguous):
        T = np.ascontiguousarray(T, dtype=np.float64)
    if T.ndim != 2 or T.shape[0] < 1 or T.shape[1] < 1:
        raise ValueError(f"writhe matrix must have shape (n1, n2) with n1, n2 >= 1, got {T.shape}")
    return T


def interaction_mass(T) -> float:
    """Σ|T_ij| of a writhe matrix T (n1, n2): the weight behind center and density.

    When it is below :data:`INTERACTION_MASS_EPS` (or whatever the caller considers
    negligible) the chains do not interact and center/density are undefined (ref §3).
    """
    return float(np.abs(_as_matrix(T)).sum())


def topology_coordinates(T) -> TopologyCoordinates:
    r"""Topology coordinates (w, c, d) of a writhe matrix (ref §3).

    **Definition** (ref §3): this is the project's own precise reading of Ho & Komura,
    "Character motion synthesis by topology coordinates" (Eurographics 2009), whose
    equations for center and density were not available. With normalised cell coordinates
    u_i = (i + ½)/n1, v_j = (j + ½)/n2 (0-based i, j) and weights m_ij = |T_ij|,
    M = Σ m_ij:

    * writhe  w = Σ T_ij;
    * center  c = (Σ m u / M, Σ m v / M);
    * density d = π/4 − φ folded into (−π/2, π/2], φ = ½ atan2(2 C_uv, C_uu − C_vv) the
      major-axis angle of the weighted second moments C (from the chain-1 axis toward
      chain 2). d = +π/4: a column; 0: the main diagonal; −π/4: a row; swapping the chains
      flips the sign of d; |d| > π/4: chains indexed in opposite directions.

    Conventions at the edges: if M <= :data:`INTERACTION_MASS_EPS` the center is (½, ½)
    and the density 0 (undefined: check :func:`interaction_mass`). If all the mass sits in
    one cell (isotropic moments, always the case for n1 = n2 = 1) d = +π/4. With n1 = 1
    the matrix is one row: c1 = ½ and d = −π/4 whenever more than one cell is non-zero;
    with n2 = 1 it is one column: c2 = ½, d = +π/4.

    Args:
        T: writhe matrix, shape (n1, n2).

    Returns:
        :class:`TopologyCoordinates` (writhe dimensionless, center in [0, 1]², density
        [rad]).
    """
    w, _, c1, c2, d = _measure_kernel(_as_matrix(T))
    return TopologyCoordinates(writhe=w, center=(c1, c2), density=d)


def interpolate_coordinates(
    a: TopologyCoordinates, b: TopologyCoordinates, s: float
) -> TopologyCoordinates:
    """Linear interpolation ``(1 − s)·a + s·b`` of every coordinate (paper §III).

    ``s`` is clipped to [0, 1] (so that s = t / duration may overshoot by rounding);
    density is interpolated linearly, not modulo π.
    """
    s = float(s)
    if math.isnan(s):
        raise ValueError("interpolation parameter s must be a number in [0, 1], got nan")
    s = min(max(s, 0.0), 1.0)
    r = 1.0 - s
    return TopologyCoordinates(
        writhe=r * a.writhe + s * b.writhe,
        center=(r * a.center[0] + s * b.center[0], r * a.center[1] + s * b.center[1]),
        density=r * a.density + s * b.density,
    )


# --------------------------------------------------------------------------------------
# desired writhe matrix  T_d = S(Tr(R(I, d − π/4), c), w)  -- ref §4, [definition]
# --------------------------------------------------------------------------------------


class DesiredWrithe(NamedTuple):
    """Result of :func:`desired_writhe_matrix_info`.

    Attributes:
        matrix: T_d, shape (n1, n2), Σ T_d = w.
        converged: True when measuring T_d gives back the requested (c, d) within the
            tolerance (only the controllable coordinates, see
            :func:`desired_writhe_matrix_info`).
        iterations: fixed-point corrections applied (0: the first guess was exact).
        residual: max |requested − measured| over the controllable coordinates of c and
            d (density difference taken modulo π), [1] and [rad].
    """

    matrix: np.ndarray
    converged: bool
    iterations: int
    residual: float


@_jit
def _splat_kernel(n1, n2, c1p, c2p, dp, out):
    """Rasterise the rotated, translated point masses of I onto out (n1, n2), ref §4.

    I = n1 masses 1/n1 at (u_k, ½); R rotates about o = (½, ½) by α = dp − π/4 with
    Q(α) = [[cos α, sin α], [−sin α, cos α]]; Tr adds (c′ − o); bilinear splatting with
    clamping to the grid (a dimension of size 1 takes all mass at index 0). With n2 = 1
    the rotation is skipped (a single column cannot show a density).
    """
    for i in range(n1):
        for j in range(n2):
            out[i, j] = 0.0
    alpha = dp - _QUARTER_PI if n2 >= 2 else 0.0
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    m = 1.0 / n1
    for k in range(n1):
        x = (k + 0.5) / n1 - 0.5
        u = ca * x + c1p
        v = -sa * x + c2p
        i0 = 0
        fx = 0.0
        if n1 >= 2:
            big_x = min(max(n1 * u - 0.5, 0.0), n1 - 1.0)
            i0 = min(int(math.floor(big_x)), n1 - 2)
            fx = big_x - i0
        j0 = 0
        fy = 0.0
        if n2 >= 2:
            big_y = min(max(n2 * v - 0.5, 0.0), n2 - 1.0)
            j0 = min(int(math.floor(big_y)), n2 - 2)
            fy = big_y - j0
        out[i0, j0] += m * (1.0 - fx) * (1.0 - fy)
        if n1 >= 2:
            out[i0 + 1, j0] += m * fx * (1.0 - fy)
        if n2 >= 2:
            out[i0, j0 + 1] += m * (1.0 - fx) * fy
            if n1 >= 2:
                out[i0 + 1, j0 + 1] += m * fx * fy


@_jit
def _desired_kernel(n1, n2, c1, c2, d, c1p, c2p, dp, tol, max_iterations):
    """Fixed point (c′, d′) += (c, d) − measure(T_d(c′, d′)) of ref §4, unit writhe.

    Returns (best matrix, converged, iterations, best residual, c1′, c2′, d′) where the
    primed values are the parameters that produced the best matrix.
    """
    use_c1 = n1 >= 2
    use_c2 = n2 >= 2
    use_d = n1 >= 2 and n2 >= 2
    out = np.empty((n1, n2))
    best = np.empty((n1, n2))
    best_residual = np.inf
    best_c1p, best_c2p, best_dp = c1p, c2p, dp
    iterations = 0
    while True:
        _splat_kernel(n1, n2, c1p, c2p, dp, out)
        _, _, m1, m2, md = _measure_kernel(out)
        e1 = c1 - m1 if use_c1 else 0.0
        e2 = c2 - m2 if use_c2 else 0.0
        ed = _fold_density(d - md) if use_d else 0.0
        residual = max(abs(e1), max(abs(e2), abs(ed)))
        if residual < best_residual:
            best_residual = residual
            best[:, :] = out
            best_c1p, best_c2p, best_dp = c1p, c2p, dp
        if residual <= tol:
            return best, True, iterations, best_residual, best_c1p, best_c2p, best_dp
        if iterations >= max_iterations:
            return best, False, iterations, best_residual, best_c1p, best_c2p, best_dp
        iterations += 1
        c1p += e1
        c2p += e2
        dp += ed


@functools.lru_cache(maxsize=1024)
def _normalised_desired(n1, n2, c1, c2, d, tol, max_iterations):
    """Unit-writhe T_d for (c, d) (read-only array) and the solve diagnostics.

    The (c, d) fixed point does not depend on w (S only scales), hence the cache. Every
    solve starts cold from (c, d) itself, so the result is a pure function of the
    arguments: warm-starting from the previous target's solution was faster but made a
    run's result (to ~1e-12, amplified by contact dynamics) depend on what the process had
    computed before.
    """
    matrix, converged, iterations, residual, _, _, _ = _desired_kernel(
        n1, n2, c1, c2, d, c1, c2, d, tol, max_iterations)
    matrix.flags.writeable = False
    return matrix, bool(converged), int(iterations), float(residual)


def desired_writhe_matrix_info(
    n1: int,
    n2: int,
    writhe: float,
    center: tuple[float, float],
    density: float,
    *,
    tol: float = 1e-12,
    max_iterations: int = 100,
) -> DesiredWrithe:
    r"""Desired writhe matrix T_d = S(Tr(R(I, d − π/4), c), w) (paper eqs. 3–4, ref §4).

    **Definition** (ref §4, the project's reading of the paper): I (paper eq. 4) is
    represented as n1 point masses 1/n1 at (u_k, ½), u_k = (k + ½)/n1; R rotates them
    about o = (½, ½) by d′ − π/4, Tr moves them by c′ − o, and they are rasterised by
    bilinear splatting (which reproduces the paper's I exactly); S multiplies by w. The
    parameters (c′, d′) are corrected by the fixed point
    (c′, d′) += (c, d) − measure(T_d(c′, d′)), with measure = :func:`topology_coordinates`,
    until measuring T_d returns the requested (c, d) within ``tol``. Measured cold-start
    iterations for reachable targets (c in [0.35, 0.65]², |d| <= π/4): <= 26 for
    n1, n2 >= 6, up to ~40 for 4-5 segments; with 2-3 segments in a dimension some such
    targets are unreachable (e.g. 3×4 at |d| ≈ 0.59, c in a corner of the box).
    Warm-started calls (c, d moving slightly) need ~8. Σ T_d = w exactly. Results are
    cached per (n1, n2, c, d, tol, max_iterations).

    Single-segment chains: with n1 = 1 the matrix is one row, so c1 = ½ and d (−π/4 for
    a spread row) cannot be controlled: only c2 is matched; with n2 = 1 it is one column
    and only c1 is matched (the rotation is skipped). With n1 = n2 = 1, T_d = [[w]].

    Args:
        n1, n2: matrix shape (segments of chain 1 and chain 2), >= 1.
        writhe: w, dimensionless.
        center: (c1, c2), normalised to [0, 1].
        density: d [rad].
        tol: convergence tolerance on the measured center and density.
        max_iterations: cap on the fixed-point corrections (unreachable targets, e.g. a
            diagonal centred in a corner, do not converge).

    Returns:
        :class:`DesiredWrithe`; when not converged, ``matrix`` is the best one found
        (smallest residual). No exception for unreachable targets.
    """
    n1, n2 = int(n1), int(n2)
    if n1 < 1 or n2 < 1:
        raise ValueError(f"n1 and n2 must be >= 1, got n1={n1}, n2={n2}")
    c1, c2 = (float(c) for c in center)
    values = (float(writhe), c1, c2, float(density))
    if not all(math.isfinite(v) for v in values):
        raise ValueError(
            f"writhe, center and density must be finite, got writhe={writhe}, "
            f"center={tuple(center)}, density={density}"
        )
    matrix, converged, iterations, residual = _normalised_desired(
        n1, n2, c1, c2, values[3], float(tol), int(max_iterations)
    )
    return DesiredWrithe(values[0] * matrix, converged, iterations, residual)


def desired_writhe_matrix(
    n1: int,
    n2: int,
    writhe: float,
    center: tuple[float, float],
    density: float,
) -> np.ndarray:
    """T_d of shape (n1, n2) for topology coordinates (w, c, d): the ``matrix`` field of
    :func:`desired_writhe_matrix_info` (best matrix found, never raises on unreachable
    targets; check the info variant's ``converged`` when that matters)."""
    return desired_writhe_matrix_info(n1, n2, writhe, center, density).matrix


# --------------------------------------------------------------------------------------


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) every kernel once, so that the first
    control frame does not pay for it. Cheap to call again."""
    rng = np.random.default_rng(0)
    p = rng.normal(size=(3, 3))
    q = rng.normal(size=(4, 3))
    T = writhe_matrix(p, q)
    T, dp, dq = writhe_matrix_and_gradient(p, q)
    accumulate_point_gradient(T, dp, dq)
    gli_matrix(p[:-1], p[1:], q[:-1], q[1:])
    gli_matrix_and_gradient(p[:-1], p[1:], q[:-1], q[1:])
    topology_coordinates(T)
    _desired_kernel(3, 2, 0.5, 0.5, 0.1, 0.5, 0.5, 0.1, 1e-12, 5)
