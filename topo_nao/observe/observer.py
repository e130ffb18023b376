"""Observing a run, one way: simulation → observer → summary → metrics.json.

Each control frame the simulation hands the :class:`RunObserver` a :class:`ControlFrame`
(the frame's index and time, the controller's result, the contacts it measured) while
MjData holds the frame's state. The observer measures that state on its own meters — the
observed writhe (the measured skeleton's GLI matrices), robot–robot and self penetration,
each Nao's balance and ZMP, the neck holds — and returns the frame's values as a
:class:`FrameObservation`; from those same values it keeps the run's record
(:class:`~topo_nao.observe.history.RunMetrics`), the rows of ``timeseries.csv`` and ``joints.csv``
and, on request, what a recorder logs (:class:`~topo_nao.observe.records.FrameRecord`) —
or, made with ``records=False`` (a Gymnasium step), the frame's values alone. At the
end :meth:`RunObserver.summary` returns a typed :class:`RunSummary`, which metrics.json and
the success criteria are made from (:mod:`topo_nao.observe.results`). The observer reads MjData and
never writes it; it knows nothing of the simulation that feeds it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from topo_nao import topology
from topo_nao.observe.contact import PairContact
from topo_nao.observe.meters import BALANCE_SERIES_KEYS, BalanceSample, NaoBalanceMeter, NaoBalanceMeters, ReachMeter
from topo_nao.observe.neck import NeckHoldMeter
from topo_nao.observe.penetration import PenetrationGroups, PenetrationMeter
from topo_nao.observe.history import DISTURBANCE_SETTLE_S, RunMetrics
from topo_nao.observe.summary import ContactSummary, PairSummary, QpCounts, RobotSummary, TimingStats
from topo_nao.observe.records import FrameRecord, PairFrame, PairInfo, SceneInfo
from topo_nao.robots import index
from topo_nao.robots.index import robot_geoms, robot_pair_key, robot_pairs
from topo_nao.robots.nao_limits import NAO_FEET, is_nao
from topo_nao.observe.series import JointLog, Table
from topo_nao.control.tasks import TreeWrithe, self_collision_pairs
from topo_nao.topology import TopologyCoordinates

if TYPE_CHECKING:
    from topo_nao.control.controller import FrameResult
    from topo_nao.scenario import Scenario

SELF_CLEARANCE_M = 0.001
"""Own geom pairs closer than this [m] at the start (around joints) are not judged."""


def _frozen(cls, fields: dict):
    """``cls(**fields)`` of a frozen dataclass without a ``__post_init__`` (``fields``: every
    field by name), without the generated ``__init__``'s ``object.__setattr__`` per field: the
    observer makes one observation and one pair frame per pair every control frame."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


@dataclass(frozen=True)
class ControlFrame:
    """What the simulation hands the observer for one control frame: after the solve,
    before the state advances (MjData holds the frame's state).

    Attributes:
        index: frame index (0-based). time: simulated time [s].
        result: the controller's result (targets, desired matrices, timings, QP status).
        physics_ms: wall time [ms] of the physics (or kinematics) that led to this state.
        contacts: per robot pair (a, b), the :class:`~topo_nao.observe.contact.PairContact` of the
            physics steps that led to this state (count, mean and largest normal force
            [N], ...; zeros in kinematic mode), as the contact holds felt it.
        push_force_n: total disturbance force [N] at ``time`` (None without disturbances).
        disturbances: every disturbance as (index, ``"<robot>/<body>"``, origin (3,) [m],
            force (3,) [N], zero while it is not active), for drawing.
        yields: per robot pair with a contact hold, its yield this frame
            (:class:`~topo_nao.control.hold_yield.YieldState`).
        squeeze_at_cap: the robot pairs whose hold's squeeze plans its full depth this
            frame (``contact.max_depth``: the force it asks for is out of its reach).
    """

    index: int
    time: float
    result: FrameResult
    physics_ms: float
    contacts: Mapping[tuple[str, str], PairContact]
    push_force_n: float | None = None
    disturbances: tuple = ()
    yields: Mapping = field(default_factory=dict)
    squeeze_at_cap: frozenset = frozenset()


