"""Tests of topo_nao.topology against the facts of reference/topology-math.md (ref §1-4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from topo_nao import topology as tp

RNG_SEED = 20100618
PROPERTY_SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much]
)


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def segments_of(points):
    points = np.asarray(points, dtype=float)
    return points[:-1], points[1:]


def reference_writhe(gli_impl, P, Q):
    """Writhe matrix of polylines with a broadcasting pairwise GLI implementation."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    return gli_impl(P[:-1, None], P[1:, None], Q[None, :-1], Q[None, 1:])


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(200)
_GL_NODES = 0.5 * (_GL_NODES + 1.0)
_GL_WEIGHTS = 0.5 * _GL_WEIGHTS


def quadrature_gli(p1, p2, p3, p4):
    """Brute-force 200x200 Gauss-Legendre quadrature of paper eq. (1) for two segments."""
    r12, r34 = p2 - p1, p4 - p3
    g1 = p1 + _GL_NODES[:, None] * r12
    g2 = p3 + _GL_NODES[:, None] * r34
    diff = g1[:, None, :] - g2[None, :, :]
    integrand = (diff @ np.cross(r12, r34)) / np.linalg.norm(diff, axis=-1) ** 3
    return float(_GL_WEIGHTS @ integrand @ _GL_WEIGHTS) / (4.0 * math.pi)


def segment_distance_lower_bound(p1, p2, p3, p4):
    """Minimum distance between the two segments, sampled on a fine grid (test filter)."""
    s = np.linspace(0.0, 1.0, 41)[:, None]
    a = p1 + s * (p2 - p1)
    b = p3 + s * (p4 - p3)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=-1)))


def relative_volume(p1, p2, p3, p4):
    """|(r34 x r12).r13| / (|r12||r34||r13|): distance from the degenerate set (ref §1.2)."""
    r12, r34, r13 = p2 - p1, p4 - p3, p3 - p1
    scale = np.linalg.norm(r12, axis=-1) * np.linalg.norm(r34, axis=-1) * np.linalg.norm(
        r13, axis=-1
    )
    return np.abs(np.einsum("...k,...k", np.cross(r34, r12), r13)) / np.maximum(scale, 1e-300)


def well_conditioned(P, Q, min_rel=1e-3, min_len=0.05):
    P, Q = np.asarray(P), np.asarray(Q)
    if np.min(np.linalg.norm(np.diff(P, axis=0), axis=1)) < min_len:
        return False
    if np.min(np.linalg.norm(np.diff(Q, axis=0), axis=1)) < min_len:
        return False
    rel = relative_volume(P[:-1, None], P[1:, None], Q[None, :-1], Q[None, 1:])
    return bool(np.min(rel) > min_rel)


def circle(n, center, axis1, axis2, radius=1.0):
    """Closed polygon of n segments (n+1 points, last = first)."""
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = np.asarray(center, float) + radius * (
        np.cos(t)[:, None] * np.asarray(axis1, float) + np.sin(t)[:, None] * np.asarray(axis2, float)
    )
    pts[-1] = pts[0]
    return pts


EX, EY, EZ = np.eye(3)


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return quaternion_matrix(q)


