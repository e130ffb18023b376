"""The checks, against the robots and their models, of what moves or acts over a run
besides the controller: ``targets`` (a controlled robot's site), ``partner_motion``
(joints of robots that are not controlled) and ``disturbances`` (a robot's body; dynamic
mode)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from topo_nao.scenario.reader import Problems
from topo_nao.scenario.robot_config import check_robot_name
from topo_nao.scenario.schema.robots import RobotConfig
from topo_nao.scenario.schema.scenario_file import Disturbance, JointSine, PositionTarget


def check_targets(problems: Problems, entries: Sequence[PositionTarget | None], robots: Mapping[str, RobotConfig],
                  given: tuple) -> list[PositionTarget]:
    """The valid position targets: a site of a controlled robot's skeleton (a robot the
    controller does not move would never follow one)."""
    from topo_nao.robots.trees import TREES

    out = []
    for k, target in enumerate(entries):
        if target is None:
            continue
        where = f"targets[{k}].site"
        robot_name, site = target.site.split("/")
        robot = check_robot_name(problems, robot_name, where, robots, given)
        if robot is None:
            continue
        nodes = TREES[robot.model].nodes
        if site not in nodes:
            problems.error(where, f"unknown site {site!r}; sites: {', '.join(nodes)}")
            continue
        if not robot.controlled:
            problems.error(where, f"robot {robot.name!r} is not controlled; a position target moves a controlled "
                           "robot's site (the controller does not move this one)")
            continue
        out.append(target)
    return out


def check_partner_motion(problems: Problems, entries: Mapping[str, Sequence[JointSine | None]],
                         robots: Mapping[str, RobotConfig], given: tuple,
                         control_dt: float | None = None) -> dict[str, tuple[JointSine, ...]]:
    """Robot → its scripted joint motions: robots that are not controlled, hinge joints of
    their model, not a joint that follows another (the Nao's RHipYawPitch), each period at
    least two control frames (``control_dt`` [s]; None: not checked): the target is set
    once a frame, and a faster sine aliases (one whose period divides control_dt never
    moves the joint)."""
    from topo_nao.robots.catalog import joint_names, joint_ranges
    from topo_nao.robots.nao_limits import COUPLED_JOINTS

    out: dict[str, tuple[JointSine, ...]] = {}
    for robot_name, motions in entries.items():
        path = f"partner_motion.{robot_name}"
        robot = check_robot_name(problems, robot_name, path, robots, given)
        if robot is None:
            continue
        if robot.controlled:
            problems.error(path, "this robot is topology-controlled; scripted motion needs controlled: false")
        valid, hinges = joint_names(robot.model), joint_ranges(robot.model)
        followers = {second: first for first, second in COUPLED_JOINTS.get(robot.model, ())}
        kept = []
        for i, motion in enumerate(motions):
            if motion is None:
                continue
            if control_dt and motion.period < 2 * control_dt * (1 - 1e-9):
                problems.error(f"{path}[{i}].period", f"{motion.period:g} s is shorter than two control frames "
                               f"({2 * control_dt:g} s): the scripted target is set once a frame, so a faster sine "
                               "aliases (a period that divides control_dt never moves the joint)")
            where = f"{path}[{i}].joint"
            if motion.joint not in valid:
                problems.error(where, f"unknown joint {motion.joint!r}; joints: {', '.join(sorted(valid))}")
            elif motion.joint not in hinges:
                problems.error(where, f"{motion.joint} is a ball joint; scripted motion needs a hinge joint")
            elif motion.joint in followers:
                first = followers[motion.joint]
                problems.error(where, f"{motion.joint} follows {first} (one motor drives both); script {first}")
            else:
                kept.append(motion)
        out[robot_name] = tuple(kept)
    return out


def check_motion_scale(problems: Problems, entries: Mapping[str, Mapping[str, float]],
                       motions: Mapping[str, tuple[JointSine, ...]], given_motion: Mapping | None) -> dict[str, dict[str, float]]:
    """``motion_scale``: scripted robot → {group: factor}; each robot must have a
    ``partner_motion`` and each group must be one of its entries' ``group``."""
    out: dict[str, dict[str, float]] = {}
    scripted = list(given_motion) if isinstance(given_motion, Mapping) else []
    for robot_name, groups in entries.items():
        path = f"motion_scale.{robot_name}"
        if robot_name not in scripted:
            problems.error(path, f"no partner_motion for robot {robot_name!r}; robots with one: "
                           f"{', '.join(scripted) or 'none'}")
            continue
        if robot_name not in motions:
            continue  # its partner_motion is reported
        known = sorted({m.group for m in motions[robot_name] if m.group})
        out[robot_name] = {}
        for group, factor in groups.items():
            if group not in known:
                problems.error(f"{path}.{group}", f"no partner_motion.{robot_name} entry has group {group!r}; "
                               f"groups: {', '.join(known) or 'none'}")
                continue
            out[robot_name][group] = factor
    return out


def check_disturbances(problems: Problems, entries: Sequence[Disturbance | None], robots: Mapping[str, RobotConfig],
                       given: tuple, mode: str | None, physics_dt: float | None = None) -> list[Disturbance]:
    """The pushes: dynamic mode only, a body of a robot of the scene, each lasting at least
    one physics step (``physics_dt`` [s]; None: not checked): a push acts for whole steps,
    so a shorter one acted for a whole step or for none, by where it started."""
    from topo_nao.robots.catalog import body_names

    if entries and mode == "kinematic":
        problems.error("disturbances", f"pushes need physics: mode is {mode!r}, use mode: dynamic")
    out = []
    for k, push in enumerate(entries):
        if push is None:
            continue
        if physics_dt and push.duration < physics_dt * (1 - 1e-9):
            problems.error(f"disturbances[{k}].duration", f"{push.duration:g} s is shorter than one physics step "
                           f"({physics_dt:g} s): a push acts for whole steps (this one for a whole step or none, by "
                           "where it starts); give at least physics_dt")
        where = f"disturbances[{k}].body"
        robot_name, body = push.body.split("/")
        robot = check_robot_name(problems, robot_name, where, robots, given)
        if robot is None:
            continue
        valid = body_names(robot.model)
        if body not in valid:
            problems.error(where, f"unknown body {body!r} of model {robot.model}; bodies: {', '.join(sorted(valid))}")
            continue
        out.append(push)
    return out
