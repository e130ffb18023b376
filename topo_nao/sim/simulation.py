"""The run loop: schedules, control rate, dynamic and kinematic modes, drives, outputs.

Dynamic mode: MuJoCo physics at ``physics_dt``; every ``control_dt`` the controller
reads MjData and its Δq is added to the position servos' targets (rate-limited by the QP's
velocity bounds, clipped to the joint ranges). Kinematic mode: the paper's motion
synthesis — Δq is integrated on the configuration with no physics. The robots a drive owns
(:mod:`topo_nao.sim.drives`: scripted partners, a frozen peer, a joint-space line, or one
handed in from outside) follow the drive instead of Δq.

Every frame is one path, whether `Simulation.run`, `step` or `finish` drives it: solve at
the current state, hand the frame to the :class:`~topo_nao.observe.observer.RunObserver` (which
measures and records it, and gives the recorders their frame), then `advance`. The
observer's summary becomes ``metrics.json`` (:mod:`topo_nao.observe.results`); a run writes
``scenario.yaml``, ``metrics.json``, ``timeseries.csv``, ``joints.csv`` (every robot's joint
angles per control frame, commanded and measured) and (unless disabled) ``recording.rrd``
into its run directory; results are written atomically.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np

from topo_nao.control.controller import FrameResult, TopologyController, check_pair_targets
from topo_nao.control.diagnosis import StallDiagnosis
from topo_nao.observe import results
from topo_nao.observe.contact import PairContact, StepContacts
from topo_nao.observe.history import LaterIterations
from topo_nao.observe.meters import HoldBalance
from topo_nao.observe.observer import ControlFrame, RunObserver
from topo_nao.observe.records import Recorder
from topo_nao.observe.results import STATE_RESET_WARNINGS
from topo_nao.robots.catalog import keyframe_joint_values
from topo_nao.robots import index
from topo_nao.robots.index import robot_geoms, robot_pair_key, robot_pairs
from topo_nao.robots.nao_limits import NAO_SOLE_GEOMS, is_nao
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.scenario import JointSpaceComparison, Scenario
from topo_nao.sim.arm_admittance import ArmAdmittance
from topo_nao.sim.drives import Drive, DriveScene, ScriptedPartner, Servos
from topo_nao.sim.footsteps import Footsteps
from topo_nao.sim.initial_overlap import check_initial_overlap
from topo_nao.sim.schedules import CoordinateSchedule, JointLine, Pushes
from topo_nao.sim.stop_signals import StopAtFrameBoundary
from topo_nao.sim.warm_up import warm_up_run_kernels
from topo_nao.scenario.approach import approach_entry, resolve_approach
from topo_nao.scenario.timing import timing_warnings
from topo_nao.topology import TopologyCoordinates

_RESET_WARNING_IDS = np.array([int(mujoco.mjtWarning.__members__[name]) for name in STATE_RESET_WARNINGS])
"""Indices of :data:`~topo_nao.observe.results.STATE_RESET_WARNINGS` in MjData's warning counters."""



@dataclasses.dataclass(frozen=True)
class RunRecord:
    """A run's record (`Simulation.new_record`): the scenario it is judged against, its
    observer (meters, tables), stall diagnosis and the diagnosis's hold window [s], and
    what its metrics count from its own first frame: the simulation's physics steps and
    MuJoCo warning counts when it started, the MuJoCo messages and later QP solves since."""

    scenario: Scenario
    observer: RunObserver
    diagnosis: StallDiagnosis
    window: tuple[float, float]
    physics_steps0: int = 0
    warnings0: Mapping[str, int] = dataclasses.field(default_factory=dict)
    messages: list = dataclasses.field(default_factory=list)
    later_iterations: LaterIterations = dataclasses.field(default_factory=LaterIterations)


