"""Success criteria: one registry that validation and evaluation both read.

A scenario's ``success`` block names criteria and their thresholds. :data:`REGISTRY` holds,
for each name, what it means (``topo-nao validate`` and docs/scenarios.md), how its
threshold is read (``kind``) and how it is judged on a run's ``metrics.json`` content
(``judge``). ``scenario.py`` reads thresholds through it and ``metrics.py`` evaluates
through it, so a new criterion is one entry here. Parameters of other criteria
(``hold_window``, ``tracking_start``) are entries without ``judge``.

The hold criteria judge the hold window (``metrics["pairs"][k]["window"]``: largest errors
and smallest |w| over it); the contact criteria judge ``metrics["contact"]`` of the robot
pairs that hold with contact (every robot pair if no pair has a contact block). A criterion
of the window (``window=True``) is not judged when the window holds fewer than
:data:`MIN_WINDOW_FRAMES` control frames: its entry says so
(``judged: false``, ``note``) and it fails, so the run cannot succeed.

Each criterion prints what it measures (:meth:`Criterion.shown`), e.g.
``contact_force_min: mean 4.22 N ≥ 0.3``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

KINDS = ("flag", "threshold", "time", "window")
"""How a criterion's value is written: ``flag`` true/false; ``threshold`` a number in the
criterion's unit, within its ``bounds`` (the range of what it judges: a share 0–1, ...);
``time`` [s]; ``window`` [t0, t1] [s] (t1 null: the end)."""

MIN_WINDOW_FRAMES = 25
"""Fewest control frames a hold window must hold for its criteria to be judged (0.5 s at 50 Hz)."""

HOLD_ASPECTS = ("writhe", "center", "density", "contact")
"""The parts of a pair's hold the criteria may judge; those no criterion set judges are the
pair's ``not_judged`` (a writhe met with the arm only resting on the partner is a hold
whose center, density and contact nobody looked at)."""

NEEDS = {
    "dynamic": ("dynamic mode only", "a kinematic run has no contacts nor forces (its contact figures are null)"),
    "nao": ("a scene with a Nao only", "it judges Naos, and the scene has none"),
    "controlled_nao": ("a scene with a controlled Nao only", "it judges the controlled Naos, and the scene has none"),
    "nao_pair": ("a pair on two Naos only", "it judges a holder Nao's forearms around a partner Nao's neck, and no "
                 "entry of pairs has its two paths on two Naos"),
    "pair": ("a scenario with a pair only", "it judges the controlled pairs' coordinates, and pairs is empty"),
    "robot_pair": ("a scene with two robots or more only", "it judges the contact between robots, and the scene "
                   "has one"),
    "frozen": ("a scenario with comparison.frozen only", "it judges the run against its frozen peer "
               "(comparison.frozen), and the scenario has none"),
    "joint_space_peer": ("a scenario with the peer joint_space only", "it judges the peer run joint_space "
                         "(comparison.peers.joint_space, or comparison.joint_space's default peer), and the "
                         "scenario has none"),
}
"""What a criterion may need of the scene (:attr:`Criterion.needs`) → (where it applies,
why it cannot be judged elsewhere): validation refuses it where the scene lacks it
(``scenario/parse.py``), with :data:`NEEDS_FIX`'s advice."""

NEEDS_FIX = {"dynamic": "use mode: dynamic or remove it", "frozen": "add comparison.frozen or remove it",
             "joint_space_peer": "add comparison.joint_space or remove it"}
"""What a scenario lacking a need can do besides removing the criterion (others: remove it)."""

WRITHE_LIMIT = 50.0
"""|w| bound of a writhe a scenario targets (a keyframe's writhe; |T_ij| ≤ ½, so |w| ≤ n1·n2 / 2,
and no scenario comes near): a writhe error is at most twice it."""

ANY_AMOUNT = (0.0, 1e6)
"""The range of a threshold whose quantity has no bound of its own (a force, a length)."""