def quaternion_matrix(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def unsigned_four_arcsin_gli(p1, p2, p3, p4):
    """DELIBERATELY WRONG: Klenin & Langowski (2000) method 1a WITHOUT the sign factor.

    The bare four-arcsin sum equals |GLI| (ref §1.1). Several public codes ship this; the
    suite must reject it (see test_linking_checks_reject_unsigned_variant).
    """
    p1, p2, p3, p4 = np.broadcast_arrays(*(np.asarray(p, float) for p in (p1, p2, p3, p4)))
    r13, r14, r23, r24 = p3 - p1, p4 - p1, p3 - p2, p4 - p2

    def unit_normal(a, b):
        c = np.cross(a, b)
        return c / np.linalg.norm(c, axis=-1, keepdims=True)

    n1, n2 = unit_normal(r13, r14), unit_normal(r14, r24)
    n3, n4 = unit_normal(r24, r23), unit_normal(r23, r13)

    def asin_dot(a, b):
        return np.arcsin(np.clip(np.einsum("...k,...k", a, b), -1.0, 1.0))

    total = asin_dot(n1, n2) + asin_dot(n2, n3) + asin_dot(n3, n4) + asin_dot(n4, n1)
    return total / (4.0 * math.pi)


def hopf_link(n=64):
    """Unit circle in the xy-plane and a unit circle in the xz-plane through its centre."""
    return circle(n, 0 * EX, EX, EY), circle(n, EX, EX, EZ)


def unlinked_circles(n=64):
    """As hopf_link but the second circle centred at (3, 0, 0): not linked."""
    return circle(n, 0 * EX, EX, EY), circle(n, 3 * EX, EX, EZ)


def linking_failures(gli_impl):
    """Failed linking-number facts (ref §2) for a pairwise GLI implementation."""
    failures = []
    A, B = hopf_link()
    w = reference_writhe(gli_impl, A, B).sum()
    if abs(abs(w) - 1.0) > 1e-9:
        failures.append(f"Hopf link |w| = {abs(w):.6f} != 1")
    w_rev = reference_writhe(gli_impl, A, B[::-1]).sum()
    if abs(w_rev + w) > 1e-9:
        failures.append(f"Hopf link reversed gives {w_rev:.6f}, not {-w:.6f}")
    A, C = unlinked_circles()
    w0 = reference_writhe(gli_impl, A, C).sum()
    if abs(w0) > 1e-9:
        failures.append(f"unlinked circles w = {w0:.6f} != 0")
    return failures


def torus_link(k, n=240, major=2.0, minor=0.6):
    """T(2, 2k): two (1, k) curves on a torus, half a meridian turn apart."""
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    chains = []
    for phase in (0.0, math.pi):
        theta = k * t + phase
        pts = np.stack(
            [
                (major + minor * np.cos(theta)) * np.cos(t),
                (major + minor * np.cos(theta)) * np.sin(t),
                minor * np.sin(theta),
            ],
            axis=1,
        )
        pts[-1] = pts[0]
        chains.append(pts)
    return chains


def double_helix(half_turns, radius, length, n, phase):
    """Strand of a double helix: radius r, length L along z, k half-turns, n segments."""
    t = np.linspace(0.0, 1.0, n + 1)
    theta = math.pi * half_turns * t + phase
    return np.stack([radius * np.cos(theta), radius * np.sin(theta), length * t], axis=1)


def coil(n, z0, z1, radius, turns=2.0):
    """Helical coil around the z axis from height z0 to z1, n segments."""
    t = np.linspace(0.0, 1.0, n + 1)
    theta = 2.0 * math.pi * turns * t
    return np.stack([radius * np.cos(theta), radius * np.sin(theta), z0 + (z1 - z0) * t], axis=1)


def straight_chain(n, length=1.0):
    return np.stack([np.zeros(n + 1), np.zeros(n + 1), np.linspace(0.0, length, n + 1)], axis=1)


def random_pairs(rng, count, min_distance=0.3):
    """Random non-degenerate segment pairs (rows of 4 points) at least min_distance apart."""
    out = []
    while len(out) < count:
        p = rng.normal(size=(4, 3))
        if segment_distance_lower_bound(*p) > min_distance and relative_volume(*p) > 1e-3:
            out.append(p)
    return np.array(out)


# --------------------------------------------------------------------------------------
# 1. GLI of two segments (ref §1)
# --------------------------------------------------------------------------------------


def test_gli_matches_brute_force_quadrature_of_eq1():
    rng = np.random.default_rng(RNG_SEED)
    for p in random_pairs(rng, 25):
        assert float(tp.gli(*p)) == pytest.approx(quadrature_gli(*p), abs=1e-10)


def test_gli_matches_quadrature_near_coplanar():
    # Nearly coplanar, well-separated pairs: smooth integrand, so the quadrature is exact;
    # topoly 1.2.1 is off by ~1e-4 on such pairs, the solid-angle form is not.
    rng = np.random.default_rng(RNG_SEED + 1)
    for height in (1e-3, 1e-5, 1e-8):
        for _ in range(5):
            p = rng.normal(size=(4, 3))
            p[:, 2] = 0.0
            p[2:, 0] += 4.0  # second segment well away from the first
            p[3, 2] = height
            assert float(tp.gli(*p)) == pytest.approx(quadrature_gli(*p), abs=1e-12)


def test_perpendicular_segments_exact_one_sixth():
    # length L = 2 centred on the common perpendicular at distance h = 1 (ref §1.2)
    p1, p2 = np.array([-1.0, 0, 0]), np.array([1.0, 0, 0])
    p3, p4 = np.array([0.0, -1, 1]), np.array([0.0, 1, 1])
    value = float(tp.gli(p1, p2, p3, p4))
    assert abs(value) == pytest.approx(1.0 / 6.0, abs=1e-15)
    assert np.sign(value) == np.sign(quadrature_gli(p1, p2, p3, p4))
    # swapping the direction of one segment flips the sign; swapping segments does not
    assert float(tp.gli(p2, p1, p3, p4)) == pytest.approx(-value, abs=1e-15)
    assert float(tp.gli(p3, p4, p1, p2)) == pytest.approx(value, abs=1e-15)


@pytest.mark.parametrize("length, height", [(1.0, 0.1), (2.0, 1.0), (0.3, 2.0), (5.0, 0.42 * 5.0)])
def test_perpendicular_segments_asin_formula(length, height):
    half = 0.5 * length
    rot = random_rotation(np.random.default_rng(int(100 * length + height)))
    pts = np.array([[-half, 0, 0], [half, 0, 0], [0, -half, height], [0, half, height]]) @ rot.T
    expected = math.asin(length**2 / (length**2 + 4 * height**2)) / math.pi
    assert abs(float(tp.gli(*pts))) == pytest.approx(expected, abs=1e-14)


def test_sigma_bound_reached_near_h_over_l_042():
    # ref §1.2: |GLI| = 0.2 at h/L ~ 0.42
    h_over_l = 0.5 * math.sqrt(1.0 / math.sin(0.2 * math.pi) - 1.0)
    assert h_over_l == pytest.approx(0.42, abs=0.005)


def test_gli_magnitude_below_one_half():
    rng = np.random.default_rng(RNG_SEED + 2)
    p = rng.normal(size=(4, 20000, 3))
    values = tp.gli(*p)
    assert np.all(np.isfinite(values)) and np.max(np.abs(values)) < 0.5
    # very long skew segments tend to 1/2 but stay below
    long = np.array([[-1e6, 0, 0], [1e6, 0, 0], [0, -1e6, 1.0], [0, 1e6, 1.0]])
    value = abs(float(tp.gli(*long)))
    assert 0.4999 < value < 0.5
    # a segment about to pass through the other: jump by exactly 1 across it
    above = float(tp.gli([-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 1e-7], [0, 1.0, 1e-7]))
    below = float(tp.gli([-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, -1e-7], [0, 1.0, -1e-7]))
    assert abs(above - below) == pytest.approx(1.0, abs=1e-6)


def _degenerate_cases():
    rng = np.random.default_rng(7)
    rot = random_rotation(rng)
    shift = rng.normal(size=3)
    cases = {
        "parallel": [[0, 0, 0], [1, 0, 0], [0.3, 1, 0.5], [2.0, 1, 0.5]],
        "antiparallel": [[0, 0, 0], [1, 0, 0], [2.0, 1, 0.5], [0.3, 1, 0.5]],
        "coplanar crossing": [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]],
        "coplanar not crossing": [[-1, 0, 0], [1, 0, 0], [3, -1, 0], [4, 1, 0]],
        "coplanar T": [[-1, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]],
        "shared start": [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 1]],
        "shared end": [[0, 0, 0], [1, 0, 0], [0, 1, 1], [1, 0, 0]],
        "end meets start": [[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 1]],
        "start meets end": [[0, 0, 0], [1, 0, 0], [0, 1, 1], [0, 0, 0]],
        "collinear apart": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]],
        "collinear overlapping": [[0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0]],
        "zero length first": [[0.2, 0.1, 0.3], [0.2, 0.1, 0.3], [0, -1, 1], [0, 1, 1]],
        "zero length second": [[-1, 0, 0], [1, 0, 0], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]],
        "all equal": [[1, 1, 1]] * 4,
    }
    out = {}
    for name, pts in cases.items():
        pts = np.array(pts, dtype=float)
        out[name] = pts
        out[name + " (rotated)"] = pts @ rot.T + shift  # rounding: caught by the tolerance
    return out


DEGENERATE = _degenerate_cases()


SINGULAR_CASES = {
    "coplanar crossing", "coplanar T", "shared start", "shared end", "end meets start",
    "start meets end", "collinear overlapping", "all equal",
}
"""Degenerate cases whose segments share a point: the only pairs without a gradient."""


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_degenerate_pairs_exactly_zero(name):
    p = DEGENERATE[name]
    assert float(tp.gli(*p)) == 0.0
    assert tp.gli_matrix(p[:1], p[1:2], p[2:3], p[3:4])[0, 0] == 0.0
    T, G = tp.gli_matrix_and_gradient(p[:1], p[1:2], p[2:3], p[3:4])
    assert T[0, 0] == 0.0
    grad = tp.gli_gradient(*p)
    assert grad.shape == (4, 3)
    base = name.removesuffix(" (rotated)")
    if base in SINGULAR_CASES:  # intersecting or touching: singular, gradient 0
        assert np.all(grad == 0.0) and np.all(G == 0.0)
    else:  # GLI is smooth here: the true gradient, equal in the kernels
        np.testing.assert_allclose(grad, central_differences(p), rtol=0, atol=FD_ATOL)
        np.testing.assert_allclose(G[0, 0], grad, rtol=0, atol=1e-15)


FD_STEP = 1e-6
FD_ATOL = 1e-8
"""Central differences with step h = 1e-6 [m] on pairs whose segments are >= 0.1 apart.
Truncation error h²|∂³GLI|/6 with |∂³GLI| ≲ 1/r³ = 1e3 m⁻³: ~2e-10; rounding: GLI is
computed to ~1e-16 absolute (the values are ~h|∇GLI| ≈ 1e-7 here), divided by 2h: ~1e-10.
So 1e-8 [1/m] is ~50× the expected error and still 1e4–1e8 times smaller than the
gradients checked (0.01–10 per metre; a zero gradient, the old treatment, fails)."""


