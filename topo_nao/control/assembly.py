"""The assembly of a controller from a scenario's settings: which tasks and limits its QP
has, for which robots, with which weights (:func:`assemble`).

Per robot pair and per controlled robot, from the scenario's ``pairs``, ``constraints``
and ``controller`` blocks:

- objective (:class:`~topo_nao.control.objective.Objective`): a writhe task per pair
  (eq. 8), the posture (legs weighted apart), the damping, the controlled Naos' torsos
  upright, the position targets;
- equalities (:class:`~topo_nao.control.constraints.Equalities`): each controlled Nao's
  feet (``feet_fixed``) and coupled HipYawPitch;
- inequalities (:class:`~topo_nao.control.constraints.Inequalities`): the σ bounds
  (``writhe_bound``, ``sigma_all_pairs``), each controlled Nao's support polygon, angular
  momentum and ZMP (``zmp``), the robot–robot distances (``robot_distance``) with the
  contact holds of the pairs that have a ``contact`` block, each controlled Nao's self
  distances (``self_distance``);
- the box (:class:`~topo_nao.control.constraints.JointBox`): joint ranges, velocity
  limits (Froude-scaled by each robot's size and proportions), frozen dofs of the robots
  that are not controlled, each controlled Nao's HeadPitch(HeadYaw) range.

The assembly happens once; every frame only fills the rows (:mod:`topo_nao.control.controller`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mink
import mujoco
import numpy as np
from mink.constants import dof_width

from topo_nao.control.constraints import Equalities, Inequalities, JointBox
from topo_nao.control.head_limit import HeadPitchBox
from topo_nao.control.objective import Objective
from topo_nao.control.hold_yield import HoldYield
from topo_nao.control.squeeze import ContactHold, SqueezeRegulator
from topo_nao.control.tasks import (
    AngularMomentumLimit,
    ContactApproach,
    RobotDistanceLimit,
    SupportPolygonLimit,
    TiltLimit,
    TreeWrithe,
    WritheBoundLimit,
    WritheTask,
    ZmpLimit,
)
from topo_nao.control.tasks.frames import FrameRows
from topo_nao.errors import ModelError
from topo_nao.robots import index
from topo_nao.robots.index import robot_geoms, robot_pairs
from topo_nao.robots.nao_limits import (
    COUPLED_JOINTS,
    JOINT_VMAX,
    NAO_FEET,
    NAO_LEG_JOINTS,
    NAO_SOLE_GEOMS,
    NAO_SWINGING_BODIES,
    is_nao,
    joint_part,
)

if TYPE_CHECKING:
    from topo_nao.scenario import ConstraintConfig, ControllerConfig, PairConfig, PositionTarget, RobotConfig

STRAND_VMAX = 4.0
"""Velocity limit of strand ball joints [rad/s] (no physical robot behind it)."""

SELF_DISTANCE_ROWS = 8
"""Rows of each controlled Nao's self-distance limit (its closest own geom pairs)."""

SELF_DETECTION_M = 0.03
"""Own geom pairs closer than this [m] get self-distance rows."""

SQUEEZE_GAIN = 0.002
"""Integral gain [m/(N·s)] of the squeeze: planned depth per newton of force error per second."""


@dataclass
class RobotDofs:
    """One robot of the controller: its settings, dofs (ascending), root body and joints."""

    config: RobotConfig
    dofs: np.ndarray
    root_body: int
    joint_ids: list[int]


@dataclass
class ControllerParts:
    """Everything :func:`assemble` builds for a :class:`~topo_nao.control.controller.TopologyController`.

    Attributes:
        robots: robot name → :class:`RobotDofs`. pairs: the controlled pairs.
        tree_writhe: the per-configuration skeleton and GLI state the writhe rows share.
        objective, equalities, inequalities, box: the QP's parts.
        holds: robot pair (scene order) → its :class:`~topo_nao.control.squeeze.ContactHold`.
        hold_tasks: robot pair → the indices of the writhe tasks of its contact holds (their
            gain follows the hold's yield).
        columns: (first, end), the dofs the QP's rows are formed over: from the first to
            the last dof of the controlled robots (the others' Δq is 0; every dof when none
            is controlled).
    """

    robots: dict[str, RobotDofs]
    pairs: list[PairConfig]
    tree_writhe: TreeWrithe
    objective: Objective
    equalities: Equalities
    inequalities: Inequalities
    box: JointBox
    holds: dict[tuple[str, str], ContactHold]
    hold_tasks: dict[tuple[str, str], list[int]]
    columns: tuple[int, int]


