"""Segment pairs and rotations the GLI and writhe-matrix tests draw: well-separated random
pairs, their volume and distance, a rotation from a quaternion, a finite-difference
gradient."""

from __future__ import annotations

import numpy as np


RNG_SEED = 20100618

def segment_distance_lower_bound(p1, p2, p3, p4):
    """Minimum distance between the two segments, sampled on a fine grid (test filter)."""
    s = np.linspace(0.0, 1.0, 41)[:, None]
    a = p1 + s * (p2 - p1)
    b = p3 + s * (p4 - p3)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=-1)))

def relative_volume(p1, p2, p3, p4):
    """|(r34 x r12).r13| / (|r12||r34| max(|r13|, |r14|, |r23|, |r24|)): distance from the
    degenerate set (ref §1.2). The triple product is the same with any of the four vectors
    from one segment's ends to the other's; scaled by the longest, a pair whose ends (nearly)
    meet is near the set, as it is (scaled by |r13| alone, p3 at p1 up to rounding reads as
    far from it: the GLI there is singular, and the chain reversed, which scales by |r23|,
    reads as degenerate)."""
    r12, r34, r13 = p2 - p1, p4 - p3, p3 - p1
    reach = np.maximum.reduce([np.linalg.norm(v, axis=-1) for v in (r13, p4 - p1, p3 - p2, p4 - p2)])
    scale = np.linalg.norm(r12, axis=-1) * np.linalg.norm(r34, axis=-1) * reach
    return np.abs(np.einsum("...k,...k", np.cross(r34, r12), r13)) / np.maximum(scale, 1e-300)

def quaternion_matrix(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )

def random_pairs(rng, count, min_distance=0.3):
    """Random non-degenerate segment pairs (rows of 4 points) at least min_distance apart."""
    out = []
    while len(out) < count:
        p = rng.normal(size=(4, 3))
        if segment_distance_lower_bound(*p) > min_distance and relative_volume(*p) > 1e-3:
            out.append(p)
    return np.array(out)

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
