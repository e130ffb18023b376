"""Writhe and GLI matrices with their gradients: checked wrappers of the numba kernels.

Segment sets (:func:`gli_matrix`, a whole skeleton tree at once), chains
(:func:`writhe_matrix`, paper eq. 2) and the scatter of per-pair gradients onto points or
segment endpoints (ref §1.3).
"""

from __future__ import annotations

import numpy as np

from topo_nao.topology.kernels import (
    _accumulate_point_kernel,
    _gli_matrix_gradient_kernel,
    _gli_matrix_kernel,
    tree_gli_matrix_into,
    _writhe_gradient_kernel,
    _writhe_kernel,
)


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


def tree_gli_matrix(points, edges_a, edges_b, out=None) -> np.ndarray:
    """:func:`gli_matrix` of segments given as node index pairs into one point set.

    Args:
        points: shape (N, 3), e.g. a skeleton's points.
        edges_a, edges_b: int64 (na, 2), (nb, 2): segment ``points[e[k, 0]] → points[e[k, 1]]``.
        out: optional float64 C-contiguous (na, nb) buffer to fill.

    Returns:
        shape (na, nb), the bits of ``gli_matrix(points[edges_a[:, 0]], points[edges_a[:, 1]],
        points[edges_b[:, 0]], points[edges_b[:, 1]])`` (the same per-pair kernel).
    """
    p = _as_points(points, "points")
    ea, eb = (np.ascontiguousarray(e, dtype=np.int64) for e in (edges_a, edges_b))
    for name, e in (("edges_a", ea), ("edges_b", eb)):
        if e.ndim != 2 or e.shape[1] != 2 or (e.size and (e.min() < 0 or e.max() >= len(p))):
            raise ValueError(f"{name} must have shape (n, 2) with indices into points (N={len(p)}), got {e.shape}")
    if out is None:
        out = np.empty((len(ea), len(eb)))
    elif out.shape != (len(ea), len(eb)) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {(len(ea), len(eb))}")
    tree_gli_matrix_into(p, ea, eb, out)
    return out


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