def central_differences(p, h=FD_STEP):
    """∂GLI/∂(p1..p4) (4, 3) by central differences on each of the 12 coordinates."""
    p = np.asarray(p, dtype=float)
    out = np.empty((4, 3))
    for k in range(4):
        for x in range(3):
            up, down = p.copy(), p.copy()
            up[k, x] += h
            down[k, x] -= h
            out[k, x] = (float(tp.gli(*up)) - float(tp.gli(*down))) / (2.0 * h)
    return out


def _unit(v):
    return v / np.linalg.norm(v)


def parallel_pairs(rng, n):
    """Random parallel (or antiparallel) non-touching segment pairs, (n, 4, 3), at
    robot scale: lengths 0.05-0.3 m, 0.1-0.3 m apart."""
    out = []
    while len(out) < n:
        p1 = rng.uniform(-0.3, 0.3, 3)
        u = _unit(rng.normal(size=3))
        p2 = p1 + rng.uniform(0.05, 0.3) * u
        off = _unit(np.cross(u, rng.normal(size=3))) * rng.uniform(0.1, 0.3)
        p3 = p1 + off + rng.uniform(-0.2, 0.2) * u
        p4 = p3 + rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.3) * u
        out.append([p1, p2, p3, p4])
    return np.array(out)


def coplanar_pairs(rng, n, min_distance=0.1):
    """Random coplanar segment pairs that do not cross, at least min_distance apart."""
    out = []
    while len(out) < n:
        origin = rng.uniform(-0.3, 0.3, 3)
        e1 = _unit(rng.normal(size=3))
        e2 = _unit(np.cross(e1, rng.normal(size=3)))
        uv = rng.uniform(-0.4, 0.4, size=(4, 2))
        pts = origin + uv[:, :1] * e1 + uv[:, 1:] * e2
        if segment_distance_lower_bound(*pts) < min_distance:
            continue
        if min(np.linalg.norm(pts[1] - pts[0]), np.linalg.norm(pts[3] - pts[2])) < 0.05:
            continue
        out.append(pts)
    return np.array(out)


@pytest.mark.parametrize("family", ["parallel", "coplanar"])
def test_gradient_matches_finite_differences_at_degenerate_pairs(family):
    rng = np.random.default_rng(RNG_SEED + (11 if family == "parallel" else 12))
    pairs = parallel_pairs(rng, 8) if family == "parallel" else coplanar_pairs(rng, 8)
    for p in pairs:
        assert relative_volume(*p) < 1e-12  # on the degenerate set: GLI is 0 here ...
        assert float(tp.gli(*p)) == 0.0
        grad = tp.gli_gradient(*p)
        assert np.abs(grad).max() > 1e-2  # ... but its gradient is not
        np.testing.assert_allclose(grad, central_differences(p), rtol=0, atol=FD_ATOL)
        # the identities of ref §1.3 hold there too
        assert np.abs(grad.sum(axis=0)).max() < 1e-12
        assert np.abs(np.cross(p, grad).sum(axis=0)).max() < 1e-12
        # and the kernels agree with the reference
        _, G = tp.gli_matrix_and_gradient(p[:1], p[1:2], p[2:3], p[3:4])
        np.testing.assert_allclose(G[0, 0], grad, rtol=0, atol=1e-14)
        T, dP, dQ = tp.writhe_matrix_and_gradient(p[:2], p[2:])
        np.testing.assert_allclose(np.concatenate([dP[0, 0], dQ[0, 0]]), grad, rtol=0, atol=1e-14)


def test_intersecting_pairs_stay_singular():
    # coplanar segments that cross (or touch) at random places: GLI jumps by 1 across
    # them (no derivative), so value and gradient are 0 in the reference and the kernels
    rng = np.random.default_rng(RNG_SEED + 13)
    for _ in range(10):
        origin = rng.uniform(-0.3, 0.3, 3)
        e1 = _unit(rng.normal(size=3))
        e2 = _unit(np.cross(e1, rng.normal(size=3)))
        e3 = np.cross(e1, e2)
        x = origin + rng.uniform(-0.1, 0.1) * e1  # the crossing point
        u, v = _unit(rng.normal(size=2)), _unit(rng.normal(size=2))
        s, t = rng.uniform(0.0, 1.0, 2)
        s = rng.choice([s, 0.0, 1.0])  # crossing inside, or touching at an endpoint
        la, lb = rng.uniform(0.1, 0.3, 2)
        da, db = (u[0] * e1 + u[1] * e2) * la, (v[0] * e1 + v[1] * e2) * lb
        p = np.array([x - s * da, x + (1 - s) * da, x - t * db, x + (1 - t) * db])
        assert float(tp.gli(*p)) == 0.0
        assert np.all(tp.gli_gradient(*p) == 0.0)
        T, G = tp.gli_matrix_and_gradient(p[:1], p[1:2], p[2:3], p[3:4])
        assert T[0, 0] == 0.0 and np.all(G == 0.0)
        if 0.0 < s < 1.0 and 0.02 < t < 0.98:  # a real crossing: the jump that makes it singular
            up, down = p.copy(), p.copy()
            up[2:] += 1e-7 * e3
            down[2:] -= 1e-7 * e3
            assert abs(float(tp.gli(*up)) - float(tp.gli(*down))) == pytest.approx(1.0, abs=1e-5)


def test_near_degenerate_gradient_finite_and_smooth():
    # heights ~1e-9 above coplanar: the arcsin chain rule would lose digits / NaN (ref §1.3)
    for height in (1e-6, 1e-9):
        p = np.array([[0, 0, 0], [1, 0.2, 0], [2.0, -1, 0], [2.5, 1, height]])
        grad = tp.gli_gradient(*p)
        assert np.all(np.isfinite(grad))
        step = 1e-3 * height
        up, down = p.copy(), p.copy()
        up[3, 2] += step
        down[3, 2] -= step
        fd = (float(tp.gli(*up)) - float(tp.gli(*down))) / (2 * step)
        assert grad[3, 2] == pytest.approx(fd, rel=1e-6)


def test_gli_broadcasts():
    rng = np.random.default_rng(3)
    p1 = rng.normal(size=(5, 1, 3))
    p2 = rng.normal(size=(1, 4, 3))
    p3 = rng.normal(size=3)
    p4 = rng.normal(size=(5, 4, 3))
    assert tp.gli(p1, p2, p3, p4).shape == (5, 4)
    assert tp.gli_gradient(p1, p2, p3, p4).shape == (5, 4, 4, 3)
    assert np.ndim(tp.gli(p3, p3 + 1, p3 - [1, 0, 0], p3 + [0, 2, 1])) == 0
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        tp.gli(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))


# --------------------------------------------------------------------------------------
# 2. linking numbers of closed polygons and the unsigned-variant trap (ref §1.1, §2)
# --------------------------------------------------------------------------------------


def test_hopf_link_plus_minus_one():
    A, B = hopf_link()
    w = tp.writhe_matrix(A, B).sum()
    # B passes through A's disk against A's normal: linking number -1 in eq. (1)'s sign
    assert w == pytest.approx(-1.0, abs=1e-12)
    assert tp.writhe_matrix(A, B[::-1]).sum() == pytest.approx(1.0, abs=1e-12)
    assert tp.writhe_matrix(A[::-1], B).sum() == pytest.approx(1.0, abs=1e-12)
    assert tp.writhe_matrix(B, A).sum() == pytest.approx(-1.0, abs=1e-12)


