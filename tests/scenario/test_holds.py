"""Scenario files: hold windows and contact blocks, validated; the default hold window."""

from __future__ import annotations

import math

import pytest

from topo_nao.scenario import parse_scenario
from topo_nao.errors import ScenarioError

from scenario_data import holding_pair as _holding  # noqa: E402


def test_hold_window_and_contact_are_validated():
    bad = _holding(8.0, contact={"start": -1.0, "force": [3.0, 0.5], "bodies": ["LWing"], "onto": "Head"})
    bad["success"]["hold_window"] = [5.0, 4.0]
    with pytest.raises(ScenarioError) as err:
        parse_scenario(bad, file="holding.yaml")
    lines = err.value.problems
    assert any(line.startswith("holding.yaml: pairs[0].contact.bodies[0]: unknown body 'LWing' of model nao")
               for line in lines)
    assert any(line.startswith("holding.yaml: pairs[0].contact.onto: expected a list") for line in lines)
    assert any(line.startswith("holding.yaml: pairs[0].contact.start: -1.0 is out of range") for line in lines)
    assert any(line.startswith("holding.yaml: pairs[0].contact.force: [3.0, 0.5]: the lower bound") for line in lines)
    assert any(line.startswith("holding.yaml: success.hold_window: [5.0, 4.0]: the window is empty") for line in lines)


def test_a_clearance_needs_clear_bodies_and_is_read():
    """contact.clearance is kept from the clear bodies: without any it is an error, not
    ignored; with them it reaches the controller's hold (its distance rows)."""
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_holding(8.0, contact={"start": 3.0, "clearance": 0.03}), file="holding.yaml")
    assert err.value.problems == ["holding.yaml: pairs[0].contact.clearance: needs clear: the clearance is kept from "
                                  "the clear bodies, and there are none"]
    sc = parse_scenario(_holding(8.0, contact={"start": 3.0, "clear": ["Head"], "clearance": 0.03}), file="holding.yaml")
    assert sc.pairs[0].contact.clearance == 0.03
    from topo_nao import Simulation
    sim = Simulation(sc)
    (hold,) = sim.controller.holds.values()
    assert hold.approach.clearance == 0.03 and hold.approach.clear.sum() == 1


def test_a_contact_hold_without_distance_rows_is_invalid():
    data = _holding(8.0)
    data["constraints"]["robot_distance"] = False
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, file="holding.yaml")
    assert err.value.problems == ["holding.yaml: pairs[0].contact: a contact hold needs the robot-robot distance "
                                  "rows it closes; remove constraints.robot_distance: false or the contact block"]


def test_default_hold_window_starts_after_the_last_keyframe():
    sc = parse_scenario(_holding(8.0), file="holding.yaml")
    assert sc.hold_window() == (4.0, 8.0)  # last keyframe 3 s + 1 s of settling
    data = _holding(8.0)
    data["success"]["hold_window"] = [5.0, None]
    assert parse_scenario(data, file="holding.yaml").hold_window() == (5.0, 8.0)
    assert math.isclose(parse_scenario(_holding(3.5), file="holding.yaml").hold_window()[0], 3.5)


def test_the_contact_holds_of_one_robot_pair_share_one_squeeze(tmp_path):
    """The controller runs one squeeze and one approach per robot pair, from the first
    hold's force, max_depth and approach_speed: a later hold of the same two robots that
    gives others is refused (was: accepted, its values ignored); start and clearance may
    differ (the earliest start and the largest clearance apply)."""
    from topo_nao.scenario import builtin_scenarios, load_yaml
    from cli_inputs import call, write

    data = load_yaml(builtin_scenarios()["mutual-hold"])
    data["pairs"][0]["contact"] = {"start": 3.0, "force": [0.5, 1.0]}
    data["pairs"][1]["contact"] = {"start": 3.0, "force": [4.0, 5.0], "max_depth": 0.03, "approach_speed": 0.2}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, file="mutual-hold.yaml")
    assert err.value.problems == [
        "mutual-hold.yaml: pairs[1].contact.force: [4.0, 5.0] differs from pairs[0].contact.force [0.5, 1.0]: the "
        "contact holds of one robot pair share one squeeze (the normal force between a and b); give them the same band",
        "mutual-hold.yaml: pairs[1].contact.max_depth: 0.03 differs from pairs[0].contact.max_depth 0.02: the contact "
        "holds of one robot pair share one squeeze (the normal force between a and b); give them the same depth",
        "mutual-hold.yaml: pairs[1].contact.approach_speed: 0.2 differs from pairs[0].contact.approach_speed 0.1: the "
        "contact holds of one robot pair share one approach (the distance rows between a and b); give them the same "
        "speed"]
    path = write(tmp_path / "m.yaml", data)
    code, out, stderr = call("validate", path)
    assert code == 2 and stderr.splitlines()[0].startswith(f"{path}: pairs[1].contact.force: [4.0, 5.0] differs"), stderr
    # the same band, another start and a clearance: valid, combined as the controller does
    data["pairs"][1]["contact"] = {"start": 4.0, "force": [0.5, 1.0], "clear": ["Head"], "clearance": 0.01}
    sc = parse_scenario(data, file="mutual-hold.yaml")
    assert [p.contact.start for p in sc.pairs] == [3.0, 4.0]