@dataclass(frozen=True)
class FrameObservation:
    """One frame as the observer measured it.

    Attributes:
        frame, time: as in the ControlFrame.
        pairs: per controlled pair, measured and target coordinates and matrices.
        penetration_m: deepest robot–robot penetration [m] (≥ 0).
        balance: per Nao, its :class:`~topo_nao.observe.meters.BalanceSample`.
        self_penetration_m: per Nao, its deepest penetration into its own body [m] (≥ 0).
        timings_ms: ``control``, ``writhe``, ``qp``, ``physics`` [ms].
        contacts: per robot pair ``"a-b"``, its :class:`~topo_nao.observe.contact.PairContact`.
        necks: per neck-judged pair, :meth:`~topo_nao.observe.neck.NeckHoldMeter.measure`.
        tangles: per robot pair ``"a-b"``, the path-pair writhes (P1, P2).
        segment_writhe: per robot pair ``"a-b"``, the all-segments GLI matrix (E1, E2).
        push_force_n: total disturbance force [N] at ``time`` (None without disturbances).
        disturbances: the frame's disturbances, as the ControlFrame gave them.
        solved, qp_status: the frame's QP outcome.
    """

    frame: int
    time: float
    pairs: tuple[PairFrame, ...]
    penetration_m: float
    balance: dict[str, BalanceSample]
    self_penetration_m: dict[str, float]
    timings_ms: dict[str, float]
    contacts: dict[str, PairContact]
    necks: dict[str, dict[str, np.ndarray]]
    tangles: dict[str, np.ndarray]
    segment_writhe: dict[str, np.ndarray]
    push_force_n: float | None
    solved: bool
    qp_status: str
    disturbances: tuple = ()

    def scalars(self) -> dict[str, float]:
        """The named per-frame values a recorder plots: ``penetration_m``,
        ``timing_ms/<part>``, ``contact_force_n/<a-b>`` and ``<key>/<robot>`` per Nao."""
        timings, contacts, balance = self.timings_ms, self.contacts, self.balance
        key = (tuple(timings), tuple(contacts), tuple(balance))
        names = _SCALAR_NAMES.get(key)
        if names is None:  # the names of a run's frames, made once
            names = ["penetration_m", *(f"timing_ms/{k}" for k in timings),
                     *(f"contact_force_n/{pair}" for pair in contacts)]
            for robot, sample in balance.items():
                names += [*(f"{field}/{robot}" for field in sample._fields), f"self_penetration_m/{robot}"]
            names = _SCALAR_NAMES[key] = tuple(names)
        values = [self.penetration_m, *timings.values(), *(c.force_n for c in contacts.values())]
        for robot, sample in balance.items():
            values += sample
            values.append(self.self_penetration_m[robot])
        return dict(zip(names, values))


_SCALAR_NAMES: dict[tuple, tuple[str, ...]] = {}
"""The names :meth:`FrameObservation.scalars` gives, per (timing keys, contact keys, robots)."""


