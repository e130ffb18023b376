"""Scripted footsteps of a controlled Nao (``robots.<r>.steps``, docs/scenarios.md "Footsteps"):
what a robot's steps mean in time — the step timeline, the min-jerk profiles, the swing foot's
path and the CoM target's blend (pure Python) — and the checks of the steps against the rest
of the scenario (:func:`check_steps`). The static gravity torques are
:mod:`topo_nao.control.footsteps`'s; the simulation's :mod:`topo_nao.sim.footsteps` reads and
writes MuJoCo with both.

The recipe (measured in docs/holding.md, "Scripted footsteps"): while a Nao steps its legs are
planned kinematically (the plan's base and joints integrated from the QP's Δq, not read back
from the measured base); a CoM task moves the CoM over the stance sole's centre, 1.5 cm lower;
the swing foot follows a frame task (lift, forward, down to 3 mm below the floor) with its rows
dropped; the servo targets are the plan plus the static gravity torques of the plan's pose over
the servo stiffness, so that the servos' sag does not eat the lift.

Timing of one step (seconds; what the prototype measured as the working "fast" schedule):

======== ======== =================================================================
phase    duration what happens
======== ======== =================================================================
shift    1.0/2.0  the CoM to the stance sole's centre (1.0 s from the middle, 2.0 s
                  from the other sole), 1.5 cm lower on a sequence's first step
settle   0.3      single support is prepared: the swing foot still down (unloaded)
lift     0.3      the swing foot up by ``lift``
forward  0.5      the swing foot ``forward``
hold     0.1      still, in the air
down     0.5      down to PRESS_M below the floor
load     0.3      both feet hard again, the CoM still over the stance sole
======== ======== =================================================================

After the last step of a sequence (steps that follow each other with no gap) the CoM goes
back to the middle and up (``center``, 1.0 s), the robot stands (0.2 s), the gravity
feed-forward fades out (``release``, 0.6 s) and the planning is handed back to the measured
base (the project's dynamic planning). The feed-forward fades in over a sequence's first
0.2 s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from topo_nao.scenario.reader import Problems
from topo_nao.scenario.schema.robots import STEP_FORWARD_MAX_M, RobotConfig

SHIFT_FROM_MIDDLE_S = 1.0
"""The CoM shift onto the stance sole from the middle (a sequence's first step) [s]."""
SHIFT_FROM_SOLE_S = 2.0
"""The CoM shift from one sole onto the other (a later step of a sequence) [s]: measured, a
0.6 s back shift rocks the robot onto the old stance foot."""
SETTLE_S, LIFT_S, FORWARD_S, HOLD_S, DOWN_S, LOAD_S = 0.3, 0.3, 0.5, 0.1, 0.5, 0.3
CENTER_S = 1.0
"""The CoM back to the middle (and up) after a sequence's last step [s]."""
STAND_S = 0.2
"""Standing still before the feed-forward fades out [s]."""
RELEASE_S = 0.6
"""The gravity feed-forward faded out before the planning is handed back [s]."""
FADE_IN_S = 0.2
"""The gravity feed-forward faded in over a sequence's first seconds."""
CROUCH_M = 0.015
"""The CoM height target lowered by this while stepping: the stand keyframe's straight knees
(a singularity) otherwise make the plan chatter at period 2 frames (measured)."""
PRESS_M = 0.003
"""The swing foot's target ends this far below the floor (a firm touch-down)."""
FIRST_START_S = 0.2
"""The default start of a robot's first step [s]."""
MAX_FORWARD_M = STEP_FORWARD_MAX_M
"""The longest step measured safe [m] (3 cm: tilt 0.059 rad, slip 0.6 mm; the declaration's bound)."""

SWING = ("lift", "forward", "hold", "down")
"""The phases in which the swing foot is in the air (its rows dropped)."""
SINGLE_SUPPORT = ("settle", *SWING)
"""The phases on the stance foot alone (its sole the support polygon, all the load on it)."""


def min_jerk(s: float) -> float:
    """The minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ of s clipped to [0, 1] (0 → 0, 1 → 1; zero
    velocity and acceleration at both ends)."""
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class Step:
    """One step: which foot (``left`` / ``right``), how far forward [m] (along the foot's own
    x axis), how high it lifts [m], and when its weight shift starts [s] (None: right after
    the previous step; the first step: FIRST_START_S)."""

    foot: str
    forward: float
    lift: float = 0.012
    start: float | None = None


@dataclass(frozen=True)
class Phase:
    """One segment [t0, t1) of a robot's step timeline.

    Attributes:
        kind: ``lead`` (the feed-forward fading in), ``shift``, ``settle``, ``lift``,
            ``forward``, ``hold``, ``down``, ``load``, ``center``, ``stand``, ``release``.
        step: the index of its step (None for lead, center, stand, release).
        stance, swing: ``left`` / ``right`` (None where there is none).
        sequence: the index of its sequence (steps that follow each other).
        first: a shift from the middle (a sequence's first step; else from the other sole).
    """

    t0: float
    t1: float
    kind: str
    step: int | None = None
    stance: str | None = None
    swing: str | None = None
    sequence: int = 0
    first: bool = False

    def progress(self, t: float) -> float:
        """Where t [s] lies in the phase, 0 to 1."""
        return min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0) if self.t1 > self.t0 else 1.0


