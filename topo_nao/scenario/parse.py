"""Validation: raw YAML data → :class:`~topo_nao.scenario.schema.Scenario`, every problem
one line (:class:`~topo_nao.errors.ScenarioError`), nothing run from an invalid file."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from topo_nao.criteria import REGISTRY
from topo_nao.errors import ScenarioError
from topo_nao.outputs import plain_name
from topo_nao.scenario.reader import _Reader, _join, _keys, _show
from topo_nao.scenario.schema import (
    COUPLED_JOINTS,
    CRITERIA,
    ConstraintConfig,
    ContactConfig,
    ControllerConfig,
    CoordinateKeyframe,
    Disturbance,
    FrozenComparison,
    GAIN,
    JointSine,
    JointSpaceComparison,
    MAX_DURATION,
    MAX_FRAMES,
    MAX_MOTIONS,
    MAX_PAIRS,
    MAX_PHYSICS_STEPS,
    MAX_ROBOTS,
    MAX_SEED,
    MAX_SUBSTEPS,
    MAX_TARGETS,
    MIN_PHYSICS_DT,
    MODES,
    PEER_LINES,
    PLACEMENT_M,
    PROPORTION_PARTS,
    PairConfig,
    PathRef,
    PeerRun,
    PositionTarget,
    ROBOT_NAME,
    RecordingConfig,
    RobotConfig,
    Scenario,
    THRESHOLD,
    TIME_S,
    Variant,
    WEIGHT,
)
from topo_nao.skeleton import MAX_SUBDIVIDE, TREES

def _read_robot(r: _Reader, name: str, node: Any, path: str,
                joint_names: Callable[[str], set[str]], keyframes: Callable[[str], set[str]]):
    if not ROBOT_NAME.match(str(name)):
        r.error(path, f"robot name {name!r} must be lowercase letters/digits/_ starting with a letter")
    node = r.mapping(node, path, [k for k in _keys(RobotConfig) if k != "name"])
    if node is None:
        return None
    model = r.string(node, "model", path, "nao", tuple(TREES))
    keyframe = r.string(node, "keyframe", path, "stand")
    if model is not None and keyframe is not None and keyframe not in keyframes(model):
        r.error(_join(path, "keyframe"),
                f"unknown keyframe {keyframe!r} of model {model}; available: {sorted(keyframes(model))}")
    joints = _read_joint_values(r, node.get("joints", {}) or {}, _join(path, "joints"), model, joint_names)
    proportions = _read_proportions(r, node, path, model)
    subdivide = r.number(node, "skeleton_subdivide", path, 1, low=1, high=MAX_SUBDIVIDE, integer=True)
    return RobotConfig(
        name=str(name),
        model=model or "nao",
        x=r.number(node, "x", path, 0.0, **PLACEMENT_M),
        y=r.number(node, "y", path, 0.0, **PLACEMENT_M),
        yaw=r.number(node, "yaw", path, 0.0, low=-2 * math.pi, high=2 * math.pi),
        scale=r.number(node, "scale", path, 1.0, low=0.5, high=2.0),
        keyframe=keyframe or "stand",
        joints=joints,
        controlled=r.boolean(node, "controlled", path, True),
        motion_cost=r.number(node, "motion_cost", path, 1.0, low=1e-3, high=1e3),
        proportions=proportions,
        skeleton_subdivide=subdivide if subdivide is not None else 1,
    )


def _read_proportions(r: _Reader, node: Mapping, path: str, model: str | None) -> dict[str, float]:
    """``robots.<r>.proportions``: part → factor in [0.5, 2] (a Nao only)."""
    if "proportions" not in node:
        return {}
    where = _join(path, "proportions")
    value = node["proportions"]
    if model is not None and model != "nao":
        r.error(where, f"proportions apply to a nao only, not to model {model}")
        return {}
    value = r.mapping(value, where, list(PROPORTION_PARTS))
    if value is None:
        return {}
    out = {}
    for part in PROPORTION_PARTS:
        if part in value:
            v = r.number(value, part, where, None, low=0.5, high=2.0)
            if v is not None:
                out[part] = v
    return out


def _read_joint_values(r: _Reader, node: Any, path: str, model: str | None, joint_names) -> dict[str, float]:
    """A mapping joint name → value [rad] of a model's 1-dof joints (unknown names
    listed), each within the model's joint range.

    Coupled joints (:data:`COUPLED_JOINTS`, the Nao's LHipYawPitch and RHipYawPitch, one
    motor): a value given for one of them is set for both; both given with different
    values is an error.
    """
    from topo_nao.robots import joint_ranges

    if not isinstance(node, Mapping):
        r.error(path, f"expected a mapping joint name → value [rad], got {_show(node)}")
        return {}
    if model is None:  # the model is already reported as wrong
        return {}
    valid = joint_names(model)
    ranges = joint_ranges(model)
    values: dict[str, float] = {}
    for name in node:
        if name not in valid:
            r.error(_join(path, name), f"unknown joint of model {model}; joints: {', '.join(sorted(valid))}")
            continue
        if name not in ranges:
            r.error(_join(path, name), f"a ball joint of model {model}; only hinge joints take a value "
                    "(set the posture with keyframe)")
            continue
        lo, hi = ranges[name]
        v = r.number(node, name, path, None, low=lo, high=hi)
        if v is not None:
            values[name] = v
    for first, second in COUPLED_JOINTS.get(model, ()):
        if first in values and second in values:
            if not math.isclose(values[first], values[second], abs_tol=1e-9):
                r.error(_join(path, second), f"{values[second]} differs from {first} ({values[first]}); "
                        "one motor drives both: give one of them")
        elif first in values or second in values:
            values[first] = values[second] = values.get(first, values.get(second))
    return values


def _read_path(r: _Reader, value: Any, where: str, robots: dict[str, RobotConfig]):
    if not isinstance(value, str) or value.count("/") != 1:
        r.error(where, f"expected '<robot>/<path>' such as 'a/l_hand-r_hand', got {_show(value)}")
        return None
    robot, path = value.split("/")
    if robot not in robots:
        r.error(where, f"unknown robot {robot!r}; robots: {', '.join(robots)}")
        return None
    tree = TREES[robots[robot].model]
    try:
        tree.path(path)
    except Exception as exc:  # ModelError lists the valid names
        r.error(where, str(exc))
        return None
    return PathRef(robot, path)


def _read_keyframe(r: _Reader, node: Any, path: str):
    node = r.mapping(node, path, ["time", "writhe", "center", "density", "from_current"], ("time",))
    if node is None:
        return None
    time = r.number(node, "time", path, None, **TIME_S)
    if r.boolean(node, "from_current", path, False):
        for key in ("writhe", "center", "density"):
            if key in node:
                r.error(_join(path, key), "not allowed together with from_current: true")
        return None if time is None else CoordinateKeyframe(time=time, from_current=True)
    writhe = r.number(node, "writhe", path, None, low=-50.0, high=50.0)
    center = r.vector(node, "center", path, 2, None, low=0.0, high=1.0)
    density = r.number(node, "density", path, None, low=-math.pi / 2, high=math.pi / 2)
    if None in (time, writhe, center, density):
        return None
    return CoordinateKeyframe(time=time, writhe=writhe, center=center, density=density)


def _read_pair(r: _Reader, k: int, node: Any, robots: dict[str, RobotConfig]):
    path = f"pairs[{k}]"
    node = r.mapping(node, path, ["name", "paths", "weight", "schedule", "contact"], ("paths", "schedule"))
    if node is None:
        return None
    name = r.plain_name(node, "name", path, f"pair{k}")
    paths_node = node.get("paths")
    paths = None
    if "paths" in node:
        if not isinstance(paths_node, list) or len(paths_node) != 2:
            r.error(_join(path, "paths"), f"expected a list of two '<robot>/<path>', got {_show(paths_node)}")
        else:
            paths = [_read_path(r, v, f"{path}.paths[{i}]", robots) for i, v in enumerate(paths_node)]
            if None in paths:
                paths = None
            elif paths[0].robot == paths[1].robot and set(paths[0].path.split("-")) == set(paths[1].path.split("-")):
                r.error(_join(path, "paths"), "a path cannot be paired with itself")
                paths = None
    weight = r.number(node, "weight", path, 1.0, **WEIGHT)
    raw_schedule = r.sequence(node, "schedule", path)
    if "schedule" in node and not raw_schedule:
        r.error(_join(path, "schedule"), "needs at least one keyframe")
    schedule = [_read_keyframe(r, kn, f"{path}.schedule[{i}]") for i, kn in enumerate(raw_schedule)]
    times = [kf.time for kf in schedule if kf is not None]
    for i in range(1, len(schedule)):
        if schedule[i] is not None and schedule[i - 1] is not None and schedule[i].time <= schedule[i - 1].time:
            r.error(f"{path}.schedule[{i}].time",
                    f"{schedule[i].time} is not after the previous keyframe's {schedule[i - 1].time}; "
                    "keyframe times must increase")
    del times
    if schedule and schedule[0] is not None and schedule[0].from_current and schedule[0].time > 0:
        r.error(f"{path}.schedule[0].time", f"a first keyframe with from_current must be at time 0, not "
                f"{schedule[0].time:g} (there is no target before it); add {{time: 0, from_current: true}} first")
    contact = (_read_contact(r, node["contact"], _join(path, "contact"), paths, robots)
               if node.get("contact") is not None else None)  # contact: null, no contact hold
    if paths is None or None in schedule or name is None or not schedule:
        return None
    return PairConfig(name=name, paths=(paths[0], paths[1]), weight=weight, schedule=tuple(schedule),
                      contact=contact)


def _read_body_names(r: _Reader, node: Mapping, key: str, path: str, robot: RobotConfig | None,
                     default: tuple[str, ...], expected: str, allow_empty: bool) -> tuple[str, ...]:
    """``node[key]``, a list of body names of ``robot``'s model (each checked when the robot
    is known), or ``default`` when absent or malformed (one line per problem)."""
    from topo_nao.robots import body_names  # the models are loaded only when a file names bodies

    names = default
    if key in node:
        raw = node[key]
        if not isinstance(raw, list) or (not raw and not allow_empty) or not all(isinstance(b, str) for b in raw):
            r.error(_join(path, key), f"expected {expected}, got {_show(raw)}")
            return default
        names = tuple(raw)
    if robot is not None:
        valid = body_names(robot.model)
        for i, b in enumerate(names):
            if b not in valid:
                r.error(f"{path}.{key}[{i}]", f"unknown body {b!r} of model {robot.model}; bodies: {', '.join(sorted(valid))}")
    return names


def _read_contact(r: _Reader, node: Any, path: str, paths, robots: dict[str, RobotConfig]):
    """A pair's ``contact`` block (see ContactConfig); the holder is the first path's robot."""
    node = r.mapping(node, path, _keys(ContactConfig))
    if node is None:
        return None
    default = ContactConfig()
    holder = partner = None
    if paths is not None:
        holder, partner = robots[paths[0].robot], robots[paths[1].robot]
        if holder.name == partner.name:
            r.error(path, "a contact hold needs the pair's two paths on two different robots")
        elif not holder.controlled:
            r.error(path, f"the holder {holder.name!r} (the first path's robot) must be controlled")
    bodies = _read_body_names(r, node, "bodies", path, holder, default.bodies, "a non-empty list of body names",
                              allow_empty=False)
    onto = _read_body_names(r, node, "onto", path, partner, (), "a list of the partner's body names",
                            allow_empty=True)
    start = r.number(node, "start", path, default.start, low=0.0)
    force = r.vector(node, "force", path, 2, default.force, low=0.0, high=100.0)
    if force is not None and force[0] > force[1]:
        r.error(_join(path, "force"), f"[{force[0]}, {force[1]}]: the lower bound must not exceed the upper")
    max_depth = r.number(node, "max_depth", path, default.max_depth, low=0.0, low_open=True, high=0.1)
    if None in (start, force, max_depth):
        return None
    return ContactConfig(bodies=bodies, onto=onto, start=start, force=tuple(force), max_depth=max_depth)


def parse_scenario(
    data: Any,
    file: str = "<scenario>",
    source: Path | None = None,
) -> Scenario:
    """Validate raw YAML data and build a :class:`Scenario`.

    Raises:
        ScenarioError: with one line per problem.
    """
    from topo_nao.robots import joint_names, keyframe_names

    r = _Reader(file)
    top_keys = ["name", "description", "mode", "duration", "physics_dt", "control_dt", "seed",
                "robots", "pairs", "constraints", "controller", "targets", "partner_motion",
                "success", "recording", "comparison", "disturbances", "variants"]
    node = r.mapping(data, "", top_keys, ("duration", "robots"))
    if node is None:
        raise ScenarioError(r.problems)
    stem = plain_name(Path(file).stem, "scenario") if file not in ("<scenario>", "") else "scenario"
    name = r.plain_name(node, "name", "", stem)
    description = r.string(node, "description", "", "")
    mode = r.string(node, "mode", "", "dynamic", MODES)
    duration = r.number(node, "duration", "", None, low=0.0, low_open=True, high=MAX_DURATION)
    physics_dt = r.number(node, "physics_dt", "", 0.002, low=MIN_PHYSICS_DT, high=0.05)
    control_dt = r.number(node, "control_dt", "", 0.02, low=MIN_PHYSICS_DT, high=1.0)
    seed = r.number(node, "seed", "", 0, low=0, high=MAX_SEED, integer=True)
    check_time_steps(r, duration, physics_dt, control_dt)

    robots: dict[str, RobotConfig] = {}
    robots_node = node.get("robots")
    if "robots" in node:
        if not isinstance(robots_node, Mapping) or not robots_node:
            r.error("robots", f"expected a mapping robot name → settings, got {_show(robots_node)}")
        elif len(robots_node) > MAX_ROBOTS:
            r.error("robots", f"{len(robots_node)} robots given; at most {MAX_ROBOTS} are supported")
        else:
            for rname, rnode in robots_node.items():
                robot = _read_robot(r, rname, rnode, f"robots.{rname}", joint_names, keyframe_names)
                if robot is not None:
                    robots[robot.name] = robot

    pairs = []
    for k, pnode in enumerate(r.sequence(node, "pairs", "", MAX_PAIRS)):
        pair = _read_pair(r, k, pnode, robots)
        if pair is not None:
            pairs.append(pair)
    names = [p.name for p in pairs]
    for dup in {n for n in names if names.count(n) > 1}:
        r.error("pairs", f"pair name {dup!r} is used twice; names must be unique")
    if robots and len(robots) == len(robots_node) and not any(rb.controlled for rb in robots.values()):
        r.error("robots", "no robot is controlled; the topology controller needs at least one "
                "robot with controlled: true")

    constraints = _read_flat(r, node, "constraints", ConstraintConfig, {
        "sigma": dict(low=0.0, low_open=True, high=0.5),
        "com_margin": dict(low=0.0, high=0.05),
        "angular_momentum_max": dict(low=0.0, low_open=True, high=100.0),
        "collision_distance": dict(low=0.0, high=0.1),
        "zmp_margin": dict(low=0.0, high=0.05),
    })
    controller = _read_flat(r, node, "controller", ControllerConfig, {
        "writhe_gain": dict(low=0.0, low_open=True, high=1.0),
        "writhe_weight": GAIN,
        "writhe_sum_weight": GAIN,
        "posture_weight": GAIN,
        "damping": WEIGHT,
        "iterations": dict(low=1, high=100, integer=True),
        "upright_weight": GAIN,
        "leg_posture_weight": GAIN,
    })
    targets = [_read_target(r, k, tnode, robots) for k, tnode in enumerate(r.sequence(node, "targets", "", MAX_TARGETS))]
    partner_motion = _read_partner_motion(r, node.get("partner_motion"), robots, joint_names)
    success = _read_success(r, node.get("success"))
    recording = _read_flat(r, node, "recording", RecordingConfig, {"every": dict(low=1, high=MAX_FRAMES, integer=True)})
    comparison = _read_comparison(r, node.get("comparison"), robots, joint_names, duration)
    frozen = _read_frozen(r, node.get("comparison"), robots, mode, duration)
    if not constraints.robot_distance:
        for k, p in enumerate(pairs):
            if p.contact is not None:
                r.error(f"pairs[{k}].contact", "a contact hold needs the robot-robot distance rows it closes; "
                        "remove constraints.robot_distance: false or the contact block")
    hold_window = success.get("hold_window")
    if hold_window is not None and duration is not None and hold_window[0] >= (hold_window[1] or duration):
        r.error("success.hold_window", f"{list(hold_window)}: the window is empty (t0 must be before t1 and the end)")
    disturbances = _read_disturbances(r, node, robots, mode)
    peer_specs, main_label = _read_peer_specs(r, node.get("comparison"), comparison, mode)
    variants = () if r.problems else _read_variants(r, node.get("variants"), node, file, source)

    if r.problems:
        raise ScenarioError(r.problems)
    scenario = Scenario(
        name=name, description=description, mode=mode, duration=duration,
        physics_dt=physics_dt, control_dt=control_dt, seed=seed,
        robots=tuple(robots.values()), pairs=tuple(pairs), constraints=constraints,
        controller=controller, targets=tuple(t for t in targets if t is not None),
        partner_motion=partner_motion, success=success, recording=recording, comparison=comparison,
        source=source, frozen=frozen, disturbances=tuple(disturbances), main_label=main_label,
        variants=variants,
    )
    if not peer_specs:
        return scenario
    peers, problems = [], []
    for peer_name, line, overrides in peer_specs:
        where = f"comparison.peers.{peer_name}.overrides"
        data_peer = copy.deepcopy({k: v for k, v in dict(data).items() if k != "comparison"})
        try:
            for path_text, value in overrides:
                _set_field(data_peer, path_text, value)
        except (IndexError, KeyError, TypeError, AttributeError):
            problems.append(f"{file}: {where}.{path_text}: cannot be set on this scenario "
                            "(a list index out of range, or a path through a value that is not a mapping)")
            continue
        try:
            peer_scenario = parse_scenario(data_peer, file=file, source=source)
        except ScenarioError as exc:
            keys = {k for k, _ in overrides}
            for problem in exc.problems:
                path, _, what = problem.removeprefix(f"{file}: ").partition(": ")
                problems.append(f"{file}: {where}.{path}: {what}" if path in keys or not what
                                else f"{file}: {where}: {path}: {what} (the scenario with these overrides)")
            continue
        peers.append(PeerRun(peer_name, line, tuple(overrides), peer_scenario))
    if problems:
        raise ScenarioError(problems)
    return dataclasses.replace(scenario, peers=tuple(peers))


_FIELD_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def _set_field(data: dict, path_text: str, value: Any) -> None:
    """Set raw scenario data at a field path (``constraints.zmp``, ``pairs[0].weight``),
    creating missing mappings; list indices must exist (IndexError otherwise)."""
    tokens: list[str | int] = []
    for part in path_text.split("."):
        m = _FIELD_STEP.fullmatch(part)
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    node: Any = data
    for tok, nxt in zip(tokens, tokens[1:]):
        if isinstance(tok, int):
            node = node[tok]
        else:
            if not isinstance(node.get(tok), (dict, list)):
                node[tok] = [] if isinstance(nxt, int) else {}
            node = node[tok]
    node[tokens[-1]] = copy.deepcopy(value)


def _read_peer_specs(r: _Reader, node: Any, comparison, mode: str):
    """(name, line, overrides) of ``comparison.peers`` and the main run's label.

    Without ``peers``, a scenario with ``comparison.joint_space`` has one peer,
    ``joint_space`` (the raw line), as before peers existed."""
    if not isinstance(node, Mapping):
        return [], "topology"
    main = node.get("main", "topology")
    if not isinstance(main, str) or not re.fullmatch(r"[A-Za-z0-9_]+", main):
        r.error("comparison.main", f"expected a name (letters, digits, _), got {_show(main)}")
        main = "topology"
    peers_node = node.get("peers")
    if peers_node is None:
        return ([("joint_space", "raw", [])] if comparison is not None else []), main
    if not isinstance(peers_node, Mapping) or not peers_node:
        r.error("comparison.peers", f"expected a mapping peer name → {{line, overrides}}, got {_show(peers_node)}")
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
            r.error(_join(path, "line"), f"{line!r} needs comparison.joint_space (the line's end posture)")
            line = None
        overrides = []
        ov = spec.get("overrides") or {}
        if not isinstance(ov, Mapping):
            r.error(_join(path, "overrides"), f"expected a mapping field path → value, got {_show(ov)}")
            continue
        for key, value in ov.items():
            if not isinstance(key, str) or not all(_FIELD_STEP.fullmatch(p) for p in key.split(".")):
                r.error(_join(path, "overrides") + f".{key}", "not a field path (e.g. constraints.zmp)")
                continue
            if key.split(".")[0].split("[")[0] in ("comparison", "name", "mode"):
                r.error(_join(path, "overrides") + f".{key}", "a peer keeps the main run's name, mode and comparison")
                continue
            overrides.append((key, value))
        if line is not None:
            out.append((peer_name, line, overrides))
    return out, main


def _read_disturbances(r: _Reader, node: Mapping, robots: dict[str, RobotConfig], mode: str) -> list[Disturbance]:
    from topo_nao.robots import body_names

    out: list[Disturbance] = []
    raw = r.sequence(node, "disturbances", "")
    if raw and mode != "dynamic":
        r.error("disturbances", f"pushes need physics: mode is {mode!r}, use mode: dynamic")
    for k, dnode in enumerate(raw):
        path = f"disturbances[{k}]"
        dnode = r.mapping(dnode, path, _keys(Disturbance), ("body", "force", "start", "duration"))
        if dnode is None:
            continue
        body = r.string(dnode, "body", path, None)
        if body is not None:
            robot, _, body_name = body.partition("/")
            if robot not in robots or not body_name:
                r.error(_join(path, "body"), f"expected '<robot>/<body>' with a robot of {list(robots)}, got {body!r}")
                body = None
            elif body_name not in body_names(robots[robot].model):
                r.error(_join(path, "body"), f"unknown body {body_name!r} of model {robots[robot].model}; "
                                            f"bodies: {', '.join(sorted(body_names(robots[robot].model)))}")
                body = None
        force = r.vector(dnode, "force", path, 3, None)
        torque = r.vector(dnode, "torque", path, 3, (0.0, 0.0, 0.0))
        start = r.number(dnode, "start", path, None, low=0.0)
        duration = r.number(dnode, "duration", path, None, low=0.0, low_open=True)
        if None not in (body, force, torque, start, duration):
            out.append(Disturbance(body=body, force=force, start=start, duration=duration, torque=torque))
    return out


def _read_robot_name(r: _Reader, node: Mapping, path: str, robots: dict[str, RobotConfig]) -> str | None:
    """``node["robot"]``: the name of one of the scenario's robots, or None (one line)."""
    robot = r.string(node, "robot", path, None)
    if robot is not None and robot not in robots:
        r.error(_join(path, "robot"), f"unknown robot {robot!r}; robots: {', '.join(robots)}")
        return None
    return robot