def robot_dofs(model: mujoco.MjModel, config: RobotConfig) -> RobotDofs:
    """The dofs (mink's widths per joint type), root body and joints of a robot of the scene."""
    joints = index.robot_joints(model, config.name)
    if not joints:
        raise ModelError(f"the model has no joints of robot {config.name!r}")
    dofs = []
    for j in joints:
        dofs.extend(range(model.jnt_dofadr[j], model.jnt_dofadr[j] + dof_width(int(model.jnt_type[j]))))
    root = model.body(model.jnt_bodyid[joints[0]]).id
    return RobotDofs(config, np.array(sorted(dofs)), root, joints)


def assemble(model: mujoco.MjModel, configuration: mink.Configuration, robots: Sequence[RobotConfig],
             pairs: Sequence[PairConfig], constraints: ConstraintConfig, settings: ControllerConfig,
             initial_qpos: np.ndarray, targets: Sequence[PositionTarget] = (), *, dt: float) -> ControllerParts:
    """The tasks and limits of a controller for ``robots`` of the scene ``model`` (see the
    module); ``configuration`` is the controller's mink Configuration (set to
    ``initial_qpos`` here: the feet and upright targets are the initial poses); ``dt`` the
    control period [s] (a contact hold's approach closes at most ``approach_speed`` · dt a
    frame)."""
    by_name = {r.name: robot_dofs(model, r) for r in robots}
    controlled = tuple(r.name for r in robots if r.controlled)
    columns = moving_columns(model, by_name)
    naos = [rb for rb in by_name.values() if rb.config.controlled and is_nao(rb.config.model)]
    """The controlled Naos: feet, coupling, balance, upright, self distance and head limit."""
    self_pairs = tuple(sorted({p.paths[0].robot for p in pairs if p.paths[0].robot == p.paths[1].robot}))
    tree_writhe = TreeWrithe(model, {r.name: r.skeleton_tree() for r in robots}, moving=controlled,
                             self_pairs=self_pairs)
    pairs = list(pairs)
    objective = _objective(model, by_name, naos, tree_writhe, pairs, settings, initial_qpos, targets)
    objective.columns = columns
    configuration.update(np.asarray(initial_qpos, dtype=float))
    for task in objective.upright_tasks:
        task.set_target_from_configuration(configuration)
    equalities = _equalities(model, configuration, naos, constraints)
    equalities.columns = columns
    names = list(by_name)
    robot_distance_limits, holds = _robot_distance_limits(model, by_name, pairs, constraints, settings, dt)
    self_distance_limits = [
        RobotDistanceLimit.within_robot(model, configuration.data, robot_geoms(model, rb.config.name).tolist(),
                                        movers=_swinging_bodies(model, rb.config.name), num_rows=SELF_DISTANCE_ROWS,
                                        min_distance=constraints.collision_distance,
                                        detection_distance=SELF_DETECTION_M)
        for rb in naos
    ] if constraints.self_distance else []
    inequalities = Inequalities(
        bound_limits=_writhe_bound_limits(tree_writhe, by_name, names, pairs, constraints),
        balance_limits=_balance_limits(model, naos, constraints, pairs if settings.hold_yield else ()),
        robot_distance_limits=robot_distance_limits,
        self_distance_limits=self_distance_limits,
        holds={pair: k for k, (pair, hold) in enumerate(holds.items()) if hold is not None},
        columns=columns)
    box = _joint_box(model, by_name)
    box.head_limits = [HeadPitchBox(model, rb.config.name) for rb in naos]
    box.stances = _stances(model, naos, pairs) if settings.hold_yield else []
    box.stance_speed = settings.hold_leg_speed
    hold_tasks = {key: [k for k, p in enumerate(pairs) if p.contact is not None
                        and {p.paths[0].robot, p.paths[1].robot} == set(key)]
                  for key, hold in holds.items() if hold is not None}
    if columns != (0, model.nv) and tuple(tree_writhe.moving_columns) != columns:
        raise ModelError(f"the writhe rows' moving dofs {tree_writhe.moving_columns} are not the QP's {columns}")
    return ControllerParts(by_name, pairs, tree_writhe, objective, equalities, inequalities, box,
                           {pair: hold for pair, hold in holds.items() if hold is not None}, hold_tasks, columns)


