"""Scripted footsteps of controlled Naos (``robots.<r>.steps``): the simulation's side of
:mod:`topo_nao.scenario.steps` (the timeline) and :mod:`topo_nao.control.footsteps` (the
gravity torques) — reading the scene, steering the controller's tasks and
rows, planning the stepping robot's legs kinematically and writing its leg servos' targets.

Each frame, in the loop's order (:class:`~topo_nao.sim.simulation.Simulation`):

1. ``before_solve(t_next)``: the phase of the step timeline at ``t_next``; the CoM task's
   and the swing foot's targets, the feet rows (the stance foot's pose error fed back by
   FEET_GAIN, the swing foot's rows dropped while it is in the air; its foothold reset to the
   plan's foot at touch-down, its height back to the floor's over the next shift), the support polygon (the stance sole in single support), the
   torso-upright weight (×UPRIGHT_FACTOR while stepping); a new sequence starts its kinematic
   plan from the planned configuration; the end of a sequence hands the planning back;
2. ``plan(q)``: the configuration the controller plans from
   (:meth:`~topo_nao.sim.simulation.Simulation.planned_configuration`), with the stepping
   robot's floating base and leg joints at the kinematic plan's (not the measured base);
3. ``solved(delta_q)``, as the loop applies a frame's result: the plan moves on by its Δq
   (q_plan ← q_plan ⊕ Δq, from the configuration the controller last solved at);
4. ``command(t_next, data)``: the leg servos' targets, the plan's joints plus the static
   gravity torques of the plan's pose over the servos' stiffness
   (:func:`~topo_nao.control.footsteps.gravity_torques`; in double support the two
   single-support torques weighed by the load share the plan's CoM sets, faded in over a
   sequence's lead and out before the hand-back);
5. ``footholds()``: each stepping robot's planned footholds and which foot is in the air
   (the observer measures the foot slip from them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np

from topo_nao.control.footsteps import gravity_torques, load_share
from topo_nao.control.tasks import SupportPolygonLimit
from topo_nao.robots import index
from topo_nao.robots.nao_limits import JOINT_VMAX, NAO_FEET, NAO_LEG_JOINTS, NAO_SOLE_GEOMS
from topo_nao.scenario import steps as fs

COM_COST = 300.0
"""The CoM task's cost, x y z [1/m]."""
SWING_POSITION_COST, SWING_ORIENTATION_COST = 1000.0, 100.0
"""The swing foot's frame task (measured: at 100 / 10 the plan lifts the foot 4 mm of 12)."""
UPRIGHT_FACTOR = 30.0
"""The torso-upright roll and pitch weight while stepping, times the scenario's
(measured: at ×1 the plan rolls the torso and the robot tilts 0.33 rad)."""
FEET_GAIN = 0.2
"""The feet rows' feedback while stepping, J Δq = −FEET_GAIN e (1: the touch-down frames
are infeasible, measured)."""
SINGLE_SUPPORT_MARGIN = 0.02
"""The support polygon's margin on the stance sole alone [m]."""
VMAX_FRACTION = 0.99
"""The leg servos' commanded targets move at most this fraction of the joint's Nao V3.3
velocity limit (``nao_limits.JOINT_VMAX``) per second: the plan keeps to the limit, the
gravity feed-forward added to it is rate-limited so (measured: without it partner-steps's
RKneePitch target moved 6.416 rad/s of 6.402, and its run could not be exported)."""
SIDES = {"left": 0, "right": 1}
"""A step's foot → its index in NAO_FEET / NAO_SOLE_GEOMS (l_sole, r_sole)."""


class SubtreeComTask(mink.ComTask):
    """mink's ComTask on one robot's subtree (its root body), not the whole model's CoM."""

    def __init__(self, root: int, cost):
        super().__init__(cost=cost)
        self.root = root
        self._jac = None

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return configuration.data.subtree_com[self.root] - self.target_com

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        jac = np.empty((3, configuration.nv))
        mujoco.mj_jacSubtreeCom(configuration.model, configuration.data, jac, self.root)
        return jac


