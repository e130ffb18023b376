"""A run's per-frame record (:class:`RunMetrics`): the observations of every frame, kept
for the summary (the observer's :class:`~topo_nao.observe.summary.RunSummary`,
``metrics.json``) and for window queries after the run (hold windows, tracking errors,
contact and neck summaries), each answered with a typed result of
:mod:`topo_nao.observe.summary`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from topo_nao.compiled import njit
from topo_nao.observe.meters import BalanceSample
from topo_nao.observe.summary import ContactSummary, NeckSummary, PairSummary, QpCounts, TimingStats, WindowErrors
from topo_nao.topology import TopologyCoordinates, density_error

WRITHE_JUMP = 0.5
"""A per-frame |Δw| above this is the signature of a limb passing through another."""

DISTURBANCE_SETTLE_S = 0.5
"""After a scripted disturbance (a push) ends, the hold has this long [s] to absorb it
before its force is judged against the band again."""


def _contact_tuple(value) -> tuple[int, float, float]:
    """(count, mean force [N], largest single-step force [N]) of a frame's contact."""
    if hasattr(value, "force_n"):
        return int(value.count), float(value.force_n), float(value.max_sample_n)
    count, force, *rest = value
    return int(count), float(force), float(rest[0]) if rest else float(force)


@njit(cache=True)
def _largest_change(new, last):  # pragma: no cover - compiled
    """max |new − last| over two matrices (P1, P2) of equal shape (NaN if any change is
    NaN, as numpy's max), then last = new."""
    out = 0.0
    for i in range(new.shape[0]):
        for j in range(new.shape[1]):
            change = abs(new[i, j] - last[i, j])
            if change > out or change != change:
                out = change if out == out else out
            last[i, j] = new[i, j]
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`_largest_change` with a run's types."""
    _largest_change(np.zeros((1, 1)), np.zeros((1, 1)))


def timing_stats(values: Sequence[float]) -> TimingStats:
    """Median, p95 and max [ms] of a per-frame time."""
    if not len(values):
        return TimingStats()
    a = np.asarray(values, dtype=float)
    return TimingStats(float(np.median(a)), float(np.percentile(a, 95)), float(np.max(a)))


class LaterIterations:
    """A kinematic run's QP solves after each frame's first (``controller.iterations`` > 1):
    solved and fallen back, the last fallback's time [s] and each frame's time in them [ms]
    (``metrics.json`` ``qp.later_iterations``; ``no_fallback_after`` judges them too)."""

    def __init__(self):
        self.solved = 0
        self.fallback = 0
        self.last_fallback_time_s: float | None = None
        self._frame_ms: dict[float, float] = {}

    def count(self, t: float, solved: bool, control_ms: float) -> None:
        """One later solve of the frame at time ``t`` [s], taking ``control_ms`` [ms]."""
        if solved:
            self.solved += 1
        else:
            self.fallback += 1
            self.last_fallback_time_s = t
        self._frame_ms[t] = self._frame_ms.get(t, 0.0) + control_ms

    def merge(self, later: LaterIterations) -> None:
        """Count ``later``'s solves (of frames after this one's) here too."""
        self.solved += later.solved
        self.fallback += later.fallback
        if later.last_fallback_time_s is not None:
            self.last_fallback_time_s = later.last_fallback_time_s
        for t, ms in later._frame_ms.items():
            self._frame_ms[t] = self._frame_ms.get(t, 0.0) + ms

    def as_dict(self) -> dict:
        """``solved``, ``fallback``, ``last_fallback_time_s`` and ``control_ms`` (median, p95
        and max over the frames of their later solves' summed time [ms])."""
        return {"solved": self.solved, "fallback": self.fallback, "last_fallback_time_s": self.last_fallback_time_s,
                "control_ms": timing_stats(list(self._frame_ms.values())).as_dict()}


