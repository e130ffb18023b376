"""The run loop: schedules, control rate, dynamic and kinematic modes, outputs.

Dynamic mode: MuJoCo physics at ``physics_dt``; every ``control_dt`` the controller
reads MjData and its Δq is added to the position servos' targets (rate-limited by the QP's
velocity bounds, clipped to the joint ranges); scripted partners follow their joint
motions. Kinematic mode: the paper's motion synthesis — Δq is integrated on the
configuration with no physics.

A run writes ``scenario.yaml``, ``metrics.json``, ``timeseries.csv`` and (unless disabled)
``recording.rrd`` into its run directory; results are written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np
import yaml

from topo_nao import __version__, tasks, topology
from topo_nao.controller import FrameResult, TopologyController
from topo_nao.errors import RunAborted, ScenarioError, one_line
from topo_nao.metrics import NaoBalanceMeter, PenetrationMeter, RunMetrics, evaluate_criteria
from topo_nao.observation import FrameRecord, PairFrame, PairInfo, Recorder, SceneInfo
from topo_nao.outputs import (check_out_dir, make_dir, sigint_deferred, timestamped_dir, write_atomic,
                              write_error_log)
from topo_nao.scenario import COUPLED_JOINTS, CoordinateKeyframe, JointSpaceComparison, Scenario
from topo_nao.solver_build import proxsuite_build
from topo_nao.robots import keyframe_joint_values, robot_geoms
from topo_nao.scene import RobotPlacement, build_scene, initial_state
from topo_nao.tasks import TreeWrithe, self_collision_pairs
from topo_nao.topology import TopologyCoordinates

EXIT_SUCCESS, EXIT_MISSED, EXIT_INVALID, EXIT_ABORTED = 0, 1, 2, 3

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


# ----------------------------------------------------------------------------- schedules


class CoordinateSchedule:
    """Target topology coordinates of one pair over time (linear between keyframes).

    A ``from_current`` keyframe takes the coordinates measured when its time is first
    reached; until then the previous keyframe's value is held. After the last keyframe
    its value is held.
    """

    def __init__(self, keyframes: Sequence[CoordinateKeyframe]):
        self.keyframes = list(keyframes)
        self.values: list[TopologyCoordinates | None] = [
            None if k.from_current else TopologyCoordinates(k.writhe, tuple(k.center), k.density)
            for k in self.keyframes
        ]

    def pending(self, t: float) -> bool:
        """A from_current keyframe at or before ``t`` still needs its measured value."""
        return any(v is None and k.time <= t + 1e-9 for k, v in zip(self.keyframes, self.values))

    def resolve(self, t: float, measured: TopologyCoordinates) -> None:
        """Fix every due from_current keyframe to ``measured``."""
        for i, k in enumerate(self.keyframes):
            if self.values[i] is None and k.time <= t + 1e-9:
                self.values[i] = measured

    def __call__(self, t: float) -> TopologyCoordinates:
        known = [(k.time, v) for k, v in zip(self.keyframes, self.values) if v is not None]
        if not known:
            raise RuntimeError("schedule evaluated before its first keyframe was resolved")
        if t <= known[0][0]:
            return known[0][1]
        for (t0, v0), (t1, v1) in zip(known, known[1:]):
            if t < t1:
                return topology.interpolate_coordinates(v0, v1, (t - t0) / (t1 - t0))
        return known[-1][1]


class PartnerScript:
    """Joint targets of scripted (not topology-controlled) robots.

    Each joint follows q0 + ramp(t)·(bias + amplitude·sin(2π(t − start)/period + phase)),
    q0 its initial value, ramp rising linearly from 0 to 1 over ``ramp`` s (JointSine),
    clipped to the joint's range (in dynamic mode the servo's control range clips it too).
    """

    def __init__(self, model: mujoco.MjModel, scenario: Scenario, qpos0: np.ndarray):
        self.entries = []
        self._ranges: list[tuple[float, float]] = []
        coupled = {first: second for kind in COUPLED_JOINTS.values() for first, second in kind}
        for robot, motions in scenario.partner_motion.items():
            for m in motions:
                j = model.joint(f"{robot}/{m.joint}").id
                adr = model.jnt_qposadr[j]
                limits = (float(model.jnt_range[j, 0]), float(model.jnt_range[j, 1])) if model.jnt_limited[j] \
                    else (-math.inf, math.inf)
                self.entries.append((m, adr, float(qpos0[adr]), self._actuator(model, j)))
                self._ranges.append(limits)
                if m.joint in coupled:  # its follower moves with it (kinematic mode sets qpos)
                    follower = model.jnt_qposadr[model.joint(f"{robot}/{coupled[m.joint]}").id]
                    self.entries.append((m, follower, float(qpos0[adr]), -1))
                    self._ranges.append(limits)

    @staticmethod
    def _actuator(model: mujoco.MjModel, joint: int) -> int:
        for i in range(model.nu):
            if model.actuator_trnid[i, 0] == joint:
                return i
        return -1

    def values(self, t: float) -> list[tuple[int, int, float]]:
        """(qpos address, actuator id or −1, value [rad]) of every scripted joint at t."""
        out = []
        for (m, adr, offset, act), (low, high) in zip(self.entries, self._ranges):
            if t < m.start:
                value = offset
            else:
                ramp = 1.0 if m.ramp <= 0 else min(1.0, (t - m.start) / m.ramp)
                swing = m.amplitude * math.sin(2 * math.pi * (t - m.start) / m.period + m.phase)
                value = offset + ramp * (m.bias + swing)
            out.append((adr, act, min(high, max(low, value))))
        return out


# ----------------------------------------------------------------------------- the run


@dataclass(frozen=True)
class RunResult:
    """Outcome of a run: its metrics (as written), exit code and run directory."""

    metrics: dict
    exit_code: int
    out_dir: Path


def default_run_dir(scenario: Scenario, root: Path = Path("runs")) -> Path:
    """Create ``runs/<scenario>-<YYYYmmdd-HHMMSS>`` (``-2``… if taken), exclusively."""
    return timestamped_dir(scenario.name, root)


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

    Args:
        scenario: a validated scenario.
    """

    def __init__(self, scenario: Scenario, joint_space: JointSpaceComparison | None = None):
        self.scenario = sc = scenario
        self.joint_space = joint_space
        topology.warm_up()  # compile (or load) the numba kernels before anything is timed
        tasks.warm_up()
        self.placements = [RobotPlacement(r.name, r.x, r.y, r.yaw, r.scale, kind=r.model) for r in sc.robots]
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
        self.metrics = RunMetrics([p.name for p in sc.pairs], names)
        # actuator → dof of its joint; which actuators the controller drives
        trn = self.model.actuator_trnid[:, 0]
        self.actuator_dof = self.model.jnt_dofadr[trn]
        moving = {r.name for r in sc.robots if r.controlled}
        self.actuator_controlled = np.array(
            [self.model.joint(j).name.split("/", 1)[0] in moving for j in trn], dtype=bool)
        self.ctrl_range = self.model.actuator_ctrlrange.copy()
        self.actuator_qposadr = self.model.jnt_qposadr[trn]
        self.coupled_qposadr = [
            (self.model.joint(f"{r.name}/LHipYawPitch").qposadr[0], self.model.joint(f"{r.name}/RHipYawPitch").qposadr[0])
            for r in sc.robots if r.controlled and r.model == "nao"]
        # What the run is judged by is measured on the physics state, apart from the
        # controller's own kinematic configuration.
        self_pairs = tuple(r1 for r1, r2 in self.controller.tree_writhe.robot_pairs if r1 == r2)
        self.observed = TreeWrithe(self.model, {r.name: r.model for r in sc.robots}, moving=(), self_pairs=self_pairs)
        self.observed.update(self.data, force=True)
        self._path_signs = self._tangle_selectors()
        self._joint_path = self._joint_interpolation(joint_space) if joint_space else None
        self.series: list[dict[str, float]] = []
        self.physics_steps = 0
        self.stop_reason: str | None = None
        self.mujoco_messages: list[str] = []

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
            penetration = max(penetration, meter.measure(d)[0])
        balance = {r: meter.measure(d, self.dynamic) for r, meter in self.balance.items()}
        for r, meter in self.self_penetration.items():
            depth = meter.measure(d)[0]
            self.max_self_penetration[r] = max(self.max_self_penetration[r], depth)
            balance[r]["self_penetration_m"] = depth
        timings = {"control": result.timings_ms["total"], "writhe": result.timings_ms["skeleton"] + result.timings_ms["writhe"],
                   "qp": result.timings_ms["qp"], "physics": physics_ms}
        actual = {p.name: p.actual for p in pairs}
        target = {p.name: p.target for p in pairs}
        self.metrics.observe(t, actual, target, penetration, timings, result.solved, balance)
        segments = {f"{a}|{b}": ow.robot_pair_matrix(a, b) for a, b in self.robot_pairs}
        tangles = {key: self._path_signs[key.split("|")[0]].T @ G @ self._path_signs[key.split("|")[1]]
                   for key, G in segments.items()}
        self.metrics.observe_tangles(tangles)
        row = {"time": t}
        for p in pairs:
            for label, c in (("", p.actual), ("target_", p.target)):
                row[f"{p.name}/{label}w"] = c.writhe
                row[f"{p.name}/{label}c1"] = c.center[0]
                row[f"{p.name}/{label}c2"] = c.center[1]
                row[f"{p.name}/{label}d"] = c.density
        row["penetration_m"] = penetration
        row["control_ms"] = result.timings_ms["total"]
        row["qp_solved"] = int(result.solved)
        for r, b in balance.items():
            for key, v in b.items():
                row[f"{r}/{key}"] = v
        self.series.append(row)
        if not recorders:
            return
        if not self.scenario.recording.tree_tangles:
            tangles, segments = {}, {}
        scalars = {"penetration_m": penetration, **{f"timing_ms/{k2}": v for k2, v in timings.items()}}
        for r, b in balance.items():
            for key, v in b.items():
                scalars[f"{key}/{r}"] = v
        rec = FrameRecord(
            frame=k, time=t, body_xpos=d.xpos.copy(), body_xquat=d.xquat.copy(),
            skeleton_points=ow.skeleton.points.copy(), pairs=tuple(pairs),
            tangles=tangles, segment_writhe=segments, scalars=scalars, qp_status=result.status)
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

    # ------------------------------------------------------------------ stepping

    def _apply_dynamic(self, result: FrameResult, t_next: float) -> float:
        m, d = self.model, self.data
        ctrl = d.ctrl
        dq = result.delta_q[self.actuator_dof]
        ctrl[self.actuator_controlled] += dq[self.actuator_controlled]
        for adr, act, value in self.partner.values(t_next):
            if act >= 0:
                ctrl[act] = value
        np.clip(ctrl, self.ctrl_range[:, 0], self.ctrl_range[:, 1], out=ctrl)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=self.substeps)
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

    def _robot_joint_values(self, robot: str) -> dict[str, float]:
        m = self.model
        return {m.joint(j).name.split("/", 1)[1]: float(self.qpos0[m.jnt_qposadr[j]]) for j in range(m.njnt)
                if m.joint(j).name.startswith(f"{robot}/") and int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)}

    def _apply_kinematic(self, result: FrameResult, t: float, t_next: float) -> float:
        m, d = self.model, self.data
        if self._joint_path is not None:  # the joint-space peer: no controller step
            js = self.joint_space
            s = min(1.0, max(0.0, (t_next - js.start) / (js.end - js.start)))
            adr, start, goal = self._joint_path
            d.qpos[adr] = start + s * (goal - start)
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
                t = k * sc.control_dt
                result = self.controller.solve(self.planned_configuration(), self._targets(t), t)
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
        peer's metrics, see joint_space_comparison) is included and judged when given.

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
        if comparison is not None:
            metrics["comparison"] = comparison
        criteria = evaluate_criteria(sc.success, metrics, self.metrics)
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
        """scenario.yaml, timeseries.csv, metrics.json (the last written last)."""
        write_atomic(out_dir / "scenario.yaml", yaml.safe_dump(self.scenario.to_dict(), sort_keys=False))
        if self.series:
            buf = io.StringIO()
            keys = list(self.series[0])
            w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            for row in self.series:
                w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in row.items()})
            write_atomic(out_dir / "timeseries.csv", buf.getvalue())
        write_atomic(out_dir / "metrics.json", json.dumps(_jsonable(metrics), indent=2) + "\n")


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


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


