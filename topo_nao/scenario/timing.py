"""What a scenario's times mean for a run: how many control frames its hold window holds,
and which of its timed parts start only after the run has ended.

A hold is judged over a window, not on a frame: criteria of the hold window judged over
fewer than :data:`MIN_WINDOW_FRAMES` control frames are reported as not judged and the
run cannot succeed; an explicit ``success.hold_window`` that short is refused. A contact
block, push, frozen peer, partner motion, position target or schedule keyframe that starts
at or after the end of the run would do nothing: it is said, in ``validate`` and in the
run's warnings, instead of being dropped in silence.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from topo_nao.observe.criteria import MIN_WINDOW_FRAMES, REGISTRY

if TYPE_CHECKING:
    from topo_nao.scenario.assembled import Scenario

__all__ = ["MIN_WINDOW_FRAMES", "frames_in", "hold_window_frames", "short_window_line",
           "timing_warnings"]

_EPS = 1e-9


def frames_in(t0: float, t1: float, duration: float, control_dt: float) -> int:
    """Control frames of a run (at times k·control_dt, k = 0 … round(duration/control_dt))
    with t0 ≤ t ≤ t1 [s]."""
    last = round(duration / control_dt)
    first = max(0, math.ceil((t0 - _EPS) / control_dt))
    end = min(last, math.floor((t1 + _EPS) / control_dt))
    return max(0, end - first + 1)


def hold_window_frames(scenario: Scenario) -> int:
    """Control frames in the scenario's hold window (:meth:`Scenario.hold_window`)."""
    t0, t1 = scenario.hold_window()
    return frames_in(t0, t1, scenario.duration, scenario.control_dt)


def short_window_line(t0: float, t1: float, frames: int, control_dt: float) -> str:
    """The sentence that says a hold window is too short to judge."""
    return (f"the hold window {t0:g}-{t1:g} s holds {frames} control frame(s), fewer than {MIN_WINDOW_FRAMES} "
            f"({MIN_WINDOW_FRAMES * control_dt:g} s): its hold criteria are not judged and the run cannot succeed "
            "(lengthen the run, or set success.hold_window)")


def _judges_the_window(scenario: Scenario) -> bool:
    return any(getattr(REGISTRY.get(name), "window", False) for name in scenario.success)


def approach_warnings(scenario: Scenario) -> list[str]:
    """One line per approach (``robots.<r>.approach``) capped at two 3 cm steps."""
    from topo_nao.scenario.approach import approach_warning, resolve_approach

    out = []
    for robot in scenario.robots:
        a = getattr(robot, "approach", None)
        if a is not None:
            line = approach_warning(robot.name, resolve_approach(robot, scenario.robot(a.partner)), a.partner,
                                    a.distance)
            if line:
                out.append(line)
    return out


def timing_warnings(scenario: Scenario) -> list[str]:
    """One line per part of the scenario whose time means it will not act or not be judged:
    a hold window too short for the criteria that judge it, and anything timed that starts
    at or after the end of the run."""
    sc, end = scenario, scenario.duration
    out = approach_warnings(sc)
    if _judges_the_window(sc):
        t0, t1 = sc.hold_window()
        n = frames_in(t0, t1, sc.duration, sc.control_dt)
        if n < MIN_WINDOW_FRAMES:
            out.append(short_window_line(t0, t1, n, sc.control_dt))
        given = sc.success.get("hold_window")
        if given is not None and given[1] is not None and given[1] > end + _EPS:
            out.append(f"success.hold_window ends at {given[1]:g} s, after the end of the run ({end:g} s): the hold "
                       f"is judged to the end, over [{t0:g}, {end:g}] s")

    after = sc.success.get("no_fallback_after")
    if after is not None and after > end + _EPS:
        out.append(f"success.no_fallback_after is {after:g} s, after the end of the run ({end:g} s): no frame "
                   "comes after it, so it passes whatever the QP does")

    def late(field: str, start: float) -> None:
        if start >= end - _EPS:
            out.append(f"{field} starts at {start:g} s, at or after the end of the run ({end:g} s): it does nothing")

    for k, pair in enumerate(sc.pairs):
        if pair.contact is not None:
            late(f"pairs[{k}].contact", pair.contact.start)
        for i, key in enumerate(pair.schedule):
            if key.time > end + _EPS:
                out.append(f"pairs[{k}].schedule[{i}] is at {key.time:g} s, after the end of the run ({end:g} s): "
                           "its target is never reached")
    for k, push in enumerate(sc.disturbances):
        late(f"disturbances[{k}]", push.start)
    if sc.frozen is not None:
        late("comparison.frozen", sc.frozen.start)
    for k, target in enumerate(sc.targets):
        late(f"targets[{k}]", target.start)
    for robot, motions in sc.partner_motion.items():
        for k, motion in enumerate(motions):
            late(f"partner_motion.{robot}[{k}]", motion.start)
    return out