def _read_frozen(r: _Reader, node: Any, robots: dict[str, RobotConfig], mode: str | None, duration):
    """``comparison.frozen``: {robot, start} (see FrozenComparison)."""
    if not isinstance(node, Mapping) or "frozen" not in node:
        return None
    path = "comparison.frozen"
    fz = r.mapping(node["frozen"], path, ["robot", "start"], ("robot", "start"))
    if fz is None:
        return None
    robot = _read_robot_name(r, fz, path, robots)
    if robot is not None and not robots[robot].controlled:
        r.error(_join(path, "robot"), f"robot {robot!r} is not controlled; only a controlled robot can be frozen")
        robot = None
    start = r.number(fz, "start", path, None, low=0.0)
    if start is not None and duration is not None and start >= duration:
        r.error(_join(path, "start"), f"{start} is not before the end of the run ({duration})")
    if mode == "kinematic":
        r.error(path, "a frozen peer needs the physics: mode must be dynamic")
    if None in (robot, start):
        return None
    return FrozenComparison(robot=robot, start=start)


VARIANT_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,31}$")


def _read_variants(r: _Reader, node: Any, data: Mapping, file: str, source: Path | None) -> tuple[Variant, ...]:
    """``variants``: name → {description, robots: {robot: fields replacing its own}}; each
    variant is the whole scenario with those robot fields replaced, validated as one
    (its problems reported under ``variants.<name>``)."""
    if node is None:
        return ()
    if not isinstance(node, Mapping) or not node:
        r.error("variants", f"expected a mapping name → {{description, robots}}, got {_show(node)}")
        return ()
    base_robots = data.get("robots") or {}
    out = []
    for vname, vnode in node.items():
        path = f"variants.{vname}"
        if not isinstance(vname, str) or not VARIANT_NAME.match(vname):
            r.error(path, f"variant name {vname!r} must be lowercase letters, digits, '_', '.', '-' (at most 32)")
            continue
        vnode = r.mapping(vnode, path, ["description", "robots"], ("robots",))
        if vnode is None or "robots" not in vnode:
            continue
        description = r.string(vnode, "description", path, "")
        overrides = vnode["robots"]
        if not isinstance(overrides, Mapping) or not overrides:
            r.error(_join(path, "robots"), f"expected a mapping robot → fields to replace, got {_show(overrides)}")
            continue
        robots = {k: dict(v or {}) for k, v in base_robots.items()}
        ok = True
        for rname, fields_ in overrides.items():
            where = f"{path}.robots.{rname}"
            if rname not in robots:
                r.error(where, f"unknown robot; robots: {', '.join(map(str, robots))}")
                ok = False
            elif not isinstance(fields_, Mapping):
                r.error(where, f"expected a mapping of robot fields, got {_show(fields_)}")
                ok = False
            elif "model" in fields_ and fields_["model"] != robots[rname].get("model", "nao"):
                r.error(_join(where, "model"), "a variant cannot change a robot's model")
                ok = False
            else:
                robots[rname].update(fields_)
        if not ok:
            continue
        merged = {k: v for k, v in data.items() if k != "variants"}
        merged["robots"] = robots
        try:
            scenario = parse_scenario(merged, file=file, source=source)
        except ScenarioError as exc:
            head = f"{file}: "
            for line in exc.problems:
                rest = line[len(head):] if line.startswith(head) else line
                r.problems.append(f"{file}: {path}.{rest}")
            continue
        out.append(Variant(vname, description or "", scenario))
    return tuple(out)