def test_unlinked_circles_zero():
    A, C = unlinked_circles()
    assert tp.writhe_matrix(A, C).sum() == pytest.approx(0.0, abs=1e-12)
    far = circle(17, [0.3, 5.0, -2.0], EY, EZ, radius=0.7)
    assert tp.writhe_matrix(A, far).sum() == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_torus_links_give_k(k):
    A, B = torus_link(k)
    w = tp.writhe_matrix(A, B).sum()
    assert abs(w) == pytest.approx(k, abs=1e-10)
    assert tp.writhe_matrix(A, B[::-1]).sum() == pytest.approx(-w, abs=1e-10)


@pytest.mark.parametrize(
    "half_turns, expected", [(1, 0.490), (2, 0.981), (3, 1.472), (4, 1.964)]
)
def test_double_helix_close_to_half_turns_over_two(half_turns, expected):
    # two open strands at radius r on opposite sides (phase 0 and pi), k half-turns over
    # length L, r/L = 0.01, 100 segments each: reproduces ref §2's listed values
    A = double_helix(half_turns, 0.01, 1.0, 100, 0.0)
    B = double_helix(half_turns, 0.01, 1.0, 100, math.pi)
    w = tp.writhe_matrix(A, B).sum()
    assert w == pytest.approx(expected, abs=6e-4)
    assert w < half_turns / 2  # not exactly k/2 ...
    wide = tp.writhe_matrix(
        double_helix(half_turns, 0.05, 1.0, 100, 0.0),
        double_helix(half_turns, 0.05, 1.0, 100, math.pi),
    ).sum()
    assert half_turns / 2 - wide > half_turns / 2 - w  # ... the shortfall grows with r/L


@pytest.mark.parametrize("impl_name, expect_pass", [("gli", True), ("unsigned", False)])
def test_linking_checks_reject_unsigned_variant(impl_name, expect_pass):
    impl = {"gli": tp.gli, "unsigned": unsigned_four_arcsin_gli}[impl_name]
    failures = linking_failures(impl)
    assert (not failures) == expect_pass, failures


def test_unsigned_variant_values_match_reference():
    # ref §1.1: without the sign factor a Hopf link gives +1.189, unlinked circles +0.187
    A, B = hopf_link()
    assert reference_writhe(unsigned_four_arcsin_gli, A, B).sum() == pytest.approx(1.189, abs=1e-3)
    A, C = unlinked_circles()
    assert reference_writhe(unsigned_four_arcsin_gli, A, C).sum() == pytest.approx(0.187, abs=1e-3)
    # and it is |GLI| of the true value pair by pair
    rng = np.random.default_rng(11)
    p = random_pairs(rng, 10, min_distance=0.1).transpose(1, 0, 2)
    assert np.allclose(unsigned_four_arcsin_gli(*p), np.abs(tp.gli(*p)), atol=1e-12)


# --------------------------------------------------------------------------------------
# 3. symmetries of the writhe matrix (ref §2), property tests
# --------------------------------------------------------------------------------------

# fixed generic jitter keeps hypothesis' favourite values (0, +-1, repeats) off the
# degenerate set, assume() removes what is left near it
_JITTER = 1e-3 * np.sin(np.arange(1, 61, dtype=float) * 1.618).reshape(20, 3)


def _chain(n_min=2, n_max=6):
    return st.integers(n_min, n_max).flatmap(
        lambda n: arrays(
            np.float64,
            (n, 3),
            elements=st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, width=64),
        ).map(lambda a: a + _JITTER[: a.shape[0]])
    )


chains = _chain()


@PROPERTY_SETTINGS
@given(P=chains, Q=chains)
def test_swap_chains_transposes(P, Q):
    assume(well_conditioned(P, Q))
    np.testing.assert_allclose(tp.writhe_matrix(Q, P), tp.writhe_matrix(P, Q).T, atol=1e-12)


@PROPERTY_SETTINGS
@given(P=chains, Q=chains)
def test_reverse_chain_negates_flipud(P, Q):
    assume(well_conditioned(P, Q))
    T = tp.writhe_matrix(P, Q)
    np.testing.assert_allclose(tp.writhe_matrix(P[::-1], Q), -np.flipud(T), atol=1e-12)
    np.testing.assert_allclose(tp.writhe_matrix(P, Q[::-1]), -np.fliplr(T), atol=1e-12)


@PROPERTY_SETTINGS
@given(P=chains, Q=chains, axis=st.integers(0, 2))
def test_mirror_negates(P, Q, axis):
    assume(well_conditioned(P, Q))
    mirror = np.ones(3)
    mirror[axis] = -1.0
    np.testing.assert_allclose(
        tp.writhe_matrix(P * mirror, Q * mirror), -tp.writhe_matrix(P, Q), atol=1e-12
    )


@PROPERTY_SETTINGS
@given(
    P=chains,
    Q=chains,
    quat=arrays(np.float64, 4, elements=st.floats(-1, 1, allow_nan=False, width=64)),
    shift=arrays(np.float64, 3, elements=st.floats(-10, 10, allow_nan=False, width=64)),
    scale=st.floats(0.01, 100.0),
)
def test_rigid_motion_and_scale_invariant(P, Q, quat, shift, scale):
    assume(well_conditioned(P, Q))
    assume(np.linalg.norm(quat) > 0.1)
    R = quaternion_matrix(quat)
    T = tp.writhe_matrix(P, Q)
    moved = tp.writhe_matrix(P @ R.T + shift, Q @ R.T + shift)
    np.testing.assert_allclose(moved, T, atol=1e-10)
    np.testing.assert_allclose(tp.writhe_matrix(scale * P, scale * Q), T, atol=1e-11)


@PROPERTY_SETTINGS
@given(P=chains, Q=chains, data=st.data())
def test_splitting_a_segment_splits_its_row(P, Q, data):
    assume(well_conditioned(P, Q))
    k = data.draw(st.integers(0, P.shape[0] - 2))
    f = data.draw(st.floats(0.1, 0.9))
    split = np.insert(P, k + 1, P[k] + f * (P[k + 1] - P[k]), axis=0)
    T = tp.writhe_matrix(P, Q)
    T_split = tp.writhe_matrix(split, Q)
    assert T_split.shape == (T.shape[0] + 1, T.shape[1])
    np.testing.assert_allclose(T_split[k] + T_split[k + 1], T[k], atol=1e-12)
    np.testing.assert_array_equal(np.delete(T_split, [k, k + 1], axis=0), np.delete(T, k, axis=0))


# --------------------------------------------------------------------------------------
# 4. numba kernels against the numpy reference
# --------------------------------------------------------------------------------------


