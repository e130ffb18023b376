"""The checks of ``robots.<r>.steps`` (scripted footsteps, :mod:`topo_nao.control.footsteps`)
that need the rest of the scenario: a controlled Nao, physics, the feet rows, the timeline
(no overlap, over by the end of the run), no contact hold and no frozen peer while it steps."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from topo_nao.control import footsteps as fs
from topo_nao.scenario.reader import Problems
from topo_nao.scenario.schema.robots import RobotConfig


def step_plan(robot: RobotConfig) -> list[fs.Step]:
    """A robot's steps as the timeline takes them."""
    return [fs.Step(s.foot, s.forward, s.lift, s.start) for s in robot.steps]


def stepping_ends(robot: RobotConfig) -> float | None:
    """When the robot's last step sequence hands back [s] (None: no steps)."""
    steps = step_plan(robot)
    if not steps:
        return None
    return fs.timeline(steps)[-1].t1


def check_steps(problems: Problems, robots: Mapping[str, RobotConfig], mode: str | None, duration: float | None,
                constraints, pairs: Sequence, frozen) -> None:
    """Each robot's ``steps`` (module docstring); ``pairs``: the valid pairs, ``frozen``: the
    comparison's frozen peer (None)."""
    from topo_nao.robots.nao_limits import is_nao

    for name, robot in robots.items():
        if not robot.steps:
            continue
        path = f"robots.{name}.steps"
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
        steps = step_plan(robot)
        if duration is not None:
            for k, fault, problem in fs.timeline_problems(steps, duration):
                problems.error(f"{path}[{k}]" + (f".{fault}" if fault else ""), problem)
        end = fs.timeline(steps)[-1].t1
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
