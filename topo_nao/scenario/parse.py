"""Validation: raw YAML data → :class:`~topo_nao.scenario.assembled.Scenario`, every problem
one line (:class:`~topo_nao.errors.ScenarioError`), all of them in one pass, nothing run
from an invalid file.

The file is read against its declaration (``reader.read``: types, ranges, defaults and each
section's rules); then, on whatever parts are valid, the checks that need the robots and
their models (``robot_config``, ``pair_config``, ``motion``, ``comparison``), the time steps
and the cross-section checks here; then the variants and the peers, each validated as the
whole scenario it makes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from topo_nao.errors import ScenarioError
from topo_nao.scenario.assembled import PeerRun, Scenario, Variant
from topo_nao.scenario.comparison import check_frozen, check_joint_space, check_peers
from topo_nao.scenario.motion import check_disturbances, check_motion_scale, check_partner_motion, check_targets
from topo_nao.scenario.pair_config import check_pairs
from topo_nao.scenario.reader import FieldPathError, Problems, read, with_fields
from topo_nao.scenario.robot_config import check_robots
from topo_nao.scenario.steps import check_steps
from topo_nao.scenario.approach import check_approaches
from topo_nao.scenario.schema.bounds import (MAX_FRAMES, MAX_PHYSICS_STEPS, MAX_STABLE_PHYSICS_DT, MAX_SUBSTEPS,
                                             MAX_WRITHE_SUM_WEIGHT, MAX_WRITHE_WEIGHT)
from topo_nao.scenario.schema.scenario_file import ScenarioFile
from topo_nao.scenario.timing import MIN_WINDOW_FRAMES, frames_in

PLACEMENT_KEYS = ("x", "y", "yaw", "place")
"""A robot's placement: a variant giving any of them replaces all of the base robot's."""


def parse_scenario(data: Any, file: str = "<scenario>", source: Path | None = None) -> Scenario:
    """Validate raw YAML data and build a :class:`Scenario`.

    Args:
        data: the file's content (a mapping).
        file: the file as the user named it (every problem line starts with it).
        source: the file's resolved path (kept with the scenario).

    Raises:
        ScenarioError: with one line per problem.
    """
    from topo_nao.files import run_name

    problems = Problems(file)
    doc = read(ScenarioFile, data, problems)
    if doc is None:
        raise ScenarioError(problems.lines)
    given = tuple(data["robots"]) if isinstance(data.get("robots"), Mapping) else ()  # the robot names written
    robots, placements = check_robots(problems, doc.robots or {})
    robots = check_approaches(problems, robots, given)
    if doc.robots is not None and len(robots) == len(doc.robots) == len(given) and \
            not any(rb.controlled for rb in robots.values()):
        problems.error("robots", "no robot is controlled; the topology controller needs at least one robot with "
                       "controlled: true")
    check_servos(problems, robots, doc.mode)
    constraints = doc.constraints
    pairs = check_pairs(problems, doc.pairs or [], robots, given,
                        constraints.robot_distance if constraints is not None else None)
    check_weight_products(problems, doc.pairs or [], doc.controller)
    targets = check_targets(problems, doc.targets or [], robots, given)
    partner_motion = check_partner_motion(problems, doc.partner_motion or {}, robots, given, doc.control_dt)
    motion_scale = check_motion_scale(problems, doc.motion_scale or {}, partner_motion, data.get("partner_motion"))
    disturbances = check_disturbances(problems, doc.disturbances or [], robots, given, doc.mode, doc.physics_dt)
    check_time_steps(problems, doc.duration, doc.physics_dt, doc.control_dt, doc.mode)
    success = _success(problems, doc.success, data.get("success"), doc.duration, doc.control_dt)
    comparison = doc.comparison
    joint_space = check_joint_space(problems, comparison.joint_space if comparison else None, robots, given)
    frozen = check_frozen(problems, comparison.frozen if comparison else None, robots, given, doc.mode, doc.duration)
    bad_duration = any(line.startswith(f"{file}: duration: ") for line in problems.lines)  # said once: its own line
    check_steps(problems, robots, doc.mode, None if bad_duration else doc.duration, constraints, pairs, frozen,
                doc.controller)
    raw_comparison = data.get("comparison")
    raw_comparison = raw_comparison if isinstance(raw_comparison, Mapping) else {}
    peer_specs, main_label = check_peers(problems, comparison, comparison.joint_space if comparison else None,
                                         raw_comparison.get("joint_space") is not None)
    raw_peers = raw_comparison.get("peers")  # the peers' names as written (an invalid peer keeps its name)
    check_judgeable(problems, success, doc.mode, robots if len(robots) == len(given) else None,
                    pairs if doc.pairs is not None and len(pairs) == len(doc.pairs) else None,
                    frozen=raw_comparison.get("frozen") is not None,
                    peers=set(raw_peers) if isinstance(raw_peers, Mapping) else
                    {"joint_space"} if raw_comparison.get("joint_space") is not None else set())
    variant_robots = _variant_robots(problems, doc.variants, data, robots, given)
    # the file's own problems (and its peers'): its peers and variants, whole scenarios made from
    # it and checked in the same pass, repeat them; only what is new in one is that one's line
    peers = _peers(problems, peer_specs, data, file, source, frozenset(problems.lines))
    variants = _variants(problems, doc.variants, variant_robots, data, file, source, frozenset(problems.lines))
    if problems:
        raise ScenarioError(problems.by_section(list(ScenarioFile.model_fields)))

    stem = run_name(Path(file).stem, "scenario") if file not in ("<scenario>", "") else "scenario"
    scenario = Scenario(
        name=doc.name or stem, description=doc.description, mode=doc.mode, duration=doc.duration,
        physics_dt=doc.physics_dt, control_dt=doc.control_dt, seed=doc.seed,
        robots=tuple(robots.values()), pairs=tuple(pairs), constraints=constraints,
        controller=doc.controller, targets=tuple(targets), partner_motion=partner_motion, success=success,
        recording=doc.recording, comparison=joint_space, source=source, frozen=frozen,
        disturbances=tuple(disturbances), main_label=main_label, placements=placements, motion_scale=motion_scale,
        file=file if file not in ("<scenario>", "") else None,
    )
    return dataclasses.replace(scenario, variants=variants, peers=peers)


def _success(problems: Problems, success, raw: Any, duration: float | None, control_dt: float | None) -> dict[str, Any]:
    """The criteria given (in the file's order) → threshold; the hold window checked
    against the run: not empty, and at least MIN_WINDOW_FRAMES control frames."""
    if success is None:
        return {}
    order = list(raw) if isinstance(raw, Mapping) else []
    out = {k: getattr(success, k) for k in order if k in type(success).model_fields and getattr(success, k) is not None}
    start = out.get("tracking_start")
    if start is not None and duration is not None and start >= duration:
        problems.error("success.tracking_start", f"{start:g} s is at or after the end of the run ({duration:g} s): "
                       "tracking_writhe_error_max would judge no frame")
    window = out.get("hold_window")
    if window is None or duration is None:
        return out
    t1 = duration if window[1] is None else window[1]
    if window[1] is None and window[0] >= duration:
        problems.error("success.hold_window", f"[{window[0]:g}, null]: the window is empty (t0 must be before the "
                       f"end, {duration:g} s)")
    elif control_dt is not None and window[0] < t1:
        frames = frames_in(window[0], t1, duration, control_dt)
        if frames < MIN_WINDOW_FRAMES:
            problems.error("success.hold_window", f"{list(window)} holds {frames} control frame(s) of this run; a "
                           f"hold is judged over at least {MIN_WINDOW_FRAMES} ({MIN_WINDOW_FRAMES * control_dt:g} s)")
    return out


def check_servos(problems: Problems, robots: Mapping[str, Any], mode: str | None) -> None:
    """A controlled robot in a dynamic run moves by its servos: a model without actuators
    (a strand's ball joints) would never feel the controller's Δq — refused, not run limp."""
    from topo_nao.robots.catalog import has_servos

    if mode != "dynamic":
        return
    for name, robot in robots.items():
        if robot.controlled and not has_servos(robot.model):
            problems.error(f"robots.{name}", f"a controlled {robot.model} cannot run in mode dynamic: its joints "
                           "have no servos, so the controller's increments would never move it; use mode: kinematic "
                           "(or controlled: false for a passive chain)")


def check_judgeable(problems: Problems, success: Mapping[str, Any], mode: str | None,
                    robots: Mapping[str, Any] | None, pairs: list | None, frozen: bool | None = None,
                    peers: set[str] | None = None) -> None:
    """Each criterion of ``success`` the scene cannot judge (what its ``needs`` asks,
    observe.criteria.NEEDS, it lacks) is refused; ``frozen``: the scenario has a
    ``comparison.frozen``; ``peers``: its peer runs' names. None: a part that is invalid,
    whose needs are not checked."""
    from topo_nao.observe.criteria import NEEDS, NEEDS_FIX, REGISTRY
    from topo_nao.robots.nao_limits import is_nao

    has = {"dynamic": None if mode is None else mode != "kinematic", "frozen": frozen,
           "joint_space_peer": None if peers is None else "joint_space" in peers}
    if pairs is not None:
        has["pair"] = len(pairs) > 0
    if robots is not None:
        has["robot_pair"] = len(robots) >= 2
        has["nao"] = any(is_nao(r.model) for r in robots.values())
        has["controlled_nao"] = any(is_nao(r.model) and r.controlled for r in robots.values())
        if pairs is not None:
            has["nao_pair"] = any(p.paths[0].robot != p.paths[1].robot and is_nao(robots[p.paths[0].robot].model)
                                  and is_nao(robots[p.paths[1].robot].model) for p in pairs)
    for name in success:
        for need in REGISTRY[name].needs if name in REGISTRY else ():
            if has.get(need) is False:
                where = "in kinematic mode" if need == "dynamic" else "in this scene"
                fix = NEEDS_FIX.get(need, "remove it")
                problems.error(f"success.{name}", f"cannot be judged {where}: {NEEDS[need][1]}; {fix} "
                               f"(success.{name}: null in overrides)")
                break


def _variant_robots(problems: Problems, entries, data: Mapping, robots, given: tuple) -> dict[str, dict]:
    """Variant name → the raw robots it runs with (the base robots with the variant's fields
    replaced; a placement, x, y, yaw or place, replaces the robot's whole placement), for
    the variants whose robots are the scenario's and keep their models."""
    out = {}
    if not isinstance(data.get("robots"), Mapping) or \
            not all(v is None or isinstance(v, Mapping) for v in data["robots"].values()):
        return out  # reported (missing, or a robot that is not a mapping)
    for name, entry in (entries or {}).items():
        if entry is None:
            continue
        path = f"variants.{name}"
        base = {k: dict(v or {}) for k, v in data["robots"].items()}
        raw = data["variants"][name]["robots"]
        ok = True
        for robot_name, fields in entry.robots.items():
            where = f"{path}.robots.{robot_name}"
            given_fields = raw.get(robot_name)
            replaced = {k: v for k, v in given_fields.items() if v is not None} if isinstance(given_fields, Mapping) else {}
            if robot_name not in given:
                problems.error(where, f"unknown robot {robot_name!r}; robots: {', '.join(map(str, given))}")
                ok = False
            elif robot_name in robots and fields is not None and "model" in replaced \
                    and fields.model != robots[robot_name].model:
                problems.error(f"{where}.model", "a variant cannot change a robot's model")
                ok = False
            elif fields is None or robot_name not in robots:
                ok = False  # reported
            else:
                if any(k in replaced for k in PLACEMENT_KEYS):
                    base[robot_name] = {k: v for k, v in base[robot_name].items() if k not in PLACEMENT_KEYS}
                base[robot_name].update(replaced)
        if ok:
            out[name] = base
    return out


def _variants(problems: Problems, entries, variant_robots: Mapping[str, dict], data: Mapping, file: str,
              source: Path | None, known: frozenset[str] = frozenset()) -> tuple[Variant, ...]:
    """``variants``: each variant is the whole scenario with its robots
    (:func:`_variant_robots`), validated as one (its problems reported under
    ``variants.<name>``, but those of ``known``, the file's own) — without the comparison
    and the criteria that judge a run against it (``observe.criteria.COMPARISON_CRITERIA``):
    a variant runs alone (its frozen or joint-space criteria were missed, 'nothing to
    judge', so that a scenario with a variant and one of them never succeeded)."""
    from topo_nao.observe.criteria import COMPARISON_CRITERIA, asks_something

    out = []
    for name, robots in variant_robots.items():
        merged = {k: v for k, v in data.items() if k not in ("variants", "comparison")}
        merged["robots"] = robots
        if isinstance(merged.get("success"), Mapping):
            given = merged["success"]
            merged["success"] = {k: v for k, v in given.items() if k not in COMPARISON_CRITERIA}
            if any(k in COMPARISON_CRITERIA for k in given) and not any(
                    asks_something(k, v) for k, v in merged["success"].items()):
                problems.error(f"variants.{name}", "the scenario's criteria all judge it against its comparison, "
                               "which a variant runs without: the variant would have nothing to judge (add a "
                               "criterion of the run itself, e.g. upright: true)")
                continue
        try:
            scenario = parse_scenario(merged, file=file, source=source)
        except ScenarioError as exc:
            for line in exc.problems:
                ours = f"{file}: variants.{name}.{line.removeprefix(f'{file}: ')}"
                if line not in known and ours not in problems.lines:
                    problems.lines.append(ours)
            continue
        out.append(Variant(name, entries[name].description, dataclasses.replace(scenario, where=f"variants.{name}.")))
    return tuple(out)


def _peers(problems: Problems, specs, data: Mapping, file: str, source: Path | None,
           known: frozenset[str] = frozenset()) -> tuple[PeerRun, ...]:
    """Each peer: the main scenario with its overrides applied, validated as a whole;
    a problem is reported under ``comparison.peers.<peer>.overrides``. The criteria that
    judge a run against its peers (``observe.criteria.COMPARISON_CRITERIA``) are not the
    peer's."""
    from topo_nao.observe.criteria import COMPARISON_CRITERIA

    out = []
    for peer_name, line, overrides in specs:
        where = f"comparison.peers.{peer_name}.overrides"
        try:
            peer_data = with_fields({k: v for k, v in data.items() if k != "comparison"}, overrides)
            if isinstance(peer_data.get("success"), Mapping):  # a peer has no peers to be judged against
                peer_data["success"] = {k: v for k, v in peer_data["success"].items() if k not in COMPARISON_CRITERIA}
        except FieldPathError as exc:
            problems.error(f"{where}.{exc.path}", exc.reason or "cannot be set on this scenario (a list index out of "
                           "range, or a path through a value that is not a mapping)")
            continue
        try:
            scenario = parse_scenario(peer_data, file=file, source=source)
        except ScenarioError as exc:
            keys = {k for k, _ in overrides}
            for problem in exc.problems:
                if problem in known:  # the file's own problem, not the peer's
                    continue
                path, _, what = problem.removeprefix(f"{file}: ").partition(": ")
                problems.lines.append(f"{file}: {where}.{path}: {what}" if path in keys or not what
                                      else f"{file}: {where}: {path}: {what} (the scenario with these overrides)")
            continue
        out.append(PeerRun(peer_name, line, tuple(overrides), dataclasses.replace(scenario, where=f"{where}: ")))
    return tuple(out)


def _g(x: float) -> str:
    """A weight as the docs write it: 30, 1e4, 3e7."""
    return f"{x:.3g}".replace("e+0", "e").replace("e+", "e")


def check_weight_products(problems: Problems, pairs: list, controller) -> None:
    """Each pair's weight times the controller's writhe weights, the weights its terms have in
    the QP (c_p² and c_w², docs/design.md), within the bounds each of those weights has alone
    (bounds.MAX_WRITHE_WEIGHT, MAX_WRITHE_SUM_WEIGHT): each factor valid, their product can
    still make the frame's QP fail (a pair's weight 1e6 × writhe_sum_weight 1e6: every frame
    fell back). None (an invalid part): not checked."""
    if controller is None:
        return
    terms = (("writhe_weight", MAX_WRITHE_WEIGHT, "each writhe-matrix entry's error",
              "3e4 fell back on 12 frames of 101 and the holder fell"),
             ("writhe_sum_weight", MAX_WRITHE_SUM_WEIGHT, "the total writhe's error",
              "1e7 fell back on 32 frames of 101, 1e12 on every frame"))
    for k, pair in enumerate(pairs):
        if pair is None:
            continue
        for field, cap, what, measured in terms:
            factor = getattr(controller, field)
            product = pair.weight * factor
            if product > cap * (1 + 1e-9):
                problems.error(f"pairs[{k}].weight", f"{_g(pair.weight)} × controller.{field} {_g(factor)} = "
                               f"{_g(product)} weighs {what} past {_g(cap)}, where the frame's QP fails (holding, measured: "
                               f"{measured}); lower either")


def whole_frames_problem(duration: float, control_dt: float) -> str | None:
    """Why ``duration`` [s] is not a run's duration at ``control_dt`` (shorter than one
    control frame, or not a whole number of them: a run simulates whole frames), or None.
    The one check of a scenario's ``duration``, ``run --duration`` and ``serve --duration``."""
    if duration < control_dt:
        return f"{duration} is shorter than one control step ({control_dt})"
    frames = duration / control_dt
    if abs(frames - round(frames)) > 1e-6 * max(1.0, frames):
        whole = max(1, math.floor(frames))
        return (f"{duration:g} s is {frames:.4g} control frames of {control_dt:g} s; a run simulates whole frames: "
                f"give a whole multiple of control_dt ({whole * control_dt:g} or {(whole + 1) * control_dt:g})")
    return None


def check_time_steps(problems: Problems, duration: float | None, physics_dt: float | None,
                     control_dt: float | None, mode: str | None = None) -> None:
    """physics_dt at most MAX_STABLE_PHYSICS_DT in dynamic mode; control_dt a whole multiple
    of physics_dt, at most MAX_SUBSTEPS of them; duration a whole number of control frames,
    at least one, at most MAX_FRAMES, and at most MAX_PHYSICS_STEPS physics steps (each
    limit itself allowed; None: a value that is invalid, not checked)."""
    if mode == "dynamic" and physics_dt and physics_dt > MAX_STABLE_PHYSICS_DT * (1 + 1e-9):
        problems.error("physics_dt", f"{physics_dt:g} s is coarser than {MAX_STABLE_PHYSICS_DT:g} s, the largest "
                       "step at which two Naos stand still in their stand keyframe (at 0.03 s their feet slip, at "
                       "0.05 s they fall); give a smaller step (the default 0.002) or mode: kinematic")
    substeps = None
    if physics_dt and control_dt:
        ratio = control_dt / physics_dt
        if ratio > MAX_SUBSTEPS * (1 + 1e-9):  # exactly MAX_SUBSTEPS, in floating point, is allowed
            problems.error("control_dt", f"{control_dt:g} is {ratio:.4g} physics steps of {physics_dt:g}; "
                           f"at most {MAX_SUBSTEPS} per control frame")
        elif ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            problems.error("control_dt", f"{control_dt} must be a whole multiple of physics_dt ({physics_dt})")
        else:
            substeps = max(1, round(ratio))
    if duration and control_dt:
        problem = whole_frames_problem(duration, control_dt)
        if problem is not None:
            problems.error("duration", problem)
            return
        frames = duration / control_dt
        if frames > MAX_FRAMES * (1 + 1e-9):
            problems.error("duration", f"{duration:g} s at control_dt {control_dt:g} s is {frames:.0f} control "
                           f"frames; at most {MAX_FRAMES} (a longer duration needs a longer control_dt)")
        elif substeps is not None and frames * substeps > MAX_PHYSICS_STEPS * (1 + 1e-9):
            problems.error("duration", f"{duration:g} s at physics_dt {physics_dt:g} s is {frames * substeps:.0f} "
                           f"physics steps; at most {MAX_PHYSICS_STEPS}")