def other(foot: str) -> str:
    return "left" if foot == "right" else "right"


def step_duration(first: bool) -> float:
    """A step's duration [s], from its shift to the end of its load."""
    return (SHIFT_FROM_MIDDLE_S if first else SHIFT_FROM_SOLE_S) + SETTLE_S + LIFT_S + FORWARD_S + HOLD_S + DOWN_S + LOAD_S


def sequence_tail() -> float:
    """The time [s] after a sequence's last load until the planning is handed back."""
    return CENTER_S + STAND_S + RELEASE_S


def step_starts(steps: Sequence[Step]) -> list[tuple[float, bool]]:
    """Each step's (start [s], whether it begins a sequence): a step with no start follows
    the previous one (the first at FIRST_START_S); a given start equal to the previous step's
    end (within 1e-6 s) continues the sequence, a later one begins a new one. Overlaps are not
    checked here (:func:`timeline_problems`)."""
    out: list[tuple[float, bool]] = []
    end = None
    for k, step in enumerate(steps):
        if k == 0:
            start = FIRST_START_S if step.start is None else float(step.start)
            first = True
        elif step.start is None or abs(float(step.start) - end) <= 1e-6:
            start, first = end, False
        else:
            start, first = float(step.start), True
        out.append((start, first))
        end = start + step_duration(first)
    return out


def timeline_problems(steps: Sequence[Step], duration: float) -> list[tuple[int, str | None, str]]:
    """(step index, its field at fault or None, problem) of a robot's steps: one that starts before the previous step
    ends, a new sequence that starts before the previous one has handed back, a sequence that
    is not over (handed back) by the end of the run (``duration`` [s])."""
    out = []
    starts = step_starts(steps)
    prev_end = prev_release = None
    for k, (step, (start, first)) in enumerate(zip(steps, starts)):
        if k and step.start is not None:
            given = float(step.start)
            if given < prev_end - 1e-6:
                out.append((k, "start", f"starts at {given:g} s, before steps[{k - 1}] ends ({prev_end:g} s): steps do not "
                               f"overlap (give start {prev_end:g} or none to step on at once)"))
            elif first and given < prev_release - 1e-6:
                out.append((k, "start", f"starts at {given:g} s, while the robot is still coming back to stand after "
                               f"steps[{k - 1}] (until {prev_release:g} s: {sequence_tail():g} s after its end); give "
                               f"start {prev_end:g} (or none) to step on at once, or at least {prev_release:g}"))
        end = start + step_duration(first)
        prev_end, prev_release = end, end + sequence_tail()
    if steps:
        last_end = prev_release
        if last_end > duration + 1e-9:
            out.append((len(steps) - 1, None, f"the robot stands again and hands back at {last_end:g} s, after the end of "
                                        f"the run ({duration:g} s): a step needs {step_duration(True):g} s from the "
                                        f"middle ({step_duration(False):g} s more for each next one) and "
                                        f"{sequence_tail():g} s to come back; make duration at least {last_end:g}"))
    return out