class Simulation:
    """One scenario, built and ready to run.

    Either `run` every frame (what ``topo-nao run`` does), or drive it yourself: `step`
    one control frame at a time (optionally with targets of your own), `iter_frames`,
    read `coordinates` and `writhe_matrices`, and `finish` for the metrics and the run
    directory. ``model``/``data`` are the scene's MjModel/MjData, ``controller`` the
    `TopologyController`, ``observer`` the `RunObserver` that measures every frame (its
    meters, record and tables), ``frames`` the number of control frames of the duration.

    Args:
        scenario: a validated scenario.
        drives: :class:`~topo_nao.sim.drives.Drive` objects that set the commands of the
            robots they own (e.g. ``RawJointLine(sc.comparison)``, the paper's joint-space
            interpolation, or ``FrozenRobot(sc.frozen)``); the scenario's scripted partners
            are driven after them (``drives`` then lists them all).
        records: whether the observer keeps the run's record (metrics, time series, joint
            log: what `finish`, `results` and `write_outputs` need); False: it measures
            only each frame's `last_observation` (:class:`~topo_nao.observe.observer.RunObserver`).
    """

    def __init__(self, scenario: Scenario, drives: Sequence[Drive] = (), records: bool = True):
        if not isinstance(scenario, Scenario):
            raise TypeError(f"Simulation needs a Scenario, got {type(scenario).__name__} {scenario!r:.60}: "
                            "topo_nao.load_scenario(name or path) makes one")
        self.scenario = sc = scenario
        warm_up_run_kernels()  # compile (or load) the numba kernels before anything is timed
        self.model = build_scene(sc.robots, timestep=sc.physics_dt)
        self.data = mujoco.MjData(self.model)
        poses = {r.name: ({**keyframe_joint_values(r.model, r.keyframe), **r.joints} if r.joints else r.keyframe)
                 for r in sc.robots}
        qpos0, ctrl0 = initial_state(self.model, sc.robots, poses)
        self.data.qpos[:] = qpos0
        self.data.ctrl[:] = ctrl0
        mujoco.mj_forward(self.model, self.data)
        self.qpos0 = qpos0.copy()
        self.dynamic = sc.mode == "dynamic"
        self.controller = TopologyController(
            self.model, sc.robots, sc.pairs, sc.constraints, sc.controller, sc.control_dt, qpos0,
            targets=sc.targets, feet_feedback=not self.dynamic)
        self.schedules = {p.name: CoordinateSchedule(p.schedule) for p in sc.pairs}
        self._pair_names = tuple(self.schedules)
        self.pushes = Pushes(self.model, sc.disturbances) if sc.disturbances else None
        self.substeps = max(1, round(sc.control_dt / sc.physics_dt))
        self.frames = round(sc.duration / sc.control_dt)
        self.robot_pairs = robot_pairs([r.name for r in sc.robots])
        check_initial_overlap(self.model, self.data, self.robot_pairs,
                              sc.file or (sc.source.name if sc.source else f"{sc.name}.yaml"), placed=set(sc.placements),
                              where=sc.where)
        names = [r.name for r in sc.robots]
        self.step_contacts = StepContacts(self.model, names, [robot_geoms(self.model, n) for n in names])
        """The contact forces of every physics step of a frame (observe.contact), averaged per frame."""
        self.contacts: dict[tuple[str, str], PairContact] = {key: PairContact() for key in self.robot_pairs}
        """Per robot pair, the contact over the physics steps that led to the current state."""
        self.floor = {}
        """Per robot, its floor support over those steps (observe.contact.FloorSupport)."""
        if self.dynamic:  # the initial state's contacts stand for frame 0's
            self.step_contacts.sample(self.data)
            self.contacts, self.floor = self.step_contacts.frame()
        held = {r for key in self.controller.holds for r in key}
        self.hold_balance = HoldBalance(self.model, {
            r.name: (index.body_id(self.model, r.name, "torso"),
                     [index.geom_id(self.model, r.name, g) for g in NAO_SOLE_GEOMS])
            for r in sc.robots if r.name in held and is_nao(r.model)}) if self.dynamic and held else None
        """The balance of the Naos of the contact holds (observe.meters.HoldBalance), read every frame."""
        self.servos = Servos.of(self.model, sc)
        self.arm_admittance = ArmAdmittance(self.model, sc, self.servos) if self.dynamic else None
        """The contact holds' arm admittance (sim.arm_admittance; None in kinematic mode)."""
        methods = ("bind", "owns", "before_solve", "command")  # the Drive protocol's
        bad = [d for d in (drives or ()) if not all(callable(getattr(d, m, None)) for m in methods)]
        if bad:
            raise TypeError(f"drives: a {type(bad[0]).__name__} is not a topo_nao.sim.drives.Drive "
                            f"(it needs {', '.join(methods)})")
        self.drives: tuple[Drive, ...] = (*(drives or ()), ScriptedPartner())
        """The drives, in the order they command (the scripted partners last)."""
        scene = DriveScene(self.model, sc, self.qpos0, self.servos, self.controller)
        for drive in self.drives:
            drive.bind(scene)
        self.footsteps = Footsteps(self.model, self.data, sc, self.controller, self.servos)
        """The scripted footsteps of the robots with ``steps`` (sim.footsteps; false without)."""
        self._controlled = frozenset(r.name for r in sc.robots if r.controlled)
        self._moving_servos: dict[frozenset[str], np.ndarray] = {}
        """Owned robots → which servos (nu,) bool Δq moves (`_apply_dynamic`)."""
        self.observer = RunObserver(self.model, self.data, sc, records=records)
        self.diagnosis = StallDiagnosis(self.controller)
        """Why a target stalls: the hold window's frames (control/diagnosis.py)."""
        self._diagnosis_window = sc.hold_window()
        self.physics_steps = 0
        """Physics steps taken since the start (the current record's metrics count from
        ``_record_steps0``, the steps when it started: `new_record`)."""
        self._record_steps0 = 0
        self._record_warnings0: Mapping[str, int] = {}
        """MuJoCo's warning counts (cumulative in MjData) when the current record started."""
        self.later_iterations = LaterIterations()
        """Kinematic mode, ``controller.iterations`` > 1: the QP solves after each frame's first
        (which the frame's record counts), of the current record."""
        self.hold_depths: dict = {}
        """The contact holds' depths of the frame being solved (robot pair → HoldDepth or None)."""
        self.hold_yields: dict = {}
        """The contact holds' yields of the frame being solved (robot pair → YieldState)."""
        self.stop_reason: str | None = None
        self.loop_wall_s = 0.0
        """Wall time [s] of :meth:`run`'s frame loop once it ended (0 before: what an aborted
        run's metrics.json gives when a stop came outside it)."""
        self.mujoco_messages: list[str] = []
        self._next_frame = 0
        self._observed_frame = -1  # the last frame _solve_and_observe recorded
        self.last_observation = None  # the observer's FrameObservation of the latest frame
        self.last_frame: ControlFrame | None = None
        """What the observer was handed of the latest frame (`observe_into` hands it on)."""
        self._last_physics_ms = 0.0
        self._created = time.perf_counter()

    def joint_distance(self, js: JointSpaceComparison) -> float:
        """Euclidean distance [rad] of the current configuration to the end posture of a
        joint-space line, over the line's joints."""
        line = JointLine(self.model, self.qpos0, js, self.scenario.robot(js.robot).model)
        return line.distance(self.data.qpos)

    def owned(self, t: float) -> frozenset[str]:
        """The robots the drives own in the frame that ends at ``t`` [s] (their Δq is not applied)."""
        return frozenset(r for drive in self.drives for r in drive.owns(t))

    def planned_configuration(self) -> np.ndarray:
        """The configuration the controller plans from (nq,).

        Kinematic mode: the state itself. Dynamic mode: the measured state with the
        controlled robots' actuated joints at their servo targets — planning from the
        targets rather than from the lagging measured joints keeps the servo lag out of
        the loop (no integrator windup), while floating bases and scripted partners are
        as measured; a robot that steps (``robots.<r>.steps``) has its floating base and
        leg joints at its kinematic plan's while it steps (:mod:`topo_nao.sim.footsteps`).
        """
        q = self._servo_planned_configuration()
        return self.footsteps.plan(q) if self.footsteps else q

    def _servo_planned_configuration(self) -> np.ndarray:
        """:meth:`planned_configuration` without the footsteps' plan."""
        q = self.data.qpos.copy()
        if self.dynamic:
            sel = self.servos.controlled
            q[self.servos.qposadr[sel]] = self.data.ctrl[sel]
            for left, right in self.servos.coupled_qposadr:
                q[right] = q[left]
        return q

    # ------------------------------------------------------------------ one frame

    @property
    def frame(self) -> int:
        """Index of the next control frame `step` computes (0 before the first)."""
        return self._next_frame

    @property
    def time(self) -> float:
        """Simulated time [s] of the next frame (``frame · control_dt``)."""
        return self._next_frame * self.scenario.control_dt

    def _targets(self, t: float) -> dict[str, TopologyCoordinates]:
        pending = [n for n, s in self.schedules.items() if s.pending(t)]
        if pending:
            measured = self.controller.measure(self.data.qpos)
            for n in pending:
                self.schedules[n].resolve(t, measured[n].actual)
        return {n: s(t) for n, s in self.schedules.items()}

    def _solve_and_observe(self, targets: Mapping[str, TopologyCoordinates] | None = None,
                           recorders: Sequence[Recorder] = ()) -> FrameResult:
        """The first half of every frame (`step`, `run`, `finish`): feed the contact holds
        the current contact forces, move a tracked line's target, solve at the planned
        configuration toward the schedules' targets (``targets`` replacing some), then
        hand the frame to the observer (and what it observed to the recorders)."""
        k = self._next_frame
        self._observed_frame = k
        t = k * self.scenario.control_dt
        if self.dynamic:  # the mean force of the physics steps since the last frame, and the balance
            balance = (self.hold_balance.read(self.data, self.floor, self.contacts)
                       if self.hold_balance is not None else None)
            self.hold_depths, self.hold_yields = self.controller.hold_depths(
                t, {key: c.force_n for key, c in self.contacts.items()}, balance)
            self._comply(t)
        else:  # no forces to feel: a contact hold closes until its geoms touch
            self.hold_depths, self.hold_yields = self.controller.hold_depths(t, None)
        for drive in self.drives:
            drive.before_solve((k + 1) * self.scenario.control_dt)
        goal = self._targets(t)
        goal.update(targets or {})
        footsteps = self.footsteps
        if footsteps:  # a stepping robot's phase, tasks and rows (sim.footsteps), its slip from its footholds
            for robot in footsteps.footholds():  # a robot that fell stops stepping (its steps are not taken)
                if self.observer.balance[robot].fell:
                    footsteps.stop(robot, t)
            footsteps.before_solve((k + 1) * self.scenario.control_dt, self._servo_planned_configuration())
            for robot, (held, up) in footsteps.footholds().items():
                self.observer.set_footholds(robot, held, up)
            self.observer.steps_stopped.update(footsteps.stopped())
        result = self.controller.solve(self.planned_configuration(), goal, t, self.hold_depths, self.hold_yields)
        t0, t1 = self._diagnosis_window
        if self.observer.records and t0 - 1e-9 <= t <= t1 + 1e-9:  # the frames the hold criteria judge
            self.diagnosis.add(t, result, {key: c.count > 0 for key, c in self.contacts.items()})
        pushes = self.pushes
        self.last_frame = frame = ControlFrame(
            k, t, result, self._last_physics_ms, self.contacts, push_force_n=pushes.magnitude(t) if pushes else None,
            disturbances=pushes.arrows(self.data, t) if pushes else (), yields=self.hold_yields,
            squeeze_at_cap=self._squeeze_at_cap())
        observed = self.observer.observe(frame)
        self.last_observation = observed
        if recorders:
            record = None
            for r in recorders:
                wants = getattr(r, "wants", None)  # a recorder that logs only some frames
                if wants is None or wants(k):
                    if record is None:
                        record = self.observer.frame_record(observed)
                    r.log_frame(record)
                else:  # its record is made only if it asks for it at its close (a run's last frame)
                    r.skip(observed, self.observer.frame_poses())
        return result

    def _squeeze_at_cap(self) -> frozenset:
        """The robot pairs whose hold plans its squeeze's full depth this frame."""
        holds = self.controller.holds
        return frozenset(key for key, depth in (self.hold_depths or {}).items()
                         if depth is not None and key in holds and depth.depth >= holds[key].squeeze.max_depth - 1e-12)

    def begin_frame(self, targets: Mapping[str, TopologyCoordinates] | None = None) -> FrameResult:
        """The first half of `step`, for a loop that must see the frame before it advances
        (the Gymnasium environment, :mod:`topo_nao.envs`, reads its observation and the
        controller's step here, then sets its drive's action): solve at the current state
        toward the schedules' targets (``targets`` replacing some), observe and record the
        frame (`last_observation`); then `advance` with the result returned (or another).
        ``targets`` as in `step` (refused the same way)."""
        self._check_targets(targets)
        return self._solve_and_observe(targets)

    def _check_targets(self, targets: Mapping[str, TopologyCoordinates] | None) -> None:
        """`step`'s, `begin_frame`'s and `finish`'s targets: pairs of the scenario, each
        TopologyCoordinates (:func:`~topo_nao.control.controller.check_pair_targets`)."""
        check_pair_targets(targets, self._pair_names, f"scenario {self.scenario.name}")

    def _comply(self, t: float) -> None:
        """The arm admittance of the contact holds (:mod:`topo_nao.sim.arm_admittance`), with
        the yield on."""
        if self.scenario.controller.hold_yield and self.arm_admittance is not None:
            self.arm_admittance.comply(self.data, t, self.controller.holds,
                                       {key: c.force_n for key, c in self.contacts.items()}, self.hold_yields,
                                       self.owned(t + self.scenario.control_dt))

    def advance(self, result: FrameResult) -> None:
        """The second half of `step`: apply a frame's result and move the state on by
        ``control_dt`` (dynamic: the servo targets move by Δq and MuJoCo steps; kinematic:
        Δq is integrated); the next frame is then `frame` + 1."""
        sc = self.scenario
        t = self._next_frame * sc.control_dt
        t_next = (self._next_frame + 1) * sc.control_dt
        if self.footsteps:  # the stepping robots' plans move on by the Δq applied (from the last solve's configuration)
            self.footsteps.solved(result.delta_q)
        if self.dynamic:
            self._last_physics_ms = self._apply_dynamic(result, t_next)
        else:
            self._last_physics_ms = self._apply_kinematic(result, t, t_next)
        self._next_frame += 1

    def step(self, targets: Mapping[str, TopologyCoordinates] | None = None) -> FrameResult:
        """One control frame, as `run` does it: solve at the current state, record the frame
        (time series, metrics, joints.csv), then advance by ``control_dt`` (dynamic: the servo
        targets move by Δq and MuJoCo steps; kinematic: Δq is integrated).

        Args:
            targets: pair name → target topology coordinates for this frame; default: the
                scenario's schedules at `time`. Pairs left out follow their schedule.

        Returns:
            The frame's `FrameResult` (Δq (nv,), QP status, per-pair coordinates before the
            step, timings).

        Raises:
            ValueError: a target for a pair the scenario does not have.
            RuntimeError: the state diverged (non-finite, or MuJoCo's instability warning).

        Stepping may go on past the scenario's duration (an open-ended loop, as ``topo-nao
        serve`` runs); `iter_frames` stops at it.
        """
        sc = self.scenario
        self._check_targets(targets)
        result = self._solve_and_observe(targets)
        self.advance(result)
        why = self.divergence()
        if why is not None:
            raise RuntimeError(f"{sc.name}: the simulation diverged at t = {self.time:.3f} s: {why}")
        return result

    def iter_frames(self) -> Iterator[FrameResult]:
        """`step` for every remaining frame of the scenario's duration (yields each result)."""
        while self._next_frame < self.frames:
            yield self.step()

    def writhe_matrices(self) -> dict[str, np.ndarray]:
        """Writhe matrix (n1, n2) of every controlled pair, measured on the current state."""
        return self.observer.writhe_matrices()

    def coordinates(self) -> dict[str, TopologyCoordinates]:
        """Topology coordinates (writhe, center, density) of every controlled pair now."""
        return self.observer.coordinates()

    def finish(self, out_dir: Path | None = None,
               targets: Mapping[str, TopologyCoordinates] | None = None) -> dict:
        """Record the final state (solved, not applied, as `run` ends) and return metrics.json's
        content for the frames so far (status ``completed``), judged against the scenario's
        success criteria; written with the run directory's other files (scenario.yaml,
        timeseries.csv, joints.csv) when ``out_dir`` is given, replacing an earlier run
        there as ``run_scenario`` does (its files, ``error.log``, ``variants/``, and
        ``plot``'s, ``render``'s and ``export``'s default outputs are removed first; nothing
        else). ``targets`` as in `step` (the final frame's, for a run that steered some
        pairs itself). Call it at the end; the final state is recorded once, however often
        it is called.

        Raises:
            ValueError, TypeError: ``targets`` as `step` refuses them.
            OutputError: an earlier run's file in ``out_dir`` cannot be removed."""
        self._check_targets(targets)
        if self._observed_frame != self._next_frame:  # the final state, as `run` ends (once:
            self._solve_and_observe(targets)         # a Gymnasium step has observed it already)
        metrics = self.results("completed", time.perf_counter() - self._created)
        if out_dir is not None:
            results.replace_previous_run(Path(out_dir))  # not mixed with an earlier run's files
            self.write_outputs(Path(out_dir), metrics)
        return metrics

    # ------------------------------------------------------------------ records in parts

    def new_record(self, scenario: Scenario, frames: int | None = None) -> RunRecord:
        """Start a fresh record of the run from the frame last observed, judged against
        ``scenario`` (this scene and robots; an end and hold window of its own): a new
        observer (its meters start from the current state; ``frames`` rows preallocated, as
        `RunObserver`) that observes that frame again as its first, and a new stall diagnosis;
        its metrics' counts (physics steps, MuJoCo warnings and messages, later QP solves)
        start here (the steps and warnings that led to this frame are the record before's).
        For a loop that writes its record in parts (``topo-nao serve``; call it between
        `begin_frame` and `advance`). Returns the record it replaces (`observe_into`,
        `resume_record`)."""
        old = self._record()
        self.scenario = scenario
        # what the new record's metrics count starts here too: the physics steps, MuJoCo's
        # warnings and messages, the later QP solves (not the run's from its start)
        self._record_steps0, self._record_warnings0 = self.physics_steps, self.mujoco_warnings()
        self.mujoco_messages, self.later_iterations = [], LaterIterations()
        self.observer = RunObserver(self.model, self.data, scenario, frames=frames)
        self.diagnosis = StallDiagnosis(self.controller)
        self._diagnosis_window = scenario.hold_window()
        self.observe_into(RunRecord(scenario, self.observer, self.diagnosis, self._diagnosis_window))
        return old

    def observe_into(self, record: RunRecord) -> None:
        """Hand the frame last observed to another record's observer (and diagnosis) too."""
        frame = self.last_frame
        if frame is None:
            return
        t0, t1 = record.window
        if t0 - 1e-9 <= frame.time <= t1 + 1e-9:
            record.diagnosis.add(frame.time, frame.result, {key: c.count > 0 for key, c in frame.contacts.items()})
        record.observer.observe(frame)

    def resume_record(self, record: RunRecord, scenario: Scenario | None = None) -> None:
        """Make ``record`` the run's record again (the current one is dropped), judged from
        now on against ``scenario`` when given (`RunObserver.extend`): a part carried on to
        the end when the part after it would be too short to judge."""
        scenario = scenario or record.scenario
        record.observer.extend(scenario)
        self.scenario, self.observer, self.diagnosis = scenario, record.observer, record.diagnosis
        self._diagnosis_window = scenario.hold_window()
        # its counts go on from its own start, over the dropped record's frames too
        self._record_steps0, self._record_warnings0 = record.physics_steps0, record.warnings0
        if record.messages is not self.mujoco_messages:
            record.messages.extend(self.mujoco_messages[:max(0, 20 - len(record.messages))])
            self.mujoco_messages = record.messages
        if record.later_iterations is not self.later_iterations:
            record.later_iterations.merge(self.later_iterations)
            self.later_iterations = record.later_iterations

    def extend_record(self, scenario: Scenario) -> None:
        """Judge the current record against ``scenario`` (its end and hold window) from now on."""
        self.resume_record(self._record(), scenario)

    def _record(self) -> RunRecord:
        """The current record."""
        return RunRecord(self.scenario, self.observer, self.diagnosis, self._diagnosis_window, self._record_steps0,
                         self._record_warnings0, self.mujoco_messages, self.later_iterations)

    # ------------------------------------------------------------------ advancing the state

    def _apply_dynamic(self, result: FrameResult, t_next: float) -> float:
        m, d, servos = self.model, self.data, self.servos
        ctrl = d.ctrl
        owned = self.owned(t_next) & self._controlled
        moving = self._moving_servos.get(owned)
        if moving is None:  # the servos of the controlled robots no drive owns, once per set of owners
            moving = self._moving_servos[owned] = servos.controlled & ~servos.of_robots(owned) if owned \
                else servos.controlled
        if moving.any():  # Δq moves the servos of the controlled robots no drive owns
            dq = result.delta_q[servos.dof]
            ctrl[moving] += dq[moving]
        if self.footsteps:
            self.footsteps.command(t_next, d, owned)
        for drive in self.drives:
            drive.command(t_next, d, True)
        np.clip(ctrl, servos.ctrl_range[:, 0], servos.ctrl_range[:, 1], out=ctrl)
        t0 = time.perf_counter()
        sampler = self.step_contacts
        sampler.reset()
        # one step at a time: the contact forces are sampled after every step, and a push
        # starts and ends at physics-step resolution
        pushes = self.pushes
        for _ in range(self.substeps):
            if pushes is not None:
                pushes.apply(d)
            mujoco.mj_step(m, d)
            sampler.sample(d)
        if pushes is not None:
            pushes.clear(d)
        self.contacts, self.floor = sampler.frame()
        elapsed = (time.perf_counter() - t0) * 1e3
        self.physics_steps += self.substeps
        mujoco.mj_kinematics(m, d)  # poses of the new state, for the observers
        mujoco.mj_comPos(m, d)
        return elapsed

    def _apply_kinematic(self, result: FrameResult, t: float, t_next: float) -> float:
        m, d = self.model, self.data
        owned = self.owned(t_next) & self._controlled
        if owned != self._controlled:  # Δq moves the controlled robots no drive owns
            mujoco.mj_integratePos(m, d.qpos, self._unowned(result.delta_q, owned), 1.0)
            for _ in range(self.scenario.controller.iterations - 1):
                extra = self.controller.solve(d.qpos, self._targets(t), t, self.hold_depths, self.hold_yields)
                self.later_iterations.count(t, extra.solved, extra.timings_ms["control"])
                mujoco.mj_integratePos(m, d.qpos, self._unowned(extra.delta_q, owned), 1.0)
        for drive in self.drives:
            drive.command(t_next, d, False)
        t0 = time.perf_counter()
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return (time.perf_counter() - t0) * 1e3

    def _unowned(self, delta_q: np.ndarray, owned: frozenset[str]) -> np.ndarray:
        """Δq (nv,) with the dofs of the owned robots at 0 (Δq itself when none is owned)."""
        if not owned:
            return delta_q
        out = delta_q.copy()
        for robot in owned:
            out[self.controller.robots[robot].dofs] = 0.0
        return out

    # ------------------------------------------------------------------ the whole run

    def run(self, recorders: Sequence[Recorder] = (), progress: Callable[[int, int], None] | None = None,
            viewer=None) -> tuple[str, float]:
        """Run all frames. Returns (status, wall time [s]); status is ``completed``,
        ``diverged`` (non-finite state or MuJoCo instability) or ``aborted`` (Ctrl-C, SIGTERM
        or SIGHUP: the run stops at the end of the current frame, ``stop_reason`` names the
        signal)."""
        for r in recorders:
            r.start(self.observer.scene_info())
        status = "completed"
        start = time.perf_counter()
        interrupted = StopAtFrameBoundary()
        previous_warning = mujoco.get_mju_user_warning()
        # MuJoCo's warnings go into the run's results (reason, mujoco_messages), not the terminal
        mujoco.set_mju_user_warning(self._keep_mujoco_message)
        try:
            while True:
                if interrupted.requested:
                    status = "aborted"
                    break
                result = self._solve_and_observe(recorders=recorders)
                if self._next_frame >= self.frames:
                    break
                self.advance(result)
                why = self.divergence()
                if why is not None:
                    status = "diverged"
                    self.stop_reason = f"{why} (t = {self.time:.3f} s)"
                    break
                if viewer is not None:
                    viewer.sync()
                if progress is not None:
                    progress(self._next_frame, self.frames)
        except KeyboardInterrupt:  # a second stop signal, mid-frame
            status = "aborted"
        finally:
            self.loop_wall_s = time.perf_counter() - start
            mujoco.set_mju_user_warning(previous_warning)
            if status == "aborted" and self.stop_reason is None:
                self.stop_reason = interrupted.reason
            interrupted.restore()
            for r in recorders:
                r.close()
        return status, time.perf_counter() - start

    def _keep_mujoco_message(self, message: str) -> None:
        """MuJoCo's warning handler during a run: the first 20 messages are kept."""
        if len(self.mujoco_messages) < 20:
            self.mujoco_messages.append(str(message)[:300])

    def divergence(self) -> str | None:
        """Why the state can no longer be trusted, or None: a non-finite qpos/qvel, or a
        MuJoCo warning after which MuJoCo reset the state (STATE_RESET_WARNINGS)."""
        d = self.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "non-finite state"
        if not d.warning.number[_RESET_WARNING_IDS].any():  # the usual frame: one read of the counters
            return None
        for name, count in self.mujoco_warnings().items():
            if name in STATE_RESET_WARNINGS:
                return f"MuJoCo {name} (x{count}): the physics went unstable and MuJoCo reset the state"
        return None

    def mujoco_warnings(self) -> dict[str, int]:
        """MuJoCo warning name → how often it was raised so far (only those raised)."""
        out = {}
        for name, w in mujoco.mjtWarning.__members__.items():
            if name == "mjNWARNING":
                continue
            n = int(self.data.warning[int(w)].number)
            if n:
                out[name] = n
        return out

    # ------------------------------------------------------------------ results

    def results(self, status: str, wall_s: float, comparison: dict | None = None,
                reason: str | None = None, variants: dict | None = None) -> dict:
        """metrics.json content of the frames so far (:func:`topo_nao.observe.results.run_metrics`
        of the observer's summary); ``comparison`` (the peer runs' entries, see
        :func:`topo_nao.app.peers.run_peers`, and the frozen peer's) and ``variants`` (see
        :func:`topo_nao.app.peers.run_variants`) are included and judged when given;
        ``reason`` (default: why the run stopped) is set when status is not completed."""
        holds = sorted({robot_pair_key(*k) for k in self.controller.holds})
        since = self._record_warnings0  # the record's own counts (a record started later: `new_record`)
        warnings = {name: n - since.get(name, 0) for name, n in self.mujoco_warnings().items()
                    if n > since.get(name, 0)}
        metrics = results.run_metrics(
            self.scenario, self.observer.summary(), status=status, wall_s=wall_s,
            physics_steps=self.physics_steps - self._record_steps0,
            contact_keys=holds, comparison=comparison, variants=variants, reason=reason or self.stop_reason,
            mujoco_warnings=warnings, mujoco_messages=self.mujoco_messages,
            scenario_warnings=timing_warnings(self.scenario), diagnosis=self.diagnosis.summary(),
            later_iterations=None if self.dynamic or self.scenario.controller.iterations == 1
            else self.later_iterations.as_dict())  # beside the frames' first solves
        for robot in self.scenario.robots:  # what each approach did (robots.<r>.approach): the gap, the steps
            a = robot.approach
            if a is not None and robot.name in metrics["robots"]:
                plan = resolve_approach(robot, self.scenario.robot(a.partner))
                metrics["robots"][robot.name]["approach"] = approach_entry(plan, a.partner, a.distance)
        return metrics

    def write_outputs(self, out_dir: Path, metrics: dict) -> None:
        """scenario.yaml, timeseries.csv, joints.csv, metrics.json (the last written last)."""
        results.write_run_dir(out_dir, self.scenario, self.observer.series_table(), self.observer.joint_table(),
                              metrics)
