"""The checks of ``robots`` that need the robot models (keyframe and joint names, joint
ranges, the Nao's coupled hip joints, proportions of a Nao only), placement relative to
another robot (``place`` → x, y, yaw), and the joint-value and robot-name checks other
sections share."""

from __future__ import annotations

import math
from collections.abc import Mapping

from topo_nao.scenario.reader import Problems
from topo_nao.scenario.schema.bounds import PLACEMENT_M
from topo_nao.scenario.schema.robots import Placement, RobotConfig, RobotEntry


def check_robots(problems: Problems, entries: Mapping[str, RobotEntry | None]) -> tuple[dict[str, RobotConfig],
                                                                                        dict[str, Placement]]:
    """The valid robots of ``entries`` (name → the robot read, None where it was invalid),
    checked against their models and placed; their ``place`` blocks by robot.

    Returns:
        (name → RobotConfig, name → Placement of each robot placed relative to another).
    """
    from topo_nao.robots.catalog import keyframe_names

    bodies: dict[str, RobotEntry] = {}
    for name, entry in entries.items():
        if entry is None:
            continue
        path = f"robots.{name}"
        if entry.keyframe not in keyframe_names(entry.model):
            problems.error(f"{path}.keyframe", f"unknown keyframe {entry.keyframe!r} of model {entry.model}; "
                           f"available: {sorted(keyframe_names(entry.model))}")
        if entry.proportions and entry.model != "nao":
            problems.error(f"{path}.proportions", f"proportions apply to a nao only, not to model {entry.model}")
        joints = check_joint_values(problems, entry.joints, f"{path}.joints", entry.model)
        bodies[name] = entry.model_copy(update={"joints": joints})
    poses = _placements(problems, bodies, tuple(entries))
    robots = {}
    for name, entry in bodies.items():
        if name not in poses:
            continue
        x, y, yaw = poses[name]
        fields = entry.model_dump(exclude={"place", "x", "y", "yaw"})
        if any(step is None for step in fields["steps"]):  # a bad step (reported): none of them is checked further
            fields["steps"] = []
        robots[name] = RobotConfig(name=name, x=x, y=y, yaw=yaw, **fields)
    placed = {name: entry.place for name, entry in bodies.items() if entry.place is not None and name in robots}
    return robots, placed


def _placements(problems: Problems, bodies: Mapping[str, RobotEntry], given: tuple) -> dict[str, tuple]:
    """Robot → (x [m], y [m], yaw [rad]): as given, or from ``place`` (the reference
    robot's root moved by ``distance`` along ``bearing`` in its frame; heading toward the
    reference with ``facing``, else the reference's heading plus ``yaw``)."""
    out: dict[str, tuple] = {}

    def pose(name: str, chain: tuple[str, ...]):
        if name in out:
            return out[name]
        entry = bodies[name]
        place = entry.place
        if place is None:
            out[name] = (entry.x, entry.y, entry.yaw)
            return out[name]
        where = f"robots.{name}.place.relative_to"
        ref = place.relative_to
        if ref == name:
            problems.error(where, "a robot cannot be placed relative to itself")
            return None
        if ref not in given:
            problems.error(where, f"unknown robot {ref!r}; robots: {', '.join(map(str, given))}")
            return None
        if ref in chain:
            problems.error(where, f"{' → '.join(chain + (name, ref))}: placed relative to each other; place one "
                           "of them by x, y and yaw")
            return None
        if ref not in bodies or pose(ref, chain + (name,)) is None:
            return None  # the reference robot is invalid: reported there
        rx, ry, ryaw = out[ref]
        angle = ryaw + place.bearing
        x = rx + place.distance * math.cos(angle)
        y = ry + place.distance * math.sin(angle)
        yaw = math.atan2(ry - y, rx - x) if place.facing else math.remainder(ryaw + place.yaw, 2 * math.pi)
        low, high = PLACEMENT_M["ge"], PLACEMENT_M["le"]
        if not (low <= x <= high and low <= y <= high):
            problems.error(f"robots.{name}.place", f"puts the robot at x = {x:.3g} m, y = {y:.3g} m; allowed: "
                           f"positions in [{low:g}, {high:g}] m")
            return None
        out[name] = (x, y, yaw)
        return out[name]

    for name in bodies:
        pose(name, ())
    return out


def check_joint_values(problems: Problems, values: Mapping[str, float], path: str, model: str | None) -> dict[str, float]:
    """A mapping joint name → value [rad] of a model's 1-dof joints (an unknown name is
    told the joints that take a value), each within the model's joint range.

    Coupled joints (:data:`COUPLED_JOINTS`, the Nao's LHipYawPitch and RHipYawPitch, one
    motor): a value given for one of them is set for both; both given with different
    values is an error.
    """
    from topo_nao.robots.catalog import joint_names, joint_ranges
    from topo_nao.robots.nao_limits import COUPLED_JOINTS

    if model is None:  # the model is already reported as wrong
        return {}
    valid = joint_names(model)
    ranges = joint_ranges(model)
    out: dict[str, float] = {}
    for name, value in values.items():
        where = f"{path}.{name}"
        if name not in valid:
            problems.error(where, f"unknown joint of model {model}; " + (
                f"joints: {', '.join(sorted(ranges))}" if ranges else
                "none takes a value (its joints are ball joints: set the posture with keyframe)"))
            continue
        if name not in ranges:
            problems.error(where, f"a ball joint of model {model}; only hinge joints take a value "
                           "(set the posture with keyframe)")
            continue
        lo, hi = ranges[name]
        if not lo <= value <= hi:
            problems.error(where, f"{value} is out of range; allowed: >= {lo} and <= {hi}")
            continue
        out[name] = value
    for first, second in COUPLED_JOINTS.get(model, ()):
        if first in out and second in out:
            if not math.isclose(out[first], out[second], abs_tol=1e-9):
                problems.error(f"{path}.{second}", f"{out[second]} differs from {first} ({out[first]}); "
                               "one motor drives both: give one of them")
        elif first in out or second in out:
            out[first] = out[second] = out.get(first, out.get(second))
    return out


def check_robot_name(problems: Problems, robot: str, path: str, robots: Mapping[str, RobotConfig],
                     given: tuple) -> RobotConfig | None:
    """The robot named ``robot`` (at ``path``), or None: unknown (one line) or invalid
    (already reported)."""
    if robot in robots:
        return robots[robot]
    if robot not in given:
        problems.error(path, f"unknown robot {robot!r}; robots: {', '.join(map(str, given))}")
    return None