def timeline(steps: Sequence[Step]) -> list[Phase]:
    """The phases of a robot's steps, in time order (gaps between sequences are not phases:
    the robot is planned as usual there)."""
    out: list[Phase] = []
    starts = step_starts(steps)
    seq = -1
    for k, (step, (start, first)) in enumerate(zip(steps, starts)):
        if first:
            if out:  # the previous sequence's tail
                _tail(out, out[-1].t1, seq)
            seq += 1
            out.append(Phase(start, start + FADE_IN_S, "lead", sequence=seq))
        stance, swing = other(step.foot), step.foot
        t = start
        shift = SHIFT_FROM_MIDDLE_S if first else SHIFT_FROM_SOLE_S
        for kind, d in (("shift", shift), ("settle", SETTLE_S), ("lift", LIFT_S), ("forward", FORWARD_S),
                        ("hold", HOLD_S), ("down", DOWN_S), ("load", LOAD_S)):
            out.append(Phase(t, t + d, kind, k, stance, swing, seq, first))
            t += d
    if out:
        _tail(out, out[-1].t1, seq)
    # the lead overlaps the first shift: it is a fade, not a segment of its own
    return out


def _tail(out: list[Phase], t: float, seq: int) -> None:
    last = next(p for p in reversed(out) if p.step is not None)
    for kind, d in (("center", CENTER_S), ("stand", STAND_S), ("release", RELEASE_S)):
        out.append(Phase(t, t + d, kind, None, last.stance, None, seq))
        t += d


def phase_at(phases: Sequence[Phase], t: float) -> Phase | None:
    """The phase (not a lead) that holds t [s], or None (before, between or after the
    sequences)."""
    for p in phases:
        if p.kind != "lead" and p.t0 - 1e-9 <= t < p.t1 - 1e-9:
            return p
    return None


def fade_in(phases: Sequence[Phase], t: float) -> float:
    """The feed-forward's fade-in factor at t: min-jerk 0 → 1 over a sequence's lead."""
    for p in phases:
        if p.kind == "lead" and p.t0 - 1e-9 <= t < p.t1 - 1e-9:
            return min_jerk(p.progress(t))
    return 1.0


def swing_offset(phase: Phase, t: float, forward: float, lift: float, press: float = PRESS_M) -> tuple[float, float]:
    """The swing foot's target (forward [m], up [m]) from where it stood, at t in a swing
    phase: lift min-jerk up, forward min-jerk, hold, then down to ``press`` below the floor."""
    s = min_jerk(phase.progress(t))
    if phase.kind == "lift":
        return 0.0, lift * s
    if phase.kind == "forward":
        return forward * s, lift
    if phase.kind == "hold":
        return forward, lift
    if phase.kind == "down":
        return forward, lift * (1.0 - s) - press * s
    return 0.0, 0.0


def com_progress(phase: Phase, t: float) -> tuple[float, float]:
    """(lateral blend, crouch blend) of the CoM target at t: the lateral blend 0 at the
    starting point of a shift (the middle or the other sole), 1 over the stance sole
    (``center``: from the stance sole, 0, back to the middle, 1); the crouch 0 (standing
    height) to 1 (CROUCH_M lower)."""
    s = min_jerk(phase.progress(t))
    if phase.kind == "shift":
        return s, s if phase.first else 1.0
    if phase.kind == "center":
        return s, 1.0 - s
    if phase.kind in ("stand", "release"):
        return 1.0, 0.0
    return 1.0, 1.0


# ----------------------------------------------------------------------------- the checks


def step_plan(robot: RobotConfig) -> list[Step]:
    """A robot's steps as the timeline takes them."""
    return [Step(s.foot, s.forward, s.lift, s.start) for s in robot.steps]