SHARE = (0.0, 1.0, "a share of the hold window's frames, 0–1")
WRITHE_ERROR = (0.0, 2 * WRITHE_LIMIT, "a writhe error |w − w*|, 0–100, as w and w* lie within ±50")
WRITHE_JUMP = (0.0, 2 * WRITHE_LIMIT, "a writhe change |Δw| in one frame, 0–100, as w lies within ±50")
"""(low, high, what) of the thresholds with a range of their own: the share of frames, the
writhe error and jump (one outside can never pass, or never fail)."""

PEER_PENETRATION_LOST_M = 0.01
"""A frozen peer whose penetration exceeds this [m] has lost the hold (it went through)."""


@dataclass(frozen=True)
class Judged:
    """What the criteria read: a run's metrics (``metrics.json`` content), the scenario's
    ``success`` block, the run's per-frame record (``tracking_error_max(pair, start)``,
    ``pair_names``) and the robot pairs ``"a-b"`` whose contact is judged."""

    metrics: Mapping
    success: Mapping
    run: Any
    contact_keys: Sequence[str] = ()
    window_frames: int | None = None
    """Control frames in the hold window (None: not counted, every window criterion judged)."""

    @property
    def windows(self) -> list[Mapping]:
        return [p["window"] for p in self.metrics.get("pairs", []) if p.get("window")]

    def worst(self, key: str, fn=max) -> float:
        """fn of a hold-window figure over every pair (NaN without pairs)."""
        values = [w[key] for w in self.windows if key in w]
        return fn(values) if values else math.nan

    def robots(self, key: str, fn=max, default=0.0):
        return fn((r.get(key, default) for r in self.metrics.get("robots", {}).values()), default=default)

    @property
    def contacts(self) -> list[Mapping]:
        contact = self.metrics.get("contact", {})
        return [contact[k] for k in (self.contact_keys or contact) if k in contact]

    def peer(self, name: str) -> Mapping | None:
        return self.metrics.get("comparison", {}).get(name)


@dataclass(frozen=True)
class Criterion:
    """One success criterion.

    Attributes:
        name: its key in ``success``. description: one line (units in brackets).
        kind: one of :data:`KINDS`.
        judge: (threshold, Judged) → (value, passed); None for a parameter of others.
        window: it judges the hold window (not judged on too short a window).
        measure, unit, op: how its value reads (``mean``, ``N``, ``≥``: ``mean 4.22 N ≥ 0.3``).
        show: (value, threshold) → the line's text, for criteria that do not read as
            ``measure value unit op threshold`` (flags, times).
        judges: which part of a pair's hold it judges (one of :data:`HOLD_ASPECTS`, or
            ``""``): what ``metrics.json`` ``pairs[k].not_judged`` leaves out.
        needs: what the scene must have for it to be judged (keys of :data:`NEEDS`).
        bounds: (low, high) of a ``threshold``: the values the quantity it judges can take
            (a share 0–1, a center error 0–1, a density error 0–π/2, ...); validation
            refuses one outside, naming ``what`` the quantity is.
        what: the quantity in words, with its range (``a share of the hold window's frames, 0–1``).
    """

    name: str
    description: str
    kind: str = "threshold"
    judge: Callable[[Any, Judged], tuple[Any, bool]] | None = None
    window: bool = False
    measure: str = ""
    unit: str = ""
    op: str = "≤"
    show: Callable[[Any, Any], str] | None = None
    judges: str = ""
    needs: tuple[str, ...] = ()
    bounds: tuple[float, float] = ANY_AMOUNT
    what: str = ""

    def shown(self, value: Any, threshold: Any) -> str:
        """What the criterion measured, against its threshold, in words."""
        if self.show is not None:
            return self.show(value, threshold)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return f"nothing to judge (threshold {self.op} {_number(threshold)})"
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.measure} {_number(value)}{unit} {self.op} {_number(threshold)}".strip()


def _number(value: Any) -> str:
    """A value as a person reads it: 4 significant digits, 'none' for None."""
    if value is None:
        return "none"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _show_upright(value, threshold) -> str:
    return ("no robot fell" if value else "a robot fell") + (" (required: no fall)" if threshold else " (not required)")