@dataclass(frozen=True)
class RunSummary:
    """What a run measured, summarised: the observed part of ``metrics.json``.

    Attributes:
        frames: frames observed. pair_names: the controlled pairs.
        pairs: per pair, its :class:`PairSummary` (with the hold window's errors).
        max_penetration_m, penetration_frames: robot–robot penetration over the run.
        max_tangle_jump, pass_through_frames: largest per-frame path-pair |Δw| and the
            frames that jumped by more than :data:`~topo_nao.observe.history.WRITHE_JUMP`.
        robots: per robot, its :class:`RobotSummary`.
        contact: per robot pair ``"a-b"``, its :class:`ContactSummary` over the hold window
            (not measured, None figures, in kinematic mode).
        timing_ms: per part (``control``, ``writhe``, ``qp``, ``physics``), its
            :class:`TimingStats`. qp: the :class:`QpCounts`.
        hold_window: the window [t0, t1] [s] the hold criteria judge.
        hold_window_frames: the control frames recorded inside it.
        history: the per-frame record (window queries after the run).
    """

    frames: int
    pair_names: tuple[str, ...]
    pairs: tuple[PairSummary, ...]
    max_penetration_m: float
    penetration_frames: int
    max_tangle_jump: float
    pass_through_frames: int
    robots: dict[str, RobotSummary]
    contact: dict[str, ContactSummary]
    timing_ms: dict[str, TimingStats]
    qp: QpCounts
    hold_window: tuple[float, float]
    hold_window_frames: int
    history: RunMetrics

    def tracking_error_max(self, pair: str, start: float) -> float:
        """Largest |w − w_target| of a pair at frames with time ≥ ``start`` [s]."""
        return self.history.tracking_error_max(pair, start)


