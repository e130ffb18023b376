"""Desired writhe matrix T_d = S(Tr(R(I, d − π/4), c), w) (paper eqs. 3–4, ref §4).

The project's reading of the paper ([definition]): point masses rotated, translated and
splatted onto the grid, corrected by a fixed point until measuring T_d gives back the
requested center and density.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from topo_nao.topology.coordinates import _fold_density, _measure_kernel
from topo_nao.topology.numerics import QUARTER_PI as _QUARTER_PI
from topo_nao.topology.numerics import jit as _jit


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
            big_x = n1 * u - 0.5
            big_x = min(0.0 if 0.0 > big_x else big_x, n1 - 1.0)  # min(max(·, 0), n1 − 1); max as a test
            i0 = min(int(math.floor(big_x)), n1 - 2)
            fx = big_x - i0
        j0 = 0
        fy = 0.0
        if n2 >= 2:
            big_y = n2 * v - 0.5
            big_y = min(0.0 if 0.0 > big_y else big_y, n2 - 1.0)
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
        a1, a2, ad = abs(e1), abs(e2), abs(ed)
        inner = ad if ad > a2 else a2  # max(a1, max(a2, ad)), as numba's max selects
        residual = inner if inner > a1 else a1
        if residual < best_residual:
            best_residual = residual
            for i in range(n1):  # element by element: an array assignment costs ~4 s of compile
                for j in range(n2):
                    best[i, j] = out[i, j]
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