def moving_columns(model: mujoco.MjModel, robots: dict[str, RobotDofs]) -> tuple[int, int]:
    """(first, end): from the first to the last dof of the controlled robots, the columns
    every row of the frame's QP is formed over (the other dofs' Δq is 0: their columns are
    zero or never used); (0, nv) when no robot is controlled."""
    dofs = [int(d) for rb in robots.values() if rb.config.controlled for d in rb.dofs]
    return (min(dofs), max(dofs) + 1) if dofs else (0, int(model.nv))


def _stances(model, naos, pairs) -> list[tuple[np.ndarray, float]]:
    """(leg dofs, from time [s]) of each controlled Nao that holds with contact: from its
    first hold's start its legs move at most ``hold_leg_speed`` (the arms hold, the legs
    keep the stance; fast leg targets against the measured trunk rock a holder)."""
    out = []
    for rb in naos:
        starts = [p.contact.start for p in pairs if p.contact is not None and p.paths[0].robot == rb.config.name]
        if starts:
            legs = [int(model.jnt_dofadr[j]) for j in rb.joint_ids
                    if index.local_name(model.joint(j).name) in NAO_LEG_JOINTS]
            out.append((np.array(sorted(legs), dtype=np.int64), min(starts)))
    return out


def _objective(model, robots, naos, tree_writhe, pairs, settings, initial_qpos, targets) -> Objective:
    """Writhe tasks, posture (no floating bases, legs at ``leg_posture_weight``), damping
    (times each robot's motion_cost), the controlled Naos' torsos upright (orientation
    only: leaning the whole body moves the arms kinematically but costs balance in dynamic
    runs), the position targets."""
    nv = model.nv
    weight = np.sqrt(settings.writhe_weight)
    writhe_tasks = [
        WritheTask(tree_writhe, p.paths[0].robot, p.paths[0].path, p.paths[1].robot, p.paths[1].path,
                   cost=weight * np.sqrt(p.weight), gain=settings.writhe_gain,
                   writhe_cost=np.sqrt(settings.writhe_sum_weight * p.weight))
        for p in pairs
    ]
    posture_cost = np.zeros(nv)
    damping = np.zeros(nv)
    for rb in robots.values():
        damping[rb.dofs] = settings.damping * rb.config.motion_cost
        if rb.config.controlled:
            posture_cost[rb.dofs] = settings.posture_weight
            for j in rb.joint_ids:  # no posture on floating bases (as mink's PostureTask)
                if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
                    posture_cost[model.jnt_dofadr[j]:model.jnt_dofadr[j] + 6] = 0.0
            for j in rb.joint_ids:
                if index.local_name(model.joint(j).name) in NAO_LEG_JOINTS:
                    posture_cost[model.jnt_dofadr[j]] = settings.leg_posture_weight
    posture_task = mink.PostureTask(model, cost=posture_cost)
    posture_task.set_target(np.asarray(initial_qpos, dtype=float))
    upright_tasks = [mink.FrameTask(index.scoped(rb.config.name, "torso"), "body", position_cost=0.0,
                                    orientation_cost=settings.upright_weight)
                     for rb in naos if settings.upright_weight > 0]
    position_targets = []
    for t in targets:
        task = mink.FrameTask(t.site, "site", position_cost=t.weight, orientation_cost=0.0)
        task.set_target(mink.SE3.from_translation(np.asarray(t.position, dtype=float)))
        position_targets.append((t, task))
    frame_rows = {id(task): FrameRows(task, model) for task in upright_tasks + [task for _, task in position_targets]}
    return Objective(writhe_tasks, posture_task, damping, settings.inertia_weighted, upright_tasks, position_targets,
                     frame_rows, inertia_floor=settings.inertia_floor)


