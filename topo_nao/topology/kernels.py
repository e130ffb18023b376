"""Numba kernels: the GLI of one segment pair, its gradient, and the matrix loops.

Scalar versions of :mod:`topo_nao.topology.reference` (ref §1.1-1.3) and the loops over
segment sets, chains and weights that :mod:`topo_nao.topology.matrices` wraps.
"""

from __future__ import annotations

import math

import numpy as np

from topo_nao.topology.numerics import DEGENERACY_TOLERANCE, TOUCH_TOLERANCE
from topo_nao.topology.numerics import FOUR_PI as _FOUR_PI
from topo_nao.topology.numerics import TWO_PI as _TWO_PI
from topo_nao.topology.numerics import jit as _jit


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
def tree_gli_matrix_into(points, edges_a, edges_b, out):
    """out[i, j] (na, nb) = GLI of segment points[edges_a[i, 0]] → points[edges_a[i, 1]]
    with points[edges_b[j, 0]] → points[edges_b[j, 1]]: :func:`_gli_matrix_kernel` on a
    point set (N, 3) and segments as node index pairs (E, 2) (no gathered copies). No
    checks: for callers that validated their shapes once (else :func:`tree_gli_matrix`)."""
    for i in range(edges_a.shape[0]):
        a0, a1 = edges_a[i, 0], edges_a[i, 1]
        p1x, p1y, p1z = points[a0, 0], points[a0, 1], points[a0, 2]
        p2x, p2y, p2z = points[a1, 0], points[a1, 1], points[a1, 2]
        for j in range(edges_b.shape[0]):
            b0, b1 = edges_b[j, 0], edges_b[j, 1]
            out[i, j] = _pair_gli(
                p1x, p1y, p1z, p2x, p2y, p2z,
                points[b0, 0], points[b0, 1], points[b0, 2], points[b1, 0], points[b1, 1], points[b1, 2],
            )  # fmt: skip


@_jit
def tree_pair_gradient(points, n1, n2, n3, n4, out):
    """∂GLI/∂(p1, p2, p3, p4) (4, 3) into ``out`` of the segment pair points[n1] →
    points[n2], points[n3] → points[n4] (:func:`_pair_gli_gradient`, the bits of
    :func:`_gli_matrix_gradient_kernel`'s entry); returns the GLI. For compiled callers
    that need the gradients of a few entries of a tree matrix (no checks)."""
    return _pair_gli_gradient(
        points[n1, 0], points[n1, 1], points[n1, 2], points[n2, 0], points[n2, 1], points[n2, 2],
        points[n3, 0], points[n3, 1], points[n3, 2], points[n4, 0], points[n4, 1], points[n4, 2], out,
    )  # fmt: skip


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

