"""Joint rows: ranges and velocity limits as box bounds, coupled joints as equalities."""

from __future__ import annotations

import mujoco
import numpy as np


def joint_box(model: mujoco.MjModel, q: np.ndarray, dt: float, vmax_by_dof: np.ndarray,
              dof_limited: np.ndarray, dof_range: np.ndarray, frozen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on Δq (nv,) from joint ranges and velocity limits.

    Args:
        q: configuration (nq,). dt: step [s].
        vmax_by_dof: velocity limit per dof [rad/s] (inf where none).
        dof_limited: bool (nv,), the dof's joint has a range; dof_range: (nv, 2) [rad].
        frozen: bool (nv,), dofs that must not move (Δq = 0).

    Returns:
        (lower, upper), each (nv,): max(q_min − q, −vmax dt) ≤ Δq ≤ min(q_max − q, vmax dt);
        a joint already outside its range may move back but not further out.
    """
    lower = -vmax_by_dof * dt
    upper = vmax_by_dof * dt
    qd = q[model.jnt_qposadr[model.dof_jntid]]
    lim = dof_limited
    lower[lim] = np.maximum(lower[lim], np.minimum(dof_range[lim, 0] - qd[lim], 0.0))
    upper[lim] = np.minimum(upper[lim], np.maximum(dof_range[lim, 1] - qd[lim], 0.0))
    lower[frozen] = 0.0
    upper[frozen] = 0.0
    return lower, upper


def coupling_rows(model: mujoco.MjModel, q: np.ndarray, joint_pairs: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows A Δq = b making joint j2 follow joint j1 (q_j2 = q_j1), also
    correcting any present mismatch. joint_pairs: (j1, j2) joint ids; returns A (k, nv), b (k,)."""
    A = np.zeros((len(joint_pairs), model.nv))
    b = np.zeros(len(joint_pairs))
    for k, (j1, j2) in enumerate(joint_pairs):
        A[k, model.jnt_dofadr[j2]] = 1.0
        A[k, model.jnt_dofadr[j1]] = -1.0
        b[k] = q[model.jnt_qposadr[j1]] - q[model.jnt_qposadr[j2]]
    return A, b