class ProgressBar:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, label: str, stream=sys.stderr):
        self.label = label
        self.stream = stream
        self.start = time.perf_counter()
        self.last = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if done < total and now - self.last < 0.1:
            return
        self.last = now
        frac = done / max(total, 1)
        elapsed = now - self.start
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  eta {eta:4.0f} s")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def run_scenario(scenario: Scenario, out_dir: Path | None = None, *, recording: bool | None = None,
                 viewer: bool = False, progress: bool | None = None, log=print) -> RunResult:
    """Build, run and write out one scenario.

    Args:
        scenario: validated scenario.
        out_dir: run directory (default ``runs/<scenario>-<timestamp>``).
        recording: write recording.rrd (default: the scenario's recording.enabled).
        viewer: open the MuJoCo passive viewer (needs a display).
        progress: show a progress bar (default: when stderr is a terminal and the run is
            longer than a couple of seconds).
        log: where to print one-line notes (stderr-like callable).

    Returns:
        RunResult; exit code 0 success, 1 criteria missed, 3 diverged or aborted.
    """
    if out_dir is not None:
        check_out_dir(out_dir)  # an unusable --out fails before the scene is built
    sim = Simulation(scenario)  # invalid placements raise before anything is written
    out_dir = make_dir(out_dir) if out_dir is not None else default_run_dir(scenario)
    try:
        return _run_in(sim, scenario, out_dir, recording=recording, viewer=viewer, progress=progress, log=log)
    except KeyboardInterrupt:  # outside the frame loop (which stops by itself)
        _write_aborted(sim, out_dir, "interrupted (Ctrl-C)")
        return RunResult(_read_metrics(out_dir), EXIT_ABORTED, out_dir)
    except Exception as exc:  # noqa: BLE001 - one place turns any failure of a run into exit 3
        logged = write_error_log(out_dir, exc) is not None
        reason = one_line(f"{type(exc).__name__}: {exc}")[:300]
        _write_aborted(sim, out_dir, f"internal error: {reason}")
        raise RunAborted(reason, out_dir, logged) from exc


