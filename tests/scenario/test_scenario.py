"""Scenario files: strict validation with one line per problem, defaults, built-ins."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from topo_nao.errors import ScenarioError
from topo_nao.scenario import builtin_scenarios, load_scenario, parse_scenario, resolve_scenario_path


MINIMAL = {
    "duration": 1.0,
    "robots": {"a": {}, "b": {"x": 0.17}},
    "pairs": [{"paths": ["a/l_hand-r_hand", "b/head-l_foot"],
               "schedule": [{"time": 0.0, "from_current": True}]}],
}


def problems(data, file="holding.yaml") -> list[str]:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, file=file)
    return info.value.problems


def with_(**changes):
    data = yaml.safe_load(yaml.safe_dump(MINIMAL))
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        last = keys[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return data


def test_minimal_scenario_fills_defaults():
    sc = parse_scenario(MINIMAL, file="mini.yaml")
    assert sc.name == "mini" and sc.mode == "dynamic"
    assert sc.physics_dt == 0.002 and sc.control_dt == 0.02 and sc.seed == 0
    assert sc.constraints.sigma == 0.2
    assert [r.name for r in sc.robots] == ["a", "b"] and sc.robot("b").x == 0.17
    assert sc.pairs[0].name == "pair0" and str(sc.pairs[0].paths[0]) == "a/l_hand-r_hand"
    # the dict form round-trips through the parser unchanged
    again = parse_scenario(sc.to_dict(), file="mini.yaml")
    assert again.to_dict() == sc.to_dict()


def test_wrong_type_names_file_field_and_allowed_values():
    data = with_(pairs__0__schedule=[{"time": 1.0, "writhe": "high", "center": [0.5, 0.5], "density": 0.1}])
    assert problems(data) == ["holding.yaml: pairs[0].schedule[0].writhe: expected a number, got 'high'"]


def test_every_problem_is_reported_once():
    data = with_(mode="dynamc", duration=-1.0, robots={"a": {"scale": 5, "colour": "red"}, "b": {}},
                 constraints={"sigma": 2})
    lines = problems(data)
    assert "holding.yaml: mode: 'dynamc' is not allowed; allowed: dynamic, kinematic" in lines
    assert "holding.yaml: duration: -1.0 is out of range; allowed: > 0.0 and <= 3600.0" in lines
    assert "holding.yaml: robots.a.scale: 5 is out of range; allowed: >= 0.5 and <= 2.0" in lines
    assert any(line.startswith("holding.yaml: robots.a.colour: unknown key; allowed: model, x, y") for line in lines)
    assert "holding.yaml: constraints.sigma: 2 is out of range; allowed: > 0.0 and <= 0.5" in lines
    assert len(lines) == len(set(lines)) == 5


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_rejected(value):
    assert problems(with_(robots={"a": {"x": value}, "b": {}})) == [
        f"holding.yaml: robots.a.x: expected a finite number, got {value}"]


def test_unknown_robot_and_path_names_list_the_valid_ones():
    lines = problems(with_(pairs__0__paths=["c/l_hand-r_hand", "b/head-l_fot"]))
    assert lines[0] == "holding.yaml: pairs[0].paths[0]: unknown robot 'c'; robots: a, b"
    assert lines[1].startswith("holding.yaml: pairs[0].paths[1]: unknown nao path 'head-l_fot'")
    assert "head-l_foot" in lines[1]


def test_schedule_out_of_order():
    data = with_(pairs__0__schedule=[{"time": 0.0, "from_current": True}, {"time": 2.0, "from_current": True},
                                     {"time": 1.0, "writhe": 0.1, "center": [0.5, 0.5], "density": 0.0}])
    assert problems(data) == [
        "holding.yaml: pairs[0].schedule[2].time: 1.0 is not after the previous keyframe's 2.0; keyframe times must increase"]


def test_unknown_keyframe_joint_and_criterion():
    data = with_(robots={"a": {"keyframe": "sit", "joints": {"LElbow": 0.1}}, "b": {}},
                 success={"writhe_error": 0.1})
    lines = problems(data)
    assert lines[0] == "holding.yaml: robots.a.keyframe: unknown keyframe 'sit' of model nao; available: ['crouch', 'stand']"
    assert lines[1].startswith("holding.yaml: robots.a.joints.LElbow: unknown joint of model nao; joints: HeadPitch")
    assert lines[2].startswith("holding.yaml: success.writhe_error: unknown key; allowed: upright")
    assert lines[2].endswith("; did you mean writhe_error_max?")  # a near miss of one name


def test_a_near_miss_of_a_key_is_named_and_a_far_one_is_not():
    """``did_you_mean``: the one allowed name a typo is close to (difflib's ratio >= 0.8), and
    nothing for a key like none of them, or for a key that is no text."""
    from topo_nao.errors import did_you_mean

    assert did_you_mean("timeot", ["seed", "timeout", "retries"]) == "; did you mean timeout?"
    assert did_you_mean("colour", ["model", "x", "y", "yaw"]) == ""
    assert did_you_mean(3, ["a", "b"]) == ""
    # a short key: one wrong letter is a quarter of it (ratio 0.75)
    assert did_you_mean("legz", ["arms", "legs", "trunk", "head"]) == "; did you mean legs?"
    assert did_you_mean("foo", ["arms", "legs", "trunk", "head"]) == ""
    lines = problems(with_(robots={"a": {"colour": "red"}, "b": {}}, constraints={"zmpp": True}))
    assert any(line.startswith("holding.yaml: robots.a.colour: unknown key; allowed: model,") and "did you mean" not in line
               for line in lines), lines
    assert any(line.startswith("holding.yaml: constraints.zmpp: unknown key;") and line.endswith("; did you mean zmp?")
               for line in lines), lines


def test_control_dt_must_be_a_multiple_of_physics_dt():
    assert problems(with_(physics_dt=0.003, control_dt=0.02)) == [
        "holding.yaml: control_dt: 0.02 must be a whole multiple of physics_dt (0.003)"]


def test_partner_motion_needs_an_uncontrolled_robot():
    data = with_(partner_motion={"b": [{"joint": "LHipRoll", "amplitude": 0.1, "period": 2.0}]})
    assert problems(data) == [
        "holding.yaml: partner_motion.b: this robot is topology-controlled; scripted motion needs controlled: false"]


def test_a_position_target_needs_a_controlled_robot():
    """A target on a robot the controller does not move was accepted and never followed."""
    target = {"site": "b/l_hand_tip", "position": [0.1, 0.0, 0.3]}
    data = with_(robots={"a": {}, "b": {"x": 0.17, "controlled": False}}, targets=[target])
    assert problems(data) == [
        "holding.yaml: targets[0].site: robot 'b' is not controlled; a position target moves a controlled robot's "
        "site (the controller does not move this one)"]
    # a variant that stops the controller moving b is the scenario it makes, refused under its name
    data = with_(targets=[target], variants={"still": {"robots": {"b": {"controlled": False}}}})
    assert problems(data) == [
        "holding.yaml: variants.still.targets[0].site: robot 'b' is not controlled; a position target moves a "
        "controlled robot's site (the controller does not move this one)"]
    assert parse_scenario(with_(targets=[target]), file="holding.yaml").targets[0].site == "b/l_hand_tip"


def test_a_pair_needs_a_controlled_robot_among_its_paths():
    """A pair whose paths are all on robots the controller does not move was accepted and
    its coordinates never moved toward the schedule."""
    still = {"a": {}, "b": {"x": 0.17, "controlled": False}}
    data = with_(robots=still, pairs__0__paths=["b/l_hand-r_hand", "b/head-l_foot"])
    assert problems(data) == [
        "holding.yaml: pairs[0].paths: both paths are on robot 'b', which is not controlled; the controller moves a "
        "pair's coordinates through a controlled robot's path"]
    data = with_(robots={"a": {"controlled": False}, "b": {"x": 0.17, "controlled": False}})
    assert problems(data) == [
        "holding.yaml: robots: no robot is controlled; the topology controller needs at least one robot with "
        "controlled: true",
        "holding.yaml: pairs[0].paths: neither of the paths' robots ('a', 'b') is controlled; the controller moves a "
        "pair's coordinates through a controlled robot's path"]
    # one controlled robot among the two is enough (the built-in holds: b still)
    assert parse_scenario(with_(robots=still), file="holding.yaml").pairs[0].name == "pair0"


def test_a_motion_cost_needs_a_controlled_robot():
    """motion_cost weighs a controlled robot's step: given for a robot with controlled:
    false it was accepted and did nothing. Not given (or null) it is the default, and the
    scenario as run (scenario.yaml) writes none for that robot, so it validates again."""
    message = ("robots.b.motion_cost: the robot is not controlled (controlled: false): motion_cost weighs a "
               "controlled robot's step in the QP; remove it")
    data = with_(robots={"a": {}, "b": {"x": 0.17, "controlled": False, "motion_cost": 2.0}})
    assert problems(data) == [f"holding.yaml: {message}"]
    data = with_(robots={"a": {}, "b": {"x": 0.17, "motion_cost": 2.0}},
                 variants={"still": {"robots": {"b": {"controlled": False}}}})
    assert problems(data) == [f"holding.yaml: variants.still.{message}"]
    sc = parse_scenario(with_(robots={"a": {}, "b": {"x": 0.17, "controlled": False, "motion_cost": None}}),
                        file="holding.yaml")
    assert sc.robot("b").motion_cost == 1.0 and "motion_cost" not in sc.to_dict()["robots"]["b"]
    assert parse_scenario(sc.to_dict(), file="holding.yaml").to_dict() == sc.to_dict()
    # the default itself changes nothing: run directories written before this rule carry it
    parse_scenario(with_(robots={"a": {}, "b": {"x": 0.17, "controlled": False, "motion_cost": 1.0}}),
                   file="holding.yaml")


def test_the_site_form_names_a_real_site():
    """The form's example was 'a/l_hand', which is no site (the hand's is l_hand_tip): the
    example the message gives is a target that validates."""
    bad = with_(targets=[{"site": "l_hand_tip", "position": [0.1, 0.0, 0.3]}])
    assert problems(bad) == ["holding.yaml: targets[0].site: 'l_hand_tip' is not '<robot>/<site>' such as "
                             "'a/l_hand_tip'"]
    example = problems(bad)[0].rsplit("such as ", 1)[1].strip("'")
    sc = parse_scenario(with_(targets=[{"site": example, "position": [0.1, 0.0, 0.3]}]), file="holding.yaml")
    assert sc.targets[0].site == "a/l_hand_tip"


def test_invalid_yaml_and_missing_file(tmp_path: Path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("robots: [1,\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert info.value.problems[0].startswith(f"{bad}: line ")
    with pytest.raises(ScenarioError) as info:
        resolve_scenario_path("no-such-scenario")
    assert "built-ins: " in info.value.problems[0] and "holding" in info.value.problems[0]
    not_a_mapping = tmp_path / "list.yaml"
    not_a_mapping.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(not_a_mapping)
    assert info.value.problems == [f"{not_a_mapping}: expected a mapping with keys ['name', 'description', 'mode', "
                                   "'duration', 'physics_dt', 'control_dt', 'seed', 'robots', 'pairs', 'constraints', "
                                   "'controller', 'targets', 'partner_motion', 'motion_scale', 'success', 'recording', "
                                   "'comparison', 'disturbances', 'variants'], got a list of 2"]


def test_builtin_names_resolve_and_validate():
    builtins = builtin_scenarios()
    assert {"holding", "neck-hold", "strands"} <= set(builtins)
    assert resolve_scenario_path("holding") == resolve_scenario_path("holding.yaml") == builtins["holding"]
    for path in builtins.values():
        sc = load_scenario(path)
        assert sc.description and sc.success, path


def test_defaults_of_the_sections_and_every_criterion_are_declared():
    """A file without a section reads its declared defaults; every criterion of the
    registry (what validation and evaluation read) is a field of ``success``."""
    from topo_nao.observe.criteria import REGISTRY
    from topo_nao.scenario import ConstraintConfig, ControllerConfig, RecordingConfig, ScenarioFile

    sc = parse_scenario(MINIMAL, file="mini.yaml")
    assert sc.constraints == ConstraintConfig() and sc.controller == ControllerConfig()
    assert sc.recording == RecordingConfig() and sc.success == {}
    assert set(ScenarioFile.model_fields["success"].annotation.model_fields) == set(REGISTRY)


def test_proportions_and_subdivision_are_validated_one_line_each():
    data = with_(robots={"a": {"proportions": {"arms": 3.0, "legs": "short", "tail": 1.0}, "skeleton_subdivide": 5},
                         "b": {"x": 0.17, "skeleton_subdivide": 1.5}})
    assert sorted(problems(data)) == sorted([
        "holding.yaml: robots.a.proportions.tail: unknown key; allowed: arms, legs, trunk, head",
        "holding.yaml: robots.a.proportions.arms: 3.0 is out of range; allowed: >= 0.5 and <= 2.0",
        "holding.yaml: robots.a.proportions.legs: expected a number, got 'short'",
        "holding.yaml: robots.a.skeleton_subdivide: 5 is out of range; allowed: >= 1 and <= 4",
        "holding.yaml: robots.b.skeleton_subdivide: expected an integer, got float 1.5",
    ])
    assert problems(with_(robots={"a": {"proportions": [1.3]}, "b": {}})) == [
        "holding.yaml: robots.a.proportions: expected a mapping with keys ['arms', 'legs', 'trunk', 'head'], "
        "got a list of 1"]
    strands = {"duration": 1.0, "mode": "kinematic", "robots": {"a": {"model": "strand", "keyframe": "straight",
                                                 "proportions": {"arms": 1.2}}}}
    assert problems(strands) == ["holding.yaml: robots.a.proportions: proportions apply to a nao only, "
                                 "not to model strand"]
    sc = parse_scenario(with_(robots={"a": {"proportions": {"arms": 1.3, "legs": 0.85}, "skeleton_subdivide": 2},
                                      "b": {"x": 0.17}}), file="x.yaml")
    assert sc.robot("a").proportions == {"arms": 1.3, "legs": 0.85}
    assert sc.robot("a").skeleton_tree().path("l_hand-r_hand").num_segments == 16
    assert parse_scenario(sc.to_dict(), file="x.yaml").to_dict() == sc.to_dict()


def test_variants_replace_robot_fields_and_report_under_their_name():
    data = with_(variants={"long-arms": {"description": "x", "robots": {"a": {"proportions": {"arms": 1.3}}}},
                           "fine": {"robots": {"a": {"skeleton_subdivide": 2}, "b": {"x": 0.2}}}})
    sc = parse_scenario(data, file="m.yaml")
    assert [v.name for v in sc.variants] == ["long-arms", "fine"]
    assert sc.variants[0].scenario.robot("a").proportions == {"arms": 1.3} and sc.robot("a").proportions == {}
    assert sc.variants[1].scenario.robot("b").x == 0.2 and sc.variants[1].scenario.variants == ()
    assert parse_scenario(sc.to_dict(), file="m.yaml").to_dict() == sc.to_dict()
    bad = with_(variants={"v": {"robots": {"a": {"proportions": {"legs": 9}}, "c": {}}},
                          "w": {"robots": {"a": {"model": "strand"}}}, "BAD NAME": {"robots": {}}})
    assert sorted(problems(bad)) == sorted([
        "holding.yaml: variants.v.robots.a.proportions.legs: 9 is out of range; allowed: >= 0.5 and <= 2.0",
        "holding.yaml: variants.v.robots.c: unknown robot 'c'; robots: a, b",
        "holding.yaml: variants.w.robots.a.model: a variant cannot change a robot's model",
        "holding.yaml: variants.BAD NAME: 'BAD NAME' is not a variant name: lowercase letters, digits, '_', '.', '-' "
        "(at most 32)",
        "holding.yaml: variants.BAD NAME.robots: needs at least 1 entry",
    ])
    assert problems(with_(variants={"v": {"robots": {"a": {"proportions": {"legs": 9}}}}})) == [
        "holding.yaml: variants.v.robots.a.proportions.legs: 9 is out of range; allowed: >= 0.5 and <= 2.0"]


def test_load_scenario_overrides_take_field_paths_as_a_sweep_s_do():
    """``load_scenario(name, overrides)``: a top-level key replaces the entry, a field path sets
    one field and leaves its neighbours (``robots.b.x`` was taken as a top-level key and
    refused with the top level's keys); a path past a list's end is one line naming it."""
    base = load_scenario("holding")
    sc = load_scenario("holding", {"robots.b.x": 0.2, "pairs[0].weight": 2.0, "duration": 3.0})
    assert (sc.robots[1].x, sc.robots[1].y, sc.robots[1].controlled) == (0.2, base.robots[1].y, False)
    assert sc.pairs[0].weight == 2.0 and sc.pairs[0].paths == base.pairs[0].paths and sc.duration == 3.0
    with pytest.raises(ScenarioError) as err:
        load_scenario("holding", {"robots.b.xx": 0.2})
    assert err.value.problems[0].startswith("holding.yaml: robots.b.xx: unknown key; allowed: model, x, y")
    with pytest.raises(ScenarioError) as err:
        load_scenario("holding", {"pairs[3].weight": 1.0})
    assert err.value.problems == ["holding.yaml: pairs[3].weight: no such field in holding.yaml to override "
                                  "(a list index past the list's end, or a name where a list takes an index)"]


def test_an_override_path_says_what_is_wrong_with_it():
    """load_scenario's overrides: a key that looks like a field path and is not one, or one
    through a robot the file does not have, said "unknown key; allowed: name, description, …"
    (the top-level keys) or "robots: 3 entries; at most 2"."""
    from topo_nao.errors import ScenarioError
    from topo_nao.scenario import load_scenario

    for key in ("pairs.5.name", "pairs[-1].weight", "pairs[x].weight"):
        with pytest.raises(ScenarioError, match=r"not a field path: names joined by '\.', a list entry written \[k\]"):
            load_scenario("holding", {key: 1})
    with pytest.raises(ScenarioError, match=r"robots\.c\.x: no robot 'c' in holding\.yaml \(robots: a, b\)"):
        load_scenario("holding", {"robots.c.x": 0.2})
    assert load_scenario("holding", {"robots.b.x": 0.2, "pairs[0].weight": 2.0}).robots[1].x == 0.2
    with pytest.raises(ScenarioError) as info:  # was 'holding.yaml: unknown key', no path
        load_scenario("holding", {"": 1.0})
    assert info.value.problems == ["holding.yaml: '': not a field path: names joined by '.', a list entry written "
                                   "[k] with k ≥ 0 (pairs[0].weight)"]
