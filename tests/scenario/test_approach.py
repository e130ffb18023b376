"""``robots.<r>.approach`` (docs/scenarios.md "Approach"): the sizing of the steps from the
placements (the pure part, topo_nao.scenario.approach), the steps a scenario and each run of
a sweep get from it, the validation lines, scenario.yaml's round trip, and — slow — that an
approach with no gap is the run without it, bit for bit."""

from __future__ import annotations

import copy
import json
import math
import subprocess

import pytest
import yaml

from topo_nao.errors import ScenarioError
from topo_nao.scenario import builtin_scenarios, parse_scenario
from topo_nao.scenario.approach import (ApproachPlan, approach_entry, approach_warning, forward_gap,
                                        plan_approach)
from topo_nao.scenario.timing import timing_warnings

from cli_inputs import call  # noqa: E402


def _base() -> dict:
    """partner-approach (its approach to 17 cm), b at 19 cm."""
    return yaml.safe_load(builtin_scenarios()["partner-approach"].read_text())


def _parse(change=None, file: str = "ap.yaml"):
    data = _base()
    if change is not None:
        change(data)
    return parse_scenario(data, file=file)


def _problems(change) -> list[str]:
    with pytest.raises(ScenarioError) as exc:
        _parse(change)
    return exc.value.problems


# ----------------------------------------------------------------------------- the sizing


def test_the_forward_gap_is_along_the_robots_heading_less_the_distance():
    assert forward_gap(0.0, 0.0, 0.0, 0.19, 0.0, 0.17) == pytest.approx(0.02)
    assert forward_gap(0.0, 0.0, 0.0, 0.19, 0.05, 0.17) == pytest.approx(0.02)  # sideways: not closed
    assert forward_gap(0.1, 0.2, math.pi / 2, 0.1, 0.4, 0.17) == pytest.approx(0.03)  # facing +y
    assert forward_gap(0.0, 0.0, math.pi, 0.19, 0.0, 0.17) == pytest.approx(-0.36)  # b behind a
    assert forward_gap(0.0, 0.0, 0.1, 0.19, 0.0, 0.17) == pytest.approx(0.19 * math.cos(0.1) - 0.17)


def test_no_steps_within_the_tolerance_two_equal_steps_up_to_3_cm_capped_above():
    assert plan_approach(-0.05).steps == [] and plan_approach(0.0).steps == []
    assert plan_approach(0.002).steps == []  # the tolerance itself: no steps
    assert plan_approach(0.0021).steps == [("right", 0.0021), ("left", 0.0021)]
    assert plan_approach(0.019999999999999) == ApproachPlan(0.019999999999999, 0.02, False)  # to the micrometre
    assert plan_approach(0.03).steps == [("right", 0.03), ("left", 0.03)] and not plan_approach(0.03).capped
    capped = plan_approach(0.045)
    assert capped.capped and capped.steps == [("right", 0.03), ("left", 0.03)]
    assert capped.left_m == pytest.approx(0.015) and plan_approach(0.001).left_m == 0.001
    assert approach_warning("a", plan_approach(0.02), "b", 0.17) is None
    assert approach_warning("a", capped, "b", 0.17) == (
        "robots.a.approach: the gap to b is 4.5 cm, over two steps' reach: the steps are capped at 3 cm each and b "
        "stands 18.5 cm in front, not 17 cm")
    assert approach_entry(plan_approach(0.0), "b", 0.17) == {
        "partner": "b", "distance_m": 0.17, "gap_m": 0.0, "capped": False, "steps": [], "gap_left_m": 0.0}


# ----------------------------------------------------------------------------- the scenario