def _show_neck(value, threshold) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "no neck hold measured"
    return (f"forearms around the neck on {100 * value:.0f} % of the window's frames"
            + (" (required: all)" if threshold else " (not required)"))


def _show_fallback(value, threshold) -> str:
    return (f"no QP fallback (none allowed after {_number(threshold)} s)" if value is None
            else f"last QP fallback at {_number(value)} s (none allowed after {_number(threshold)} s)")


def _at_most(value: float, threshold: float) -> tuple[float, bool]:
    return value, value <= threshold  # NaN (nothing to judge) fails


def _at_least(value: float, threshold: float) -> tuple[float, bool]:
    return value, value >= threshold


def _upright(threshold, j: Judged):
    fell = [r for r, v in j.metrics.get("robots", {}).items() if v.get("fell")]
    return not fell, (not fell) or not threshold


def _neck_hold(threshold, j: Judged):
    necks = [p["neck"] for p in j.metrics.get("pairs", []) if p.get("neck")]
    value = min((n["held_fraction"] for n in necks), default=math.nan)
    return value, bool(necks) and (all(n["held"] for n in necks) or not threshold)


@dataclass(frozen=True)
class NotJudged:
    """What a criterion's judge returns when the run gives it nothing to judge: the
    criterion is ``judged: false`` with this ``note``, and missed (as a window too short)."""

    note: str


SHORT_WINDOW_NOTE = "not judged (window of "
"""How the note of a window criterion not judged on too short a window begins."""

PUSHES_COVER_WINDOW = NotJudged("not judged (every frame of the hold window lies within a push or the 0.5 s after it)")


def _contact(key: str, fn, at: Callable):
    def judge(threshold, j: Judged):
        values = [c[key] for c in j.contacts if c.get(key) is not None]
        if not values and any(c.get("fraction") is not None and c.get("force_excluded_s") for c in j.contacts):
            return PUSHES_COVER_WINDOW  # contact measured, but no frame left outside the pushes to band
        return at(fn(values, default=math.nan), threshold)
    return judge


def _frozen_lost(threshold, j: Judged):
    peer = j.peer("frozen")
    if peer is None:
        return math.nan, False
    value = peer["max_writhe_error"]
    return value, value >= threshold or peer["fell"] or peer["max_penetration_m"] > PEER_PENETRATION_LOST_M


def _controlled(threshold, j: Judged):
    peer = j.peer("controlled")
    return (math.nan, False) if peer is None else _at_most(peer["max_writhe_error"], threshold)


def _joint_space(key: str):
    def judge(threshold, j: Judged):
        peer = j.peer("joint_space")
        return (math.nan, False) if peer is None else _at_least(peer[key], threshold)
    return judge


def _no_fallback_after(threshold, j: Judged):
    qp = j.metrics["qp"]  # after the end of the run it passes as no fallback did (the scenario's warnings say so)
    times = [t for t in (qp["last_fallback_time_s"], (qp.get("later_iterations") or {}).get("last_fallback_time_s"))
             if t is not None]  # a frame's first solve, and a kinematic frame's later ones
    last = max(times, default=None)
    return last, last is None or last < threshold


def _tracking(threshold, j: Judged):
    start = float(j.success.get("tracking_start", 0.0))
    return _at_most(max((j.run.tracking_error_max(p, start) for p in j.run.pair_names), default=math.nan), threshold)


def _registry(*criteria: Criterion) -> dict[str, Criterion]:
    return {c.name: c for c in criteria}