def _read_metrics(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return {"status": "aborted", "success": False}


def _write_aborted(sim: Simulation, out_dir: Path, reason: str) -> None:
    """metrics.json (status aborted, the reason) and what was recorded, as far as possible."""
    try:
        with sigint_deferred():
            sim.write_outputs(out_dir, sim.results("aborted", 0.0, reason=reason))
        return
    except BaseException:  # noqa: BLE001 - the outputs themselves may be what fails
        pass
    try:
        write_atomic(out_dir / "metrics.json", json.dumps(
            {"scenario": sim.scenario.name, "status": "aborted", "reason": reason, "success": False,
             "frames": sim.metrics.frames}, indent=2) + "\n")
    except OSError:
        pass


def _run_in(sim: Simulation, scenario: Scenario, out_dir: Path, *, recording, viewer, progress, log) -> RunResult:
    """run_scenario's body once the run directory exists."""
    recorders: list[Recorder] = []
    if recording if recording is not None else scenario.recording.enabled:
        from topo_nao.recording import RerunRecorder
        recorders.append(_EveryNth(RerunRecorder(out_dir / "recording.rrd"), scenario.recording.every))
    bar = None
    if progress or (progress is None and sys.stderr.isatty() and scenario.duration > 2.0):
        bar = ProgressBar(scenario.name)
    handle = None
    if viewer:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            log("topo-nao: --viewer: no display found (DISPLAY/WAYLAND_DISPLAY unset); running headless")
        else:
            import mujoco.viewer
            handle = mujoco.viewer.launch_passive(sim.model, sim.data)
    try:
        status, wall = sim.run(recorders, bar, handle)
    finally:
        if handle is not None:
            handle.close()
    metrics = sim.results(status, wall)
    if scenario.comparison is not None and status == "completed":
        comparison = joint_space_comparison(scenario, metrics)
        if comparison["joint_space"]["status"] == "aborted":  # Ctrl-C during the peer
            status = "aborted"
            sim.stop_reason = "interrupted (Ctrl-C) during the joint-space comparison"
        metrics = sim.results(status, wall, comparison=comparison)
    with sigint_deferred():  # a Ctrl-C now waits until every result file is written
        sim.write_outputs(out_dir, metrics)
    if status != "completed":
        code = EXIT_ABORTED
    else:
        code = EXIT_SUCCESS if metrics["success"] else EXIT_MISSED
    return RunResult(metrics, code, out_dir)


COMPARISON_KEYS = ("max_penetration_m", "penetration_frames", "max_tangle_jump", "pass_through_frames")


def joint_space_comparison(scenario: Scenario, topology_metrics: dict) -> dict:
    """Run the scenario's joint-space peer (kinematic, no recording) and return
    ``{joint_space: {...}, topology: {...}}`` with the penetration and writhe-jump metrics
    of both runs (paper Fig. 8)."""
    peer = Simulation(scenario, joint_space=scenario.comparison)
    status, wall = peer.run()
    peer_metrics = peer.results(status, wall)
    return {
        "joint_space": {k: peer_metrics[k] for k in COMPARISON_KEYS} | {"max_writhe_jump": _max_pair_jump(peer_metrics),
                                                                          "status": status},
        "topology": {k: topology_metrics[k] for k in COMPARISON_KEYS} | {"max_writhe_jump": _max_pair_jump(topology_metrics)},
    }


def _max_pair_jump(metrics: dict) -> float:
    return max((p.get("max_writhe_jump", 0.0) for p in metrics["pairs"]), default=0.0)


class _EveryNth:
    """Forwards every n-th frame (and always the last) to a recorder."""

    def __init__(self, recorder: Recorder, every: int):
        self.recorder = recorder
        self.every = max(1, every)
        self._last = None

    def start(self, scene: SceneInfo) -> None:
        self.recorder.start(scene)

    def log_frame(self, frame: FrameRecord) -> None:
        if frame.frame % self.every == 0:
            self.recorder.log_frame(frame)
            self._last = None
        else:
            self._last = frame

    def close(self) -> None:
        if self._last is not None:
            self.recorder.log_frame(self._last)
        self.recorder.close()
