"""The run loop: schedules, control rate, dynamic and kinematic modes, outputs.

Dynamic mode: MuJoCo physics at ``physics_dt``; every ``control_dt`` the controller
reads MjData and its Δq is added to the position servos' targets (rate-limited by the QP's
velocity bounds, clipped to the joint ranges); scripted partners follow their joint
motions. Kinematic mode: the paper's motion synthesis — Δq is integrated on the
configuration with no physics.

A run writes ``scenario.yaml``, ``metrics.json``, ``timeseries.csv``, ``joints.csv`` (every
robot's joint angles per control frame, commanded and measured) and (unless disabled)
``recording.rrd`` into its run directory; results are written atomically.
"""

from __future__ import annotations

import io
import json
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np
import yaml

from topo_nao import __version__, tasks, topology
from topo_nao.schedules import CoordinateSchedule, LineTracking, PartnerScript, Pushes
from topo_nao.controller import FrameResult, TopologyController
from topo_nao.contact import ContactForceMeter
from topo_nao.errors import ScenarioError, one_line
from topo_nao.metrics import NaoBalanceMeter, NeckHoldMeter, PenetrationMeter, RunMetrics, evaluate_criteria
from topo_nao.metrics import BALANCE_SERIES_KEYS
from topo_nao.metrics import warm_up as metrics_warm_up
from topo_nao.observation import FrameRecord, PairFrame, PairInfo, Recorder, SceneInfo
from topo_nao.outputs import jsonable as _jsonable
from topo_nao.outputs import write_atomic
from topo_nao.scenario import FrozenComparison, JointSpaceComparison, Scenario
from topo_nao.solver_build import proxsuite_build
from topo_nao.robots import keyframe_joint_values, robot_geoms
from topo_nao.scene import Proportions, RobotPlacement, build_scene, initial_state
from topo_nao.tasks import TreeWrithe, self_collision_pairs
from topo_nao.topology import TopologyCoordinates

SELF_CLEARANCE_M = 0.001
"""Own geom pairs closer than this [m] at the start (around joints) are not judged."""

INITIAL_OVERLAP_M = 0.001
"""Robots overlapping by more than this [m] at the start are rejected as invalid input."""

STATE_RESET_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
"""MuJoCo warnings after which MuJoCo resets the state to qpos0 and goes on: the run
has diverged (the reset would otherwise pass silently as a completed run)."""

FALLBACK_WARNING_FRACTION = 0.5
"""A run whose QP fell back on more than this fraction of its frames is flagged
(``warnings`` in metrics.json and the status line), whatever its criteria say."""

def versions() -> dict[str, str]:
    """Versions of topo-nao and the libraries that shape its results."""
    out = {"topo_nao": __version__, "proxsuite_build": proxsuite_build()}
    for key, dist in (("mujoco", "mujoco"), ("proxsuite", "proxsuite"), ("mink", "mink"),
                      ("rerun", "rerun-sdk"), ("numpy", "numpy"), ("numba", "numba")):
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[key] = "not installed"
    return out


