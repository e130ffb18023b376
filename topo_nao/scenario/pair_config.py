"""The checks of ``pairs`` that need the robots and their models: each path's robot and
its name in the robot's skeleton, a controlled robot among the two, a contact hold's
holder, partner and body names, the contact holds of one robot pair agreeing on their
shared squeeze; unique pair names. The schedule's own rules (coordinates, order) are
declared with it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from topo_nao.scenario.assembled import PairConfig, PathRef
from topo_nao.scenario.reader import Problems
from topo_nao.scenario.robot_config import check_robot_name
from topo_nao.scenario.schema.pairs import HOLD_BODIES, ContactConfig, PairEntry
from topo_nao.scenario.schema.robots import RobotConfig


def check_pairs(problems: Problems, entries: Sequence[PairEntry | None], robots: Mapping[str, RobotConfig],
                given: tuple, robot_distance: bool | None) -> list[PairConfig]:
    """The valid pairs of ``entries`` (None where a pair was invalid), checked against the
    robots; ``robot_distance``: constraints.robot_distance (None: invalid, not checked)."""
    out: list[PairConfig] = []
    holds: dict[frozenset, tuple] = {}  # robot pair → its first contact hold (k, block, its two robots)
    for k, entry in enumerate(entries):
        if entry is None:
            continue
        path = f"pairs[{k}]"
        paths = [_check_path(problems, text, f"{path}.paths[{i}]", robots, given) for i, text in enumerate(entry.paths)]
        if None not in paths and paths[0].robot == paths[1].robot and \
                set(paths[0].path.split("-")) == set(paths[1].path.split("-")):
            problems.error(f"{path}.paths", "a path cannot be paired with itself")
            paths = [None, None]
        if None not in paths and not any(robots[p.robot].controlled for p in paths):
            owners = dict.fromkeys(p.robot for p in paths)
            whose = (f"both paths are on robot {paths[0].robot!r}, which is not controlled" if len(owners) == 1
                     else f"neither of the paths' robots ({', '.join(map(repr, owners))}) is controlled")
            problems.error(f"{path}.paths", f"{whose}; the controller moves a pair's coordinates through a "
                           "controlled robot's path")
            paths = [None, None]
        contact = entry.contact
        if contact is not None:
            if robot_distance is False:
                problems.error(f"{path}.contact", "a contact hold needs the robot-robot distance rows it closes; "
                               "remove constraints.robot_distance: false or the contact block")
            if None not in paths and contact.bodies is None:  # the holder's model gives the default
                contact = contact.model_copy(update={"bodies": HOLD_BODIES[robots[paths[0].robot].model]})
            if not _check_contact(problems, contact, f"{path}.contact", paths, robots):
                contact = None
        if contact is not None and None not in paths:
            robot_pair = frozenset((paths[0].robot, paths[1].robot))
            if robot_pair in holds:
                _check_shared_squeeze(problems, contact, path, *holds[robot_pair])
            else:
                holds[robot_pair] = (k, contact, (paths[0].robot, paths[1].robot))
        if None in paths or None in entry.schedule or (entry.contact is not None and contact is None):
            continue
        out.append(PairConfig(name=entry.name or f"pair{k}", paths=(paths[0], paths[1]), weight=entry.weight,
                              schedule=tuple(entry.schedule), contact=contact))
    names = [p.name for p in out]
    for dup in dict.fromkeys(n for n in names if names.count(n) > 1):
        problems.error("pairs", f"pair name {dup!r} is used twice; names must be unique")
    return out


def _check_path(problems: Problems, text: str, where: str, robots: Mapping[str, RobotConfig],
                given: tuple) -> PathRef | None:
    from topo_nao.errors import ModelError
    from topo_nao.robots.trees import TREES

    robot_name, path = text.split("/")
    robot = check_robot_name(problems, robot_name, where, robots, given)
    if robot is None:
        return None
    try:
        TREES[robot.model].path(path)
    except (ModelError, KeyError, ValueError) as exc:  # ModelError lists the valid names
        problems.error(where, str(exc))
        return None
    return PathRef(robot_name, path)


def _check_contact(problems: Problems, contact: ContactConfig, path: str, paths: Sequence[PathRef | None],
                   robots: Mapping[str, RobotConfig]) -> bool:
    """Whether a pair's contact block fits its robots: the holder (the first path's robot)
    controlled, the partner another robot, the bodies (held, closed onto, kept clear of) theirs."""
    if None in paths:
        return True  # the paths are reported; the bodies cannot be checked without them
    holder, partner = robots[paths[0].robot], robots[paths[1].robot]
    ok = True
    if holder.name == partner.name:
        problems.error(path, "a contact hold needs the pair's two paths on two different robots")
        ok = False
    elif not holder.controlled:
        problems.error(path, f"the holder {holder.name!r} (the first path's robot) must be controlled")
        ok = False
    for key, robot in (("bodies", holder), ("onto", partner), ("clear", partner)):
        ok &= _check_bodies(problems, getattr(contact, key) or (), f"{path}.{key}", robot)
    return ok


SHARED_BY_A_ROBOT_PAIR = {"force": ("squeeze", "the normal force", "band"),
                          "max_depth": ("squeeze", "the normal force", "depth"),
                          "approach_speed": ("approach", "the distance rows", "speed")}
"""The fields of a contact block the holds of one robot pair share (the controller builds
one squeeze and one approach per robot pair, control/assembly.py): field → (what they
share, what it acts on between the two robots, what the problem line asks to agree)."""


def _check_shared_squeeze(problems: Problems, contact: ContactConfig, path: str, first: int,
                          earlier: ContactConfig, robots: tuple[str, str]) -> None:
    """A contact hold on the two ``robots`` that an earlier pair ``first`` already holds
    with contact (``earlier``): the regulated normal force is the one between the two robots, so both blocks
    give the same force band, max_depth and approach_speed (start and clearance may differ:
    the earliest start and the largest clearance apply)."""
    for key, (shared, acting, what) in SHARED_BY_A_ROBOT_PAIR.items():
        mine, theirs = getattr(contact, key), getattr(earlier, key)
        if mine != theirs:
            show = (lambda v: list(v)) if key == "force" else (lambda v: v)
            problems.error(f"{path}.contact.{key}", f"{show(mine)} differs from pairs[{first}].contact.{key} "
                           f"{show(theirs)}: the contact holds of one robot pair share one {shared} ({acting} "
                           f"between {robots[0]} and {robots[1]}); give them the same {what}")


def _check_bodies(problems: Problems, names: Sequence[str], path: str, robot: RobotConfig) -> bool:
    from topo_nao.robots.catalog import body_names  # the models are loaded only when a file names bodies

    valid = body_names(robot.model)
    unknown = [(i, b) for i, b in enumerate(names) if b not in valid]
    for i, b in unknown:
        problems.error(f"{path}[{i}]", f"unknown body {b!r} of model {robot.model}; bodies: {', '.join(sorted(valid))}")
    return not unknown
