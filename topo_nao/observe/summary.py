"""A run's results, typed: per pair, per robot, per robot pair's contact, timings, QP
counts (the parts of the observer's :class:`~topo_nao.observe.observer.RunSummary`),
kept as dataclasses up to the one function that writes metrics.json
(:func:`topo_nao.observe.results.run_metrics`), which turns each into its JSON form with
``as_dict`` (the keys metrics.json has always had)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from topo_nao.topology import TopologyCoordinates


def coordinates_dict(c: TopologyCoordinates) -> dict[str, float | list[float]]:
    """Topology coordinates in metrics.json's form: {writhe, center [c1, c2], density}."""
    return {"writhe": float(c.writhe), "center": [float(c.center[0]), float(c.center[1])],
            "density": float(c.density)}


@dataclass(frozen=True)
class WindowErrors:
    """A pair's largest coordinate errors over a time window, and its smallest |w| there.

    Attributes:
        window_s: (first, last) frame time in the window [s]. writhe_error_max: max |w − w*|.
        center_error_max: max |c − c*| of either component. density_error_max: max |d − d*|
        [rad]. min_abs_writhe: min |w|.
    """

    window_s: tuple[float, float]
    writhe_error_max: float
    center_error_max: float
    density_error_max: float
    min_abs_writhe: float

    def as_dict(self) -> dict:
        return {"window_s": list(self.window_s), "writhe_error_max": self.writhe_error_max,
                "center_error_max": self.center_error_max, "density_error_max": self.density_error_max,
                "min_abs_writhe": self.min_abs_writhe}


@dataclass(frozen=True)
class NeckSummary:
    """The worst frame of a window for a neck hold (:class:`~topo_nao.observe.neck.NeckHoldMeter`)
    [m]: the lowest wrist above the partner's shoulder line, the farthest forearm midpoint
    from its neck axis, the highest forearm midpoint, the head centre's height; the radius
    judged; the share of frames that are a neck hold, and whether every one is."""

    min_wrist_height_m: float
    max_forearm_radius_m: float
    max_forearm_height_m: float
    head_height_m: float
    neck_radius_m: float
    held_fraction: float
    held: bool

    def as_dict(self) -> dict:
        return {"min_wrist_height_m": self.min_wrist_height_m, "max_forearm_radius_m": self.max_forearm_radius_m,
                "max_forearm_height_m": self.max_forearm_height_m, "head_height_m": self.head_height_m,
                "neck_radius_m": self.neck_radius_m, "held_fraction": self.held_fraction, "held": self.held}


@dataclass(frozen=True)
class PairSummary:
    """One controlled pair over a run (``metrics.json`` ``pairs[k]``); every figure None
    when no frame was observed.

    Attributes:
        name: the pair. target, final: the last frame's target and measured coordinates.
        writhe_error, center_error, density_error: their differences at the last frame.
        max_writhe_jump: largest per-frame |Δw|. max_abs_writhe: largest |w|.
        writhe_error_series_max: largest |w − w*| over the run.
        window: the hold window's errors (None without frames). neck: the neck hold over
            the hold window, for a pair of two Naos (else None).
    """

    name: str
    target: TopologyCoordinates | None = None
    final: TopologyCoordinates | None = None
    writhe_error: float | None = None
    center_error: float | None = None
    density_error: float | None = None
    max_writhe_jump: float | None = None
    max_abs_writhe: float | None = None
    writhe_error_series_max: float | None = None
    window: WindowErrors | None = None
    neck: NeckSummary | None = None

    def as_dict(self) -> dict:
        out: dict = {"name": self.name}
        if self.final is not None:
            out |= {"target": coordinates_dict(self.target), "final": coordinates_dict(self.final),
                    "writhe_error": self.writhe_error, "center_error": self.center_error,
                    "density_error": self.density_error, "max_writhe_jump": self.max_writhe_jump,
                    "max_abs_writhe": self.max_abs_writhe, "writhe_error_series_max": self.writhe_error_series_max}
        out["window"] = self.window.as_dict() if self.window is not None else {}
        if self.neck is not None:
            out["neck"] = self.neck.as_dict()
        return out