@dataclass
class _Stepper:
    """One stepping robot's state."""

    robot: str
    steps: list[fs.Step]
    phases: list[fs.Phase]
    base_adr: tuple[int, int]          # the free joint's qpos [first, first + 7)
    leg_adr: np.ndarray                # the leg joints' qpos addresses
    actuators: np.ndarray              # the leg servos (actuator ids)
    actuator_adr: np.ndarray           # their joints' qpos addresses
    kp: np.ndarray                     # their stiffness [N m/rad]
    anchors: np.ndarray                # their joints' ids
    in_subtree: np.ndarray             # (k, nb) bool
    on_chain: dict[str, np.ndarray]    # stance foot → (k,) bool
    mass: np.ndarray                   # (nb,) the robot's bodies' masses, 0 elsewhere
    feet: list                         # the controller's feet tasks (l_sole, r_sole)
    sites: list[int]
    soles: list[int]
    polygon: SupportPolygonLimit
    upright: list
    com_task: SubtreeComTask
    swing_tasks: list
    sole_offset: list[np.ndarray]      # sole geom centre in its site's frame
    com_offset: np.ndarray = None      # the CoM's xy offset from the feet's midpoint at a sequence start
    com_height: float = 0.0
    footholds: list = field(default_factory=list)  # mink.SE3 per foot
    q_plan: np.ndarray | None = None
    active: bool = False
    sequence: int = -1
    phase: fs.Phase | None = None
    com_from: np.ndarray | None = None
    com_target: np.ndarray | None = None
    pending_landing: int | None = None
    upright_costs: list = field(default_factory=list)
    margin0: float = 0.0
    soles0: np.ndarray | None = None
    pressed: dict = field(default_factory=dict)  # landed foot → (its pressed height, the floor's) [m]
    max_step: np.ndarray | None = None  # the leg servos' largest target change per control frame [rad]
    commanded: np.ndarray | None = None  # their targets of the last frame (None: not yet this sequence)
    stopped_s: float | None = None  # when the robot's fall stopped its steps [s] (None: not stopped)
    sole_pairs: list = field(default_factory=list)  # (robot–robot distance limit, (K,) bool per sole: its pairs)
    held: tuple = ()  # the soles (indices into soles) held this frame: their clearance pairs left out


def _sole_pairs(limits, soles: list[int]) -> list:
    """(limit, [(K,) bool per sole: the limit's pairs that hold it]) of each robot–robot
    distance limit with a pair on one of ``soles`` (geom ids)."""
    out = []
    for limit in limits:
        masks = [np.isin(limit.pairs, sole).any(axis=1) for sole in soles]
        if any(m.any() for m in masks):
            out.append((limit, masks))
    return out