def check_time_steps(r: _Reader, duration: float | None, physics_dt: float | None,
                     control_dt: float | None) -> None:
    """control_dt a whole multiple of physics_dt, at most MAX_SUBSTEPS of them; at least one
    control frame, at most MAX_FRAMES, and at most MAX_PHYSICS_STEPS physics steps."""
    substeps = None
    if physics_dt and control_dt:
        ratio = control_dt / physics_dt
        if ratio > MAX_SUBSTEPS:
            r.error("control_dt", f"{control_dt:g} is {ratio:.4g} physics steps of {physics_dt:g}; "
                    f"at most {MAX_SUBSTEPS} per control frame")
        elif ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            r.error("control_dt", f"{control_dt} must be a whole multiple of physics_dt ({physics_dt})")
        else:
            substeps = max(1, round(ratio))
    if duration and control_dt:
        if duration < control_dt:
            r.error("duration", f"{duration} is shorter than one control step ({control_dt})")
            return
        frames = duration / control_dt
        if frames > MAX_FRAMES:
            r.error("duration", f"{duration:g} s at control_dt {control_dt:g} s is {frames:.0f} control "
                    f"frames; at most {MAX_FRAMES} (a longer duration needs a longer control_dt)")
        elif substeps is not None and frames * substeps > MAX_PHYSICS_STEPS:
            r.error("duration", f"{duration:g} s at physics_dt {physics_dt:g} s is {frames * substeps:.0f} "
                    f"physics steps; at most {MAX_PHYSICS_STEPS}")


