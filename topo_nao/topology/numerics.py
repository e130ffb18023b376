"""Tolerances, constants and compiler settings shared by the topology modules.

Pure Python (math and numba only). The tolerances are the ones of
``docs/topology-math.md`` §1.2 and §3; every numba kernel of the package is compiled
with :data:`jit` (``@njit(cache=True, fastmath=False)``: IEEE arithmetic, on-disk cache).
"""

from __future__ import annotations

import math

from topo_nao.compiled import njit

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

TWO_PI = 2.0 * math.pi
FOUR_PI = 4.0 * math.pi
QUARTER_PI = 0.25 * math.pi
HALF_PI = 0.5 * math.pi

jit = njit(cache=True, fastmath=False)
"""The decorator of every topology kernel: compiled once, cached on disk, no fast-math
(:data:`topo_nao.compiled.njit`: no cfunc wrapper)."""
