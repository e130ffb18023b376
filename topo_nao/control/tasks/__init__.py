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
- :class:`RobotDistanceLimit`: distances between two robots' geoms stay ≥ d_min; it
  returns the soft rows of the same distances (:class:`ClearanceRows`: the push-apart of
  pairs too close, a :class:`ContactApproach`'s approach rows), which the objective weighs.
- :func:`joint_box`: joint ranges and velocity limits as bounds on Δq.
- :func:`coupling_rows`: equal joints (Nao's HipYawPitch) as equality rows.

Double-sided limits implement ``fill_rows`` (l ≤ C Δq ≤ u written into the controller's
preallocated problem; ``compute_rows`` → :class:`Rows` in fresh arrays); mink's one-sided
``compute_qp_inequalities`` is derived from it, so every limit here also works with
``mink.solve_ik``.

Modules, by concept (each imports only those before it): ``rows`` (Rows, row slots),
``joints`` (box bounds, coupled joints), ``frames`` (mink FrameTasks' rows with their
look-ups done once), ``tree_writhe`` (TreeWrithe: the writhe state of a configuration),
``writhe`` (the writhe task and σ bounds), ``balance`` (support polygon, angular momentum,
ZMP), ``distance`` (clearances and contact holds). The per-frame work of each is a numba
kernel over preallocated buffers; MuJoCo's C functions are called from them through
:mod:`topo_nao.robots.native`.
"""

from __future__ import annotations

import numpy as np

from topo_nao.robots.native import data_pointer, model_pointer
from topo_nao.robots.skeleton import _site_jacobians
from topo_nao.robots.skeleton import warm_up as warm_up_skeleton
from topo_nao.control.tasks.balance import (
    GRAVITY,
    AngularMomentumLimit,
    SupportPolygonLimit,
    TiltLimit,
    ZmpLimit,
    _hull_kernel,
    point_polygon_margin,
    polygon_halfplanes,
    support_polygon,
)
from topo_nao.control.tasks.contact_approach import ContactApproach
from topo_nao.control.tasks.distance import (
    ClearanceRows,
    HoldDepth,
    RobotDistanceLimit,
    SoftRows,
    fill_distance_rows,
    no_soft_rows,
    self_collision_pairs,
)
from topo_nao.control.tasks.joints import coupling_rows, damped_inertia, joint_box
from topo_nao.control.tasks.rows import DoubleSidedLimit, Rows, RowSlots
from topo_nao.control.tasks.tree_writhe import TreeWrithe
from topo_nao.control.tasks.writhe import WritheBoundLimit, WritheTask, warm_up_writhe

__all__ = [
    "GRAVITY", "AngularMomentumLimit", "ClearanceRows", "ContactApproach", "DoubleSidedLimit", "HoldDepth",
    "RobotDistanceLimit", "RowSlots", "SoftRows", "no_soft_rows",
    "Rows", "SupportPolygonLimit", "TiltLimit", "TreeWrithe", "WritheBoundLimit", "WritheTask", "ZmpLimit", "coupling_rows",
    "fill_distance_rows", "joint_box", "point_polygon_margin", "polygon_halfplanes", "self_collision_pairs",
    "support_polygon", "warm_up", "warm_up_distance", "warm_up_rows",
]


_WARM_UP_MODEL = """<mujoco><worldbody>
  <body name="a"><freejoint/><geom name="a" type="box" size=".05 .05 .01"/><site name="s"/></body>
  <body name="b" pos="0 0 .03"><joint type="hinge" range="-1 1"/><geom type="capsule" size=".01 .05"/></body>
</worldbody></mujoco>"""
"""Two touching geoms on a free and a hinged body: enough to run every row kernel once."""


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels of this package, so that the first
    control frame is not the one paying for it: each kernel is run once on a two-body model
    with the argument types the controller passes (:func:`warm_up_rows`, then
    :func:`warm_up_distance`)."""
    warm_up_rows()
    warm_up_distance()


def _warm_up_configuration():
    """The two-body model of :data:`_WARM_UP_MODEL` and a mink Configuration at its qpos0."""
    import mink  # noqa: PLC0415
    import mujoco  # noqa: PLC0415

    model = mujoco.MjModel.from_xml_string(_WARM_UP_MODEL)
    cfg = mink.Configuration(model)
    cfg.update(model.qpos0)
    return model, cfg


def warm_up_distance() -> None:
    """:func:`warm_up` of the distance rows alone (a :class:`RobotDistanceLimit` with a
    contact hold, then without): about half of this package's compile time on a cold cache."""
    model, cfg = _warm_up_configuration()
    hold = ContactApproach(model, [0], max_depth=0.01, onto=[(0, 1)])
    limit = RobotDistanceLimit(model, [0], [1], num_rows=2, hold=hold)
    rows = (np.empty((2, model.nv)), np.empty(2), np.empty(2))
    limit.fill_clearance_rows(cfg, 0.02, *rows, hold.depth(0.0))
    hold.onto = None
    limit.fill_clearance_rows(cfg, 0.02, *rows, hold.depth(0.0))


def warm_up_rows() -> None:
    """:func:`warm_up` of every kernel but the distance rows': the support polygon, the
    joint box, the writhe rows, the skeleton, the inertia and the site Jacobians."""
    _hull_kernel(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros((6, 2)))
    model, cfg = _warm_up_configuration()
    SupportPolygonLimit(model, 1, [0]).compute_rows(cfg, 0.02)
    joint_box(model, cfg.q, 0.02, np.ones(model.nv), np.ones(model.nv, dtype=bool), np.zeros((model.nv, 2)),
              np.zeros(model.nv, dtype=bool))
    warm_up_writhe(model.nv)
    warm_up_skeleton()
    damped_inertia(np.eye(model.nv), np.ones(model.nv), np.ones(model.nv), np.ones(model.nv), 0.05)
    _site_jacobians(model_pointer(model), data_pointer(cfg.data), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),  # noqa: SLF001
                    np.zeros((1, 3, model.nv)))