def test_numba_kernels_match_numpy_reference():
    rng = np.random.default_rng(RNG_SEED + 3)
    for n1, n2 in [(1, 1), (1, 5), (4, 1), (19, 19), (7, 12)]:
        P = np.cumsum(rng.normal(size=(n1 + 1, 3)), axis=0)
        Q = np.cumsum(rng.normal(size=(n2 + 1, 3)), axis=0) + 0.3
        if n1 >= 3:
            P[2] = P[1]  # a zero-length segment: degenerate rows must agree too
        T_ref = reference_writhe(tp.gli, P, Q)
        G_ref = tp.gli_gradient(P[:-1, None], P[1:, None], Q[None, :-1], Q[None, 1:])
        np.testing.assert_allclose(tp.writhe_matrix(P, Q), T_ref, rtol=0, atol=1e-13)
        T, dP, dQ = tp.writhe_matrix_and_gradient(P, Q)
        scale = max(1.0, np.abs(G_ref).max())
        np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(dP, G_ref[:, :, :2], rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(dQ, G_ref[:, :, 2:], rtol=0, atol=1e-13 * scale)
        sa, ea = segments_of(P)
        sb, eb = segments_of(Q)
        np.testing.assert_allclose(tp.gli_matrix(sa, ea, sb, eb), T_ref, rtol=0, atol=1e-13)
        T2, G2 = tp.gli_matrix_and_gradient(sa, ea, sb, eb)
        np.testing.assert_allclose(T2, T_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(G2, G_ref, rtol=0, atol=1e-13 * scale)


def test_matrix_wrappers_accept_lists_and_other_dtypes_and_validate():
    P = [[0, 0, 0], [1, 0, 0], [1, 1, 0]]
    Q = np.array([[0.5, -1, 1], [0.5, 1, 1], [0.5, 1, -1]], dtype=np.float32)
    T = tp.writhe_matrix(P, Q)
    assert T.shape == (2, 2) and T.dtype == np.float64
    Pf = np.asfortranarray(np.array(P, float))
    np.testing.assert_array_equal(tp.writhe_matrix(Pf, Q), T)
    with pytest.raises(ValueError, match="points_a must have shape"):
        tp.writhe_matrix(np.zeros((1, 3)), Q)
    with pytest.raises(ValueError, match="starts_a and ends_a"):
        tp.gli_matrix(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((1, 3)), np.ones((1, 3)))


# --------------------------------------------------------------------------------------
# 5. gradients (ref §1.3)
# --------------------------------------------------------------------------------------

FD_STEP = 1e-6


def numeric_gradient(f, x):
    """Central finite differences of scalar f at array x (any shape)."""
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        up, down = x.copy(), x.copy()
        up[idx] += FD_STEP
        down[idx] -= FD_STEP
        g[idx] = (f(up) - f(down)) / (2 * FD_STEP)
    return g


def test_gli_gradient_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED + 4)
    for p in random_pairs(rng, 10, min_distance=0.2):
        fd = numeric_gradient(lambda x: float(tp.gli(*x)), p)
        np.testing.assert_allclose(tp.gli_gradient(*p), fd, rtol=1e-6, atol=1e-8)


def test_gli_gradient_identities():
    rng = np.random.default_rng(RNG_SEED + 5)
    p = rng.normal(size=(4, 500, 3))
    grads = [tp.gli_gradient(*p)]
    _, G = tp.gli_matrix_and_gradient(p[0], p[1], p[2], p[3])
    idx = np.arange(500)
    grads.append(G[idx, idx])
    pts = np.moveaxis(p, 0, 1)  # (500, 4, 3)
    for grad in grads:
        tol = 1e-12 * np.maximum(1.0, np.abs(grad).max(axis=(1, 2)) * np.abs(pts).max(axis=(1, 2)))
        translation = grad.sum(axis=1)
        scale = np.einsum("nkx,nkx->n", pts, grad)
        rotation = np.cross(pts, grad).sum(axis=1)
        assert np.all(np.abs(translation).max(axis=1) <= tol)
        assert np.all(np.abs(scale) <= tol)
        assert np.all(np.abs(rotation).max(axis=1) <= tol)


def test_gli_matrix_and_gradient_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED + 6)
    sa, ea = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    sb, eb = rng.normal(size=(2, 3)) + 0.5, rng.normal(size=(2, 3)) - 0.5
    T, G = tp.gli_matrix_and_gradient(sa, ea, sb, eb)
    for i in range(3):
        for j in range(2):
            pts = np.array([sa[i], ea[i], sb[j], eb[j]])
            fd = numeric_gradient(lambda x: float(tp.gli(*x)), pts)
            np.testing.assert_allclose(G[i, j], fd, rtol=1e-6, atol=1e-8)


def test_writhe_matrix_gradient_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED + 7)
    P = np.cumsum(rng.normal(size=(4, 3)), axis=0)
    Q = np.cumsum(rng.normal(size=(5, 3)), axis=0) + [0.4, 0.2, -0.1]
    T, dP, dQ = tp.writhe_matrix_and_gradient(P, Q)
    n1, n2 = T.shape
    for k in range(n1 + 1):
        for x in range(3):
            up, down = P.copy(), P.copy()
            up[k, x] += FD_STEP
            down[k, x] -= FD_STEP
            fd = (tp.writhe_matrix(up, Q) - tp.writhe_matrix(down, Q)) / (2 * FD_STEP)
            analytic = np.zeros((n1, n2))
            if k < n1:
                analytic[k] += dP[k, :, 0, x]
            if k >= 1:
                analytic[k - 1] += dP[k - 1, :, 1, x]
            np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-8)
    for k in range(n2 + 1):
        for x in range(3):
            up, down = Q.copy(), Q.copy()
            up[k, x] += FD_STEP
            down[k, x] -= FD_STEP
            fd = (tp.writhe_matrix(P, up) - tp.writhe_matrix(P, down)) / (2 * FD_STEP)
            analytic = np.zeros((n1, n2))
            if k < n2:
                analytic[:, k] += dQ[:, k, 0, x]
            if k >= 1:
                analytic[:, k - 1] += dQ[:, k - 1, 1, x]
            np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-8)


def test_accumulate_point_gradient_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED + 8)
    P = np.cumsum(rng.normal(size=(5, 3)), axis=0)
    Q = np.cumsum(rng.normal(size=(4, 3)), axis=0) + [0.3, -0.2, 0.1]
    W = rng.normal(size=(4, 3))
    T, dP, dQ = tp.writhe_matrix_and_gradient(P, Q)
    gP, gQ = tp.accumulate_point_gradient(W, dP, dQ)
    assert gP.shape == P.shape and gQ.shape == Q.shape
    np.testing.assert_allclose(
        gP, numeric_gradient(lambda x: float((W * tp.writhe_matrix(x, Q)).sum()), P),
        rtol=1e-6, atol=1e-8,
    )  # fmt: skip
    np.testing.assert_allclose(
        gQ, numeric_gradient(lambda x: float((W * tp.writhe_matrix(P, x)).sum()), Q),
        rtol=1e-6, atol=1e-8,
    )  # fmt: skip
    # translation identity for the total writhe gradient: sum over all points is zero
    gP1, gQ1 = tp.accumulate_point_gradient(np.ones_like(T), dP, dQ)
    assert np.abs(gP1.sum(0) + gQ1.sum(0)).max() < 1e-12 * max(1, np.abs(gP1).max())
    with pytest.raises(ValueError, match="weights must have shape"):
        tp.accumulate_point_gradient(W[:, :2], dP, dQ)