def _equalities(model, configuration, naos, constraints) -> Equalities:
    """Each controlled Nao's feet (``feet_fixed``: the sole sites keep their initial pose)
    and its coupled joints."""
    feet_tasks, couplings, frame_rows = [], [], {}
    for rb in naos:
        name = rb.config.name
        if constraints.feet_fixed:
            for site in NAO_FEET:
                task = mink.FrameTask(index.scoped(name, site), "site", position_cost=1.0, orientation_cost=1.0)
                task.set_target_from_configuration(configuration)
                feet_tasks.append(task)
                frame_rows[id(task)] = FrameRows(task, model)
        couplings += [(index.joint_id(model, name, leader), index.joint_id(model, name, follower))
                      for leader, follower in COUPLED_JOINTS[rb.config.model]]
    return Equalities(feet_tasks, couplings, frame_rows)


def _writhe_bound_limits(tree_writhe, robots, names, pairs, constraints) -> list[WritheBoundLimit]:
    """The σ rows (eq. 7): none (``writhe_bound: false``); the close segment pairs of
    every two robots of which one is controlled (``sigma_all_pairs: true``); or the
    entries of the controlled pairs' writhe matrices (``sigma_all_pairs: false``, the
    paper's form)."""
    c = constraints
    if not c.writhe_bound:
        return []
    if not c.sigma_all_pairs:
        paths = [(p.paths[0].robot, p.paths[0].path, p.paths[1].robot, p.paths[1].path) for p in pairs]
        return WritheBoundLimit.for_pairs(tree_writhe, paths, sigma=c.sigma)
    return [WritheBoundLimit(tree_writhe, r1, r2, sigma=c.sigma) for r1, r2 in robot_pairs(names)
            if robots[r1].config.controlled or robots[r2].config.controlled]


def _balance_limits(model, naos, constraints, pairs) -> list:
    """Per controlled Nao: CoM inside the support polygon, angular momentum, the ZMP
    (``zmp``); and per controlled Nao that holds with contact, the torso within
    ``tilt_max`` of the vertical (a holder reaches with its arms, not by leaning)."""
    holders = {p.paths[0].robot for p in pairs if p.contact is not None}
    limits = []
    for rb in naos:
        soles = [index.geom_id(model, rb.config.name, g) for g in NAO_SOLE_GEOMS]
        limits.append(SupportPolygonLimit(model, rb.root_body, soles, constraints.com_margin))
        limits.append(AngularMomentumLimit(model, rb.root_body, constraints.angular_momentum_max))
        if constraints.zmp:
            limits.append(ZmpLimit(model, rb.root_body, soles, constraints.zmp_margin))
        if rb.config.name in holders:
            limits.append(TiltLimit(model, index.body_id(model, rb.config.name, "torso"), constraints.tilt_max))
    return limits


def _robot_distance_limits(model, robots, pairs, constraints, settings, dt) -> tuple[list[RobotDistanceLimit], dict]:
    """One distance limit per robot pair (``robot_distance``), and per pair its contact
    hold (None for a pair that holds without contact), yielding to both robots' balance
    unless ``hold_yield`` is off."""
    if not constraints.robot_distance:
        return [], {}
    limits, holds = [], {}
    for r1, r2 in robot_pairs(list(robots)):
        contact = [p for p in pairs if p.contact is not None and {p.paths[0].robot, p.paths[1].robot} == {r1, r2}]
        approach = _contact_approach(model, r1, contact, dt) if contact else None
        limits.append(RobotDistanceLimit(model, robot_geoms(model, r1).tolist(), robot_geoms(model, r2).tolist(),
                                         min_distance=constraints.collision_distance,
                                         moving=(robots[r1].config.controlled, robots[r2].config.controlled),
                                         hold=approach))
        holds[(r1, r2)] = None if approach is None else ContactHold(
            SqueezeRegulator(contact[0].contact.force, contact[0].contact.max_depth, SQUEEZE_GAIN,
                             start=min(p.contact.start for p in contact)), approach,
            HoldYield(settings.yield_margin, settings.open_margin) if settings.hold_yield else None)
    return limits, holds


