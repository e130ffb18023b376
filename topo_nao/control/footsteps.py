"""Scripted footsteps (``robots.<r>.steps``): the mechanics the simulation's
:mod:`topo_nao.sim.footsteps` feeds its leg servos with — the static gravity torques of a pose
supported on one foot and the share of the load between the two feet (pure numpy; the step
timeline is :mod:`topo_nao.scenario.steps`'s)."""

from __future__ import annotations

import numpy as np


def gravity_torques(xipos: np.ndarray, mass: np.ndarray, anchor: np.ndarray, axis: np.ndarray,
                    in_subtree: np.ndarray, on_chain: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """The static joint torques (k,) [N m] that hold a pose supported on one foot.

    A joint whose subtree holds the stance foot (``on_chain``) carries the rest of the body:
    τ_j = a_j · Σ_{b∉sub(j)} (c_b − p_j) × m_b g; any other joint carries its subtree:
    τ_j = −a_j · Σ_{b∈sub(j)} (c_b − p_j) × m_b g (for those, MuJoCo's qfrc_bias at rest).

    Args:
        xipos: (nb, 3) the bodies' centres of mass [m]; mass: (nb,) [kg] (0 for bodies of
            other robots); anchor, axis: (k, 3) each joint's anchor [m] and unit axis;
        in_subtree: (k, nb) bool, body b below joint j; on_chain: (k,) bool; gravity: (3,).
    """
    weight = mass[:, None] * gravity[None, :]  # (nb, 3)
    out = np.empty(len(anchor))
    for j in range(len(anchor)):
        bodies = ~in_subtree[j] if on_chain[j] else in_subtree[j]
        arm = xipos[bodies] - anchor[j]
        moment = np.cross(arm, weight[bodies]).sum(axis=0)
        out[j] = (1.0 if on_chain[j] else -1.0) * float(axis[j] @ moment)
    return out


def load_share(com: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
    """The left foot's share of the load, 0 to 1: where the CoM's ground projection lies
    between the two sole centres (projected on the line through them)."""
    d = np.asarray(left, dtype=float)[:2] - np.asarray(right, dtype=float)[:2]
    n = float(d @ d)
    if n <= 1e-12:
        return 0.5
    w = float((np.asarray(com, dtype=float)[:2] - np.asarray(right, dtype=float)[:2]) @ d) / n
    return min(max(w, 0.0), 1.0)