def test_accumulate_segment_gradient_matches_finite_differences():
    rng = np.random.default_rng(RNG_SEED + 9)
    sa, ea = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    sb, eb = rng.normal(size=(4, 3)) + 0.5, rng.normal(size=(4, 3)) - 0.5
    W = rng.normal(size=(3, 4))
    _, G = tp.gli_matrix_and_gradient(sa, ea, sb, eb)
    got = tp.accumulate_segment_gradient(W, G)
    args = [sa, ea, sb, eb]
    for slot in range(4):

        def f(x, slot=slot):
            a = list(args)
            a[slot] = x
            return float((W * tp.gli_matrix(*a)).sum())

        np.testing.assert_allclose(got[slot], numeric_gradient(f, args[slot]), rtol=1e-6, atol=1e-8)


# --------------------------------------------------------------------------------------
# 6. tree paths (paper §II.C)
# --------------------------------------------------------------------------------------


def test_path_writhe_matrix_from_tree_matrix():
    rng = np.random.default_rng(RNG_SEED + 10)
    # tree a: 6 nodes, edges stored parent->child; tree b: 5 nodes
    nodes_a = rng.normal(size=(6, 3))
    edges_a = [(0, 1), (1, 2), (1, 3), (3, 4), (0, 5)]
    nodes_b = rng.normal(size=(5, 3)) + [0.2, 0.1, 0.0]
    edges_b = [(0, 1), (1, 2), (2, 3), (1, 4)]
    sa = nodes_a[[e[0] for e in edges_a]]
    ea = nodes_a[[e[1] for e in edges_a]]
    sb = nodes_b[[e[0] for e in edges_b]]
    eb = nodes_b[[e[1] for e in edges_b]]
    T_all, G_all = tp.gli_matrix_and_gradient(sa, ea, sb, eb)

    def path(node_seq, edges):
        rows, signs = [], []
        for u, v in zip(node_seq[:-1], node_seq[1:]):
            if (u, v) in edges:
                rows.append(edges.index((u, v)))
                signs.append(1)
            else:
                rows.append(edges.index((v, u)))
                signs.append(-1)
        return rows, signs

    seq_a, seq_b = [2, 1, 3, 4], [3, 2, 1, 4]  # both traverse edges backwards and forwards
    rows_a, signs_a = path(seq_a, edges_a)
    rows_b, signs_b = path(seq_b, edges_b)
    T_path = tp.path_writhe_matrix(T_all, rows_a, signs_a, rows_b, signs_b)
    np.testing.assert_allclose(T_path, tp.writhe_matrix(nodes_a[seq_a], nodes_b[seq_b]), atol=1e-14)
    T2, dP, dQ = tp.path_writhe_matrix_and_gradient(T_all, G_all, rows_a, signs_a, rows_b, signs_b)
    T_ref, dP_ref, dQ_ref = tp.writhe_matrix_and_gradient(nodes_a[seq_a], nodes_b[seq_b])
    np.testing.assert_allclose(T2, T_ref, atol=1e-14)
    np.testing.assert_allclose(dP, dP_ref, atol=1e-13)
    np.testing.assert_allclose(dQ, dQ_ref, atol=1e-13)
    with pytest.raises(ValueError, match=r"signs_a must be \+1 or -1"):
        tp.path_writhe_matrix(T_all, rows_a, [1, 0, 1], rows_b, signs_b)
    with pytest.raises(ValueError, match=r"rows_b must lie in \[0, 3\]"):
        tp.path_writhe_matrix(T_all, rows_a, signs_a, [0, 9, 1], signs_b)


# --------------------------------------------------------------------------------------
# 7. topology coordinates (ref §3)
# --------------------------------------------------------------------------------------


def numpy_coordinates(T):
    """Independent transcription of ref §3 (1-based i, j as written there)."""
    n1, n2 = T.shape
    u = (np.arange(1, n1 + 1) - 0.5) / n1
    v = (np.arange(1, n2 + 1) - 0.5) / n2
    m = np.abs(T)
    M = m.sum()
    c1 = (m.sum(axis=1) @ u) / M
    c2 = (m.sum(axis=0) @ v) / M
    cuu = (m.sum(axis=1) @ (u - c1) ** 2) / M
    cvv = (m.sum(axis=0) @ (v - c2) ** 2) / M
    cuv = ((u - c1) @ m @ (v - c2)) / M
    phi = 0.5 * math.atan2(2 * cuv, cuu - cvv)
    d = math.pi / 4 - phi
    while d > math.pi / 2:
        d -= math.pi
    while d <= -math.pi / 2:
        d += math.pi
    return T.sum(), c1, c2, d


def test_topology_coordinates_match_independent_transcription():
    rng = np.random.default_rng(RNG_SEED + 11)
    for n1, n2 in [(8, 6), (5, 7), (19, 19), (2, 3)]:
        for _ in range(20):
            T = rng.normal(size=(n1, n2)) * rng.random((n1, n2)) ** 4
            tc = tp.topology_coordinates(T)
            w, c1, c2, d = numpy_coordinates(T)
            assert tc.writhe == pytest.approx(w, abs=1e-12)
            assert tc.center == pytest.approx((c1, c2), abs=1e-12)
            assert tc.density == pytest.approx(d, abs=1e-12)
            assert -math.pi / 2 < tc.density <= math.pi / 2
            assert tp.interaction_mass(T) == pytest.approx(np.abs(T).sum(), rel=1e-14)


def test_column_diagonal_row_densities():
    column = np.zeros((6, 5))
    column[:, 2] = 0.1
    assert tp.topology_coordinates(column).density == pytest.approx(math.pi / 4, abs=1e-15)
    assert tp.topology_coordinates(column).center == pytest.approx((0.5, 0.5), abs=1e-15)
    diagonal = np.eye(6) * -0.2
    assert tp.topology_coordinates(diagonal).density == pytest.approx(0.0, abs=1e-15)
    row = np.zeros((5, 6))
    row[1, :] = 0.1
    tc = tp.topology_coordinates(row)
    assert tc.density == pytest.approx(-math.pi / 4, abs=1e-15)
    assert tc.center == pytest.approx((0.3, 0.5), abs=1e-15)
    anti = np.fliplr(np.eye(6))
    assert tp.topology_coordinates(anti).density == pytest.approx(math.pi / 2, abs=1e-15)


def test_transpose_flips_density_and_swaps_center():
    rng = np.random.default_rng(RNG_SEED + 12)
    for _ in range(30):
        T = rng.normal(size=(7, 4)) * rng.random((7, 4)) ** 3
        a, b = tp.topology_coordinates(T), tp.topology_coordinates(T.T)
        assert b.writhe == pytest.approx(a.writhe, abs=1e-12)
        assert b.center == pytest.approx(a.center[::-1], abs=1e-12)
        assert b.density == pytest.approx(-a.density, abs=1e-12)


def test_no_interaction_reports_middle_and_zero_density():
    tc = tp.topology_coordinates(np.zeros((4, 3)))
    assert tc == tp.TopologyCoordinates(writhe=0.0, center=(0.5, 0.5), density=0.0)
    assert tp.interaction_mass(np.zeros((4, 3))) == 0.0
    tiny = np.full((4, 3), 1e-15)
    assert tp.topology_coordinates(tiny).center == (0.5, 0.5)