REGISTRY: dict[str, Criterion] = _registry(
    Criterion("upright", "true: no robot falls (torso 25 % below its start, or tilted more than 0.35 rad)",
              "flag", _upright, show=_show_upright, needs=("nao",)),
    Criterion("holder_tilt_max_rad", "largest torso tilt [rad] over the hold window allowed, every controlled "
              "Nao and every Nao that holds with contact, whoever moves it (a holder reaches with its arms, it "
              "does not lean on its partner)",
              judge=lambda t, j: _at_most(max((r["window_max_tilt_rad"] for r in j.metrics.get("robots", {}).values()
                                               if (r.get("controlled") or r.get("holds"))
                                               and r.get("window_max_tilt_rad") is not None),
                                              default=math.nan), t), window=True, measure="largest tilt", unit="rad",
              needs=("controlled_nao",),
              bounds=(0.0, math.pi), what="a torso tilt from upright [rad], 0–π"),
    Criterion("max_foot_slip_m", "largest horizontal foot displacement [m] allowed, every Nao (a stepping Nao's, "
              "robots.<r>.steps, from its planned footholds)",
              judge=lambda t, j: _at_most(j.robots("max_foot_slip_m"), t), measure="largest", unit="m", needs=("nao",),
              what="a distance [m]"),
    Criterion("max_penetration_m", "largest robot–robot penetration depth [m] allowed",
              judge=lambda t, j: _at_most(j.metrics["max_penetration_m"], t), measure="largest", unit="m",
              what="a penetration depth [m]"),
    Criterion("max_self_penetration_m", "largest penetration [m] of a Nao's limbs into its own body allowed",
              judge=lambda t, j: _at_most(j.robots("max_self_penetration_m"), t), measure="largest", unit="m",
              needs=("nao",),
              what="a penetration depth [m]"),
    Criterion("hold_window", "[t0, t1] [s]: the window the hold criteria judge (default: the last schedule "
              "keyframe + 1 s to the end; t1 null: the end)", "window"),
    Criterion("writhe_error_max", "largest |w − w_target| over the hold window allowed, every pair",
              judge=lambda t, j: _at_most(j.worst("writhe_error_max"), t), window=True, measure="largest", judges="writhe",
              needs=("pair",),
              bounds=WRITHE_ERROR[:2], what=WRITHE_ERROR[2]),
    Criterion("center_error_max", "largest |c − c_target| (max of both components) over the hold window "
              "allowed, every pair", judge=lambda t, j: _at_most(j.worst("center_error_max"), t), window=True,
              measure="largest", judges="center", needs=("pair",),
              bounds=(0.0, 1.0), what="a center error, 0–1, as c lies in [0, 1]²"),
    Criterion("density_error_max", "largest |d − d_target| [rad] (modulo π, as the density is defined: at most π/2) over "
              "the hold window allowed, every pair",
              judge=lambda t, j: _at_most(j.worst("density_error_max"), t), window=True, measure="largest",
              unit="rad", judges="density", needs=("pair",),
              bounds=(0.0, math.pi / 2), what="a density error [rad] modulo π, 0–π/2"),
    Criterion("writhe_min_abs", "smallest |w| over the hold window required, every pair",
              judge=lambda t, j: _at_least(j.worst("min_abs_writhe", min), t), window=True, measure="smallest |w|",
              op="≥", judges="writhe", needs=("pair",),
              bounds=(0.0, WRITHE_LIMIT), what="a writhe |w|, 0–50"),
    Criterion("contact_fraction_min", "share of the hold window's frames with contact between the robots "
              "of every pair with a contact block (every robot pair when no pair has one), at least",
              judge=_contact("fraction", min, _at_least),
              window=True, measure="share of frames", op="≥", judges="contact", needs=("dynamic", "robot_pair"),
              bounds=SHARE[:2], what=SHARE[2]),
    Criterion("contact_force_min", "mean normal force [N] between them over the hold window, at least",
              judge=_contact("mean_force_n", min, _at_least), window=True, measure="mean", unit="N", op="≥", judges="contact",
              needs=("dynamic", "robot_pair"),
              what="a force [N]"),
    Criterion("contact_force_max", "mean normal force [N] between them over the hold window, at most",
              judge=_contact("mean_force_n", max, _at_most), window=True, measure="mean", unit="N", judges="contact",
              needs=("dynamic", "robot_pair"),
              what="a force [N]"),
    Criterion("contact_p95_force_max", "95th percentile of the per-frame mean normal force [N] between them "
              "over the hold window (leaving out each push and 0.5 s after it), at most (a band's top + 1 N)",
              judge=_contact("p95_force_n", max, _at_most), window=True, measure="p95 of frame means", unit="N",
              judges="contact", needs=("dynamic", "robot_pair"),
              what="a force [N]"),
    Criterion("contact_peak_force_max", "largest per-frame mean normal force [N] between them over the hold "
              "window (leaving out each push and 0.5 s after it), at most (2 × a band's top)",
              judge=_contact("frame_peak_force_n", max, _at_most), window=True, measure="largest frame mean",
              unit="N", judges="contact", needs=("dynamic", "robot_pair"),
              what="a force [N]"),
    Criterion("neck_hold", "true: every pair's holder has its forearms around the partner's neck over the "
              "whole hold window (see docs/scenarios.md for the geometry)", "flag", _neck_hold, window=True,
              show=_show_neck, needs=("nao_pair",)),
    Criterion("max_writhe_jump", "largest per-frame |Δw| of a controlled pair allowed (a pass-through "
              "jumps by ≈ 1)", judge=lambda t, j: _at_most(max(
                  (p["max_writhe_jump"] for p in j.metrics.get("pairs", []) if "max_writhe_jump" in p),
                  default=math.nan), t), measure="largest |Δw|", needs=("pair",),
              bounds=WRITHE_JUMP[:2], what=WRITHE_JUMP[2]),
    Criterion("max_tangle_jump", "largest per-frame |Δw| allowed over all path pairs of the two robots",
              judge=lambda t, j: _at_most(j.metrics["max_tangle_jump"], t), measure="largest |Δw|",
              bounds=WRITHE_JUMP[:2], what=WRITHE_JUMP[2]),
    Criterion("no_fallback_after", "no QP fallback after this time [s]", "time", _no_fallback_after,
              show=_show_fallback),
    Criterion("tracking_writhe_error_max", "|w − w_target| allowed at every frame after tracking_start",
              judge=_tracking, measure="largest", judges="writhe", needs=("pair",),
              bounds=WRITHE_ERROR[:2], what=WRITHE_ERROR[2]),
    Criterion("tracking_start", "time [s] from which tracking_writhe_error_max applies", "time"),
    Criterion("joint_space_min_penetration_m", "comparison: the joint-space run must penetrate at least "
              "this [m]", judge=_joint_space("max_penetration_m"), measure="joint-space peer's largest", unit="m",
              op="≥", needs=("joint_space_peer",),
              what="a penetration depth [m]"),
    Criterion("joint_space_min_tangle_jump", "comparison: the joint-space run must jump at least this in "
              "writhe", judge=_joint_space("max_tangle_jump"), measure="joint-space peer's largest |Δw|", op="≥",
              needs=("joint_space_peer",),
              bounds=WRITHE_JUMP[:2], what=WRITHE_JUMP[2]),
    Criterion("frozen_min_writhe_error", "comparison: the frozen peer's largest writhe error after the "
              "freeze must be at least this (or the peer fell, or penetrated more than 1 cm)",
              judge=_frozen_lost, measure="frozen peer's largest writhe error", op="≥", needs=("frozen",),
              bounds=WRITHE_ERROR[:2], what=WRITHE_ERROR[2]),
    Criterion("controlled_writhe_error_max", "comparison: the main run's largest writhe error after the "
              "freeze, at most", judge=_controlled, measure="largest writhe error after the freeze", judges="writhe",
              needs=("frozen",),
              bounds=WRITHE_ERROR[:2], what=WRITHE_ERROR[2]),
)
"""Every criterion a scenario's ``success`` block may set, by name."""