def test_the_builtin_approaches_b_at_19_cm_to_17_cm_with_the_examples_two_2_cm_steps():
    sc = parse_scenario(yaml.safe_load(builtin_scenarios()["partner-approach"].read_text()), file="ap.yaml")
    a = sc.robot("a")
    assert a.approach.partner == "b" and a.approach.distance == 0.17 and sc.robot("b").x == 0.19
    # the steps of examples/partner-steps.yaml, written out there
    assert [(s.foot, s.forward, s.lift, s.start) for s in a.steps] == [("right", 0.02, 0.012, None),
                                                                        ("left", 0.02, 0.012, None)]
    assert timing_warnings(sc) == []
    # to 17.5 cm: two 1.5 cm steps
    half = _parse(lambda d: d["robots"]["a"]["approach"].update(distance=0.175)).robot("a")
    assert [(s.foot, s.forward) for s in half.steps] == [("right", 0.015), ("left", 0.015)]


@pytest.mark.parametrize(("x", "y", "yaw", "forward"), [(0.17, 0.0, 0.0, None), (0.171, 0.0, 0.0, None),
                                                        (0.18, 0.01, 0.05, 0.01), (0.195, -0.02, 0.0, 0.025)])
def test_the_steps_follow_bs_placement(x, y, yaw, forward):
    sc = _parse(lambda d: d["robots"]["b"].update(x=x, y=y, yaw=yaw))
    steps = sc.robot("a").steps
    assert [(s.foot, s.forward) for s in steps] == ([] if forward is None else [("right", forward), ("left", forward)])


def test_a_placed_robot_approaches_from_where_place_puts_it():
    """b placed with place (relative to a, turned): the gap is from the resolved placement;
    a turned robot steps along its own heading."""
    def change(d):
        d["robots"]["a"].update(yaw=0.3)
        d["robots"]["b"] = {"place": {"relative_to": "a", "distance": 0.185, "bearing": 0.0}, "keyframe": "stand",
                            "controlled": False}
    sc = _parse(change)
    assert [s.forward for s in sc.robot("a").steps] == [0.015, 0.015]


def test_a_capped_approach_says_so_in_the_warnings():
    sc = _parse(lambda d: d["robots"]["b"].update(x=0.25))
    assert [s.forward for s in sc.robot("a").steps] == [0.03, 0.03]
    assert timing_warnings(sc)[0].startswith("robots.a.approach: the gap to b is 8.0 cm, over two steps' reach")


def test_scenario_yaml_keeps_the_approach_not_its_steps_and_reads_back_the_same():
    sc = _parse(lambda d: d["robots"]["b"].update(x=0.185))
    out = sc.to_dict()["robots"]["a"]
    assert out["approach"] == {"partner": "b", "distance": 0.17, "start": None, "lift": 0.012} and "steps" not in out
    again = parse_scenario(yaml.safe_load(sc.to_yaml()), file="scenario.yaml")
    assert again.robot("a").steps == sc.robot("a").steps and [s.forward for s in again.robot("a").steps] == [0.015] * 2
    plain = parse_scenario(yaml.safe_load(builtin_scenarios()["partner-moves"].read_text()), file="pm.yaml")
    assert "approach" not in plain.to_dict()["robots"]["a"]  # the files written before approach existed


def test_a_sweep_over_bs_x_resizes_the_steps_run_by_run(tmp_path):
    from topo_nao.sweep import load_sweep
    from topo_nao.sweep.expansion import expand_sweep

    sweep = tmp_path / "s.yaml"
    sweep.write_text(yaml.safe_dump({"base": str(builtin_scenarios()["partner-approach"]), "seed": 0,
                                     "overrides": {"recording": {"enabled": False}, "robots.a.approach.distance": 0.17},
                                     "grid": {"robots.b.x": [0.165, 0.17, 0.18, 0.19, 0.21]}}))
    runs = expand_sweep(load_sweep(sweep))
    steps = [[s.forward for s in parse_scenario(r.data, file="r.yaml").robot("a").steps] for r in runs]
    assert steps == [[], [], [0.01, 0.01], [0.02, 0.02], [0.03, 0.03]]