def test_single_segment_conventions():
    row = np.array([[0.1, 0.3, 0.0, 0.0]])
    tc = tp.topology_coordinates(row)
    assert tc.center[0] == 0.5 and tc.density == pytest.approx(-math.pi / 4)
    col = row.T
    tc = tp.topology_coordinates(col)
    assert tc.center[1] == 0.5 and tc.density == pytest.approx(math.pi / 4)
    one = tp.topology_coordinates(np.array([[0.3]]))
    assert one == tp.TopologyCoordinates(0.3, (0.5, 0.5), math.pi / 4)


def test_coil_around_middle_of_straight_chain():
    # chain 1: a coil of radius 0.1 making 2 turns with 16 segments between heights 0.4
    # and 0.6 (the middle 20 %) around chain 2, a straight chain of length 1 with 20
    # segments on the z axis. Gives (1.964, 0.5, 0.5, 0.563); ref §3 lists
    # (1.966, 0.5, 0.5, +0.563) for its (unstated) discretisation.
    line = straight_chain(20)
    tc = tp.topology_coordinates(tp.writhe_matrix(coil(16, 0.4, 0.6, 0.1), line))
    assert tc.writhe == pytest.approx(1.966, abs=0.005)
    assert tc.center == pytest.approx((0.5, 0.5), abs=1e-9)
    assert tc.density == pytest.approx(0.563, abs=0.005)
    swapped = tp.topology_coordinates(tp.writhe_matrix(line, coil(16, 0.4, 0.6, 0.1)))
    assert swapped.density == pytest.approx(-0.563, abs=0.005)
    assert swapped.writhe == pytest.approx(tc.writhe, abs=1e-12)
    # the same coil moved to heights 0.1-0.3 (near the start of chain 2)
    near_start = tp.topology_coordinates(tp.writhe_matrix(coil(16, 0.1, 0.3, 0.1), line))
    assert near_start.center[1] == pytest.approx(0.22, abs=0.01)
    assert near_start.center[0] == pytest.approx(0.5, abs=0.02)


def test_co_oriented_double_helix_has_zero_density():
    A = double_helix(4, 0.1, 1.0, 12, 0.0)
    B = double_helix(4, 0.1, 1.0, 12, math.pi)
    tc = tp.topology_coordinates(tp.writhe_matrix(A, B))
    assert tc.density == pytest.approx(0.0, abs=1e-9)
    assert tc.center == pytest.approx((0.5, 0.5), abs=1e-9)
    # indexed in opposite directions: |d| > pi/4
    flipped = tp.topology_coordinates(tp.writhe_matrix(A, B[::-1]))
    assert abs(flipped.density) > math.pi / 4


def test_interpolate_coordinates():
    a = tp.TopologyCoordinates(writhe=0.0, center=(0.5, 0.5), density=0.0)
    b = tp.TopologyCoordinates(writhe=2.0, center=(0.3, 0.7), density=-0.6)
    assert tp.interpolate_coordinates(a, b, 0.0) == a
    assert tp.interpolate_coordinates(a, b, 1.0) == b
    mid = tp.interpolate_coordinates(a, b, 0.25)
    assert mid.writhe == pytest.approx(0.5)
    assert mid.center == pytest.approx((0.45, 0.55))
    assert mid.density == pytest.approx(-0.15)
    assert tp.interpolate_coordinates(a, b, 1.0 + 1e-12) == b
    with pytest.raises(ValueError, match="interpolation parameter"):
        tp.interpolate_coordinates(a, b, float("nan"))


def test_topology_coordinates_is_frozen_and_normalised():
    tc = tp.TopologyCoordinates(writhe=np.float64(1.0), center=np.array([0.2, 0.3]), density=1)
    assert tc.center == (0.2, 0.3) and type(tc.center[0]) is float
    with pytest.raises(AttributeError):
        tc.writhe = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="center must be a pair"):
        tp.TopologyCoordinates(writhe=1.0, center=(0.1, 0.2, 0.3), density=0.0)