COMPARISON_CRITERIA = tuple(name for name, c in REGISTRY.items() if {"frozen", "joint_space_peer"} & set(c.needs))
"""The criteria that judge a run against its peers (the frozen peer, the joint-space line):
a peer run, made from the scenario without its comparison, is not judged by them."""

DYNAMIC_ONLY = tuple(name for name, c in REGISTRY.items() if "dynamic" in c.needs)
"""The criteria only a dynamic run judges (the contact criteria): a scenario run kinematic
leaves them out (overrides ``success.<name>: None``)."""


def asks_something(name: str, threshold: Any) -> bool:
    """Whether ``success.<name>: threshold`` is a criterion: not a parameter of others
    (``hold_window``, ``tracking_start``), nor a flag set false (``upright: false`` asks
    nothing: it counted as a criterion met, so a file with it alone 'succeeded')."""
    criterion = REGISTRY.get(name)
    return criterion is not None and criterion.judge is not None and not (criterion.kind == "flag"
                                                                           and threshold is False)


def evaluate(success: Mapping[str, Any], judged: Judged) -> dict[str, dict]:
    """name → {"value", "threshold", "passed"} for every criterion ``success`` sets
    (:func:`asks_something`: parameters such as ``hold_window`` and flags set false are
    left out)."""
    out = {}
    short = judged.window_frames is not None and judged.window_frames < MIN_WINDOW_FRAMES
    for name, threshold in success.items():
        criterion = REGISTRY.get(name)
        if not asks_something(name, threshold):
            continue
        if criterion.window and short:
            out[name] = {"value": None, "threshold": threshold, "passed": False, "judged": False,
                         "note": f"{SHORT_WINDOW_NOTE}{judged.window_frames} frames)"}
            continue
        result = criterion.judge(threshold, judged)
        if isinstance(result, NotJudged):
            out[name] = {"value": None, "threshold": threshold, "passed": False, "judged": False, "note": result.note}
            continue
        value, passed = result
        out[name] = {"value": value, "threshold": threshold, "passed": bool(passed)}
    return out


