"""Scenario files: disturbances (pushes) and comparison peers, validated one line per problem
and carried into the scenarios they build."""

from __future__ import annotations

import pytest
import yaml

from topo_nao.errors import ScenarioError
from topo_nao.observe.criteria import DYNAMIC_ONLY
from topo_nao.scenario import ConstraintConfig, builtin_scenarios, load_scenario, parse_scenario

from scenario_data import holding as _holding  # noqa: E402


PUSH = {"body": "a/torso", "force": [-12.0, 0.0, 0.0], "start": 5.0, "duration": 0.2}


def test_disturbances_are_validated_one_line_per_problem():
    bad = [
        {"body": "a/Tail", "force": [1.0, 0.0, 0.0], "start": 1.0, "duration": 0.2},
        {"body": "c/torso", "force": [1.0, 0.0, 0.0], "start": 1.0, "duration": 0.2},
        {"body": "a/torso", "force": [float("nan"), 0.0, 0.0], "start": 1.0, "duration": 0.2},
        {"body": "a/torso", "force": [1.0, 0.0, 0.0], "start": -1.0, "duration": -0.2},
        {"body": "a/torso", "force": [1.0, 0.0], "start": 1.0, "duration": 0.2, "torque": [0.0, 0.0, float("inf")]},
        {"body": "a/torso", "force": [1.0, 0.0, 0.0], "start": 1.0, "duration": 0.2, "speed": 3},
    ]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_holding(disturbances=bad), file="push.yaml")
    problems = info.value.problems
    assert all(p.startswith("push.yaml: disturbances[") for p in problems), problems
    expected = ["[0].body: unknown body 'Tail' of model nao; bodies:", "[1].body: unknown robot 'c'; robots: a, b",
                "[2].force[0]: expected a finite number", "[3].start: -1.0 is out of range",
                "[3].duration: -0.2 is out of range", "[4].force: expected a list of 3 numbers",
                "[4].torque[2]: expected a finite number", "[5].speed: unknown key"]
    for text in expected:
        assert sum(text in p for p in problems) == 1, (text, problems)
    assert len(problems) == len(expected)
    with pytest.raises(ScenarioError) as info:
        data = _holding(disturbances=[PUSH], mode="kinematic")
        data["success"] = {k: v for k, v in data["success"].items() if k not in DYNAMIC_ONLY}  # refused too
        parse_scenario(data, file="push.yaml")
    assert info.value.problems == ["push.yaml: disturbances: pushes need physics: mode is 'kinematic', use mode: dynamic"]


def test_validate_cli_rejects_bad_disturbances(tmp_path, capsys):
    from topo_nao.app.cli import main

    path = tmp_path / "push.yaml"
    path.write_text(yaml.safe_dump(_holding(disturbances=[{**PUSH, "duration": 0.0}])))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{path}: disturbances[0].duration: 0.0 is out of range; allowed: > 0.0 and <= 3600.0"]


def _interpolation(**comparison) -> dict:
    data = yaml.safe_load(builtin_scenarios()["interpolation"].read_text())
    data["comparison"].update(comparison)
    return data


def test_peer_runs_are_validated_one_line_per_problem():
    peers = {
        "bad_line": {"line": "curved"},
        "bad_value": {"overrides": {"constraints.sigma": 5.0}},
        "bad_field": {"overrides": {"constraints.zmpp": True}},
        "bad_index": {"overrides": {"pairs[3].weight": 2.0}},
        "topology": {},
    }
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_interpolation(peers=peers), file="i.yaml")
    problems = [line for line in info.value.problems if ": success." not in line]  # (no peer joint_space: below)
    assert problems[:2] == [
        "i.yaml: comparison.peers.bad_line.line: 'curved' is not allowed; allowed: none, raw, tracked",
        "i.yaml: comparison.peers.topology: a peer needs a name other than the main run's ('topology')"]
    # the overrides are judged on the scenario they make, one line each, naming the peer
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_interpolation(peers={k: v for k, v in peers.items() if k.startswith("bad_") and k != "bad_line"}
                                      | {"joint_space": {"line": "raw"}}), file="i.yaml")
    assert info.value.problems == [
        "i.yaml: comparison.peers.bad_value.overrides.constraints.sigma: 5.0 is out of range; allowed: > 0.0 and <= 0.5",
        "i.yaml: comparison.peers.bad_field.overrides.constraints.zmpp: unknown key; allowed: sigma, sigma_all_pairs, "
        "com_margin, angular_momentum_max, collision_distance, feet_fixed, writhe_bound, robot_distance, "
        "self_distance, zmp, zmp_margin, tilt_max; did you mean zmp?",
        "i.yaml: comparison.peers.bad_index.overrides.pairs[3].weight: cannot be set on this scenario (a list index "
        "out of range, or a path through a value that is not a mapping)"]
    data = _interpolation(peers={"joint_space": {"line": "raw"}})
    del data["comparison"]["joint_space"]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, file="i.yaml")
    assert info.value.problems == ["i.yaml: comparison.peers.joint_space.line: 'raw' needs comparison.joint_space "
                                   "(the line's end posture)"]
    # a joint_space given but invalid is its own line, not also one per peer that needs it
    data = _interpolation(peers={"joint_space": {"line": "raw"}})
    data["comparison"]["joint_space"]["end"] = data["comparison"]["joint_space"]["start"]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, file="i.yaml")
    assert info.value.problems == ["i.yaml: comparison.joint_space.end: 0.5 must be after start (0.5)"]


def test_peer_scenarios_carry_their_overrides_and_round_trip():
    sc = load_scenario("interpolation")
    peers = {p.name: p for p in sc.peers}
    assert list(peers) == ["joint_space", "joint_space_constrained", "topology_paper"]
    paper = peers["topology_paper"].scenario.constraints
    assert not paper.sigma_all_pairs and not paper.robot_distance and not paper.self_distance and paper.writhe_bound
    tracked = peers["joint_space_constrained"]
    assert tracked.line == "tracked" and tracked.scenario.controller.writhe_weight == 0.0
    assert not tracked.scenario.constraints.writhe_bound and tracked.scenario.constraints.robot_distance
    assert sc.constraints == ConstraintConfig()  # the main run keeps every row
    again = parse_scenario(yaml.safe_load(yaml.safe_dump(sc.to_dict(), sort_keys=False)), file="interpolation.yaml")
    assert [(p.name, p.line, p.overrides) for p in again.peers] == [(p.name, p.line, p.overrides) for p in sc.peers]