# --------------------------------------------------------------------------------------
# 8. desired writhe matrix (ref §4)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("n1, n2", [(4, 5), (3, 6), (1, 4), (5, 1)])
def test_base_matrix_reproduces_paper_I(n1, n2):
    T = tp.desired_writhe_matrix(n1, n2, 1.0, (0.5, 0.5), math.pi / 4)
    expected = np.zeros((n1, n2))
    if n2 % 2:
        expected[:, n2 // 2] = 1.0 / n1
    else:
        expected[:, n2 // 2 - 1 : n2 // 2 + 1] = 0.5 / n1
    np.testing.assert_allclose(T, expected, atol=1e-15)


def test_density_quarter_pi_zero_minus_quarter_pi_shapes():
    n = 7
    col = tp.desired_writhe_matrix(n, n, 1.0, (0.5, 0.5), math.pi / 4)
    assert np.count_nonzero(np.abs(col).sum(axis=0) > 1e-12) == 1
    row = tp.desired_writhe_matrix(n, n, 1.0, (0.5, 0.5), -math.pi / 4)
    assert np.count_nonzero(np.abs(row).sum(axis=1) > 1e-12) == 1
    diag = tp.desired_writhe_matrix(n, n, 1.0, (0.5, 0.5), 0.0)
    i, j = np.indices(diag.shape)
    assert np.abs(diag[np.abs(i - j) > 1]).sum() < 1e-12  # on the diagonal band
    assert np.abs(np.diag(diag)).sum() > 0.6  # mostly on the diagonal itself
    np.testing.assert_allclose(diag, diag.T, atol=1e-12)
    assert tp.topology_coordinates(diag).density == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("writhe", [1.0, -2.5, 0.37])
def test_desired_matrix_sums_to_writhe(writhe):
    for n1, n2 in [(8, 6), (5, 7), (1, 3), (3, 1), (1, 1)]:
        for center, density in [((0.5, 0.5), 0.3), ((0.05, 0.95), 0.0), ((0.4, 0.6), -1.2)]:
            T = tp.desired_writhe_matrix(n1, n2, writhe, center, density)
            assert T.shape == (n1, n2)
            assert T.sum() == pytest.approx(writhe, abs=1e-12)


REACHABLE_SIZES = [(8, 6), (5, 7), (4, 4), (6, 9), (7, 5), (3, 3), (10, 10)]


@pytest.mark.parametrize("n1, n2", REACHABLE_SIZES)
def test_desired_matrix_round_trip(n1, n2):
    for c1 in np.linspace(0.35, 0.65, 4):
        for c2 in np.linspace(0.35, 0.65, 4):
            for d in np.linspace(-math.pi / 4, math.pi / 4, 5):
                info = tp.desired_writhe_matrix_info(n1, n2, 1.7, (c1, c2), d)
                assert info.converged, (n1, n2, c1, c2, d, info)
                tc = tp.topology_coordinates(info.matrix)
                assert tc.writhe == pytest.approx(1.7, abs=1e-12)
                assert tc.center == pytest.approx((c1, c2), abs=1e-6)
                assert tc.density == pytest.approx(d, abs=1e-6)
                assert info.residual <= 1e-12


def test_desired_matrix_cold_start_needs_at_most_26_iterations():
    worst = 0
    for n1, n2 in [(8, 6), (10, 10), (6, 9)]:
        for c1 in np.linspace(0.35, 0.65, 3):
            for c2 in np.linspace(0.35, 0.65, 3):
                for d in np.linspace(-math.pi / 4, math.pi / 4, 5):
                    info = tp.desired_writhe_matrix_info(n1, n2, 1.0, (c1, c2), d + 1e-9)
                    assert info.converged
                    worst = max(worst, info.iterations)
    assert worst <= 26


def test_desired_matrix_does_not_depend_on_call_history():
    """A pure function of its arguments: the same target gives the bit-identical matrix
    whatever was computed before (a run's results must not depend on its process's past)."""
    path = [(0.4 + 0.01 * k, 0.6 - 0.01 * k, -0.7 + 0.05 * k) for k in range(20)]
    after_path = [tp.desired_writhe_matrix_info(8, 6, 2.0, (c1, c2), d) for c1, c2, d in path]
    for (c1, c2, d), info in zip(path, after_path):
        tp._normalised_desired.cache_clear()  # noqa: SLF001
        fresh = tp.desired_writhe_matrix_info(8, 6, 2.0, (c1, c2), d)
        assert info.converged and fresh.converged
        np.testing.assert_array_equal(info.matrix, fresh.matrix)


def test_desired_matrix_unreachable_target_stops_at_cap():
    info = tp.desired_writhe_matrix_info(8, 6, 1.0, (0.05, 0.95), 0.0, max_iterations=50)
    assert not info.converged
    assert info.iterations == 50
    assert info.residual > 1e-3
    assert np.all(np.isfinite(info.matrix)) and info.matrix.sum() == pytest.approx(1.0, abs=1e-12)
    # the plain variant returns the same best matrix without raising
    plain = tp.desired_writhe_matrix(8, 6, 1.0, (0.05, 0.95), 0.0)
    assert plain.shape == (8, 6) and plain.sum() == pytest.approx(1.0, abs=1e-12)


def test_desired_matrix_result_is_a_fresh_writable_array():
    a = tp.desired_writhe_matrix(8, 6, 1.0, (0.5, 0.5), 0.2)
    a[:] = 0.0
    b = tp.desired_writhe_matrix(8, 6, 1.0, (0.5, 0.5), 0.2)
    assert b.sum() == pytest.approx(1.0)


def test_desired_matrix_single_segment_chains():
    row = tp.desired_writhe_matrix_info(1, 6, 2.0, (0.9, 0.3), 0.4)
    assert row.converged and row.matrix.shape == (1, 6)
    assert tp.topology_coordinates(row.matrix).center[1] == pytest.approx(0.3, abs=1e-9)
    col = tp.desired_writhe_matrix_info(5, 1, 2.0, (0.6, 0.1), -0.4)
    assert col.converged and col.matrix.shape == (5, 1)
    assert tp.topology_coordinates(col.matrix).center[0] == pytest.approx(0.6, abs=1e-9)
    one = tp.desired_writhe_matrix_info(1, 1, -0.8, (0.2, 0.7), 0.1)
    assert one.converged and one.iterations == 0
    np.testing.assert_array_equal(one.matrix, [[-0.8]])


def test_desired_matrix_validates_input():
    with pytest.raises(ValueError, match="n1 and n2 must be >= 1"):
        tp.desired_writhe_matrix(0, 3, 1.0, (0.5, 0.5), 0.0)
    with pytest.raises(ValueError, match="must be finite"):
        tp.desired_writhe_matrix(3, 3, float("nan"), (0.5, 0.5), 0.0)


def test_desired_matrix_is_continuous_in_coordinates():
    base = tp.desired_writhe_matrix(8, 6, 1.0, (0.5, 0.5), 0.2)
    for delta in [(1e-6, 0, 0), (0, 1e-6, 0), (0, 0, 1e-6)]:
        moved = tp.desired_writhe_matrix(8, 6, 1.0, (0.5 + delta[0], 0.5 + delta[1]), 0.2 + delta[2])
        assert np.abs(moved - base).max() < 1e-4


# --------------------------------------------------------------------------------------
# 9. independent cross-check with topoly (test-only dependency, `bench` extra)
# --------------------------------------------------------------------------------------


def test_writhe_agrees_with_topoly_gln():
    topoly = pytest.importorskip("topoly")
    rng = np.random.default_rng(RNG_SEED + 13)
    checked = 0
    while checked < 4:
        P = np.cumsum(rng.normal(size=(8, 3)) * 0.5, axis=0)
        Q = np.cumsum(rng.normal(size=(8, 3)) * 0.5, axis=0) + rng.normal(size=3) * 0.5
        # topoly 1.2.1 loses ~1e-4 on nearly coplanar pairs (see
        # test_gli_matches_quadrature_near_coplanar); compare on well-conditioned chains
        if not well_conditioned(P, Q, min_rel=0.05, min_len=0.0):
            continue
        ours = tp.writhe_matrix(P, Q).sum()
        theirs = topoly.gln(P.tolist(), Q.tolist(), precision_output=12)
        assert ours == pytest.approx(theirs, abs=1e-7)
        checked += 1


def test_warm_up_runs():
    tp.warm_up()


def test_bench_topology_quick_smoke():
    # no timing assertions (timings are measured by the benchmark, not by tests)
    import json

    from topo_nao.bench import bench_topology

    result = bench_topology(quick=True)
    json.dumps(result)
    for key in ("writhe_numpy", "writhe_numba", "writhe_gradient_numpy", "writhe_gradient_numba"):
        assert result[key]["median_us"] > 0 and result[key]["p95_us"] >= result[key]["median_us"]
    assert result["max_abs_diff_numba_vs_numpy"]["writhe"] < 1e-13
    assert "topoly" in result and "desired_writhe_8x6" in result


def test_tree_gli_matrix_is_gli_matrix_on_gathered_segments():
    rng = np.random.default_rng(11)
    points = rng.normal(size=(9, 3))
    points[5] = points[1] + 0.5 * (points[2] - points[1])  # a point on another segment: a singular pair
    edges_a = np.array([[0, 1], [1, 2], [1, 3], [3, 4]], dtype=np.int64)
    edges_b = np.array([[5, 6], [6, 7], [7, 8], [2, 5]], dtype=np.int64)
    segments = (points[edges_a[:, 0]], points[edges_a[:, 1]], points[edges_b[:, 0]], points[edges_b[:, 1]])
    T = tp.tree_gli_matrix(points, edges_a, edges_b)
    T_ref, grad_ref = tp.gli_matrix_and_gradient(*segments)
    assert np.array_equal(T, tp.gli_matrix(*segments)) and np.array_equal(T, T_ref)
    out = np.empty((4, 4, 4, 3))
    for i, (n1, n2) in enumerate(edges_a):
        for j, (n3, n4) in enumerate(edges_b):
            value = tp.tree_pair_gradient(points, n1, n2, n3, n4, out[i, j])
            assert value == T_ref[i, j]
    assert np.array_equal(out, grad_ref)
    with pytest.raises(ValueError, match="edges_b must have shape"):
        tp.tree_gli_matrix(points, edges_a, edges_b + 9)