def not_judged(success: Mapping[str, Any], pair_robots: Sequence[str], contact_keys: Sequence[str]) -> list[str]:
    """The :data:`HOLD_ASPECTS` of a pair (its robot pair ``"a-b"``) that no criterion of
    ``success`` judges; contact criteria judge the pairs in ``contact_keys`` (every pair
    when that is empty)."""
    judged = set()
    for name in success:
        criterion = REGISTRY.get(name)
        if criterion is None or not criterion.judges:
            continue
        if criterion.judges == "contact" and contact_keys and pair_robots not in contact_keys:
            continue
        judged.add(criterion.judges)
    return [aspect for aspect in HOLD_ASPECTS if aspect not in judged]


def missed_hold_criteria(criteria: Mapping[str, Mapping]) -> list[str]:
    """The criteria of a run's ``criteria`` (metrics.json form) that judge a pair's hold over
    the hold window (a part of :data:`HOLD_ASPECTS`, or ``neck_hold``), were judged and were
    missed: when there is one, each pair gets its stall diagnosis and ``warnings`` says what
    held the hold back (:func:`topo_nao.observe.results.stall_warnings`)."""
    return [name for name, c in criteria.items()
            if name in REGISTRY and REGISTRY[name].window and (REGISTRY[name].judges or name == "neck_hold")
            and not c["passed"] and c.get("judged", True)]


def evaluate_criteria(success: Mapping[str, float | bool], metrics: Mapping, run,
                      contact_keys: Sequence[str] = (), window_frames: int | None = None) -> dict[str, dict]:
    """Evaluate a scenario's success criteria on a run's metrics (the registry of
    :mod:`topo_nao.observe.criteria`). ``run``: what the per-frame criteria read besides the
    metrics, ``pair_names`` and ``tracking_error_max(pair, start)`` (a
    :class:`~topo_nao.observe.observer.RunSummary`, or the :class:`RunMetrics` record itself).

    The coordinate criteria judge the hold window (``metrics["pairs"][k]["window"]``), the
    contact criteria ``metrics["contact"]`` of the robot pairs in ``contact_keys`` (those of
    the pairs with a contact block; every robot pair if none has one).

    ``window_frames``: the control frames of the hold window; with fewer than
    MIN_WINDOW_FRAMES the window criteria are not judged (and fail).

    Returns:
        name → {"value", "threshold", "passed"} for every criterion the scenario sets (and
        ``judged: false`` with a ``note`` for one not judged).
    """
    return evaluate(success, Judged(metrics, success, run, tuple(contact_keys), window_frames))