def _contact_approach(model: mujoco.MjModel, r1: str, holds: list[PairConfig], dt: float) -> ContactApproach:
    """The ContactApproach of the holds between robot ``r1`` and the other robot of
    their pairs (in a mutual hold both robots hold): the holders' ``bodies`` may touch;
    with ``onto``, (r1 geom, r2 geom) pairs of a holding geom and one of the partner's
    ``onto`` bodies; the first hold's ``max_depth`` and ``approach_speed`` (times the
    control period ``dt`` [s]: the largest approach a frame)."""
    geoms_of = {p.paths[k].robot: robot_geoms(model, p.paths[k].robot).tolist() for p in holds for k in (0, 1)}

    def on(geoms: list[int], robot: str, bodies) -> list[int]:
        names = {index.scoped(robot, b) for b in bodies}
        return [g for g in geoms if model.body(model.geom_bodyid[g]).name in names]

    holding, onto, clear = [], [], []
    for p in holds:
        holder, partner = p.paths[0].robot, p.paths[1].robot
        mine = on(geoms_of[holder], holder, p.contact.bodies)
        holding += mine
        targets = on(geoms_of[partner], partner, p.contact.onto)
        onto += [(g, h) if holder == r1 else (h, g) for g in mine for h in targets]
        clear += on(geoms_of[partner], partner, p.contact.clear)
    clearance = max((p.contact.clearance or 0.0 for p in holds), default=0.0)
    return ContactApproach(model, holding, max_depth=holds[0].contact.max_depth, onto=onto or None, clear=clear,
                           clearance=clearance, step=holds[0].contact.approach_speed * dt)


def _swinging_bodies(model: mujoco.MjModel, robot: str) -> set[int]:
    """Bodies of a Nao's arms and head: the limbs that can swing into its own body (the
    legs carry the feet rows and a high posture weight)."""
    return {b for b in index.robot_bodies(model, robot) if index.local_name(model.body(b).name) in NAO_SWINGING_BODIES}


def _joint_box(model: mujoco.MjModel, robots: dict[str, RobotDofs]) -> JointBox:
    """Joint ranges and velocity limits per dof; frozen: the dofs of robots not controlled.
    A body s times as big moves sqrt(s) times slower (Froude scaling, robots.scene), per
    part for a robot with proportions."""
    nv = model.nv
    frozen = np.ones(nv, dtype=bool)
    for rb in robots.values():
        if rb.config.controlled:
            frozen[rb.dofs] = False
    vmax = np.full(nv, np.inf)
    dof_limited = np.zeros(nv, dtype=bool)
    dof_range = np.zeros((nv, 2))
    for j in range(model.njnt):
        jtype = int(model.jnt_type[j])
        if jtype == int(mujoco.mjtJoint.mjJNT_FREE):
            continue
        adr = model.jnt_dofadr[j]
        robot_name, name = index.split_scoped(model.joint(j).name)
        width = dof_width(jtype)
        robot = robots.get(robot_name)
        scale = robot.config.scale if robot is not None else 1.0
        if robot is not None and robot.config.proportions:  # per part (scene.Proportions)
            scale *= robot.config.proportions.get(joint_part(name), 1.0)
        vmax[adr:adr + width] = JOINT_VMAX.get(name, STRAND_VMAX) / np.sqrt(scale)
        if width == 1 and model.jnt_limited[j]:
            dof_limited[adr] = True
            dof_range[adr] = model.jnt_range[j]
    return JointBox(vmax, dof_limited, dof_range, frozen, head_limits=[], stances=[])
