"""Writhe matrices of path pairs cut out of a tree-vs-tree GLI matrix (paper §II.C).

A path through a skeleton tree is a list of tree segments with a traversal sign each; its
writhe matrix against another path is a signed sub-matrix of :func:`gli_matrix`'s result,
and its gradient a re-indexing of the tree gradient.
"""

from __future__ import annotations

import numpy as np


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