@dataclass(frozen=True)
class ContactSummary:
    """Contact between a robot pair over a window (``metrics.json`` ``contact.<a-b>``):
    ``fraction`` of frames with at least one contact; ``mean_force_n``, the mean of the
    frames' mean normal force [N] (frames without contact count 0 N); ``p95_force_n`` and
    ``frame_peak_force_n``, the 95th percentile and the largest per-frame mean [N] over the
    window without the intervals ``force_excluded_s`` (each push and 0.5 s after it, which
    the hold must absorb); ``max_force_n``, the largest single physics step [N]. Each None
    when not measured: a kinematic run (no contacts nor forces), a window without frames;
    the p95 and the frame peak also when the pushes' intervals cover the whole window."""

    fraction: float | None = None
    mean_force_n: float | None = None
    p95_force_n: float | None = None
    frame_peak_force_n: float | None = None
    max_force_n: float | None = None
    force_excluded_s: tuple[tuple[float, float], ...] = ()

    def as_dict(self) -> dict:
        out = {"fraction": self.fraction, "mean_force_n": self.mean_force_n, "p95_force_n": self.p95_force_n,
               "frame_peak_force_n": self.frame_peak_force_n, "max_force_n": self.max_force_n}
        if self.force_excluded_s:
            out["force_excluded_s"] = [[float(a), float(b)] for a, b in self.force_excluded_s]
        return out


@dataclass(frozen=True)
class TimingStats:
    """Median, 95th percentile and maximum of a per-frame time [ms] (NaN without frames)."""

    median: float = math.nan
    p95: float = math.nan
    max: float = math.nan

    def as_dict(self) -> dict:
        return {"median": self.median, "p95": self.p95, "max": self.max}


@dataclass(frozen=True)
class QpCounts:
    """Frames the QP solved and fell back on, and the time of the last fallback [s] (or None)."""

    solved: int
    fallback: int
    last_fallback_time_s: float | None

    def as_dict(self) -> dict:
        return {"solved": self.solved, "fallback": self.fallback, "last_fallback_time_s": self.last_fallback_time_s}


@dataclass(frozen=True)
class RobotSummary:
    """How one robot fared (``metrics.json`` ``robots.<name>``); the balance figures are
    None for a robot without balance meters (not a Nao). ``window_max_tilt_rad``: its
    largest torso tilt over the hold window; ``controlled``: the controller moves it;
    ``holds``: it holds a partner with contact (the first path's robot of a pair with a
    ``contact`` block), whoever moves it (the controller, a NAOqi client, a replay);
    ``reach_limits`` (a holder): what bounded its reach over the window
    (:meth:`~topo_nao.observe.meters.ReachMeter.shares`)."""

    fell: bool
    min_torso_height_m: float | None = None
    max_tilt_rad: float | None = None
    max_foot_slip_m: float | None = None
    max_self_penetration_m: float | None = None
    min_com_margin_m: float | None = None
    min_zmp_margin_m: float | None = None
    measured: bool = False
    window_max_tilt_rad: float | None = None
    controlled: bool = False
    holds: bool = False
    reach_limits: dict | None = None
    footholds: dict | None = None
    """A stepping Nao (``robots.<r>.steps``): per sole site, its planned foothold after the
    steps (``planned_m``), where the foot is at the end (``final_m``), the distance between them
    (``offset_m``), how far the steps moved the foothold over the record (``stepped_m``) and the
    foot's highest lift above where it started while it swung (``max_lift_m``); ``stopped_s``
    when a fall stopped the robot's steps."""

    def as_dict(self) -> dict:
        if not self.measured:
            return {"fell": self.fell, "controlled": self.controlled, "holds": self.holds}
        return {"fell": self.fell, "controlled": self.controlled, "holds": self.holds, "min_torso_height_m": self.min_torso_height_m,
                "max_tilt_rad": self.max_tilt_rad, "window_max_tilt_rad": self.window_max_tilt_rad,
                "max_foot_slip_m": self.max_foot_slip_m, "max_self_penetration_m": self.max_self_penetration_m,
                "min_com_margin_m": self.min_com_margin_m, "min_zmp_margin_m": self.min_zmp_margin_m,
                **({"reach_limits": self.reach_limits} if self.reach_limits is not None else {}),
                **({"footholds": self.footholds} if self.footholds is not None else {})}