def test_the_control_override_null_removes_the_approach(tmp_path):
    from topo_nao.sweep import load_sweep
    from topo_nao.sweep.schema import resolve_sweep_path
    from topo_nao.sweep.expansion import expand_sweep

    data = yaml.safe_load(resolve_sweep_path("sweep-robust-partner-steps-control").read_text())
    data["base"] = str(builtin_scenarios()[data["base"]])
    data["random"]["samples"] = 3
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    for run in expand_sweep(load_sweep(tmp_path / "c.yaml")):
        a = parse_scenario(run.data, file="r.yaml").robot("a")
        assert a.approach is None and a.steps == []


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(("change", "line"), [
    (lambda d: d["robots"]["a"]["approach"].update(partner="c"),
     "ap.yaml: robots.a.approach.partner: unknown robot 'c'; robots: a, b"),
    (lambda d: d["robots"]["a"]["approach"].update(partner="a"),
     "ap.yaml: robots.a.approach.partner: a robot cannot approach itself"),
    (lambda d: d["robots"]["b"].update(approach={"partner": "a", "distance": 0.17}),
     "ap.yaml: robots.b.approach: the robot is not controlled (controlled: false): its approach's steps are planned "
     "by the controller; remove it or set controlled: true"),
    (lambda d: d["robots"]["a"].update(steps=[{"foot": "left", "forward": 0.01}]),
     "ap.yaml: robots.a.approach: given together with steps: the approach makes the robot's steps; give one or the "
     "other"),
    (lambda d: d["robots"]["a"]["approach"].update(distance=0.0),
     "ap.yaml: robots.a.approach.distance: 0.0 is out of range; allowed: > 0.0 and <= 1.0"),
    (lambda d: d["pairs"][0]["contact"].update(start=5.0),
     "ap.yaml: robots.a.approach: the robot steps until 9 s (its last step, back to standing and the hand-back), "
     "after pairs[0].contact.start (5 s): a robot of a contact hold steps before the hold closes; start the contact "
     "at 9 s or later"),
    (lambda d: d["comparison"]["frozen"].update(start=3.0),
     "ap.yaml: comparison.frozen.start: 3 s: the frozen peer would freeze a while it steps (until 9 s); freeze it at "
     "9 s or later"),
])
def test_each_problem_is_one_line(change, line):
    assert line in _problems(change)


def test_the_step_checks_apply_to_the_two_steps_whatever_the_gap():
    """b at 17 cm (no steps to take) with a contact hold at 5 s: refused as at 19 cm, so a
    sweep's draws are valid or not all alike."""
    def change(d):
        d["robots"]["b"]["x"] = 0.17
        d["pairs"][0]["contact"]["start"] = 5.0
    assert any(p.startswith("ap.yaml: robots.a.approach: the robot steps until 9 s") for p in _problems(change))
    def short(d):
        d["duration"] = 8.0
        d.pop("comparison")
        d["success"].pop("frozen_min_writhe_error")
        d["success"].pop("controlled_writhe_error_max")
    assert ("ap.yaml: duration: robots.a.approach: its two steps: the robot stands again and hands back at 9 s, after "
            "the end of the run (8 s): a step needs 3 s from the middle (4 s more for each next one) and 1.8 s to come back; "
            "make duration at least 9") in _problems(short)


def test_an_approach_of_a_strand_or_in_a_kinematic_run_is_refused():
    def strand(d):
        d["robots"]["a"].update(model="strand", keyframe="straight")
    assert "ap.yaml: robots.a.approach: a strand has no feet to step with: an approach is a Nao's" in _problems(strand)
    problems = _problems(lambda d: d.update(mode="kinematic"))
    assert any(p.startswith("ap.yaml: robots.a.approach: steps need physics") for p in problems), problems


def test_the_validate_command_says_it_in_one_line_and_exits_2(tmp_path):
    data = _base()
    data["robots"]["a"]["approach"]["partner"] = "zz"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, out, err = call("validate", str(path))
    assert code == 2 and err.strip().splitlines() == [f"{path}: robots.a.approach.partner: unknown robot 'zz'; "
                                                      "robots: a, b"], (out, err)