def _read_comparison(r: _Reader, node: Any, robots: dict[str, RobotConfig], joint_names, duration):
    if node is None:
        return None
    node = r.mapping(node, "comparison", ["joint_space", "frozen", "peers", "main"])
    if node is None or "joint_space" not in node:
        return None
    path = "comparison.joint_space"
    js = r.mapping(node.get("joint_space"), path, ["robot", "to", "start", "end"], ("robot", "to", "end"))
    if js is None:
        return None
    robot = _read_robot_name(r, js, path, robots)
    to = _read_joint_values(r, js.get("to"), _join(path, "to"), robots[robot].model if robot else None, joint_names)
    start = r.number(js, "start", path, 0.0, **TIME_S)
    end = r.number(js, "end", path, None, **TIME_S)
    if start is not None and end is not None and end <= start:
        r.error(_join(path, "end"), f"{end} must be after start ({start})")
    if None in (robot, start, end):
        return None
    return JointSpaceComparison(robot=robot, to=to, start=start, end=end)


def _read_flat(r: _Reader, node: Mapping, key: str, cls, ranges: dict[str, dict]):
    """A flat section of numbers and booleans with the dataclass's defaults."""
    sub = r.mapping(node.get(key), key, _keys(cls))
    if sub is None:
        return cls()
    values = {}
    for f in fields(cls):
        default = f.default
        if isinstance(default, bool):
            values[f.name] = r.boolean(sub, f.name, key, default)
        else:
            got = r.number(sub, f.name, key, default, **ranges.get(f.name, {}))
            values[f.name] = default if got is None else got
    return cls(**values)


