"""Joint-space rows and terms: ranges and velocity limits as box bounds, coupled joints as
equalities, the inertia-weighted damping and posture diagonal of the objective."""

from __future__ import annotations

import mujoco
import numpy as np

from topo_nao.compiled import njit


def joint_box(model: mujoco.MjModel, q: np.ndarray, dt: float, vmax_by_dof: np.ndarray,
              dof_limited: np.ndarray, dof_range: np.ndarray, frozen: np.ndarray,
              dof_qpos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on Δq (nv,) from joint ranges and velocity limits.

    Args:
        q: configuration (nq,). dt: step [s].
        vmax_by_dof: velocity limit per dof [rad/s] (inf where none).
        dof_limited: bool (nv,), the dof's joint has a range; dof_range: (nv, 2) [rad].
        frozen: bool (nv,), dofs that must not move (Δq = 0).
        dof_qpos: int64 (nv,), the qpos address of each dof's joint (the model's
            ``jnt_qposadr[dof_jntid]``, looked up when not given: a caller calling every
            frame keeps it).

    Returns:
        (lower, upper), each (nv,): max(q_min − q, −vmax dt) ≤ Δq ≤ min(q_max − q, vmax dt);
        a joint already outside its range may move back but not further out.
    """
    if dof_qpos is None:
        dof_qpos = model.jnt_qposadr[model.dof_jntid]
    lower, upper = np.empty(model.nv), np.empty(model.nv)
    _joint_box(np.asarray(q, dtype=float), dof_qpos, float(dt), vmax_by_dof, dof_limited, dof_range, frozen, lower,
               upper)
    return lower, upper


@njit(cache=True)
def _np_max(a, b):  # pragma: no cover - compiled
    """np.maximum's choice for two floats (NaN propagates; equal values give b)."""
    return a if (a > b or a != a) else b


@njit(cache=True)
def _np_min(a, b):  # pragma: no cover - compiled
    """np.minimum's choice for two floats (NaN propagates; equal values give b)."""
    return a if (a < b or a != a) else b


@njit(cache=True)
def _joint_box(q, dof_qpos, dt, vmax, limited, ranges, frozen, lower, upper):  # pragma: no cover - compiled
    """:func:`joint_box` into lower, upper (nv,), with NumPy's max/min choices (same bits);
    dof_qpos (nv,): the qpos address of each dof's joint."""
    for i in range(lower.shape[0]):
        lo, hi = -vmax[i] * dt, vmax[i] * dt
        if limited[i]:
            qd = q[dof_qpos[i]]
            lo = _np_max(lo, _np_min(ranges[i, 0] - qd, 0.0))
            hi = _np_min(hi, _np_max(ranges[i, 1] - qd, 0.0))
        if frozen[i]:
            lo = hi = 0.0
        lower[i], upper[i] = lo, hi


def coupling_rows(model: mujoco.MjModel, q: np.ndarray, joint_pairs: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows A Δq = b making joint j2 follow joint j1 (q_j2 = q_j1), also
    correcting any present mismatch. joint_pairs: (j1, j2) joint ids; returns A (k, nv), b (k,)."""
    A = np.zeros((len(joint_pairs), model.nv))
    b = np.zeros(len(joint_pairs))
    coupling_rows_into(coupling_addresses(model, joint_pairs), q, A, b)
    return A, b


def coupling_addresses(model: mujoco.MjModel, joint_pairs: list[tuple[int, int]]) -> list[tuple[int, int, int, int]]:
    """(dof of j1, dof of j2, qpos of j1, qpos of j2) of each coupled pair (j1, j2): what
    :func:`coupling_rows_into` reads (a frame looks them up once per model)."""
    return [(int(model.jnt_dofadr[j1]), int(model.jnt_dofadr[j2]), int(model.jnt_qposadr[j1]),
             int(model.jnt_qposadr[j2])) for j1, j2 in joint_pairs]


def coupling_rows_into(addresses: list[tuple[int, int, int, int]], q: np.ndarray, A: np.ndarray, b: np.ndarray,
                       first_column: int = 0) -> None:
    """:func:`coupling_rows` written into A (k, w) and b (k,) from the pairs'
    :func:`coupling_addresses`, A's columns the dofs from ``first_column`` on (w = nv from
    0: every dof)."""
    A[:] = 0.0
    for k, (dof1, dof2, qpos1, qpos2) in enumerate(addresses):
        A[k, dof2 - first_column] = 1.0
        A[k, dof1 - first_column] = -1.0
        b[k] = q[qpos1] - q[qpos2]


def damped_inertia(mass: np.ndarray, sqrt_damping: np.ndarray, damping_diagonal: np.ndarray,
                   posture_diagonal: np.ndarray, inertia_floor: float = 0.0,
                   columns: tuple[int, int] | None = None) -> np.ndarray:
    """The objective's joint-space block H (nv, nv): s_i M_ij s_j (the joint-space inertia
    M (nv, nv) weighted by each dof's sqrt damping s), plus ``damping_diagonal`` d and
    ``posture_diagonal`` p (nv,) on the diagonal; one compiled pass with the bits of
    ``s[:, None] * M * s[None, :] + np.diag(d)``, each diagonal entry then raised to at
    least s_i² ``inertia_floor`` [kg m²] (a dof weighed as if its inertia were at least
    that), then ``+= p``. With ``columns`` (first, end), only the block of those dofs,
    (end − first, end − first)."""
    first, end = (0, mass.shape[0]) if columns is None else columns
    H = np.empty((end - first, end - first))
    _damped_inertia(mass, sqrt_damping, damping_diagonal, posture_diagonal, float(inertia_floor), first, H)
    return H


@njit(cache=True)
def _damped_inertia(M, s, d, p, floor, first, H):  # pragma: no cover - compiled
    """H (n, n) = the block of dofs first … first + n − 1 of :func:`damped_inertia`'s matrix."""
    n = H.shape[0]
    for r in range(n):
        i = first + r
        for c in range(n):
            j = first + c
            H[r, c] = (s[i] * M[i, j]) * s[j] + (d[i] if i == j else 0.0)
        least = (s[i] * s[i]) * floor
        if H[r, r] < least:
            H[r, r] = least
        H[r, r] = H[r, r] + p[i]
