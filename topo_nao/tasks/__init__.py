"""QP building blocks of the topology controller, beside mink's own tasks and limits.

Every block returns plain matrices. Conventions (mink's): the QP variable is the
configuration displacement Δq (nv,) in MuJoCo's tangent space; a task's error e and
Jacobian J ask for J Δq = −gain·e; a limit returns rows of an inequality.

- :class:`TreeWrithe`: per configuration, the skeleton points and Jacobians of every robot
  and the all-segments GLI matrix (with gradients) between two robots' trees (paper §II.C).
  Writhe matrices of path pairs are signed sub-matrices of it.
- :class:`WritheTask` (a mink Task): drive a pair's writhe matrix T toward T_d (eq. 8).
- :class:`WritheBoundLimit` (a mink Limit): |T_ij + ΔT_ij| ≤ max(σ, |T_ij|) for the
  closest segment pairs between the two robots (eq. 7, extended to every close pair).
- :class:`SupportPolygonLimit`: a robot's CoM ground projection stays inside its feet's
  support polygon shrunk by a margin.
- :class:`AngularMomentumLimit`: bound on a robot's centroidal angular momentum.
- :class:`ZmpLimit`: a robot's cart-table ZMP, with the CoM acceleration that Δq implies,
  stays inside its support polygon (eq. 9's ZMP constraint).
- :class:`RobotDistanceLimit`: distances between two robots' geoms stay ≥ d_min.
- :func:`joint_box`: joint ranges and velocity limits as bounds on Δq.
- :func:`coupling_rows`: equal joints (Nao's HipYawPitch) as equality rows.

Double-sided limits implement ``fill_rows`` (l ≤ C Δq ≤ u written into the controller's
preallocated problem; ``compute_rows`` → :class:`Rows` in fresh arrays); mink's one-sided
``compute_qp_inequalities`` is derived from it, so every limit here also works with
``mink.solve_ik``.
"""

from __future__ import annotations

import numpy as np

from topo_nao.tasks.balance import (
    GRAVITY,
    AngularMomentumLimit,
    SupportPolygonLimit,
    ZmpLimit,
    _hull_kernel,
    point_polygon_margin,
    polygon_halfplanes,
    support_polygon,
)
from topo_nao.tasks.distance import (
    ContactApproach,
    RobotDistanceLimit,
    _distance_rows,
    _spheres_within,
    fill_distance_rows,
    self_collision_pairs,
)
from topo_nao.tasks.joints import coupling_rows, joint_box
from topo_nao.tasks.rows import DoubleSidedLimit, Rows, RowSlots
from topo_nao.tasks.writhe import TreeWrithe, WritheBoundLimit, WritheTask

__all__ = [
    "GRAVITY", "AngularMomentumLimit", "ContactApproach", "DoubleSidedLimit", "RobotDistanceLimit", "RowSlots",
    "Rows", "SupportPolygonLimit", "TreeWrithe", "WritheBoundLimit", "WritheTask", "ZmpLimit", "coupling_rows",
    "fill_distance_rows", "joint_box", "point_polygon_margin", "polygon_halfplanes", "self_collision_pairs",
    "support_polygon", "warm_up",
]


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels of this module, so that the first
    control frame is not the one paying for it."""
    z = np.zeros((1, 3))
    _hull_kernel(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros((6, 2)))
    _spheres_within(np.zeros((2, 3)), np.array([[0, 1]], dtype=np.int64), np.ones(1), 0.04, np.zeros(1, np.int64))
    _distance_rows(np.zeros((1, 6)), np.ones(1), z, z, z, z, np.zeros((1, 6, 1)), np.zeros(1, np.int64),
                   np.zeros(1, np.int64), True, True, np.zeros(1, np.int64), 0.005, np.zeros((1, 1)), np.zeros(1))