class Simulation:
    """One scenario, built and ready to run.

    Either `run` every frame (what ``topo-nao run`` does), or drive it yourself: `step`
    one control frame at a time (optionally with targets of your own), `iter_frames`,
    read `coordinates` and `writhe_matrices`, and `finish` for the metrics and the run
    directory. ``model``/``data`` are the scene's MjModel/MjData, ``controller`` the
    `TopologyController`, ``frames`` the number of control frames of the duration.

    Args:
        scenario: a validated scenario.
        joint_space: run the scenario's joint-space peer instead (interpolation).
    """

    def __init__(self, scenario: Scenario, joint_space: JointSpaceComparison | None = None, line: str = "raw",
                 frozen: FrozenComparison | None = None):
        """``joint_space``: run the joint-space line of a comparison instead of the
        controller (``line="raw"``, the paper's joint-space interpolation), or track it
        with the controller's QP (``line="tracked"``: a joint-tracking objective toward
        the line's point at each frame; the scenario's constraints stay on).
        ``frozen``: the frozen peer, the robot's servo targets held from its start on."""
        self.scenario = sc = scenario
        self.joint_space = joint_space
        self.line = line
        self.frozen = frozen
        topology.warm_up()  # compile (or load) the numba kernels before anything is timed
        tasks.warm_up()
        metrics_warm_up()
        self.placements = [RobotPlacement(r.name, r.x, r.y, r.yaw, r.scale, kind=r.model,
                                          proportions=Proportions(**r.proportions)) for r in sc.robots]
        self.model = build_scene(self.placements, timestep=sc.physics_dt)
        self.data = mujoco.MjData(self.model)
        poses = {r.name: ({**keyframe_joint_values(r.model, r.keyframe), **r.joints} if r.joints else r.keyframe)
                 for r in sc.robots}
        qpos0, ctrl0 = initial_state(self.model, self.placements, poses)
        self.data.qpos[:] = qpos0
        self.data.ctrl[:] = ctrl0
        mujoco.mj_forward(self.model, self.data)
        self.qpos0 = qpos0.copy()
        self.dynamic = sc.mode == "dynamic"
        self.controller = TopologyController(
            self.model, sc.robots, sc.pairs, sc.constraints, sc.controller, sc.control_dt, qpos0,
            targets=sc.targets, feet_feedback=not self.dynamic)
        self.schedules = {p.name: CoordinateSchedule(p.schedule) for p in sc.pairs}
        self.partner = PartnerScript(self.model, sc, qpos0)
        self.substeps = max(1, round(sc.control_dt / sc.physics_dt))
        self.frames = round(sc.duration / sc.control_dt)
        names = [r.name for r in sc.robots]
        self.robot_pairs = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
        self.penetration = [PenetrationMeter(self.model, a, b) for a, b in self.robot_pairs]
        self._check_initial_overlap()
        self.balance = {r.name: NaoBalanceMeter(self.model, r.name, self.data) for r in sc.robots if r.model == "nao"}
        self.self_penetration = {
            r.name: PenetrationMeter(self.model, pairs=self_collision_pairs(
                self.model, self.data, robot_geoms(self.model, r.name).tolist(), SELF_CLEARANCE_M))
            for r in sc.robots if r.model == "nao"}
        self.max_self_penetration = {name: 0.0 for name in self.self_penetration}
        self.contact_meters = {(a, b): ContactForceMeter(self.model, robot_geoms(self.model, a), robot_geoms(self.model, b))
                               for a, b in self.robot_pairs}
        self.contacts = {key: (0, 0.0) for key in self.contact_meters}
        kinds = {r.name: r.model for r in sc.robots}
        self.neck_meters = {p.name: NeckHoldMeter(self.model, p.paths[0].robot, p.paths[1].robot) for p in sc.pairs
                            if p.paths[0].robot != p.paths[1].robot
                            and kinds[p.paths[0].robot] == kinds[p.paths[1].robot] == "nao"}
        self.metrics = RunMetrics([p.name for p in sc.pairs], names)
        # actuator → dof of its joint; which actuators the controller drives
        trn = self.model.actuator_trnid[:, 0]
        self.actuator_dof = self.model.jnt_dofadr[trn]
        moving = {r.name for r in sc.robots if r.controlled}
        self.actuator_controlled = np.array(
            [self.model.joint(j).name.split("/", 1)[0] in moving for j in trn], dtype=bool)
        self.actuator_frozen = np.array(
            [frozen is not None and self.model.joint(j).name.split("/", 1)[0] == frozen.robot for j in trn], dtype=bool)
        self.ctrl_range = self.model.actuator_ctrlrange.copy()
        self.actuator_qposadr = self.model.jnt_qposadr[trn]
        self.coupled_qposadr = [
            (self.model.joint(f"{r.name}/LHipYawPitch").qposadr[0], self.model.joint(f"{r.name}/RHipYawPitch").qposadr[0])
            for r in sc.robots if r.controlled and r.model == "nao"]
        # What the run is judged by is measured on the physics state, apart from the
        # controller's own kinematic configuration.
        self_pairs = tuple(r1 for r1, r2 in self.controller.tree_writhe.robot_pairs if r1 == r2)
        self.observed = TreeWrithe(self.model, {r.name: r.skeleton_tree() for r in sc.robots}, moving=(), self_pairs=self_pairs,
                                   gradients=False)
        self.observed.update(self.data, force=True)
        self._path_signs = self._tangle_selectors()
        self._joint_path = self._joint_interpolation(joint_space) if joint_space and line == "raw" else None
        self._line_tracking = LineTracking(self, joint_space) if joint_space and line == "tracked" else None
        self.pushes = Pushes(self.model, sc.disturbances) if sc.disturbances else None
        if self._joint_path is not None:  # dynamic mode: the servos of the line's joints
            act_of_adr = {int(a): i for i, a in enumerate(self.actuator_qposadr)}
            self._line_has_actuator = np.array([int(a) in act_of_adr for a in self._joint_path[0]])
            self._line_actuators = np.array([act_of_adr[int(a)] for a in self._joint_path[0] if int(a) in act_of_adr],
                                            dtype=np.int64)
        self._setup_series()
        self.physics_steps = 0
        self.stop_reason: str | None = None
        self.mujoco_messages: list[str] = []
        self._setup_joint_log()
        self._next_frame = 0  # the public stepping API (step)
        self._last_physics_ms = 0.0
        self._created = time.perf_counter()

    def _setup_series(self) -> None:
        """Columns and preallocated rows of timeseries.csv (see `series_table`)."""
        cols = ["time"]
        for p in self.scenario.pairs:
            for label in ("", "target_"):
                cols += [f"{p.name}/{label}{c}" for c in ("w", "c1", "c2", "d")]
        cols.append("penetration_m")
        for a, b in self.robot_pairs:
            cols += [f"contact/{a}-{b}/count", f"contact/{a}-{b}/force_n"]
        if self.pushes is not None:
            cols.append("push_force_n")
        cols += ["control_ms", "qp_solved"]
        for r in self.balance:
            cols += [f"{r}/{key}" for key in BALANCE_SERIES_KEYS]
        self.series_columns = cols
        self._series = np.full((self.frames + 2, len(cols)), np.nan)
        self._series_rows = 0

    def _log_series(self, t: float, pairs, penetration: float, result: FrameResult,
                    balance: Mapping[str, Mapping[str, float]]) -> None:
        """One row of timeseries.csv, written into the preallocated array in
        `series_columns` order."""
        k = self._series_rows
        if k >= len(self._series):  # stepped beyond the duration (step): grow
            self._series = np.vstack([self._series, np.full_like(self._series, np.nan)])
        row = self._series[k]
        row[0] = t
        i = 1
        for p in pairs:
            for c in (p.actual, p.target):
                row[i] = c.writhe
                row[i + 1] = c.center[0]
                row[i + 2] = c.center[1]
                row[i + 3] = c.density
                i += 4
        row[i] = penetration
        i += 1
        for count, force in self.contacts.values():
            row[i] = count
            row[i + 1] = force
            i += 2
        if self.pushes is not None:
            row[i] = self.pushes.magnitude(t)
            i += 1
        row[i] = result.timings_ms["total"]
        row[i + 1] = int(result.solved)
        i += 2
        for b in balance.values():
            for key in BALANCE_SERIES_KEYS:
                row[i] = b[key]
                i += 1
        self._series_rows = k + 1

    def series_table(self) -> tuple[list[str], np.ndarray]:
        """timeseries.csv as (column names, rows (frames observed, columns)): ``time`` [s];
        per pair ``<pair>/{w,c1,c2,d}`` and ``<pair>/target_{w,c1,c2,d}``;
        ``penetration_m``; per robot pair ``contact/<a>-<b>/{count,force_n}``;
        ``push_force_n`` (with disturbances); ``control_ms``; ``qp_solved`` (0/1); per Nao
        ``<robot>/<key>`` for :data:`BALANCE_SERIES_KEYS`."""
        return list(self.series_columns), self._series[: self._series_rows]

    @property
    def series(self) -> list[dict[str, float]]:
        """The time series as one dict per frame (column → value; counts and ``qp_solved``
        as int), built from `series_table`."""
        cols, rows = self.series_table()
        ints = {i for i, c in enumerate(cols) if c == "qp_solved" or (c.startswith("contact/") and c.endswith("/count"))}
        return [{c: (int(v) if i in ints else float(v)) for i, (c, v) in enumerate(zip(cols, row))} for row in rows]

    def _setup_joint_log(self) -> None:
        """Columns and preallocated rows of joints.csv (see `joint_columns`)."""
        m = self.model
        names, meas, cmd_kind, cmd_index = [], [], [], []
        actuator_of = {int(m.actuator_trnid[i, 0]): i for i in range(m.nu)}
        for r in self.scenario.robots:
            for j in range(m.njnt):
                full = m.joint(j).name
                if not full.startswith(f"{r.name}/"):
                    continue
                joint = full.split("/", 1)[1]
                adr = int(m.jnt_qposadr[j])
                jtype = int(m.jnt_type[j])
                if jtype == int(mujoco.mjtJoint.mjJNT_FREE):
                    for k, part in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
                        names.append(f"{r.name}/base/{part}/meas")
                        meas.append(adr + k)
                    continue
                if jtype == int(mujoco.mjtJoint.mjJNT_BALL):
                    for k, part in enumerate(("qw", "qx", "qy", "qz")):
                        names.append(f"{r.name}/{joint}/{part}/meas")
                        meas.append(adr + k)
                    continue
                # a hinge: commanded (servo target; a coupled follower takes its leader's;
                # kinematic mode, or no servo: the configuration itself), then measured
                act = actuator_of.get(j)
                if act is None and joint == "RHipYawPitch":
                    act = actuator_of.get(m.joint(f"{r.name}/LHipYawPitch").id)
                names += [f"{r.name}/{joint}/cmd", f"{r.name}/{joint}/meas"]
                cmd_kind.append(len(names) - 2)
                cmd_index.append(act if (act is not None and self.dynamic) else -1 - adr)
                meas.append(adr)
        self.joint_columns = ["time"] + names
        cmd_cols = np.array(cmd_kind, dtype=np.int64) + 1
        self._joint_meas_cols = np.array([c + 1 for c, n in enumerate(names) if n not in
                                          {names[i] for i in cmd_kind}], dtype=np.int64)
        self._joint_meas_adr = np.array(meas, dtype=np.int64)
        cmd_index = np.array(cmd_index, dtype=np.int64)
        ctrl = cmd_index >= 0
        self._joint_cmd_ctrl = (cmd_cols[ctrl], cmd_index[ctrl])
        self._joint_cmd_qpos = (cmd_cols[~ctrl], -1 - cmd_index[~ctrl])
        self._joint_log = np.full((self.frames + 1, len(self.joint_columns)), np.nan)
        self._joint_rows = 0

    def _log_joints(self, k: int, t: float) -> None:
        """Row k of joints.csv: a gather into the preallocated array (no allocation)."""
        if k >= len(self._joint_log):  # stepped beyond the duration (step): grow
            more = np.full((len(self._joint_log), self._joint_log.shape[1]), np.nan)
            self._joint_log = np.vstack([self._joint_log, more])
        row = self._joint_log[k]
        row[0] = t
        d = self.data
        row[self._joint_meas_cols] = d.qpos[self._joint_meas_adr]
        cols, idx = self._joint_cmd_ctrl
        row[cols] = d.ctrl[idx]
        cols, idx = self._joint_cmd_qpos
        row[cols] = d.qpos[idx]
        self._joint_rows = k + 1

    def joint_table(self) -> tuple[list[str], np.ndarray]:
        """joints.csv as (column names, rows (frames logged, columns)): ``time`` [s], then per
        robot and joint ``<robot>/<joint>/cmd`` and ``<robot>/<joint>/meas`` [rad] (hinges;
        joints named as NAOqi names them on a Nao, the 0–1 LHand/RHand included),
        ``<robot>/base/{x,y,z,qw,qx,qy,qz}/meas`` [m, quaternion] for a floating base and
        ``<robot>/<joint>/{qw,qx,qy,qz}/meas`` for a ball joint. ``cmd`` is the servo target
        in dynamic mode (RHipYawPitch: LHipYawPitch's, its one motor) and the configuration
        itself in kinematic mode."""
        return list(self.joint_columns), self._joint_log[: self._joint_rows]

    def _check_initial_overlap(self) -> None:
        """Robots that start inside each other are an invalid placement, not a run to judge.

        Raises:
            ScenarioError: naming the robots, the geoms and the depth.
        """
        problems = []
        file = self.scenario.source.name if self.scenario.source else f"{self.scenario.name}.yaml"
        for (a, b), meter in zip(self.robot_pairs, self.penetration):
            dist, pair = meter.closest_pair(self.data)
            if -dist > INITIAL_OVERLAP_M:
                g1, g2 = (self.model.geom(g).name for g in pair)
                problems.append(f"{file}: robots: {a} and {b} overlap by {-dist * 1e3:.1f} mm at the start "
                                f"({g1} and {g2} intersect); place them further apart")
        if problems:
            raise ScenarioError(problems)

    # ------------------------------------------------------------------ observation

    def _tangle_selectors(self) -> dict[str, np.ndarray]:
        """Per robot, the (E, P) matrix of each canonical path's edge signs, so that the
        path-pair writhes of robots r1, r2 are V_r1ᵀ · GLI(r1, r2) · V_r2 (P1, P2)."""
        sk = self.controller.tree_writhe.skeleton
        out = {}
        for name, rs in sk.robots.items():
            tree = rs.tree
            V = np.zeros((len(tree.edges), len(tree.path_names)))
            for p, pname in enumerate(tree.path_names):
                path = tree.path(pname)
                V[list(path.edges), p] = path.signs
            out[name] = V
        return out

    def scene_info(self) -> SceneInfo:
        sk = self.controller.tree_writhe.skeleton
        return SceneInfo(
            scenario=self.scenario.name,
            mode=self.scenario.mode,
            model=self.model,
            robots=tuple(sk.robots),
            skeleton_edges={n: np.array(rs.tree.edges, dtype=np.int64) for n, rs in sk.robots.items()},
            skeleton_slices={n: (rs.node_offset, rs.node_offset + len(rs.tree.nodes)) for n, rs in sk.robots.items()},
            pairs=tuple(PairInfo(p.name, (str(p.paths[0]), str(p.paths[1]))) for p in self.scenario.pairs),
            path_names={n: rs.tree.path_names for n, rs in sk.robots.items()},
            control_dt=self.scenario.control_dt,
        )

    def _targets(self, t: float) -> dict[str, TopologyCoordinates]:
        pending = [n for n, s in self.schedules.items() if s.pending(t)]
        if pending:
            measured = self.controller.measure(self.data.qpos)
            for n in pending:
                self.schedules[n].resolve(t, measured[n].actual)
        return {n: s(t) for n, s in self.schedules.items()}

    def _observe(self, k: int, t: float, result: FrameResult, physics_ms: float,
                 recorders: Sequence[Recorder]) -> None:
        d = self.data
        ow = self.observed
        ow.update(d, force=True)
        pairs = []
        for pair, planned in zip(self.scenario.pairs, result.pairs):
            T = ow.path_pair_matrix(pair.paths[0].robot, pair.paths[0].path, pair.paths[1].robot, pair.paths[1].path)
            pairs.append(PairFrame(pair.name, topology.topology_coordinates(T), planned.target, T, planned.desired_matrix))
        penetration = 0.0
        for meter in self.penetration:
            penetration = max(penetration, meter.depth(d))
        balance = {r: meter.measure(d, self.dynamic) for r, meter in self.balance.items()}
        for r, meter in self.self_penetration.items():
            depth = meter.depth(d)
            self.max_self_penetration[r] = max(self.max_self_penetration[r], depth)
            balance[r]["self_penetration_m"] = depth
        timings = {"control": result.timings_ms["total"], "writhe": result.timings_ms["skeleton"] + result.timings_ms["writhe"],
                   "qp": result.timings_ms["qp"], "physics": physics_ms}
        actual = {p.name: p.actual for p in pairs}
        target = {p.name: p.target for p in pairs}
        contacts = {f"{a}-{b}": value for (a, b), value in self.contacts.items()}
        necks = {name: meter.measure(d) for name, meter in self.neck_meters.items()}
        self.metrics.observe(t, actual, target, penetration, timings, result.solved, balance,
                             contacts=contacts, necks=necks)
        segments = {f"{a}|{b}": ow.robot_pair_matrix(a, b) for a, b in self.robot_pairs}
        tangles = {key: self._path_signs[key.split("|")[0]].T @ G @ self._path_signs[key.split("|")[1]]
                   for key, G in segments.items()}
        self.metrics.observe_tangles(tangles)
        self._log_joints(k, t)
        self._log_series(t, pairs, penetration, result, balance)
        if not recorders:
            return
        if not self.scenario.recording.tree_tangles:
            tangles, segments = {}, {}
        scalars = {"penetration_m": penetration, **{f"timing_ms/{k2}": v for k2, v in timings.items()},
                   **{f"contact_force_n/{key}": force for key, (_, force) in contacts.items()}}
        for r, b in balance.items():
            for key, v in b.items():
                scalars[f"{key}/{r}"] = v
        rec = FrameRecord(
            frame=k, time=t, body_xpos=d.xpos.copy(), body_xquat=d.xquat.copy(),
            skeleton_points=ow.skeleton.points.copy(), pairs=tuple(pairs),
            tangles=tangles, segment_writhe=segments, scalars=scalars, qp_status=result.status,
            disturbances=self.pushes.arrows(d, t) if self.pushes is not None else ())
        for r in recorders:
            r.log_frame(rec)

    def planned_configuration(self) -> np.ndarray:
        """The configuration the controller plans from (nq,).

        Kinematic mode: the state itself. Dynamic mode: the measured state with the
        controlled robots' actuated joints at their servo targets — planning from the
        targets rather than from the lagging measured joints keeps the servo lag out of
        the loop (no integrator windup), while floating bases and scripted partners are
        as measured.
        """
        q = self.data.qpos.copy()
        if self.dynamic:
            sel = self.actuator_controlled
            q[self.actuator_qposadr[sel]] = self.data.ctrl[sel]
            for left, right in self.coupled_qposadr:
                q[right] = q[left]
        return q

    # ------------------------------------------------------------------ public stepping

    @property
    def frame(self) -> int:
        """Index of the next control frame `step` computes (0 before the first)."""
        return self._next_frame

    @property
    def time(self) -> float:
        """Simulated time [s] of the next frame (``frame · control_dt``)."""
        return self._next_frame * self.scenario.control_dt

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
        """
        sc = self.scenario
        unknown = set(targets or {}) - set(self.schedules)
        if unknown:
            raise ValueError(f"no pair {sorted(unknown)[0]!r} in scenario {sc.name}; pairs: {', '.join(self.schedules)}")
        k = self._next_frame
        t, result = self._control_frame(k, targets)
        self._observe(k, t, result, self._last_physics_ms, ())
        t_next = (k + 1) * sc.control_dt
        if self.dynamic:
            self._last_physics_ms = self._apply_dynamic(result, t_next)
        else:
            self._last_physics_ms = self._apply_kinematic(result, t, t_next)
        self._next_frame = k + 1
        why = self.divergence()
        if why is not None:
            raise RuntimeError(f"{sc.name}: the simulation diverged at t = {t_next:.3f} s: {why}")
        return result

    def _control_frame(self, k: int, targets: Mapping[str, TopologyCoordinates] | None = None):
        """The controller's part of frame ``k`` (the same in `run` and `step`): feed the
        contact holds the current contact forces, move a tracked line's target, solve at
        the planned configuration toward the schedules' targets (``targets`` replacing
        some). Returns (t [s], FrameResult)."""
        t = k * self.scenario.control_dt
        if self.dynamic:  # contacts of the current state (kinematic runs have none)
            self.contacts = {key: meter.measure(self.data) for key, meter in self.contact_meters.items()}
            self.controller.update_contact(t, {key: f for key, (_, f) in self.contacts.items()})
        else:  # no forces to feel: a contact hold closes until its geoms touch
            self.controller.update_contact(t, None)
        if self._line_tracking is not None:
            self._line_tracking.set_target((k + 1) * self.scenario.control_dt)
        goal = self._targets(t)
        goal.update(targets or {})
        return t, self.controller.solve(self.planned_configuration(), goal, t)

    def iter_frames(self) -> Iterator[FrameResult]:
        """`step` for every remaining frame of the scenario's duration (yields each result)."""
        while self._next_frame < self.frames:
            yield self.step()

    def writhe_matrices(self) -> dict[str, np.ndarray]:
        """Writhe matrix (n1, n2) of every controlled pair, measured on the current state."""
        ow = self.observed
        ow.update(self.data, force=True)
        return {p.name: ow.path_pair_matrix(p.paths[0].robot, p.paths[0].path, p.paths[1].robot, p.paths[1].path)
                for p in self.scenario.pairs}

    def coordinates(self) -> dict[str, TopologyCoordinates]:
        """Topology coordinates (writhe, center, density) of every controlled pair now."""
        return {name: topology.topology_coordinates(T) for name, T in self.writhe_matrices().items()}

    def finish(self, out_dir: Path | None = None) -> dict:
        """Record the final state (solved, not applied, as `run` ends) and return metrics.json's
        content for the frames so far (status ``completed``), judged against the scenario's
        success criteria; written with the run directory's other files (scenario.yaml,
        timeseries.csv, joints.csv) when ``out_dir`` is given. Call it once, at the end."""
        k = self._next_frame
        t, result = self._control_frame(k)
        self._observe(k, t, result, self._last_physics_ms, ())  # the final state, as `run` ends
        metrics = self.results("completed", time.perf_counter() - self._created)
        if out_dir is not None:
            self.write_outputs(Path(out_dir), metrics)
        return metrics

    # ------------------------------------------------------------------ stepping

    def _apply_dynamic(self, result: FrameResult, t_next: float) -> float:
        m, d = self.model, self.data
        ctrl = d.ctrl
        if self._joint_path is not None:  # the joint-space peer: the line drives the servos
            ctrl[self._line_actuators] = self._line_point(t_next)[self._line_has_actuator]
        else:
            dq = result.delta_q[self.actuator_dof]
            moving = self.actuator_controlled
            if self.frozen is not None and t_next > self.frozen.start + 1e-9:
                moving = moving & ~self.actuator_frozen  # the frozen peer: its targets stay
            ctrl[moving] += dq[moving]
        for adr, act, value in self.partner.values(t_next):
            if act >= 0:
                ctrl[act] = value
        np.clip(ctrl, self.ctrl_range[:, 0], self.ctrl_range[:, 1], out=ctrl)
        t0 = time.perf_counter()
        if self.pushes is None:
            mujoco.mj_step(m, d, nstep=self.substeps)
        else:  # one step at a time: a push starts and ends at physics-step resolution
            for _ in range(self.substeps):
                self.pushes.apply(d)
                mujoco.mj_step(m, d)
            self.pushes.clear(d)
        elapsed = (time.perf_counter() - t0) * 1e3
        self.physics_steps += self.substeps
        mujoco.mj_kinematics(m, d)  # poses of the new state, for the observers
        mujoco.mj_comPos(m, d)
        return elapsed

    def _joint_interpolation(self, js: JointSpaceComparison) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(qpos addresses, from values, to values) of the interpolated joints."""
        m = self.model
        names = {**self._robot_joint_values(js.robot), **js.to}
        adr, start, goal = [], [], []
        for name, value in names.items():
            a = m.joint(f"{js.robot}/{name}").qposadr[0]
            adr.append(a)
            start.append(self.qpos0[a])
            goal.append(value)
        if js.robot in {r.name for r in self.scenario.robots if r.model == "nao"} and "LHipYawPitch" in js.to:
            adr.append(m.joint(f"{js.robot}/RHipYawPitch").qposadr[0])
            start.append(self.qpos0[adr[-1]])
            goal.append(js.to["LHipYawPitch"])
        return np.array(adr), np.array(start), np.array(goal)

    def _line_point(self, t: float) -> np.ndarray:
        """The raw joint-space line's joint values at time ``t`` [s] (its qpos addresses)."""
        js = self.joint_space
        s = min(1.0, max(0.0, (t - js.start) / (js.end - js.start)))
        adr, start, goal = self._joint_path
        return start + s * (goal - start)

    def joint_distance(self, js: JointSpaceComparison) -> float:
        """Euclidean distance [rad] of the current configuration to the end posture of a
        joint-space line, over the line's joints."""
        adr, _, goal = self._joint_interpolation(js)
        return float(np.linalg.norm(self.data.qpos[adr] - goal))

    def _robot_joint_values(self, robot: str) -> dict[str, float]:
        m = self.model
        return {m.joint(j).name.split("/", 1)[1]: float(self.qpos0[m.jnt_qposadr[j]]) for j in range(m.njnt)
                if m.joint(j).name.startswith(f"{robot}/") and int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)}

    def _apply_kinematic(self, result: FrameResult, t: float, t_next: float) -> float:
        m, d = self.model, self.data
        if self._joint_path is not None:  # the joint-space peer: no controller step
            d.qpos[self._joint_path[0]] = self._line_point(t_next)
        else:
            mujoco.mj_integratePos(m, d.qpos, result.delta_q, 1.0)
            for _ in range(self.scenario.controller.iterations - 1):
                extra = self.controller.solve(d.qpos, self._targets(t), t)
                mujoco.mj_integratePos(m, d.qpos, extra.delta_q, 1.0)
        for adr, _act, value in self.partner.values(t_next):
            d.qpos[adr] = value
        t0 = time.perf_counter()
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return (time.perf_counter() - t0) * 1e3

    def run(self, recorders: Sequence[Recorder] = (), progress: Callable[[int, int], None] | None = None,
            viewer=None) -> tuple[str, float]:
        """Run all frames. Returns (status, wall time [s]); status is ``completed``,
        ``diverged`` (non-finite state or MuJoCo instability) or ``aborted`` (Ctrl-C)."""
        sc = self.scenario
        for r in recorders:
            r.start(self.scene_info())
        status = "completed"
        start = time.perf_counter()
        physics_ms = 0.0
        interrupted = _StopAtFrameBoundary()
        previous_warning = mujoco.get_mju_user_warning()
        # MuJoCo's warnings go into the run's results (reason, mujoco_messages), not the terminal
        mujoco.set_mju_user_warning(self._keep_mujoco_message)
        try:
            for k in range(self.frames + 1):
                if interrupted.requested:
                    status = "aborted"
                    break
                t, result = self._control_frame(k)
                self._observe(k, t, result, physics_ms, recorders)
                if k == self.frames:
                    break
                t_next = (k + 1) * sc.control_dt
                if self.dynamic:
                    physics_ms = self._apply_dynamic(result, t_next)
                else:
                    physics_ms = self._apply_kinematic(result, t, t_next)
                why = self.divergence()
                if why is not None:
                    status = "diverged"
                    self.stop_reason = f"{why} (t = {t_next:.3f} s)"
                    break
                if viewer is not None:
                    viewer.sync()
                if progress is not None:
                    progress(k + 1, self.frames)
        except KeyboardInterrupt:  # a second Ctrl-C, mid-frame
            status = "aborted"
        finally:
            mujoco.set_mju_user_warning(previous_warning)
            if status == "aborted" and self.stop_reason is None:
                self.stop_reason = "interrupted (Ctrl-C)"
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
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "non-finite state"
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
                reason: str | None = None) -> dict:
        """metrics.json content (DESIGN.md keys and more); ``comparison`` (the joint-space
        peer runs' entries, see :func:`run_peers`, and the frozen peer's) is included and
        judged when given.

        ``reason`` (default: why the run stopped) is set when status is not completed.
        ``success`` is None when the scenario sets no criterion (nothing was judged);
        ``warnings`` lists what went wrong whether or not a criterion asks (a robot fell,
        the QP fell back on most frames, no criteria, MuJoCo warnings)."""
        sc = self.scenario
        summary = self.metrics.summary()
        robots = {}
        for r in sc.robots:
            meter = self.balance.get(r.name)
            if meter is None:
                robots[r.name] = {"fell": False}
                continue
            zmp = [v for v in self.metrics.zmp_margins[r.name] if not math.isnan(v)]
            robots[r.name] = {
                "fell": meter.fell,
                "min_torso_height_m": meter.min_height,
                "max_tilt_rad": meter.max_tilt,
                "max_foot_slip_m": meter.max_slip,
                "max_self_penetration_m": self.max_self_penetration[r.name],
                "min_com_margin_m": float(np.min(self.metrics.com_margins[r.name])) if self.metrics.com_margins[r.name] else None,
                "min_zmp_margin_m": float(np.min(zmp)) if zmp else None,
            }
        simulated = max(0, self.metrics.frames - 1) * sc.control_dt
        metrics = {
            "scenario": sc.name,
            "mode": sc.mode,
            "seed": sc.seed,
            "status": status,
            "success": False,
            "criteria": {},
            "duration_s": simulated,
            "frames": summary["frames"],
            "physics_steps": self.physics_steps,
            "pairs": summary["pairs"],
            "max_penetration_m": summary["max_penetration_m"],
            "penetration_frames": summary["penetration_frames"],
            "robots": robots,
            "timing_ms": summary["timing_ms"],
            "qp": summary["qp"],
            "wall_s": wall_s,
            "realtime_factor": simulated / wall_s if wall_s > 0 else None,
            "versions": versions(),
        }
        metrics["max_tangle_jump"] = summary["max_tangle_jump"]
        metrics["pass_through_frames"] = summary["pass_through_frames"]
        t0, t1 = sc.hold_window()
        metrics["hold_window_s"] = [t0, t1]
        for pair in metrics["pairs"]:
            pair["window"] = self.metrics.window_errors(pair["name"], t0, t1)
            neck = self.metrics.neck_summary(pair["name"], t0, t1)
            if neck is not None:
                pair["neck"] = neck
        metrics["contact"] = {f"{a}-{b}": self.metrics.contact_summary(f"{a}-{b}", t0, t1) for a, b in self.robot_pairs}
        if comparison is not None:
            metrics["comparison"] = comparison
        holds = sorted({"-".join(k) for k in self.controller.squeezes})
        criteria = evaluate_criteria(sc.success, metrics, self.metrics, contact_keys=holds)
        metrics["criteria"] = criteria
        metrics["judged"] = bool(criteria)
        metrics["success"] = (status == "completed" and all(c["passed"] for c in criteria.values())) if criteria else None
        reason = reason or self.stop_reason
        if status != "completed":
            metrics["reason"] = one_line(reason or status)
        metrics["mujoco_warnings"] = self.mujoco_warnings()
        metrics["mujoco_messages"] = [one_line(m) for m in self.mujoco_messages]
        metrics["warnings"] = self.run_warnings(metrics)
        return metrics

    def run_warnings(self, metrics: dict) -> list[str]:
        """One line per thing that went wrong in a run, whether or not a criterion asks."""
        out = []
        for name, robot in metrics["robots"].items():
            if robot.get("fell"):
                out.append(f"robot {name} fell")
        frames = max(1, metrics["frames"])
        fallback = metrics["qp"]["fallback"]
        if fallback > FALLBACK_WARNING_FRACTION * frames:
            out.append(f"the QP fell back on {fallback} of {metrics['frames']} frames ({100 * fallback / frames:.0f}%): "
                       "the controller mostly did not move")
        for name, n in metrics["mujoco_warnings"].items():
            if name not in STATE_RESET_WARNINGS:
                out.append(f"MuJoCo {name} raised {n} time(s)")
        if not metrics["criteria"]:
            out.append("no success criteria: nothing was judged (success: null, exit code 1)")
        return out

    def write_outputs(self, out_dir: Path, metrics: dict) -> None:
        """scenario.yaml, timeseries.csv, joints.csv, metrics.json (the last written last)."""
        out_dir.mkdir(parents=True, exist_ok=True)
        write_atomic(out_dir / "scenario.yaml", yaml.safe_dump(self.scenario.to_dict(), sort_keys=False))
        columns, rows = self.series_table()
        if len(rows):  # CSV lines end in \r\n (the csv module's excel dialect, as before)
            buf = io.StringIO()
            buf.write(",".join(columns) + "\r\n")
            np.savetxt(buf, rows, fmt="%.9g", delimiter=",", newline="\r\n")
            write_atomic(out_dir / "timeseries.csv", buf.getvalue())
        columns, rows = self.joint_table()
        if len(rows):
            buf = io.StringIO()
            buf.write(",".join(columns) + "\n")
            np.savetxt(buf, rows, fmt="%.9g", delimiter=",")
            write_atomic(out_dir / "joints.csv", buf.getvalue())
        write_atomic(out_dir / "metrics.json", json.dumps(_jsonable(metrics), indent=2) + "\n")


class _StopAtFrameBoundary:
    """While a run is on, the first Ctrl-C (SIGINT) asks it to stop after the current frame,
    so that metrics, time series and recording end on the same frame; a second one
    interrupts at once. Only installed in the main thread (signal handlers live there)."""

    def __init__(self):
        self.requested = False
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def __getattr__(name: str):
    """``run_scenario``, ``RunResult`` and ``default_run_dir`` live in :mod:`topo_nao.run`
    (which builds on this module); still importable from here."""
    if name in ("run_scenario", "RunResult", "default_run_dir"):
        from topo_nao import run

        return getattr(run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