def _read_target(r: _Reader, k: int, node: Any, robots: dict[str, RobotConfig]):
    path = f"targets[{k}]"
    node = r.mapping(node, path, _keys(PositionTarget), ("site", "position"))
    if node is None:
        return None
    site = r.string(node, "site", path)
    if site is not None:
        robot, _, site_name = site.partition("/")
        if robot not in robots or not site_name:
            r.error(_join(path, "site"), f"expected '<robot>/<site>' with a robot of {list(robots)}, got {site!r}")
        elif site_name not in TREES[robots[robot].model].nodes:
            r.error(_join(path, "site"), f"unknown site {site_name!r}; sites: {', '.join(TREES[robots[robot].model].nodes)}")
    position = r.vector(node, "position", path, 3, **PLACEMENT_M)
    weight = r.number(node, "weight", path, 1.0, **WEIGHT)
    start = r.number(node, "start", path, 0.0, **TIME_S)
    end = r.number(node, "end", path, None, allow_none=True, **TIME_S)
    if start is not None and end is not None and end <= start:
        r.error(_join(path, "end"), f"{end} must be after start ({start})")
    if None in (site, position, weight, start):
        return None
    return PositionTarget(site=site, position=position, weight=weight, start=start, end=end)


def _read_partner_motion(r: _Reader, node: Any, robots: dict[str, RobotConfig], joint_names):
    from topo_nao.robots import joint_ranges

    out: dict[str, tuple[JointSine, ...]] = {}
    if node is None:
        return out
    if not isinstance(node, Mapping):
        r.error("partner_motion", f"expected a mapping robot name → list of joint motions, got {_show(node)}")
        return out
    for robot, motions in node.items():
        path = f"partner_motion.{robot}"
        if robot not in robots:
            r.error(path, f"unknown robot; robots: {', '.join(robots)}")
            continue
        if robots[robot].controlled:
            r.error(path, "this robot is topology-controlled; scripted motion needs controlled: false")
        if not isinstance(motions, list):
            r.error(path, f"expected a list of joint motions, got {_show(motions)}")
            continue
        if len(motions) > MAX_MOTIONS:
            r.error(path, f"{len(motions)} joint motions; at most {MAX_MOTIONS}")
            continue
        valid = joint_names(robots[robot].model)
        parsed = []
        for i, m in enumerate(motions):
            mp = f"{path}[{i}]"
            m = r.mapping(m, mp, _keys(JointSine), ("joint", "amplitude", "period"))
            if m is None:
                continue
            joint = r.string(m, "joint", mp)
            if joint is not None and joint not in valid:
                r.error(_join(mp, "joint"), f"unknown joint {joint!r}; joints: {', '.join(sorted(valid))}")
                joint = None
            elif joint is not None and joint not in joint_ranges(robots[robot].model):
                r.error(_join(mp, "joint"), f"{joint} is a ball joint; scripted motion needs a hinge joint")
                joint = None
            elif joint is not None and any(joint == second for _, second in
                                           COUPLED_JOINTS.get(robots[robot].model, ())):
                first = next(f for f, s2 in COUPLED_JOINTS[robots[robot].model] if s2 == joint)
                r.error(_join(mp, "joint"), f"{joint} follows {first} (one motor drives both); script {first}")
                joint = None
            sine = dict(
                amplitude=r.number(m, "amplitude", mp, None, low=-3.0, high=3.0),
                period=r.number(m, "period", mp, None, low=1e-3, high=MAX_DURATION),
                phase=r.number(m, "phase", mp, 0.0, low=-100.0, high=100.0),
                start=r.number(m, "start", mp, 0.0, **TIME_S),
                ramp=r.number(m, "ramp", mp, 1.0, **TIME_S),
                bias=r.number(m, "bias", mp, 0.0, low=-3.0, high=3.0),
            )
            if joint is not None and None not in sine.values():
                parsed.append(JointSine(joint=joint, **sine))
        out[robot] = tuple(parsed)
    return out


def _read_success(r: _Reader, node: Any) -> dict[str, float | bool]:
    node = r.mapping(node, "success", list(CRITERIA))
    if node is None:
        return {}
    out: dict[str, float | bool] = {}
    for key in node:
        if key not in CRITERIA:
            continue
        kind = REGISTRY[key].kind
        if kind == "flag":
            out[key] = r.boolean(node, key, "success", True)
        elif kind == "window":
            raw = node[key]
            if not isinstance(raw, list) or len(raw) != 2:
                r.error("success.hold_window", f"expected [t0, t1] in seconds (t1 may be null: the end), got {_show(raw)}")
                continue
            items = {i: v for i, v in enumerate(raw)}
            t0 = r.number(items, 0, "success.hold_window", None, low=0.0)
            t1 = r.number(items, 1, "success.hold_window", None, low=0.0, allow_none=True)
            if t0 is not None and (t1 is not None or raw[1] is None):
                out[key] = (t0, t1)
        else:
            v = r.number(node, key, "success", None, **(TIME_S if kind == "time" else THRESHOLD))
            if v is not None:
                out[key] = v
    if "tracking_start" in out and "tracking_writhe_error_max" not in out:
        r.error("success.tracking_start", "only meaningful with tracking_writhe_error_max")
    return out