# ----------------------------------------------------------------------------- the no-gap identity


@pytest.mark.slow
def test_an_approach_with_no_gap_is_the_run_without_it_bit_for_bit(tmp_path):
    """b at 17 cm + 1 mm (within the 2 mm tolerance): the run with the approach and the run
    with it removed give the same timeseries.csv and joints.csv text and the same metrics
    (less wall times — control_ms, wall_s, timing_ms —, versions, and the approach's own entry)."""
    data = _base()
    data["robots"]["b"]["x"] = 0.171
    data["duration"] = 16.0
    data["recording"] = {"enabled": False}
    plain = copy.deepcopy(data)
    del plain["robots"]["a"]["approach"]
    outs = {}
    for name, d in (("with", data), ("without", plain)):
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(d, sort_keys=False))
        code, out, err = call("run", str(path), "--no-recording", "--quiet", "--out", str(tmp_path / name))
        assert code in (0, 1), (out, err)
        outs[name] = tmp_path / name
    for f in ("timeseries.csv", "joints.csv"):  # every column but the control frame's wall time
        assert _without_wall_time(outs["with"] / f) == _without_wall_time(outs["without"] / f), f

    def comparable(m):
        m = json.loads(json.dumps(m))
        for k in ("wall_s", "realtime_factor", "timing_ms", "versions"):
            m.pop(k, None)
        for part in m.get("comparison", {}).values():
            for k in ("wall_s", "realtime_factor", "timing_ms"):
                part.pop(k, None)
        return m

    w = json.loads((outs["with"] / "metrics.json").read_text())
    wo = json.loads((outs["without"] / "metrics.json").read_text())
    assert w["robots"]["a"].pop("approach") == {"partner": "b", "distance_m": 0.17, "gap_m": pytest.approx(0.001),
                                                "capped": False, "steps": [], "gap_left_m": pytest.approx(0.001)}
    assert comparable(w) == comparable(wo)


def _without_wall_time(path) -> list[list[str]]:
    """A CSV's cells as written, less the columns of wall times (``control_ms``)."""
    import csv

    rows = list(csv.reader(path.open(newline="")))
    keep = [k for k, name in enumerate(rows[0]) if not name.endswith("_ms")]
    return [[row[k] for k in keep] for row in rows]


@pytest.mark.slow
def test_a_capped_approach_steps_3_cm_and_its_run_says_so(tmp_path):
    """b at 25 cm, to 17 cm: two 3 cm steps; metrics.json says what the approach did and its
    warnings that it was capped; both feet land 3 cm further forward."""
    data = _base()
    data["robots"]["b"]["x"] = 0.25
    data.update(duration=10.0, recording={"enabled": False})
    data.pop("comparison")
    for key in ("frozen_min_writhe_error", "controlled_writhe_error_max"):
        data["success"].pop(key)
    path = tmp_path / "capped.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, out, err = call("run", str(path), "--no-recording", "--quiet", "--out", str(tmp_path / "r"))
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    approach = metrics["robots"]["a"]["approach"]
    assert approach["capped"] and approach["gap_m"] == pytest.approx(0.08) and approach["gap_left_m"] == pytest.approx(0.05)
    assert [(s["foot"], s["forward_m"]) for s in approach["steps"]] == [("right", 0.03), ("left", 0.03)]
    assert metrics["warnings"][0] == ("robots.a.approach: the gap to b is 8.0 cm, over two steps' reach: the steps "
                                      "are capped at 3 cm each and b stands 22.0 cm in front, not 17 cm")
    holds = metrics["robots"]["a"]["footholds"]
    assert all(abs(holds[site]["stepped_m"] - 0.03) < 0.003 for site in holds), holds
    assert not metrics["robots"]["a"]["fell"]