class RunObserver:
    """Measures a run's frames and keeps its record, time series and joint log.

    Args:
        model, data: the scene and its MjData at the initial state (read, never written).
        scenario: the scenario (robots, pairs, mode, duration, hold window, recording).
        records: keep the run's record (metrics, time series, joint log, with the neck and
            reach meters and the robot pairs' tangles they need). False: `observe` measures
            only the frame's values that a caller reads from the :class:`FrameObservation`
            (the pairs' coordinates and matrices, the penetrations, the balance, the
            contacts; ``necks``, ``tangles`` and ``segment_writhe`` empty), the same values
            as with the record; `summary` and the tables then raise (a Gymnasium step,
            :mod:`topo_nao.envs`, which returns those values alone).
        frames: the frames to preallocate the tables for (default: the scenario's duration's;
            a record of part of a run, ``topo-nao serve``'s, gives the part's).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario, records: bool = True,
                 frames: int | None = None):
        sc = scenario
        self.model, self.data = model, data
        self.scenario = sc
        self.records = bool(records)
        self.dynamic = sc.mode == "dynamic"
        self.pushes = bool(sc.disturbances)
        """Whether the scenario pushes (timeseries.csv then has a push_force_n column)."""
        names = [r.name for r in sc.robots]
        self.robot_pairs = robot_pairs(names)
        naos = [r for r in sc.robots if is_nao(r.model)]
        self.penetration = [PenetrationMeter(model, a, b) for a, b in self.robot_pairs]
        self.balance = {r.name: NaoBalanceMeter(model, r.name, data) for r in naos}
        self.balance_meters = NaoBalanceMeters(self.balance)
        """Those meters measured in one compiled call a frame."""
        self.footholds: dict[str, np.ndarray] = {}
        """A stepping Nao's planned footholds (robot → (2, 2) l_sole, r_sole ground positions
        [m], :meth:`set_footholds`); metrics.json ``robots.<r>.footholds`` compares its feet
        with them."""
        self._start_feet = {name: meter.initial_feet.copy() for name, meter in self.balance.items()}
        self._start_height = {name: data.site_xpos[meter.feet, 2].copy() for name, meter in self.balance.items()}
        self._lifts: dict[str, list[float]] = {}
        self._step_origin: dict[str, np.ndarray] = {}
        """A stepping Nao's planned footholds at the record's first frame (``stepped_m`` is
        from them: a served run's later part starts where the previous one's steps ended)."""
        self.steps_stopped: dict[str, float] = {}
        """A stepping Nao whose fall stopped its steps → when [s] (``footholds.<site>.stopped_s``)."""
        self.self_penetration = {
            r.name: PenetrationMeter(model, pairs=self_collision_pairs(
                model, data, robot_geoms(model, r.name).tolist(), SELF_CLEARANCE_M)) for r in naos}
        self.max_self_penetration = {name: 0.0 for name in self.self_penetration}
        self.depths = PenetrationGroups([*self.penetration, *self.self_penetration.values()])
        """All those meters in one compiled pass: each one's depth, robot pairs first."""
        self._pair_keys = {(a, b): robot_pair_key(a, b) for a, b in self.robot_pairs}
        self._pair_paths = [(p.name, p.paths[0].robot, p.paths[0].path, p.paths[1].robot, p.paths[1].path)
                            for p in sc.pairs]
        kinds = {r.name: r.model for r in sc.robots}
        self.neck_meters = {p.name: NeckHoldMeter(model, p.paths[0].robot, p.paths[1].robot) for p in sc.pairs
                            if p.paths[0].robot != p.paths[1].robot
                            and is_nao(kinds[p.paths[0].robot]) and is_nao(kinds[p.paths[1].robot])
                            } if self.records else {}
        holders = {p.paths[0].robot for p in sc.pairs if p.contact is not None}
        tilt_max = sc.constraints.tilt_max if sc.controller.hold_yield else None  # no tilt rows without the yield
        self.reach = {r.name: ReachMeter(model, r.name, tilt_max, sc.constraints.com_margin)
                      for r in naos if r.controlled and r.name in holders} if self.records else {}
        """Per holder Nao, what bounds its reach over the hold window (ReachMeter)."""
        self._window = sc.hold_window()
        self.metrics = RunMetrics([p.name for p in sc.pairs], names) if self.records else None
        # the writhe measured on the physics state, apart from the controller's own configuration
        # (without the record: the controlled pairs' entries alone, no robot-pair tangles)
        self_pairs = tuple(sorted({p.paths[0].robot for p in sc.pairs if p.paths[0].robot == p.paths[1].robot}))
        self.observed = TreeWrithe(model, {r.name: r.skeleton_tree() for r in sc.robots}, moving=(),
                                   self_pairs=self_pairs, gradients=False,
                                   only_paths=None if self.records else tuple(path[1:] for path in self._pair_paths))
        self.observed.update(data, force=True)
        self._path_signs = self._tangle_selectors()
        self._pair_blocks = self._path_pair_blocks() if self.records else None
        """Per controlled pair, (rows, columns, signs) of its writhe matrix in its robot pair's matrix."""
        frames = round(sc.duration / sc.control_dt) if frames is None else int(frames)
        self.series = Table(self._series_columns(), frames + 2) if self.records else None
        self.joints = JointLog(model, names, self.dynamic, frames + 1) if self.records else None

    def extend(self, scenario: Scenario) -> None:
        """Judge the record against ``scenario`` from now on: the same scene and robots, an
        end (duration) and hold window of its own (a record a loop carried on past, or ended
        before, the end it was started for: ``topo-nao serve``'s last part)."""
        self.scenario = scenario
        self._window = scenario.hold_window()

    def set_footholds(self, robot: str, planned: np.ndarray, swinging: tuple[bool, bool] = (False, False)) -> None:
        """A stepping Nao's planned footholds (2, 2) [m] (l_sole, r_sole) from this frame on:
        its foot slip is measured from them, not from where its feet started; a foot in the
        air (``swinging``) counts no slip (its reference is where it is)."""
        planned = np.array(planned, dtype=float).reshape(2, 2)
        self.footholds[robot] = planned.copy()
        self._step_origin.setdefault(robot, planned.copy())
        meter = self.balance[robot]
        reference = planned.copy()
        lifts = self._lifts.setdefault(robot, [0.0, 0.0])
        for k, up in enumerate(swinging):
            if up:
                site = self.data.site_xpos[meter.feet[k]]
                reference[k] = site[:2]
                lifts[k] = max(lifts[k], float(site[2] - self._start_height[robot][k]))
        self.balance_meters.set_reference(robot, reference)

    def _foothold_summary(self, robot: str) -> dict | None:
        """metrics.json ``robots.<r>.footholds`` of a stepping Nao: per sole site, its planned
        foothold, where it is, how far from the plan, how far the plan moved it over the record
        (from its first frame's footholds), and when a fall stopped its steps (stopped_s)."""
        planned = self.footholds.get(robot)
        if planned is None:
            return None
        meter = self.balance[robot]
        out = {}
        for k, site in enumerate(NAO_FEET):
            final = self.data.site_xpos[meter.feet[k], :2]
            out[site] = {"planned_m": [round(float(v), 6) for v in planned[k]],
                         "final_m": [round(float(v), 6) for v in final],
                         "offset_m": float(np.linalg.norm(final - planned[k])),
                         "stepped_m": float(np.linalg.norm(planned[k] - self._step_origin[robot][k])),
                         "max_lift_m": self._lifts.get(robot, [0.0, 0.0])[k],
                         **({"stopped_s": self.steps_stopped[robot]} if robot in self.steps_stopped else {})}
        return out

    # ------------------------------------------------------------------ per frame

    def observe(self, frame: ControlFrame) -> FrameObservation:
        """Measure the frame's state, record it (metrics, time series, joints) and return
        its values."""
        d, ow, t = self.data, self.observed, frame.time
        result = frame.result
        ow.update(d, force=True)
        pairs = []
        blocks = self._pair_blocks
        for (name, r1, p1, r2, p2), planned in zip(self._pair_paths, result.pairs):
            if blocks is None:  # the path pairs' own entries alone
                T = ow.path_pair_matrix(r1, p1, r2, p2)
                actual = topology.topology_coordinates(T)
            else:  # the path pair's block of the robot pair's matrix: ow.path_pair_matrix's entries, bit for bit
                rows, cols, signs = blocks[name]
                T = np.empty(signs.shape)
                actual = topology.block_coordinates(np.ascontiguousarray(ow.robot_pair_matrix(r1, r2)), rows, cols,
                                                    signs, T)
            pairs.append(_frozen(PairFrame, {"name": name, "actual": actual, "target": planned.target,
                                             "writhe_matrix": T, "desired_matrix": planned.desired_matrix}))
        depths = self.depths.depths(d).tolist()  # robot pairs', then each Nao's own
        penetration = 0.0
        for depth in depths[:len(self.penetration)]:
            if depth > penetration:  # max(penetration, depth), as before
                penetration = depth
        c = d.contact
        contacts_now = (c.geom, c.frame, c.pos)
        balance = self.balance_meters.measure(d, self.dynamic, contacts_now)
        self_penetration = dict(zip(self.self_penetration, depths[len(self.penetration):]))
        worst = self.max_self_penetration
        for r, depth in self_penetration.items():
            if depth > worst[r]:
                worst[r] = depth
        ms = result.timings_ms
        timings = {"control": ms["control"], "writhe": ms["writhe"], "qp": ms["qp"],
                   "physics": frame.physics_ms}
        keys = self._pair_keys
        contacts = {keys.get(pair) or robot_pair_key(*pair): value for pair, value in frame.contacts.items()}
        if not self.records:  # the frame's values alone
            return _frozen(FrameObservation, {
                "frame": frame.index, "time": t, "pairs": tuple(pairs), "penetration_m": penetration,
                "balance": balance, "self_penetration_m": self_penetration, "timings_ms": timings,
                "contacts": contacts, "necks": {}, "tangles": {}, "segment_writhe": {},
                "push_force_n": frame.push_force_n, "solved": result.solved, "qp_status": result.status,
                "disturbances": frame.disturbances})
        if self.reach and self._window[0] - 1e-9 <= t <= self._window[1] + 1e-9:
            for r, meter in self.reach.items():
                level = max((y.level for key, y in frame.yields.items() if r in key), default=0.0)
                meter.measure(d, balance[r], level, any(r in key for key in frame.squeeze_at_cap))
        necks = {name: meter.measure(d) for name, meter in self.neck_meters.items()}
        segments, tangles = {}, {}
        signs = self._path_signs
        for a, b in self.robot_pairs:
            key = self._pair_keys[(a, b)]
            segments[key] = G = ow.robot_pair_matrix(a, b)
            tangles[key] = signs[a].T @ G @ signs[b]
        obs = _frozen(FrameObservation, {
            "frame": frame.index, "time": t, "pairs": tuple(pairs), "penetration_m": penetration, "balance": balance,
            "self_penetration_m": self_penetration, "timings_ms": timings, "contacts": contacts, "necks": necks,
            "tangles": tangles, "segment_writhe": segments, "push_force_n": frame.push_force_n,
            "solved": result.solved, "qp_status": result.status, "disturbances": frame.disturbances})
        self.metrics.observe(t, {p.name: p.actual for p in pairs}, {p.name: p.target for p in pairs}, penetration,
                             timings, result.solved, balance, contacts=contacts, necks=necks)
        self.metrics.observe_tangles(tangles)
        self.joints.log(t, d)
        self._log_series(obs)
        return obs

    def frame_record(self, obs: FrameObservation, poses: tuple | None = None) -> FrameRecord:
        """What a recorder logs of an observed frame: its values and the bodies' and
        skeleton's poses now (call it before the state advances), or ``poses``, what
        :meth:`frame_poses` gave at that frame (the record is then made later)."""
        xpos, xquat, skeleton = self.frame_poses() if poses is None else poses
        tangles, segments = (obs.tangles, obs.segment_writhe) if self.scenario.recording.tree_tangles else ({}, {})
        return _frozen(FrameRecord, {
            "frame": obs.frame, "time": obs.time, "body_xpos": xpos, "body_xquat": xquat,
            "skeleton_points": skeleton, "pairs": obs.pairs, "tangles": tangles,
            "segment_writhe": segments, "scalars": obs.scalars(), "qp_status": obs.qp_status,
            "disturbances": obs.disturbances})

    def frame_poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of what a :meth:`frame_record` takes of the state now: the bodies' xpos,
        xquat and the skeleton's points."""
        d = self.data
        return d.xpos.copy(), d.xquat.copy(), self.observed.skeleton.points.copy()

    def scene_info(self) -> SceneInfo:
        """The static description a recorder starts with."""
        sk = self.observed.skeleton
        sc = self.scenario
        return SceneInfo(
            scenario=sc.name, mode=sc.mode, model=self.model, robots=tuple(sk.robots),
            skeleton_edges={n: np.array(rs.tree.edges, dtype=np.int64) for n, rs in sk.robots.items()},
            skeleton_slices={n: (rs.node_offset, rs.node_offset + len(rs.tree.nodes)) for n, rs in sk.robots.items()},
            pairs=tuple(PairInfo(p.name, (str(p.paths[0]), str(p.paths[1]))) for p in sc.pairs),
            path_names={n: rs.tree.path_names for n, rs in sk.robots.items()},
            control_dt=sc.control_dt)

    def writhe_matrices(self) -> dict[str, np.ndarray]:
        """Writhe matrix (n1, n2) of every controlled pair, measured on the current state."""
        ow = self.observed
        ow.update(self.data, force=True)
        return {p.name: ow.path_pair_matrix(p.paths[0].robot, p.paths[0].path, p.paths[1].robot, p.paths[1].path)
                for p in self.scenario.pairs}

    def coordinates(self) -> dict[str, TopologyCoordinates]:
        """Topology coordinates (writhe, center, density) of every controlled pair now."""
        return {name: topology.topology_coordinates(T) for name, T in self.writhe_matrices().items()}

    @property
    def frames(self) -> int:
        """Frames observed so far."""
        return self._record().frames

    def _record(self) -> RunMetrics:
        """The run's record; a clear error for an observer made without it."""
        if not self.records:
            raise RuntimeError("this observer keeps no run record (records=False): no summary, time series or joint "
                               "log; make it with records=True (a Gymnasium environment: keep_run=True)")
        return self.metrics

    # ------------------------------------------------------------------ tables

    def _series_columns(self) -> list[str]:
        cols = ["time"]
        for p in self.scenario.pairs:
            for label in ("", "target_"):
                cols += [f"{p.name}/{label}{c}" for c in ("w", "c1", "c2", "d")]
        cols.append("penetration_m")
        for a, b in self.robot_pairs:
            key = robot_pair_key(a, b)
            cols += [f"contact/{key}/count", f"contact/{key}/force_n", f"contact/{key}/max_sample_n"]
        if self.pushes:
            cols.append("push_force_n")
        cols += ["control_ms", "qp_solved"]
        for r in self.balance:
            cols += [index.scoped(r, key) for key in BALANCE_SERIES_KEYS]
        return cols

    def _log_series(self, obs: FrameObservation) -> None:
        """One row of timeseries.csv, in `series_table`'s column order."""
        values = [obs.time]
        for p in obs.pairs:
            for c in (p.actual, p.target):
                center = c.center
                values += (c.writhe, center[0], center[1], c.density)
        values.append(obs.penetration_m)
        if self.dynamic:
            for c in obs.contacts.values():
                values += (c.count, c.force_n, c.max_sample_n)
        else:  # kinematic: no contacts nor forces measured, NaN (nan in the CSV), as metrics.json's null
            values += (math.nan,) * (3 * len(obs.contacts))
        if obs.push_force_n is not None:
            values.append(obs.push_force_n)
        values += (obs.timings_ms["control"], int(obs.solved))
        for robot, sample in obs.balance.items():
            values += sample
            values.append(obs.self_penetration_m[robot])
        row = self.series.append()
        row[:len(values)] = values

    def series_table(self) -> tuple[list[str], np.ndarray]:
        """timeseries.csv as (column names, rows (frames observed, columns)): ``time`` [s];
        per pair ``<pair>/{w,c1,c2,d}`` and ``<pair>/target_{w,c1,c2,d}``;
        ``penetration_m``; per robot pair ``contact/<a>-<b>/{count,force_n,max_sample_n}``
        (the most contacts at a physics step of the frame, the frame's mean and largest
        single-step normal force [N]; NaN in kinematic mode: not measured);
        ``push_force_n`` (with disturbances); ``control_ms``; ``qp_solved`` (0/1); per Nao
        ``<robot>/<key>`` for :data:`~topo_nao.observe.meters.BALANCE_SERIES_KEYS`."""
        self._record()
        return self.series.table()

    def series_dicts(self) -> list[dict[str, float]]:
        """The time series as one dict per frame (column → value; counts and ``qp_solved``
        as int, a count not measured, kinematic mode's, NaN)."""
        cols, rows = self.series_table()
        ints = {i for i, c in enumerate(cols) if c == "qp_solved" or (c.startswith("contact/") and c.endswith("/count"))}
        return [{c: (int(v) if i in ints and v == v else float(v)) for i, (c, v) in enumerate(zip(cols, row))}
                for row in rows]

    def joint_table(self) -> tuple[list[str], np.ndarray]:
        """joints.csv as (column names, rows (frames logged, columns)); see `JointLog`."""
        self._record()
        return self.joints.rows.table()

    # ------------------------------------------------------------------ summary

    def summary(self) -> RunSummary:
        """The run so far, summarised over its frames and the scenario's hold window."""
        m = self._record()
        # a run stopped early (Ctrl-C, a divergence) is judged up to where it got
        t0, t1 = self.scenario.hold_window(float(m.times[-1]) if m.times else None)
        robots = {}
        holders = {p.paths[0].robot for p in self.scenario.pairs if p.contact is not None}
        for r in self.scenario.robots:
            meter = self.balance.get(r.name)
            if meter is None:
                robots[r.name] = RobotSummary(fell=False, controlled=r.controlled, holds=r.name in holders)
                continue
            zmp = [v for v in m.zmp_margins[r.name] if not math.isnan(v)]
            com = m.com_margins[r.name]
            robots[r.name] = RobotSummary(
                fell=meter.fell, min_torso_height_m=meter.min_height, max_tilt_rad=meter.max_tilt,
                max_foot_slip_m=meter.max_slip, max_self_penetration_m=self.max_self_penetration[r.name],
                min_com_margin_m=float(np.min(com)) if com else None,
                min_zmp_margin_m=float(np.min(zmp)) if zmp else None, measured=True,
                window_max_tilt_rad=m.window_max_tilt(r.name, t0, t1), controlled=r.controlled,
                holds=r.name in holders,
                reach_limits=self.reach[r.name].shares() if r.name in self.reach else None,
                footholds=self._foothold_summary(r.name))
        max_penetration, penetration_frames = m.penetration_summary()
        return RunSummary(
            frames=m.frames, pair_names=tuple(m.pair_names),
            pairs=tuple(m.pair_summary(p, (t0, t1)) for p in m.pair_names),
            max_penetration_m=max_penetration, penetration_frames=penetration_frames,
            max_tangle_jump=m.max_tangle_jump, pass_through_frames=m.pass_through_frames, robots=robots,
            contact={robot_pair_key(a, b): m.contact_summary(robot_pair_key(a, b), t0, t1, self.absorbed())
                     if self.dynamic else ContactSummary() for a, b in self.robot_pairs},  # kinematic: none measured
            timing_ms=m.timing_summary(), qp=m.qp_counts(), hold_window=(t0, t1),
            hold_window_frames=m.frames_in_window(t0, t1), history=m)

    # ------------------------------------------------------------------ helpers

    def absorbed(self) -> list[tuple[float, float]]:
        """The intervals [s] a hold's force is not judged in: each scripted disturbance,
        from its start to :data:`~topo_nao.observe.history.DISTURBANCE_SETTLE_S` after its end."""
        return [(d.start, d.start + d.duration + DISTURBANCE_SETTLE_S) for d in self.scenario.disturbances]

    def _path_pair_blocks(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per controlled pair, its path segments' rows and columns (n1,), (n2,) in the robot
        pair's all-segments matrix (``robot_pair_matrix(r1, r2)``: each robot's tree edges) and
        the products of their orientation signs (n1, n2): T = signs ∘ G[rows][:, cols]
        (``TreeWrithe.path_pair_matrix``)."""
        sk = self.observed.skeleton
        out = {}
        for name, r1, p1, r2, p2 in self._pair_paths:
            (e1, s1), (e2, s2) = sk.path_edges(r1, p1), sk.path_edges(r2, p2)
            rows = np.ascontiguousarray(e1 - sk.robot_edges(r1)[0], dtype=np.int64)
            cols = np.ascontiguousarray(e2 - sk.robot_edges(r2)[0], dtype=np.int64)
            out[name] = (rows, cols, np.outer(s1, s2))
        return out

    def _tangle_selectors(self) -> dict[str, np.ndarray]:
        """Per robot, the (E, P) matrix of each canonical path's edge signs, so that the
        path-pair writhes of robots r1, r2 are V_r1ᵀ · GLI(r1, r2) · V_r2 (P1, P2)."""
        out = {}
        for name, rs in self.observed.skeleton.robots.items():
            tree = rs.tree
            V = np.zeros((len(tree.edges), len(tree.path_names)))
            for p, pname in enumerate(tree.path_names):
                path = tree.path(pname)
                V[list(path.edges), p] = path.signs
            out[name] = V
        return out