def stepping_ends(robot: RobotConfig) -> float | None:
    """When the robot's last step sequence hands back [s] (None: no steps)."""
    steps = step_plan(robot)
    if not steps:
        return None
    return timeline(steps)[-1].t1


def duration_problems(robots: Sequence[RobotConfig], duration: float) -> list[str]:
    """A run of ``duration`` [s] that ends before some robot's steps are over (handed back):
    ``"robots.<r>.steps[k]: <problem>"`` per such robot (what ``serve --duration`` checks, as
    :func:`check_steps` does a file's duration)."""
    return [f"robots.{robot.name}.steps[{k}]: {problem}" for robot in robots if robot.steps
            for k, fault, problem in timeline_problems(step_plan(robot), duration) if fault is None]


def check_steps(problems: Problems, robots: Mapping[str, RobotConfig], mode: str | None, duration: float | None,
                constraints, pairs: Sequence, frozen, controller=None) -> None:
    """Each robot's ``steps`` (module docstring); ``pairs``: the valid pairs, ``frozen``: the
    comparison's frozen peer (None), ``controller``: the controller section (None: invalid)."""
    from topo_nao.robots.nao_limits import is_nao

    for name, robot in robots.items():
        approach = getattr(robot, "approach", None)
        if not robot.steps and approach is None:
            continue
        # an approach (topo_nao.scenario.approach) is checked as its two steps whatever their size
        # (their timing does not depend on it): a file's validity does not depend on where the partner stands
        path = f"robots.{name}.approach" if approach is not None else f"robots.{name}.steps"
        if not is_nao(robot.model):
            problems.error(path, f"a {robot.model} has no feet to step with: steps are a Nao's")
            continue
        if not robot.controlled:
            problems.error(path, "the robot is not controlled (controlled: false): its steps are planned by the "
                           "controller; remove them or set controlled: true")
            continue
        if mode == "kinematic":
            problems.error(path, "steps need physics (mode is 'kinematic': with no floor to stand on there is no "
                           "weight to shift); use mode: dynamic")
            continue
        if constraints is not None and not constraints.feet_fixed:
            problems.error(path, "steps need constraints.feet_fixed: true (the feet rows hold the stance foot and "
                           "put the stepping foot down)")
        if controller is not None and controller.upright_weight <= 0.0:
            problems.error(path, "steps need controller.upright_weight > 0: the stepping plan keeps the torso upright "
                           "with 30 times that weight (measured: at 1 times it tilts 0.33 rad)")
        steps = step_plan(robot) if approach is None else [
            Step("right", 0.0, approach.lift, approach.start), Step("left", 0.0, approach.lift)]
        if duration is not None:
            for k, fault, problem in timeline_problems(steps, duration):
                if fault is None:  # past the run's end: the duration's problem (--duration's, given by a flag)
                    problems.error("duration", f"{path}: its two steps: {problem}" if approach is not None
                                   else f"{path}[{k}]: {problem}")
                elif approach is not None:
                    problems.error(path, f"its two steps: {problem}")
                else:
                    problems.error(f"{path}[{k}].{fault}", problem)
        end = timeline(steps)[-1].t1
        for i, pair in enumerate(pairs):
            contact = getattr(pair, "contact", None)
            if contact is None or name not in (pair.paths[0].robot, pair.paths[1].robot):
                continue
            if contact.start < end - 1e-9:
                problems.error(path, f"the robot steps until {end:g} s (its last step, back to standing and the "
                               f"hand-back), after pairs[{i}].contact.start ({contact.start:g} s): a robot of a "
                               f"contact hold steps before the hold closes; start the contact at {end:g} s or later")
        if frozen is not None and frozen.robot == name and frozen.start < end - 1e-9:
            problems.error("comparison.frozen.start", f"{frozen.start:g} s: the frozen peer would freeze {name} while "
                           f"it steps (until {end:g} s); freeze it at {end:g} s or later")
