"""Steps sized to a partner (``robots.<r>.approach``, docs/scenarios.md "Approach"): from the
resolved placements, the forward gap between a robot and the partner it approaches and the
scripted steps (``robots.<r>.steps``) that close it (pure Python), and the checks of an
approach against the rest of the scenario (:func:`check_approaches`).

The forward gap g = (partner's root − robot's root) · (cos yaw, sin yaw) − distance, along the
robot's own heading (the steps go straight ahead; a sideways offset stays as it is). Then:

- g ≤ :data:`~topo_nao.scenario.schema.robots.APPROACH_TOLERANCE_M` (2 mm): no steps; the run
  is exactly the run without the approach;
- g ≤ 3 cm (a step's longest, :data:`~topo_nao.scenario.schema.robots.STEP_FORWARD_MAX_M`):
  two steps, right then left, of g each: both feet land g further forward;
- g > 3 cm: capped, two steps of 3 cm; the partner then stands g − 3 cm further than asked,
  and the run's warnings (metrics.json ``warnings``) say so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from topo_nao.scenario.reader import Problems
from topo_nao.scenario.schema.robots import APPROACH_TOLERANCE_M, STEP_FORWARD_MAX_M, Footstep, RobotConfig


@dataclass(frozen=True)
class ApproachPlan:
    """What an approach resolves to.

    Attributes:
        gap_m: the forward gap g [m] before the steps (negative: the partner is nearer than asked).
        forward_m: how far each of the two steps moves its foot [m] (0: no steps).
        capped: g was over a step's longest (3 cm): the steps are 3 cm each.
    """

    gap_m: float
    forward_m: float
    capped: bool

    @property
    def steps(self) -> list[tuple[str, float]]:
        """(foot, forward [m]) of each step: none, or right then left."""
        return [] if self.forward_m <= 0.0 else [("right", self.forward_m), ("left", self.forward_m)]

    @property
    def left_m(self) -> float:
        """The gap left after the steps [m] (0 unless capped or within the tolerance)."""
        return self.gap_m - self.forward_m if self.forward_m > 0.0 else self.gap_m


def forward_gap(x: float, y: float, yaw: float, px: float, py: float, distance: float) -> float:
    """The partner's root (px, py) ahead of the robot's root (x, y) along its heading yaw,
    less ``distance`` [m]."""
    return (px - x) * math.cos(yaw) + (py - y) * math.sin(yaw) - distance


def plan_approach(gap: float, tolerance: float = APPROACH_TOLERANCE_M,
                  longest: float = STEP_FORWARD_MAX_M) -> ApproachPlan:
    """The steps that close a forward gap ``gap`` [m] (module docstring)."""
    if gap <= tolerance:
        return ApproachPlan(gap, 0.0, False)
    if gap <= longest:
        return ApproachPlan(gap, round(gap, 6), False)  # to the micrometre: the steps a user would write
    return ApproachPlan(gap, longest, True)


def resolve_approach(robot: RobotConfig, partner: RobotConfig) -> ApproachPlan:
    """The plan of ``robot``'s approach toward ``partner`` (both placed)."""
    assert robot.approach is not None
    return plan_approach(forward_gap(robot.x, robot.y, robot.yaw, partner.x, partner.y, robot.approach.distance))


def approach_steps(robot: RobotConfig, plan: ApproachPlan) -> list[Footstep]:
    """The robot's ``steps`` of an approach plan (the first at the approach's start)."""
    a = robot.approach
    return [Footstep(foot=foot, forward=forward, lift=a.lift, start=a.start if k == 0 else None)
            for k, (foot, forward) in enumerate(plan.steps)]


def approach_entry(plan: ApproachPlan, partner: str, distance: float) -> dict:
    """metrics.json ``robots.<r>.approach``: what the approach did."""
    return {"partner": partner, "distance_m": distance, "gap_m": plan.gap_m, "capped": plan.capped,
            "steps": [{"foot": f, "forward_m": d} for f, d in plan.steps], "gap_left_m": plan.left_m}


def approach_warning(name: str, plan: ApproachPlan, partner: str, distance: float) -> str | None:
    """The run's warning of a capped approach (None: not capped)."""
    if not plan.capped:
        return None
    return (f"robots.{name}.approach: the gap to {partner} is {100 * plan.gap_m:.1f} cm, over two steps' reach: the "
            f"steps are capped at {100 * plan.forward_m:g} cm each and {partner} stands "
            f"{100 * (distance + plan.left_m):.1f} cm in front, not {100 * distance:g} cm")


def check_approaches(problems: Problems, robots: Mapping[str, RobotConfig], given: tuple) -> dict[str, RobotConfig]:
    """The robots with each approach resolved into its steps (the robot as it was where it has
    none; an approach with a problem — one line each — is dropped, so that its steps are not
    checked too)."""
    from topo_nao.robots.nao_limits import is_nao

    out = dict(robots)
    for name, robot in robots.items():
        a = robot.approach
        if a is None:
            continue
        path = f"robots.{name}.approach"
        bad = False
        if not is_nao(robot.model):
            problems.error(path, f"a {robot.model} has no feet to step with: an approach is a Nao's")
            bad = True
        elif not robot.controlled:
            problems.error(path, "the robot is not controlled (controlled: false): its approach's steps are "
                           "planned by the controller; remove it or set controlled: true")
            bad = True
        if a.partner == name:
            problems.error(f"{path}.partner", "a robot cannot approach itself")
            bad = True
        elif a.partner not in given:
            problems.error(f"{path}.partner", f"unknown robot {a.partner!r}; robots: {', '.join(map(str, given))}")
            bad = True
        elif a.partner not in robots:
            bad = True  # the partner is invalid: reported there
        if bad:
            out[name] = robot.model_copy(update={"approach": None, "steps": []})
            continue
        plan = resolve_approach(robot, robots[a.partner])
        out[name] = robot.model_copy(update={"steps": approach_steps(robot, plan)})
    return out
