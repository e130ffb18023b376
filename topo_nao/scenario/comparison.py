"""Reading ``comparison``: the joint-space line, the frozen peer, the peers and their
field-path overrides (set on raw data by :func:`topo_nao.scenario.reader.set_field`)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from topo_nao.scenario.reader import FieldReader, join_path, parse_field_path, show_value
from topo_nao.scenario.robot_config import read_joint_values, read_robot_name
from topo_nao.scenario.schema import (
    FrozenComparison,
    JointSpaceComparison,
    PEER_LINES,
    RobotConfig,
    TIME_S,
)


def read_comparison(r: FieldReader, node: Any, robots: dict[str, RobotConfig], joint_names):
    if node is None:
        return None
    node = r.mapping(node, "comparison", ["joint_space", "frozen", "peers", "main"])
    if node is None or "joint_space" not in node:
        return None
    path = "comparison.joint_space"
    js = r.mapping(node.get("joint_space"), path, ["robot", "to", "start", "end"], ("robot", "to", "end"))
    if js is None:
        return None
    robot = read_robot_name(r, js, path, robots)
    to = read_joint_values(r, js.get("to"), join_path(path, "to"), robots[robot].model if robot else None, joint_names)
    start = r.number(js, "start", path, 0.0, **TIME_S)
    end = r.number(js, "end", path, None, **TIME_S)
    if start is not None and end is not None and end <= start:
        r.error(join_path(path, "end"), f"{end} must be after start ({start})")
    if None in (robot, start, end):
        return None
    return JointSpaceComparison(robot=robot, to=to, start=start, end=end)


def read_frozen(r: FieldReader, node: Any, robots: dict[str, RobotConfig], mode: str | None, duration):
    """``comparison.frozen``: {robot, start} (see FrozenComparison)."""
    if not isinstance(node, Mapping) or "frozen" not in node:
        return None
    path = "comparison.frozen"
    fz = r.mapping(node["frozen"], path, ["robot", "start"], ("robot", "start"))
    if fz is None:
        return None
    robot = read_robot_name(r, fz, path, robots)
    if robot is not None and not robots[robot].controlled:
        r.error(join_path(path, "robot"), f"robot {robot!r} is not controlled; only a controlled robot can be frozen")
        robot = None
    start = r.number(fz, "start", path, None, low=0.0)
    if start is not None and duration is not None and start >= duration:
        r.error(join_path(path, "start"), f"{start} is not before the end of the run ({duration})")
    if mode == "kinematic":
        r.error(path, "a frozen peer needs the physics: mode must be dynamic")
    if None in (robot, start):
        return None
    return FrozenComparison(robot=robot, start=start)


def read_peer_specs(r: FieldReader, node: Any, comparison, mode: str):
    """(name, line, overrides) of ``comparison.peers`` and the main run's label.

    Without ``peers``, a scenario with ``comparison.joint_space`` has one peer,
    ``joint_space`` (the raw line), as before peers existed."""
    if not isinstance(node, Mapping):
        return [], "topology"
    main = node.get("main", "topology")
    if not isinstance(main, str) or not re.fullmatch(r"[A-Za-z0-9_]+", main):
        r.error("comparison.main", f"expected a name (letters, digits, _), got {show_value(main)}")
        main = "topology"
    peers_node = node.get("peers")
    if peers_node is None:
        return ([("joint_space", "raw", [])] if comparison is not None else []), main
    if not isinstance(peers_node, Mapping) or not peers_node:
        r.error("comparison.peers", f"expected a mapping peer name → {{line, overrides}}, got {show_value(peers_node)}")
        return [], main
    out = []
    for peer_name, spec in peers_node.items():
        path = f"comparison.peers.{peer_name}"
        if not isinstance(peer_name, str) or not re.fullmatch(r"[A-Za-z0-9_]+", peer_name) or peer_name == main:
            r.error(path, f"a peer needs a name of letters, digits and _ other than the main run's ({main!r})")
            continue
        spec = r.mapping(spec, path, ["line", "overrides"])
        if spec is None:
            continue
        line = r.string(spec, "line", path, "none", PEER_LINES)
        if line in ("raw", "tracked") and comparison is None:
            r.error(join_path(path, "line"), f"{line!r} needs comparison.joint_space (the line's end posture)")
            line = None
        overrides = []
        ov = spec.get("overrides") or {}
        if not isinstance(ov, Mapping):
            r.error(join_path(path, "overrides"), f"expected a mapping field path → value, got {show_value(ov)}")
            continue
        for key, value in ov.items():
            if parse_field_path(key) is None:
                r.error(join_path(path, "overrides") + f".{key}", "not a field path (e.g. constraints.zmp)")
                continue
            if key.split(".")[0].split("[")[0] in ("comparison", "name", "mode"):
                r.error(join_path(path, "overrides") + f".{key}", "a peer keeps the main run's name, mode and comparison")
                continue
            overrides.append((key, value))
        if line is not None:
            out.append((peer_name, line, overrides))
    return out, main