class Footsteps:
    """The scripted footsteps of a scenario's robots (None of them: nothing is done).

    Args:
        model, data: the scene. scenario: the scenario run. controller: its
            TopologyController. servos: the scene's Servos.
    """

    kinematic_base = True
    """Plan the stepping robot's floating base kinematically (False: from the measured base,
    the project's dynamic planning, with the feet rows' feedback 1 — the control of
    tests/sim/test_footsteps.py: measured, it tilts 0.53 rad)."""
    feed_forward = True
    """Add the gravity torques over the servos' stiffness to the leg targets (False: the
    control: measured, the servos' sag eats a third of the lift)."""
    leave_out_held_soles = True
    """Leave out the robot–robot clearance rows of a stepping robot's held soles (False: the
    control: with a's toes within the clearance of b's heels the weight shift's frames are
    infeasible and fall back; tests/sim/test_footsteps.py)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scenario, controller, servos):
        self.model, self.controller = model, controller
        self.steppers: list[_Stepper] = []
        for robot in scenario.robots:
            if robot.steps:
                st = self._stepper(model, data, robot, controller, servos)
                st.max_step = VMAX_FRACTION * float(scenario.control_dt) * np.array(
                    [JOINT_VMAX[index.local_name(model.joint(int(j)).name)] for j in st.anchors])
                self.steppers.append(st)

    def __bool__(self) -> bool:
        return bool(self.steppers)

    def _stepper(self, model, data, robot, controller, servos) -> _Stepper:
        name = robot.name
        steps = [fs.Step(s.foot, s.forward, s.lift, s.start) for s in robot.steps]
        free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
                and index.robot_of(model.joint(j).name) == name]
        first = int(model.jnt_qposadr[free[0]])
        legs = [index.joint_id(model, name, j) for j in sorted(NAO_LEG_JOINTS)]
        leg_adr = np.array([model.jnt_qposadr[j] for j in legs], dtype=np.int64)
        acts = np.array([a for a in range(model.nu) if servos.robot[a] == name
                         and index.local_name(model.joint(int(model.actuator_trnid[a, 0])).name) in NAO_LEG_JOINTS],
                        dtype=np.int64)
        joints = model.actuator_trnid[acts, 0]
        bodies = np.array([index.robot_of(model.body(b).name) == name for b in range(model.nbody)])
        in_subtree = np.zeros((len(joints), model.nbody), dtype=bool)
        for k, j in enumerate(joints):
            top = int(model.jnt_bodyid[j])
            for b in range(model.nbody):
                x = b
                while x not in (0, top):
                    x = int(model.body_parentid[x])
                in_subtree[k, b] = x == top and bodies[b]
        sites = [index.site_id(model, name, s) for s in NAO_FEET]
        soles = [index.geom_id(model, name, g) for g in NAO_SOLE_GEOMS]
        on_chain = {side: in_subtree[:, int(model.site_bodyid[sites[k]])] for side, k in SIDES.items()}
        feet = [next(t for t in controller.equalities.feet_tasks if t.frame_name == index.scoped(name, s))
                for s in NAO_FEET]
        root = index.body_id(model, name, "torso")
        polygon = next(limit for limit in controller.inequalities.balance_limits
                       if isinstance(limit, SupportPolygonLimit) and limit.root_body == int(model.body_rootid[root]))
        upright = [t for t in controller.objective.upright_tasks if t.frame_name == index.scoped(name, "torso")]
        sole_offset = []
        for site, geom in zip(sites, soles):
            R = data.site_xmat[site].reshape(3, 3)
            sole_offset.append(R.T @ (data.geom_xpos[geom] - data.site_xpos[site]))
        swing_tasks = [mink.FrameTask(index.scoped(name, s), "site", position_cost=SWING_POSITION_COST,
                                      orientation_cost=SWING_ORIENTATION_COST) for s in NAO_FEET]
        return _Stepper(
            robot=name, steps=steps, phases=fs.timeline(steps), base_adr=(first, first + 7), leg_adr=leg_adr,
            actuators=acts, actuator_adr=model.jnt_qposadr[joints].astype(np.int64),
            kp=model.actuator_gainprm[acts, 0].copy(), anchors=joints, in_subtree=in_subtree, on_chain=on_chain,
            mass=np.where(bodies, model.body_mass, 0.0), feet=feet, sites=sites, soles=soles, polygon=polygon,
            upright=upright, com_task=SubtreeComTask(polygon.root_body, [COM_COST] * 3), swing_tasks=swing_tasks,
            sole_offset=sole_offset, footholds=[t.transform_target_to_world for t in feet],
            sole_pairs=_sole_pairs(controller.inequalities.robot_distance_limits, soles))

    # ------------------------------------------------------------------ per frame

    def before_solve(self, t: float, planned: np.ndarray) -> None:
        """The frame that ends at ``t`` [s]: each robot's phase, tasks, rows and polygon
        (``planned``: the configuration the loop would plan from, where a sequence starts)."""
        for st in self.steppers:
            self._before(st, t, planned)
        if self.leave_out_held_soles:
            self._leave_out_held_soles()

    def _leave_out_held_soles(self) -> None:
        """The robot–robot clearance pairs of every stepping robot's held soles get no row this
        frame. A held sole moves as its equality says (the stance rows, b = −0.2 e) and the floor
        holds it, so a clearance row on it can only conflict with that equality: with a's toes
        4.7 mm from b's heels (closer than the 5 mm clearance: the row reads "not closer") the
        stance foot's 40 µm correction toward b made the weight shift's frames infeasible and a
        fell (docs/holding.md, "The held soles"). A swinging foot keeps its rows."""
        marked: dict[int, list] = {}  # id(limit) → [limit, its pairs left out (None: none)]
        for st in self.steppers:
            for limit, masks in st.sole_pairs:
                entry = marked.setdefault(id(limit), [limit, None])
                for k in st.held if st.active else ():
                    entry[1] = masks[k] if entry[1] is None else entry[1] | masks[k]
        for limit, pairs in marked.values():
            limit.leave_out(pairs)

    def stop(self, robot: str, t: float) -> None:
        """``robot`` fell (the observer saw it, the frame before ``t`` [s]): its steps stop
        — a sequence under way is handed back at once, none is started again; its footholds
        stay where the plan had put them."""
        for st in self.steppers:
            if st.robot == robot and st.stopped_s is None:
                st.stopped_s = float(t)
                if st.active:
                    st.pending_landing = None
                    self._hand_back(st)

    def stopped(self) -> dict[str, float]:
        """Robot → when its fall stopped its steps [s], for those stopped."""
        return {st.robot: st.stopped_s for st in self.steppers if st.stopped_s is not None}

    def _before(self, st: _Stepper, t: float, planned: np.ndarray) -> None:
        if st.stopped_s is not None:  # fallen: no step is planned any more
            return
        phase = fs.phase_at(st.phases, t)  # a sequence's lead lies in its first shift
        if not st.active:
            if phase is None or phase.kind == "release":
                return
            self._start(st, planned, phase.sequence)
        if phase is None:  # past the release: hand back
            self._hand_back(st)
            return
        changed = phase is not st.phase
        st.phase = phase
        if st.pending_landing is not None and phase.kind not in fs.SWING:
            self._land(st)
        if st.pressed and phase.kind in ("shift", "center"):
            self._unpress(st, fs.min_jerk(phase.progress(t)))
        L, R = self._com_points(st, phase)
        lateral, crouch = fs.com_progress(phase, t)
        if changed or st.com_from is None:
            st.com_from = st.com_target[:2].copy() if st.com_target is not None else self._middle(st)
        if phase.kind == "shift":
            goal = L if phase.stance == "left" else R
        elif phase.kind in ("center", "stand", "release"):
            goal = self._middle(st)
        else:
            goal = L if phase.stance == "left" else R
        xy = st.com_from + lateral * (goal - st.com_from)
        if phase.kind not in ("shift", "center"):
            xy = goal
        st.com_target = np.array([xy[0], xy[1], st.com_height - fs.CROUCH_M * crouch])
        st.com_task.set_target(st.com_target)
        gains = self.controller.equalities.foot_gains
        for k, task in enumerate(st.feet):
            gains[id(task)] = FEET_GAIN if self.kinematic_base else 1.0
        swing = SIDES[phase.swing] if phase.swing is not None and phase.kind in fs.SWING else None
        extra = self.controller.objective.extra_tasks
        for k, task in enumerate(st.swing_tasks):
            if k == swing:
                if task not in extra:
                    extra.append(task)
                gains[id(st.feet[k])] = None
                step = st.steps[phase.step]
                forward, up = fs.swing_offset(phase, t, step.forward, step.lift)
                hold = st.footholds[k]
                p = hold.translation() + hold.rotation().as_matrix() @ np.array([forward, 0.0, 0.0])
                p[2] += up
                task.set_target(mink.SE3.from_rotation_and_translation(hold.rotation(), p))
                st.pending_landing = k
            elif task in extra:
                extra.remove(task)
        st.held = tuple(k for k in range(len(st.soles)) if k != swing)
        if phase.kind in fs.SINGLE_SUPPORT:
            k = SIDES[phase.stance]
            st.polygon.set_soles([st.soles[k], st.soles[k]], SINGLE_SUPPORT_MARGIN)
        else:
            st.polygon.set_soles(list(st.soles0), st.margin0)

    def _start(self, st: _Stepper, planned: np.ndarray, sequence: int) -> None:
        """A sequence begins: the plan from the planned configuration, the tasks on."""
        st.active, st.sequence, st.phase, st.commanded = True, sequence, None, None
        st.q_plan = planned.copy()
        st.footholds = [t.transform_target_to_world for t in st.feet]
        sites = np.array([f.translation() for f in st.footholds])
        com = self._com_of(planned, st)
        st.com_offset = com[:2] - sites[:, :2].mean(axis=0)
        st.com_height = float(com[2])
        st.com_from = st.com_target = None
        st.pressed = {}
        if self.controller.equalities.foot_gains is None:
            self.controller.equalities.foot_gains = {}
        self.controller.objective.extra_tasks.append(st.com_task)
        st.upright_costs = [t.cost.copy() for t in st.upright]
        for t in st.upright:
            t.cost[3:5] *= UPRIGHT_FACTOR
        st.margin0, st.soles0 = st.polygon.margin, st.polygon._soles.copy()

    def _com_of(self, q: np.ndarray, st: _Stepper) -> np.ndarray:
        d = mujoco.MjData(self.model)
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        return d.subtree_com[st.polygon.root_body].copy()

    def _hand_back(self, st: _Stepper) -> None:
        """The sequence is over: the measured base and the servo targets are planned from
        again, the tasks off, the rows, polygon and upright weight as the scenario sets them."""
        st.active, st.phase, st.q_plan = False, None, None
        extra = self.controller.objective.extra_tasks
        for task in [st.com_task, *st.swing_tasks]:
            if task in extra:
                extra.remove(task)
        for task, cost in zip(st.upright, st.upright_costs):
            task.cost[:] = cost
        gains = self.controller.equalities.foot_gains
        for task in st.feet:
            gains.pop(id(task), None)
        st.polygon.set_soles(list(st.soles0), st.margin0)

    def _land(self, st: _Stepper) -> None:
        """Touch-down: the swing foot's foothold is where the plan put it (its rotation kept),
        pressed PRESS_M into the floor; its height goes back to the floor's over the next
        weight shift (:meth:`_unpress`)."""
        k = st.pending_landing
        st.pending_landing = None
        data = self.controller.configuration.data
        hold = st.footholds[k]
        where = data.site_xpos[st.sites[k]].copy()
        st.pressed[k] = (float(where[2]), float(hold.translation()[2]))
        self._set_foothold(st, k, where)

    def _unpress(self, st: _Stepper, s: float) -> None:
        """A landed foot's foothold height from where the plan pressed it (s = 0) back to the
        floor's (s = 1): kept pressed, the plan would sink PRESS_M with every landing
        (measured: four steps in a row tilted 0.117 rad and slipped 9.3 mm; 0.054 and 3.1 mm
        so)."""
        for k, (pressed, floor) in list(st.pressed.items()):
            where = st.footholds[k].translation().copy()
            where[2] = pressed + (floor - pressed) * s
            self._set_foothold(st, k, where)
            if s >= 1.0:
                del st.pressed[k]

    def _set_foothold(self, st: _Stepper, k: int, where: np.ndarray) -> None:
        T = mink.SE3.from_rotation_and_translation(st.footholds[k].rotation(), where)
        st.footholds[k] = T
        st.feet[k].set_target(T)

    def _sole_centre(self, st: _Stepper, k: int) -> np.ndarray:
        hold = st.footholds[k]
        return (hold.translation() + hold.rotation().as_matrix() @ st.sole_offset[k])[:2]

    def _middle(self, st: _Stepper) -> np.ndarray:
        sites = np.array([f.translation()[:2] for f in st.footholds])
        return sites.mean(axis=0) + st.com_offset

    def _com_points(self, st: _Stepper, phase: fs.Phase) -> tuple[np.ndarray, np.ndarray]:
        """The CoM targets over the left and the right sole: the middle moved sideways (along
        the feet's mean y axis, the robot's left) to the level of the sole box's centre; a
        foot ahead of the other does not pull the target forward or back."""
        middle = self._middle(st)
        across = sum(f.rotation().as_matrix()[:2, 1] for f in st.footholds)
        across /= np.linalg.norm(across)
        return tuple(middle + float((self._sole_centre(st, k) - middle) @ across) * across for k in range(2))

    def plan(self, q: np.ndarray) -> np.ndarray:
        """The configuration to plan from: ``q`` with each stepping robot's base and legs at
        its kinematic plan's."""
        for st in self.steppers:
            if st.active:
                a, b = st.base_adr
                if self.kinematic_base:
                    q[a:b] = st.q_plan[a:b]
                q[st.leg_adr] = st.q_plan[st.leg_adr]
        return q

    def solved(self, delta_q: np.ndarray) -> None:
        """The plan moves on by the frame's Δq (the controller's configuration is the plan's)."""
        q = None
        for st in self.steppers:
            if st.active:
                if q is None:
                    q = np.array(self.controller.configuration.q)
                    mujoco.mj_integratePos(self.model, q, delta_q, 1.0)
                st.q_plan = q.copy()

    def command(self, t: float, data: mujoco.MjData, owned=frozenset()) -> None:
        """The leg servos' targets: the plan plus the gravity feed-forward, each moving at most
        VMAX_FRACTION of its joint's velocity limit (not of a robot a drive owns: its servos
        follow the drive, a frozen or joint-space peer's)."""
        for st in self.steppers:
            if not st.active or st.q_plan is None or st.robot in owned:
                continue
            target = st.q_plan[st.actuator_adr]
            scale = fs.fade_in(st.phases, t)
            phase = st.phase
            if phase is not None and phase.kind == "release":
                scale *= 1.0 - fs.min_jerk(phase.progress(t))
            if scale > 0.0 and self.feed_forward:
                target = target + scale * self._feed_forward(st, phase) / st.kp
            last = data.ctrl[st.actuators] if st.commanded is None else st.commanded
            st.commanded = np.clip(target, last - st.max_step, last + st.max_step)  # the velocity limit
            data.ctrl[st.actuators] = st.commanded

    def _feed_forward(self, st: _Stepper, phase: fs.Phase | None) -> np.ndarray:
        """The static torques of the plan's pose (the controller's configuration): on the
        stance foot while the other swings, else the two single-support torques weighed by the
        load share the plan's CoM sets between the sole centres."""
        m, d = self.model, self.controller.configuration.data
        args = (d.xipos, st.mass, d.xanchor[st.anchors], d.xaxis[st.anchors], st.in_subtree)
        g = m.opt.gravity
        if phase is not None and phase.kind in fs.SWING:
            return gravity_torques(*args, st.on_chain[phase.stance], g)
        w = load_share(d.subtree_com[st.polygon.root_body], d.site_xpos[st.sites[0]], d.site_xpos[st.sites[1]])
        return w * gravity_torques(*args, st.on_chain["left"], g) + \
            (1.0 - w) * gravity_torques(*args, st.on_chain["right"], g)

    def footholds(self) -> dict[str, tuple[np.ndarray, tuple[bool, bool]]]:
        """Robot → (its planned footholds (2, 2) [m], l_sole and r_sole; which foot is in the
        air), for the observer's foot slip."""
        out = {}
        for st in self.steppers:
            planned = np.array([f.translation()[:2] for f in st.footholds])
            phase = st.phase if st.active else None
            up = phase is not None and phase.kind in fs.SWING
            out[st.robot] = (planned, tuple(up and SIDES[phase.swing] == k for k in range(2)))
        return out