class RunMetrics:
    """Accumulates per-frame observations and summarises a run.

    Args:
        pair_names: controlled pairs. robots: robot names. timing keys are free-form.
    """

    def __init__(self, pair_names: Sequence[str], robots: Sequence[str]):
        self.pair_names = list(pair_names)
        self.robots = list(robots)
        self.frames = 0
        self.times: list[float] = []
        self.actual: dict[str, list[TopologyCoordinates]] = {p: [] for p in pair_names}
        self.target: dict[str, list[TopologyCoordinates]] = {p: [] for p in pair_names}
        self.penetration: list[float] = []
        self.timings: dict[str, list[float]] = {}
        self.fallback_times: list[float] = []
        self.solved = 0
        self.fallback = 0
        self.zmp_margins: dict[str, list[float]] = {r: [] for r in robots}
        self.com_margins: dict[str, list[float]] = {r: [] for r in robots}
        self.tilts: dict[str, list[float]] = {r: [] for r in robots}
        self._last_tangles: dict[str, np.ndarray] = {}
        self.max_tangle_jump = 0.0
        self.pass_through_frames = 0
        self.contacts: dict[str, list[tuple[int, float]]] = {}
        self.necks: dict[str, list[dict[str, np.ndarray]]] = {}
        self.fell_at: dict[str, float] = {}

    def observe(self, time: float, actual: Mapping[str, TopologyCoordinates],
                target: Mapping[str, TopologyCoordinates], penetration: float,
                timings_ms: Mapping[str, float], solved: bool,
                balance: Mapping[str, BalanceSample] | None = None,
                contacts: Mapping[str, tuple[int, float]] | None = None,
                necks: Mapping[str, Mapping[str, np.ndarray]] | None = None) -> None:
        """Record one control frame. contacts: robot pair ``"a-b"`` → its
        :class:`~topo_nao.observe.contact.PairContact`, or (contact count, mean normal force
        [N][, largest single-step force [N]]); necks: pair name → :meth:`NeckHoldMeter.measure`."""
        for key, value in (contacts or {}).items():
            self.contacts.setdefault(key, []).append(_contact_tuple(value))
        for key, value in (necks or {}).items():
            self.necks.setdefault(key, []).append(value)
        for r, b in (balance or {}).items():
            if r not in self.fell_at and b.fell:
                self.fell_at[r] = time
        self.frames += 1
        self.times.append(time)
        for p in self.pair_names:
            self.actual[p].append(actual[p])
            self.target[p].append(target[p])
        self.penetration.append(penetration)
        for k, v in timings_ms.items():
            self.timings.setdefault(k, []).append(v)
        if solved:
            self.solved += 1
        else:
            self.fallback += 1
            self.fallback_times.append(time)
        for r, b in (balance or {}).items():
            self.zmp_margins[r].append(b.zmp_margin_m)
            self.com_margins[r].append(b.com_margin_m)
            self.tilts[r].append(b.tilt_rad)

    def observe_tangles(self, tangles: Mapping[str, np.ndarray]) -> None:
        """Record one frame's writhe of every path pair of every robot pair (P1, P2) and
        track the largest per-frame jump (a pass-through jumps by ≈ 1)."""
        jump = 0.0
        for key, w in tangles.items():
            last = self._last_tangles.get(key)
            if last is None or last.shape != w.shape:
                self._last_tangles[key] = w.copy()
                continue
            jump = max(jump, _largest_change(w, last))  # and w copied into last
        self.max_tangle_jump = max(self.max_tangle_jump, jump)
        self.pass_through_frames += int(jump > WRITHE_JUMP)

    def writhe_series(self, pair: str) -> np.ndarray:
        return np.array([c.writhe for c in self.actual[pair]])

    def pair_summary(self, pair: str, window: tuple[float, float] = (0.0, math.inf)) -> PairSummary:
        """Final and target coordinates, errors, the largest per-frame writhe jump, and the
        errors (and, for a neck-judged pair, the neck hold) over ``window`` [t0, t1] [s]."""
        t0, t1 = window
        errors, neck = self.window_errors(pair, t0, t1), self.neck_summary(pair, t0, t1)
        if not self.actual[pair]:
            return PairSummary(pair, window=errors, neck=neck)
        final, target = self.actual[pair][-1], self.target[pair][-1]
        w = self.writhe_series(pair)
        tw = np.array([c.writhe for c in self.target[pair]])
        return PairSummary(
            pair, target=target, final=final,
            writhe_error=float(abs(final.writhe - target.writhe)),
            center_error=float(max(abs(final.center[0] - target.center[0]), abs(final.center[1] - target.center[1]))),
            density_error=density_error(final.density, target.density),
            max_writhe_jump=float(np.max(np.abs(np.diff(w)))) if len(w) > 1 else 0.0,
            max_abs_writhe=float(np.max(np.abs(w))),
            writhe_error_series_max=float(np.max(np.abs(w - tw))),
            window=errors, neck=neck)

    def window(self, t0: float, t1: float = math.inf) -> np.ndarray:
        """Frame indices with t0 ≤ time ≤ t1 [s] (empty if none is: a run stopped before
        the window has no figures over it, not the last frame's)."""
        t = np.array(self.times)
        return np.flatnonzero((t >= t0 - 1e-9) & (t <= t1 + 1e-9))

    def frames_in_window(self, t0: float, t1: float = math.inf) -> int:
        """How many recorded frames have t0 ≤ time ≤ t1 [s]."""
        return len(self.window(t0, t1))

    def window_errors(self, pair: str, t0: float, t1: float = math.inf) -> WindowErrors | None:
        """Largest coordinate errors of a pair over the frames of [t0, t1] [s], and the
        smallest |w| there (None without frames)."""
        sel = self.window(t0, t1)
        if not len(sel):
            return None
        act = [self.actual[pair][i] for i in sel]
        tgt = [self.target[pair][i] for i in sel]
        w = np.array([c.writhe for c in act])
        center = np.array([c.center for c in act])
        density = np.array([c.density for c in act])
        tw = np.array([c.writhe for c in tgt])
        tc = np.array([c.center for c in tgt])
        td = np.array([c.density for c in tgt])
        return WindowErrors((float(self.times[sel[0]]), float(self.times[sel[-1]])),
                            writhe_error_max=float(np.max(np.abs(w - tw))),
                            center_error_max=float(np.max(np.abs(center - tc))),
                            density_error_max=float(np.max(density_error(density, td))),
                            min_abs_writhe=float(np.min(np.abs(w))))

    def contact_summary(self, key: str, t0: float, t1: float = math.inf,
                        exclude: Sequence[tuple[float, float]] = ()) -> ContactSummary:
        """Contact between a robot pair ``"a-b"`` over [t0, t1] [s] (:class:`ContactSummary`):
        the p95 and the largest of the per-frame means leave out the intervals of
        ``exclude`` ([start, end] [s] each: a push and the :data:`DISTURBANCE_SETTLE_S` after
        it)."""
        series = self.contacts.get(key)
        sel = self.window(t0, t1)
        if not series or not len(sel):  # no frame in it: nothing to tell
            return ContactSummary(force_excluded_s=tuple(exclude))
        count = np.array([series[i][0] for i in sel])
        force = np.array([series[i][1] for i in sel])
        peak = np.array([series[i][2] for i in sel])
        t = np.asarray(self.times)[sel]
        judged = np.ones(len(sel), dtype=bool)
        for a, b in exclude:
            judged &= ~((t >= a - 1e-9) & (t <= b + 1e-9))
        banded = force[judged]  # none left (the pushes and their settling cover the window): not measured
        return ContactSummary(float(np.mean(count > 0)), float(np.mean(force)),
                              float(np.percentile(banded, 95)) if len(banded) else None,
                              float(np.max(banded)) if len(banded) else None, float(np.max(peak)), tuple(exclude))

    def neck_summary(self, pair: str, t0: float, t1: float = math.inf) -> NeckSummary | None:
        """The worst frame of [t0, t1] for a neck hold (see NeckHoldMeter): the lowest wrist
        above the partner's shoulder line [m], the farthest forearm midpoint from its neck
        axis [m], the highest forearm midpoint and the head centre's height [m]; ``held``:
        every frame of the window is a neck hold (None: not measured, or no frame in it)."""
        series = self.necks.get(pair)
        sel = self.window(t0, t1)
        if not series or not len(sel):
            return None
        wrist = np.array([series[i]["wrist_height_m"] for i in sel])
        radius = np.array([series[i]["forearm_radius_m"] for i in sel])
        height = np.array([series[i]["forearm_height_m"] for i in sel])
        head = np.array([series[i]["head_height_m"] for i in sel])
        limit = float(series[0]["neck_radius_m"])  # the meter's radius: the partner's shoulders, the holder's forearm
        held = (wrist.min(axis=1) >= 0.0) & (radius.max(axis=1) <= limit) & (height.max(axis=1) <= head)
        return NeckSummary(float(wrist.min()), float(radius.max()), float(height.max()), float(head.min()),
                           limit, float(np.mean(held)), bool(held.all()))

    def window_max_tilt(self, robot: str, t0: float, t1: float = math.inf) -> float | None:
        """Largest torso tilt [rad] of a Nao over the frames of [t0, t1] [s] (None: not
        measured, or no frame in it)."""
        tilts, sel = self.tilts.get(robot), self.window(t0, t1)
        if not tilts or not len(sel):
            return None
        return float(np.max(np.asarray(tilts)[sel]))

    def tracking_error_max(self, pair: str, start: float) -> float:
        """Largest |w − w_target| [crossings] at frames with time ≥ start."""
        t = np.array(self.times)
        w = self.writhe_series(pair)
        tw = np.array([c.writhe for c in self.target[pair]])
        sel = t >= start - 1e-9
        return float(np.max(np.abs(w[sel] - tw[sel]))) if np.any(sel) else math.nan

    def penetration_summary(self) -> tuple[float, int]:
        """(largest robot–robot penetration [m], frames deeper than 1 mm)."""
        pen = np.asarray(self.penetration) if self.penetration else np.zeros(1)
        return float(np.max(pen)), int(np.sum(pen > 1e-3))

    def timing_summary(self) -> dict[str, TimingStats]:
        """Per timed part, its :class:`~topo_nao.observe.summary.TimingStats` [ms]."""
        return {k: timing_stats(v) for k, v in self.timings.items()}

    def qp_counts(self) -> QpCounts:
        """Frames solved, fallen back on, and the last fallback's time [s]."""
        return QpCounts(self.solved, self.fallback, self.fallback_times[-1] if self.fallback_times else None)
