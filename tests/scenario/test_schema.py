"""The declared schema (topo_nao/scenario/schema/) and what follows from it: the JSON
Schema, the field reference of docs/scenarios.md, and the reader's rule that every input
means what it says or is refused (issue 21: absent is not invalid; issue 24: one
declaration). Placement relative to another robot (``robots.<r>.place``).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import typing
from pathlib import Path

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from topo_nao.app import cli
from topo_nao.errors import ScenarioError
from topo_nao.scenario import (
    ScenarioFile,
    SweepFile,
    builtin_scenarios,
    builtin_sweeps,
    declared_at,
    format_field_path,
    load_scenario,
    load_yaml,
    parse_scenario,
    show_value,
)
from topo_nao.scenario.reference import DOCS, docs_with_reference, json_schema
from topo_nao.sweep import expand_sweep, load_sweep, parse_sweep

FUZZ_SCALE = float(os.environ.get("TOPO_NAO_FUZZ_SCALE", "1"))
"""Multiplies the property tests' example counts (TOPO_NAO_FUZZ_SCALE=20: a long hunt)."""
FUZZ_FIXED = "TOPO_NAO_FUZZ_SCALE" not in os.environ
"""Without TOPO_NAO_FUZZ_SCALE the examples are the same every run (CI is repeatable)."""

SCENARIOS = {name: load_yaml(path) for name, path in builtin_scenarios().items()}
SWEEPS = {name: load_yaml(path) for name, path in builtin_sweeps().items()}
SCENARIO_SCHEMA = jsonschema.Draft202012Validator(json_schema("scenario"))
SWEEP_SCHEMA = jsonschema.Draft202012Validator(json_schema("sweep"))


def call(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def problems_of(data, file="s.yaml") -> list[str]:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, file=file)
    return info.value.problems


# ----------------------------------------------------------------------------- the declaration


def test_declaration_agrees_with_the_models():
    from topo_nao.files import is_plain_name
    from topo_nao.robots.nao_limits import PROPORTION_PARTS
    from topo_nao.robots.skeleton import MAX_SUBDIVIDE, TREES
    from topo_nao.scenario.schema import bounds, robots

    assert robots.MODEL_KINDS == tuple(TREES)
    assert robots.RobotBody.model_fields["model"].annotation.__args__ == tuple(TREES)
    assert bounds.MAX_SUBDIVIDE == MAX_SUBDIVIDE and robots.PROPORTION_KEYS == tuple(PROPORTION_PARTS)
    from topo_nao.robots.catalog import DEFAULT_KEYFRAME, body_names
    from topo_nao.scenario.schema.pairs import HOLD_BODIES

    assert robots.DEFAULT_KEYFRAMES == DEFAULT_KEYFRAME
    assert set(HOLD_BODIES) == set(TREES) and all(set(b) <= body_names(k) for k, b in HOLD_BODIES.items())
    for name in ["a", "run-1", "a.b", "a.", "a..b", "..", ".a", "-a", "x" * 64, "x" * 65, "a/b", "a b", "ä", "a._-"]:
        assert (bool(re.fullmatch(bounds.PLAIN_NAME_PATTERN, name)) and len(name) <= 64) == is_plain_name(name), name


@settings(max_examples=int(300 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED)
@given(st.text(alphabet="ab.-_/ 0Zäü拥抱\u0308²\u3000，", max_size=70))
def test_run_name_pattern_is_outputs_rule(name):
    """A scenario's or sweep's name (letters of any script) as the declaration reads it
    (pydantic's regex engine) and as the run directory's check does."""
    from pydantic import TypeAdapter, ValidationError

    from topo_nao.files import is_run_name, run_name
    from topo_nao.scenario.schema.bounds import RunName

    try:
        TypeAdapter(RunName).validate_python(name)
        declared = True
    except ValidationError:
        declared = False
    assert declared == is_run_name(name), name
    assert is_run_name(run_name(name, "x"))


@settings(max_examples=int(200 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED)
@given(st.text(alphabet="ab.-_/ 0Z", max_size=70))
def test_plain_name_pattern_is_outputs_rule(name):
    from topo_nao.files import is_plain_name
    from topo_nao.scenario.schema.bounds import PLAIN_NAME_PATTERN

    assert (re.fullmatch(PLAIN_NAME_PATTERN, name) is not None and len(name) <= 64) == is_plain_name(name)


def test_docs_field_reference_is_generated_from_the_declaration():
    """CI fails when docs/scenarios.md's field reference and the declaration differ
    (regenerate with `python -m topo_nao.scenario.reference`)."""
    text = DOCS.read_text(encoding="utf-8")
    assert text == docs_with_reference(text), "docs/scenarios.md: run `python -m topo_nao.scenario.reference`"
    for field in ("robots.<name>.place", "pairs[k].schedule[i]", "success", "random", "disturbances[k]"):
        assert f"#### `{field}`" in text


def test_documented_example_is_a_valid_scenario():
    text = DOCS.read_text(encoding="utf-8")
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    sc = parse_scenario(yaml.safe_load(block), file="scenarios.md")
    assert sc.robot("b").x == 0.17 and sc.placements["b"].relative_to == "a"
    assert SCENARIO_SCHEMA.is_valid(yaml.safe_load(block))


def test_the_json_schemas_are_valid_and_every_builtin_meets_them():
    jsonschema.Draft202012Validator.check_schema(json_schema("scenario"))
    jsonschema.Draft202012Validator.check_schema(json_schema("sweep"))
    for name, data in SCENARIOS.items():
        assert not list(SCENARIO_SCHEMA.iter_errors(data)), name
    for name, data in SWEEPS.items():
        assert not list(SWEEP_SCHEMA.iter_errors(data)), name


def test_schema_command(tmp_path):
    code, out, err = call("schema")
    assert code == 0 and json.loads(out) == json_schema("scenario"), err
    code, out, _ = call("schema", "--sweep", "--out", tmp_path / "sweep.schema.json")
    assert code == 0 and json.loads((tmp_path / "sweep.schema.json").read_text()) == json_schema("sweep")
    assert call("schema", "--out", tmp_path)[0] == 2
    # a missing folder is made (as export --out); a path through a file is one line, exit 2
    code, out, _ = call("schema", "--out", tmp_path / "new" / "deeper" / "scenario.schema.json")
    assert code == 0 and json.loads((tmp_path / "new" / "deeper" / "scenario.schema.json").read_text())
    code, _, err = call("schema", "--out", tmp_path / "sweep.schema.json" / "x.json")
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err


def _schema_nodes(node, where="#"):
    """(JSON pointer, subschema) of every subschema of a JSON Schema."""
    if isinstance(node, dict):
        yield where, node
        for key, value in node.items():
            yield from _schema_nodes(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _schema_nodes(value, f"{where}/{i}")


def _reader_refuses(data, kind="scenario", tmp_path=None) -> bool:
    try:
        parse_scenario(data, file="s.yaml") if kind == "scenario" else parse_sweep(data, tmp_path / "s.yaml")
    except ScenarioError:
        return True
    return False


def test_a_mappings_length_is_its_number_of_entries_in_the_json_schema(tmp_path):
    """QA 5: ``comparison.peers``'s min_length came out as ``"minLength": 1`` (a string's
    length, which says nothing of an object): ``comparison: {peers: {}}`` met the JSON
    Schema and failed validate. Every mapping's and list's length is minProperties /
    minItems (robots 1..2, peers, variants' robots, a sweep's grid values and ranges), and
    the JSON Schema and the reader agree on each at and past its bounds."""
    for kind in ("scenario", "sweep"):
        for where, node in _schema_nodes(json_schema(kind)):
            if node.get("type") != "string":
                assert not {"minLength", "maxLength"} & set(node), (kind, where, node)
    robots = SCENARIOS["holding"]["robots"]
    cases = {
        "peers {}": (_holding(comparison={"peers": {}}), False),
        "one peer": (_holding(comparison={"peers": {"p": {"line": "none"}}}), True),
        "no robots": (_holding(robots={}), False),
        "one robot": ({"duration": 1.0, "robots": {"a": {}}}, True),
        "two robots": (_holding(), True),
        "three robots": (_holding(robots={**robots, "c": {"x": 1.0}}), False),
        "a variant replacing no robot": (_holding(variants={"v": {"robots": {}}}), False),
    }
    for name, (data, valid) in cases.items():
        assert _reader_refuses(data) is not valid, name
        assert SCENARIO_SCHEMA.is_valid(data) is valid, name
    sweeps = {
        "ranges {}": ({"base": "holding", "random": {"samples": 2, "ranges": {}}}, False),
        "one range": ({"base": "holding", "random": {"samples": 2, "ranges": {"robots.b.y": [0.0, 0.1]}}}, True),
        "an empty grid list": ({"base": "holding", "grid": {"robots.b.x": []}}, False),
        "a grid of one value": ({"base": "holding", "grid": {"robots.b.x": [0.17]}}, True),
    }
    for name, (data, valid) in sweeps.items():
        assert _reader_refuses(data, "sweep", tmp_path) is not valid, name
        assert SWEEP_SCHEMA.is_valid(data) is valid, name


def test_a_null_entry_is_refused_by_the_json_schema_where_the_reader_refuses_it():
    """QA 6: a named entry given as null is the entry with every default (the reader's
    rule); ``variants: {v1: }`` met the JSON Schema and validate said
    ``variants.v1.robots: missing (required)``. The robots, peers, scripted motions and a
    variant's robots, whose empty entry is valid, stay accepted as null by both."""
    robots = SCENARIOS["holding"]["robots"]
    cases = {
        "variants.v1: null": (_holding(variants={"v1": None}), False),
        "variants.v1.robots.b: null": (_holding(variants={"v1": {"robots": {"b": None}}}), True),
        "robots.b: null": (_holding(robots={**robots, "b": None}), True),
        "comparison.peers.p: null": (_holding(comparison={"peers": {"p": None}}), True),
        "partner_motion.b: null": (_holding(partner_motion={"b": None}), True),
    }
    for name, (data, valid) in cases.items():
        assert _reader_refuses(data) is not valid, name
        assert SCENARIO_SCHEMA.is_valid(data) is valid, name


def _holding(**changes):
    data = copy.deepcopy(SCENARIOS["holding"])
    for path, value in changes.items():
        node, keys = data, path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return data


KEYFRAME = {"time": 3.0, "writhe": -0.45, "center": [0.5, 0.3], "density": 0.6}

BAD_WITHOUT_THE_MODEL = {
    "mode": _holding(mode="dynamc"),
    "duration": _holding(duration=-1.0),
    "no duration": {k: v for k, v in SCENARIOS["holding"].items() if k != "duration"},
    "scale": _holding(robots__a__scale=5),
    "unknown key": _holding(robots__a__colour="red"),
    "sigma": _holding(constraints={"sigma": 2}),
    "writhe text": _holding(pairs__0__schedule__1__writhe="high"),
    "proportion part": _holding(robots__a__proportions={"tail": 1.0}),
    "proportion range": _holding(robots__a__proportions={"arms": 3.0}),
    "subdivide": _holding(robots__a__skeleton_subdivide=1.5),
    "name": _holding(name="../../x"),
    "pair name": _holding(pairs__0__name="ho/ld"),
    "physics_dt": _holding(physics_dt=1e-320),
    "seed": _holding(seed=2**40),
    "x": _holding(robots__b__x=1e6),
    "motion_cost": _holding(robots__a__motion_cost=1e300),
    "motion_cost of a robot not controlled": _holding(robots__b__motion_cost=2.0),
    "gain": _holding(controller={"writhe_weight": 1e300}),
    "position": _holding(targets=[{"site": "a/l_hand_tip", "position": [0, 0, 1e9]}]),
    "every": _holding(recording={"every": 10**9}),
    "17 pairs": _holding(pairs=SCENARIOS["holding"]["pairs"] * 17),
    "1001 keyframes": _holding(pairs__0__schedule=[{"time": 0.0, "from_current": True}] * 1001),
    "keyframe without center and density": _holding(pairs__0__schedule__1={"time": 3.0, "writhe": -0.2}),
    "keyframe from_current with writhe": _holding(pairs__0__schedule__0={"time": 0.0, "from_current": True,
                                                                         "writhe": 0.1}),
    "place and x": _holding(robots__b__place={"relative_to": "a", "distance": 0.2}),
    "facing and yaw": _holding(robots__b={"place": {"relative_to": "a", "distance": 0.2, "facing": True,
                                                    "yaw": 0.1}, "controlled": False}),
    "robot name": _holding(robots={"A": {}, "b": {"x": 0.17}}),
    "three robots": _holding(robots={"a": {}, "b": {"x": 0.17}, "c": {"x": 1.0}}),
    "no robots": _holding(robots={}),
    "criterion": _holding(success={"writhe_error": 0.1}),
    "hold window": _holding(success={"hold_window": [1.0]}),
    "force": _holding(disturbances=[{"body": "a/torso", "force": [1.0, 0.0], "start": 1.0, "duration": 0.2}]),
    "push duration": _holding(disturbances=[{"body": "a/torso", "force": [1.0, 0.0, 0.0], "start": 1.0,
                                             "duration": 0.0}]),
    "onto": _holding(pairs__0__contact={"onto": "Head"}),
    "contact start": _holding(pairs__0__contact={"start": -1.0}),
    "variant name": _holding(variants={"BAD NAME": {"robots": {"a": {}}}}),
    "path form": _holding(pairs__0__paths=["a/l_hand-r_hand", "b"]),
    "peer line": _holding(comparison={"peers": {"p": {"line": "curved"}}}),
    "true as a number": _holding(robots__b__x=True),
    "a number as text": _holding(robots__b__x="0.17"),
    "not a mapping": [1, 2],
}
"""Bad files of the tests whose problem is known without the robot models."""

BAD_SWEEPS = {
    "unknown key": {"base": "holding", "timeot": 5},
    "seed": {"base": "holding", "seed": -1},
    "samples": {"base": "holding", "random": {"samples": 0, "ranges": {"robots.b.y": [0, 1]}}},
    "grid value": {"base": "holding", "grid": {"robots.b.x": 0.2}},
    "range bound": {"base": "holding", "random": {"samples": 2, "ranges": {"robots.a.x": [0, "a"]}}},
    "no base": {"grid": {"robots.b.x": [0.2]}},
    "name": {"base": "holding", "name": "../up"},
}


def _mutual_hold_with_another_band():
    data = copy.deepcopy(SCENARIOS["mutual-hold"])
    data["pairs"][1]["contact"]["force"] = [0.2, 0.4]
    return data


CONTACT = {"start": 3.0, "force": [4.0, 5.0]}
VALIDATOR_ONLY = {
    "clearance without clear": _holding(pairs__0__contact={**CONTACT, "clearance": 0.01}),
    "a body onto and clear": _holding(pairs__0__contact={**CONTACT, "onto": ["torso"], "clear": ["torso"]}),
    "open_margin not below yield_margin": _holding(controller={"open_margin": 0.03, "yield_margin": 0.02}),
    "tracking_start without its criterion": _holding(success={"tracking_start": 1.0}),
    "a first from_current keyframe after 0": _holding(pairs__0__schedule__0={"time": 0.5, "from_current": True}),
    "keyframe times not increasing": _holding(pairs__0__schedule__1__time=0.0),
    "partner_motion of a controlled robot": _holding(partner_motion={"a": [{"joint": "HeadYaw", "amplitude": 0.1,
                                                                            "period": 1.0}]}),
    "contact criteria in kinematic mode": _holding(mode="kinematic"),
    "contact without robot_distance": _holding(constraints={"robot_distance": False}),
    "a variant changing model": _holding(variants={"v": {"robots": {"b": {"model": "strand"}}}}),
    "two pairs of one name": _holding(pairs=[SCENARIOS["holding"]["pairs"][0]] * 2),
    "a path paired with itself": _holding(pairs__0__paths=["a/l_hand-r_hand", "a/l_hand-r_hand"]),
    "a mutual hold's blocks differing": _mutual_hold_with_another_band(),
    "an end before its start": _holding(targets=[{"site": "a/l_hand_tip", "position": [0.2, 0.0, 0.3],
                                                  "start": 2.0, "end": 1.0}]),
    "a force band upside down": _holding(pairs__0__contact={"start": 3.0, "force": [5.0, 4.0]}),
    "control_dt not a multiple of physics_dt": _holding(physics_dt=0.003),
    "an unknown joint": _holding(robots__a__joints={"LElbw": 0.1}),
    "no robot controlled": _holding(robots__a__controlled=False, pairs=[], success={}),
}
"""Files the JSON Schema accepts and validate refuses: docs/scenarios.md ("Editors: the JSON
Schema") lists these rules as what only validate checks."""


@pytest.mark.parametrize("name", VALIDATOR_ONLY)
def test_the_rules_the_docs_call_validator_only_are(name):
    """QA 7: the page listed a few of the rules the JSON Schema cannot say; these are
    some of the others it lists now, each accepted by the schema and refused by validate."""
    data = VALIDATOR_ONLY[name]
    assert problems_of(data), name
    assert SCENARIO_SCHEMA.is_valid(data), (name, [e.message for e in SCENARIO_SCHEMA.iter_errors(data)])


def test_a_sweeps_range_upside_down_is_validator_only(tmp_path):
    data = {"base": "holding", "random": {"samples": 2, "ranges": {"robots.b.x": [0.3, 0.2]}}}
    assert _reader_refuses(data, "sweep", tmp_path) and SWEEP_SCHEMA.is_valid(data)


@pytest.mark.parametrize("name", BAD_WITHOUT_THE_MODEL)
def test_the_schema_rejects_each_bad_file_it_can_know(name):
    data = BAD_WITHOUT_THE_MODEL[name]
    assert problems_of(data)  # the reader refuses it ...
    assert not SCENARIO_SCHEMA.is_valid(data), name  # ... and so does an editor with the JSON Schema


@pytest.mark.parametrize("name", BAD_SWEEPS)
def test_the_sweep_schema_rejects_each_bad_sweep(name, tmp_path):
    data = BAD_SWEEPS[name]
    with pytest.raises(ScenarioError):
        parse_sweep(data, tmp_path / "s.yaml")
    assert not SWEEP_SCHEMA.is_valid(data), name


# ----------------------------------------------------------------------------- issue 21, first bullet


def test_a_keyframe_without_center_and_density_is_refused_with_the_other_problems(tmp_path):
    """The issue's file: `{time: 1.0, writhe: -0.2}` validated as `ok (0 pair(s))` and the
    keyframe out of order in the same schedule was not reported."""
    data = _holding(pairs__0__schedule=[{"time": 0.0, "from_current": True}, {"time": 1.0, "writhe": -0.2},
                                        {"time": 0.5, "writhe": -0.4, "center": [0.5, 0.3], "density": 0.6}])
    path = tmp_path / "partial.yaml"
    path.write_text(yaml.safe_dump(data))
    code, out, err = call("validate", path)
    assert code == 2 and "ok" not in out, out
    assert err.splitlines() == [
        f"{path}: pairs[0].schedule[1].center: missing: a keyframe needs writhe, center and density "
        "(or from_current: true)",
        f"{path}: pairs[0].schedule[1].density: missing: a keyframe needs writhe, center and density "
        "(or from_current: true)",
        f"{path}: pairs[0].schedule[2].time: 0.5 is not after the previous keyframe's 1.0; keyframe times must increase",
    ]


def test_every_problem_of_a_file_in_one_pass_whatever_else_failed():
    """A bad field does not hide the checks that need the model in the rest of the file."""
    data = _holding(duration="long", robots__a__scale=9, robots__a__keyframe="sit",
                    pairs__0__paths=["a/l_hand-r_hnd", "c/head-l_foot"], pairs__0__weight=-1,
                    partner_motion={"b": [{"joint": "LElbw", "amplitude": 0.1, "period": 1.0}]})
    lines = problems_of(data, "h.yaml")
    assert lines[:2] == ["h.yaml: duration: expected a number, got 'long'",
                         "h.yaml: robots.a.scale: 9 is out of range; allowed: >= 0.5 and <= 2.0"]
    assert "h.yaml: robots.a.keyframe: unknown keyframe 'sit' of model nao; available: ['crouch', 'stand']" in lines
    assert "h.yaml: pairs[0].weight: -1 is out of range; allowed: > 0.0 and <= 1000000.0" in lines
    assert any(line.startswith("h.yaml: partner_motion.b[0].joint: unknown joint 'LElbw'") for line in lines)
    # a pair with a bad weight keeps its paths checked against the robots
    assert any(line.startswith("h.yaml: pairs[0].paths[0]: unknown nao path 'l_hand-r_hnd'") for line in lines)
    assert "h.yaml: pairs[0].paths[1]: unknown robot 'c'; robots: a, b" in lines


def test_a_bad_robot_is_not_replaced_by_its_defaults():
    """A robot whose model is bad is left out of the model checks (not read as a Nao)."""
    data = _holding(robots__b__model="strnd", robots__b__keyframe="bent")
    assert problems_of(data, "h.yaml") == ["h.yaml: robots.b.model: 'strnd' is not allowed; allowed: nao, strand"]


def test_too_many_robots_says_how_many():
    """pydantic leaves a mapping's length out of its error (the line said 'None entries')."""
    data = {"duration": 1.0, "robots": {"a": {}, "b": {"x": 0.5}, "c": {"x": -0.5}}}
    assert problems_of(data, "r.yaml") == ["r.yaml: robots: 3 entries; at most 2"]


def test_validate_and_list_know_the_sweeps_and_batch_knows_a_scenario(tmp_path):
    code, out, err = call("validate", "sweep-holding")
    assert code == 0 and out == ("sweep-holding: ok (sweep sweep-holding, base holding.yaml, 12 run(s); "
                                 "placement checked when the scene is built (validate --scene))\n"), err
    close = tmp_path / "close.yaml"  # b 16 cm in front turned 0.2 rad: its heel inside a's toes
    close.write_text("base: holding\ngrid: {robots.b.x: [0.16, 0.3], robots.b.yaw: [0.2]}\n")
    code, out, err = call("validate", "--scene", close)
    assert code == 0 and out == f"{close}: ok (sweep close, base holding.yaml, 2 run(s); 1 of 2 placement(s) valid)\n"
    assert len(err.splitlines()) == 1 and err.startswith(f"{close}: warning: run 0 (robots.b.x=0.16, robots.b.yaw=0.2): "
                                                         "robots: a and b overlap by "), err
    assert err.rstrip().endswith("(batch records this run as invalid)"), err
    code, out, _ = call("list")
    scenarios, sweeps = out.split("\nsweeps (topo-nao batch NAME):\n")
    assert "holding " in scenarios and "sweep-holding" not in scenarios and "sweep-holding" in sweeps
    code, _, err = call("batch", "holding")
    assert code == 2 and err == "holding: a built-in scenario, not a sweep; run it with topo-nao run holding\n"
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(SCENARIOS["holding"]))
    code, _, err = call("batch", path)
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith(f"{path}: a scenario, not a sweep"), err
    code, _, err = call("run", "sweep-holding")
    assert code == 2 and err == "sweep-holding: a built-in sweep, not a scenario; run it with topo-nao batch sweep-holding\n"


def test_error_lines_name_the_path_as_given(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "bad.yaml").write_text("duration: 1\nrobots: {a: {scale: 9}}\n")
    code, _, err = call("validate", "sub/bad.yaml")
    assert code == 2 and err == "sub/bad.yaml: robots.a.scale: 9 is out of range; allowed: >= 0.5 and <= 2.0\n"
    (tmp_path / "sub" / "sw.yaml").write_text("base: holding\nseed: -1\n")
    code, _, err = call("validate", "sub/sw.yaml")
    assert code == 2 and err == "sub/sw.yaml: seed: -1 is out of range; allowed: >= 0 and <= 4294967295\n"
    (tmp_path / "sub" / "overlap.yaml").write_text("duration: 1\nrobots: {a: {}, b: {x: 0.16, yaw: 0.2}}\n")
    code, _, err = call("validate", "--scene", "sub/overlap.yaml")
    assert code == 2 and err.startswith("sub/overlap.yaml: robots: a and b overlap by 18.9 mm"), err


# ----------------------------------------------------------------------------- absent, null, invalid


def _keys(node, prefix=()):
    """Every mapping key's path in raw data (through lists)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _keys(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _keys(v, prefix + (i,))


def _edit(data, path, value=None, delete=False):
    data = copy.deepcopy(data)
    node = data
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def _outcome(data, file="holding.yaml"):
    try:
        return parse_scenario(data, file=file).to_dict()
    except ScenarioError as exc:
        return exc.problems


def _flat(node, prefix=()):
    if isinstance(node, dict) and node:
        for k, v in node.items():
            yield from _flat(v, prefix + (k,))
    elif isinstance(node, list) and node and any(isinstance(v, (dict, list)) for v in node):
        for i, v in enumerate(node):
            yield from _flat(v, prefix + (i,))
    else:
        yield prefix, node


def _field(root, path):
    """The declared field at ``path`` (its FieldInfo), or None for an entry of an open mapping."""
    known, parent = declared_at(root, path[:-1])
    fields = getattr(parent, "model_fields", None)
    return fields.get(path[-1]) if known and fields is not None else None


DYNAMIC_DEFAULTS = {
    ("name",): lambda data, file: Path(file).stem,
    ("comparison", "peers"): lambda data, file: ({"joint_space": {"line": "raw", "overrides": {}}}
                                                 if data["comparison"].get("joint_space") else None),
}
"""Fields whose documented default is not a constant."""


def _names_field(line: str, path: tuple) -> bool:
    """Whether a problem line is about the field at ``path``: it names the path (or a
    path below it), or the field's name in its message."""
    where, _, message = line.partition(": ")[2].partition(": ")
    text = format_field_path(path)
    if "place" in path[:-1] and where == format_field_path(path[:path.index("place") + 1]):
        return True  # a placement's fields together put the robot somewhere refused: the line names the place
    return bool(re.search(rf"(^|\.){re.escape(text)}($|[.\[])", where)) or str(path[-1]) in message


def _documented_default(data, path, info, file):
    if path in DYNAMIC_DEFAULTS:
        return DYNAMIC_DEFAULTS[path](data, file)
    from topo_nao.scenario.schema.pairs import HOLD_BODIES
    from topo_nao.scenario.schema.robots import DEFAULT_KEYFRAMES

    if path[0] == "pairs" and path[2:] == ("name",):
        return f"pair{path[1]}"
    if path[0] == "pairs" and path[2:] == ("contact", "bodies"):  # the holder's model's
        holder = data["pairs"][path[1]]["paths"][0].split("/")[0]
        return HOLD_BODIES[(data["robots"][holder] or {}).get("model", "nao")]
    if path[0] == "variants" and len(path) == 5 and path[2] == "robots":  # not replaced: the base robot's
        base = data["robots"][path[3]] or {}
        return base.get(path[4], DEFAULT_KEYFRAMES[base.get("model", "nao")] if path[4] == "keyframe"
                        else info.get_default(call_default_factory=True))
    if path[0] == "robots" and path[2:] == ("keyframe",):  # the model's
        return DEFAULT_KEYFRAMES[(data["robots"][path[1]] or {}).get("model", "nao")]
    return info.get_default(call_default_factory=True)


def _dumped(value):
    if hasattr(value, "model_dump"):
        return value.model_dump(mode="json", exclude_none=True)
    return json.loads(json.dumps(value)) if isinstance(value, (tuple, list, dict)) else value


def _check_absent_field(data, path, file="holding.yaml"):
    """Deleting the field at ``path`` and setting it to null: each gives the scenario with
    that field's documented default (nothing else different), or a refusal naming it."""
    info = _field(ScenarioFile, path)
    original = _outcome(data, file)
    assert isinstance(original, dict)
    deleted = _outcome(_edit(data, path, delete=True), file)
    nulled = _outcome(_edit(data, path, None), file)
    where = format_field_path(path)
    if info is None:  # an entry of a mapping name → entry: null is the entry with nothing in it
        _, entry = declared_at(ScenarioFile, path)
        if entry is None or entry is typing.Any:
            return  # an override's value: null there removes the field it names (docs/scenarios.md)
        empty = {} if hasattr(entry, "model_fields") else [] if getattr(entry, "__origin__", None) is list else None
        expected = deleted if empty is None else _outcome(_edit(data, path, empty), file)
        assert nulled == expected, f"{where}: null is not the entry with every default"
        return
    assert nulled == deleted, f"{where}: null and not given differ"
    if isinstance(deleted, list):
        assert any(_names_field(line, path) for line in deleted), (where, deleted)
        return
    assert not info.is_required(), f"{where} is required but its absence was accepted"
    before, after = dict(_flat(original)), dict(_flat(deleted))
    changed = {p for p in set(before) | set(after) if before.get(p, "absent") != after.get(p, "absent")}
    outside = {p for p in changed if p[:len(path)] != path and not _derived(path, p)}
    assert not outside, f"deleting {where} changed {sorted(map(format_field_path, outside))}"
    if "place" in path:
        return  # resolved into the robot's x, y and yaw (the scenario as run keeps no place)
    default = _documented_default(data, path, info, file)
    got = _at(deleted, path)
    if default is None or _dumped(default) in ({}, []):
        assert got in (None, "absent", [], {}), (where, got)
    else:
        assert _same(got, _dumped(default)), (where, got, default)


def _derived(path, changed) -> bool:
    """What else a field's default may change in the scenario as run: a pair's name its
    peers' and variants' copies, a variant's robot field its variant, a robot's placement
    relative to another (``place``) its resolved x, y and yaw, a robot's ``controlled`` its
    ``motion_cost`` (written for a controlled robot only)."""
    if path[0] == "robots" and path[2:] == ("controlled",) and changed == path[:2] + ("motion_cost",):
        return True
    if "place" in path:
        robot = path[:path.index("place")]
        if changed[:-1] == robot and changed[-1] in ("x", "y", "yaw"):
            return True
    return changed[0] in ("variants",) and path[0] != "variants"


def _at(node, path):
    for k in path:
        if isinstance(node, dict) and k in node:
            node = node[k]
        elif isinstance(node, list) and isinstance(k, int) and k < len(node):
            node = node[k]
        else:
            return "absent"
    return node


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_field_of_every_builtin_absent_or_null_means_its_default_or_is_refused(name):
    """Issue 21's whole-class test: delete each field in turn, and separately set it to
    null; each result is the same scenario with that field's documented default, or is
    refused with a line naming the field."""
    data = SCENARIOS[name]
    for path in _keys(data):
        _check_absent_field(data, path, f"{name}.yaml")


@pytest.mark.parametrize("value", [[], 0, False, ""])
def test_a_mapping_given_as_another_empty_value_is_refused(value):
    """The reader before the declaration read `joints: []` (or 0, false, "") and a peer's
    `overrides: []` as empty mappings, without a line."""
    assert problems_of(_holding(robots__a__joints=value)) == [
        f"s.yaml: robots.a.joints: expected a mapping joint name → value [rad], got {show_value(value)}"]
    data = copy.deepcopy(SCENARIOS["interpolation"])
    data["comparison"]["peers"]["topology_paper"]["overrides"] = value
    assert problems_of(data) == [f"s.yaml: comparison.peers.topology_paper.overrides: expected a mapping field path "
                                 f"→ value, got {show_value(value)}"]


def _sections(node, prefix=()):
    """The path of every mapping and list below the top of raw data."""
    if isinstance(node, dict):
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return
    for k, v in items:
        if isinstance(v, (dict, list)):
            yield prefix + (k,)
            yield from _sections(v, prefix + (k,))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_section_of_every_builtin_given_as_a_scalar_is_refused_naming_it(name):
    """A mapping or list of a built-in (a robot, a pair, a variant's robots, a schedule)
    replaced by a string or a number: a refusal naming it, never an exception (a robot
    given as 0.5 in a scenario with variants raised TypeError)."""
    data = SCENARIOS[name]
    for path in _sections(data):
        for value in ("zz", 0.5):
            lines = problems_of(_edit(data, path, value), f"{name}.yaml")
            assert any(_names_field(line, path) for line in lines), (format_field_path(path), value, lines)


def test_a_name_given_with_nothing_is_the_entry_with_every_default():
    assert _outcome(_holding(robots__b=None)) == _outcome(_holding(robots__b={}))
    data = copy.deepcopy(SCENARIOS["partner-moves"])
    data["partner_motion"]["b"] = None
    assert parse_scenario(data, file="p.yaml").partner_motion == {"b": ()}
    assert _outcome(_holding(robots__a__joints={"HeadYaw": None})) == _outcome(SCENARIOS["holding"])


@pytest.fixture
def base_read_once(monkeypatch):
    """The sweep tests below parse one sweep some fifty times over: its base scenario's file
    is read and parsed as YAML once (each parse gets a copy of it, as from the file); the
    base's validation, the sweep's reading and every run's expansion are done each time."""
    import functools

    import topo_nao.sweep.schema as sweep_schema

    read = functools.lru_cache(maxsize=None)(sweep_schema.load_yaml)
    monkeypatch.setattr(sweep_schema, "load_yaml", lambda path, label=None: copy.deepcopy(read(path, label)))


def _sweep_outcome(data, tmp_path):
    try:
        sweep = parse_sweep(data, tmp_path / "sweep.yaml")
        runs = expand_sweep(sweep)
    except ScenarioError as exc:
        return exc.problems
    return {"name": sweep.name, "seed": sweep.seed, "timeout": sweep.timeout, "retries": sweep.retries,
            "overrides": sweep.overrides, "grid": sweep.grid, "samples": sweep.samples, "ranges": sweep.ranges,
            "runs": [(r.name, r.params, r.data) for r in runs]}


def _few_draws(data: dict, samples: int = 3) -> dict:
    """A built-in sweep's raw data with at most ``samples`` random draws (the field checks
    below expand it twice per field: every run of its grid, 3 draws each, instead of up to 80)."""
    if isinstance(data.get("random"), dict) and isinstance(data["random"].get("samples"), int):
        return {**data, "random": {**data["random"], "samples": min(samples, data["random"]["samples"])}}
    return data


@pytest.mark.parametrize("name", sorted(SWEEPS))
def test_every_field_of_every_builtin_sweep_absent_or_null(name, tmp_path, base_read_once):
    data = _few_draws(SWEEPS[name])
    original = _sweep_outcome(data, tmp_path)
    assert isinstance(original, dict)
    for path in _keys(data):
        deleted = _sweep_outcome(_edit(data, path, delete=True), tmp_path)
        nulled = _sweep_outcome(_edit(data, path, None), tmp_path)
        where = format_field_path(path)
        info = _field(SweepFile, path)
        if info is None:  # an override, a grid entry: null removes the field, or is refused naming it
            assert isinstance(nulled, dict) or any(_names_field(line, path) for line in nulled), (where, nulled)
            continue
        assert nulled == deleted, where
        if isinstance(deleted, list):
            assert any(_names_field(line, path) for line in deleted), (where, deleted)
            continue
        default = info.get_default(call_default_factory=True)
        key = path[0]
        expected = {"name": "sweep", "description": None}.get(key, default)
        if key in ("seed", "timeout", "retries", "name"):
            assert deleted[key] == expected, (where, deleted[key])
        changed = {k for k in original if original[k] != deleted[k]} - {key, "runs"}
        assert not changed or key in ("overrides", "grid", "random"), (where, changed)


@pytest.mark.parametrize("name", sorted(SWEEPS))
def test_every_section_and_entry_of_every_builtin_sweep_given_as_null_or_a_scalar(name, tmp_path, base_read_once):
    """A mapping or list of a built-in sweep, or an entry of one of its lists (an
    override's disturbances[0]), given as null or a string: a sweep that validates or a
    refusal naming it, never an exception (overrides.disturbances: [null] under a grid on
    disturbances[0].force raised TypeError)."""
    data = _few_draws(SWEEPS[name])
    for path in _sections(data):
        if path[0] == "grid" and len(path) > 2:
            continue  # a grid's values (each run's value of the field: the runs' checks)
        for value in (None, "zz"):
            outcome = _sweep_outcome(_edit(data, path, value), tmp_path)
            assert isinstance(outcome, dict) or any(_names_field(line, path) for line in outcome), \
                (format_field_path(path), value, outcome)


# ----------------------------------------------------------------------------- property-based

VALUES = st.one_of(
    st.booleans(), st.integers(min_value=-3, max_value=40), st.sampled_from([2**31, 2**63, 10**30, -(10**20)]),
    st.floats(allow_nan=False, allow_infinity=False), st.floats(min_value=-1.0, max_value=1.0),
    st.sampled_from(["../../x", "a/b", "", "x" * 100, "stand", "crouch", "nao", "strand", "dynamic", "kinematic",
                     "a/l_hand", "a/l_hand-r_hand", "b/head-l_foot", "LHipYawPitch", "Head", "hold", "none", "raw"]),
    st.text(max_size=6),
    st.lists(st.one_of(st.floats(-1, 1), st.integers(-2, 2)), max_size=4),
    st.dictionaries(st.sampled_from(["x", "time", "writhe", "enabled", "joint"]), st.integers(-2, 2), max_size=2),
)


def _leaves(node, prefix=()):
    """Paths of every scalar (or list of scalars) in raw data."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, prefix + (k,))
    elif isinstance(node, list) and any(isinstance(v, (dict, list)) for v in node):
        for i, v in enumerate(node):
            yield from _leaves(v, prefix + (i,))
    else:
        yield prefix


def _means_what_it_says(data, path, value, file):
    """A value given is taken as given or refused with a line naming its field."""
    outcome = _outcome(_edit(data, path, value), file)
    where = format_field_path(path)
    if isinstance(outcome, list):
        assert outcome and all("\n" not in line for line in outcome)
        assert any(_names_field(line, path) for line in outcome), (where, value, outcome)
        return
    if path[0] in ("comparison", "variants") or "place" in path:
        return  # read into other fields of the scenario as run (peers, variants, resolved placement)
    got = _at(outcome, path)
    if path[-1] == "name" and len(path) == 1:
        assert got == value
    elif path[-1] in ("LHipYawPitch", "RHipYawPitch") and isinstance(value, (int, float)):
        assert _same(got, value)
    else:
        assert _same(got, value), (where, value, got)


@settings(max_examples=int(150 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_a_value_means_what_it_says_or_is_refused(data):
    """Property-based: any field of a built-in set to any value is either read as that
    value (nothing dropped or misread) or refused with a line naming that field."""
    name = data.draw(st.sampled_from(sorted(SCENARIOS)))
    scenario = SCENARIOS[name]
    path = data.draw(st.sampled_from(list(_leaves(scenario))))
    _means_what_it_says(scenario, path, data.draw(VALUES), f"{name}.yaml")


def _json_data(data):
    try:
        return json.loads(json.dumps(data, allow_nan=False))
    except (ValueError, TypeError):
        return None


@settings(max_examples=int(150 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_the_json_schema_agrees_with_the_reader(data):
    """Property-based: a mutated built-in that the JSON Schema accepts has no problem the
    schema could know (it is never stricter than validation), and one the reader refuses
    for a declared type, range or key is refused by the schema too."""
    from pydantic import ValidationError

    name = data.draw(st.sampled_from(sorted(SCENARIOS)))
    scenario = SCENARIOS[name]
    path = data.draw(st.sampled_from([p for p in _keys(scenario)]))
    mutated = _json_data(_edit(scenario, path, data.draw(st.one_of(st.none(), VALUES)))
                         if data.draw(st.booleans()) else _edit(scenario, path, delete=True))
    if mutated is None or any(isinstance(v, str) and v.endswith("\n") for _, v in _flat(mutated)):
        return  # not JSON (NaN), or a trailing newline ($ in a JSON Schema pattern matches before it)
    try:
        ScenarioFile.model_validate(mutated)
        declared_problems = []
    except ValidationError as exc:
        declared_problems = [e for e in exc.errors() if e["type"] != "rule" or "missing" in e["msg"]
                             or "not allowed together" in e["msg"] or "excludes" in e["msg"]]
    assert SCENARIO_SCHEMA.is_valid(mutated) == (not declared_problems), (format_field_path(path), declared_problems)


# ----------------------------------------------------------------------------- placement


def test_place_resolves_to_x_y_yaw():
    sc = parse_scenario(_holding(robots={"a": {"x": 0.1, "y": -0.2, "yaw": 0.5},
                                         "b": {"place": {"relative_to": "a", "distance": 0.22, "facing": True},
                                               "controlled": False}}), file="p.yaml")
    b = sc.robot("b")
    assert b.x == pytest.approx(0.1 + 0.22 * math.cos(0.5)) and b.y == pytest.approx(-0.2 + 0.22 * math.sin(0.5))
    assert b.yaw == pytest.approx(0.5 - math.pi)  # facing a: a's heading turned around
    left = parse_scenario(_holding(robots__b={"place": {"relative_to": "a", "distance": 0.3, "bearing": math.pi / 2,
                                                        "yaw": 0.2}, "controlled": False}), file="p.yaml").robot("b")
    assert (left.x, left.y, left.yaw) == pytest.approx((0.0, 0.3, 0.2))
    assert problems_of(_holding(robots__b={"place": {"relative_to": "b", "distance": 0.3}}), "p.yaml") == [
        "p.yaml: robots.b.place.relative_to: a robot cannot be placed relative to itself"]
    assert problems_of(_holding(robots__b={"place": {"relative_to": "c", "distance": 0.3}}), "p.yaml") == [
        "p.yaml: robots.b.place.relative_to: unknown robot 'c'; robots: a, b"]
    cycle = _holding(robots={"a": {"place": {"relative_to": "b", "distance": 0.2}},
                             "b": {"place": {"relative_to": "a", "distance": 0.2}, "controlled": False}})
    assert any("placed relative to each other" in line for line in problems_of(cycle, "p.yaml"))
    assert problems_of(_holding(robots__b__place={"relative_to": "a", "distance": 0.2}), "p.yaml") == [
        "p.yaml: robots.b.place: excludes x, y and yaw (x, y, yaw given too); give one or the other"]


def test_scenario_yaml_of_a_placed_robot_holds_the_place_and_its_resolved_pose(tmp_path):
    """scenario.yaml writes a placed robot's place as the file gives it (a comment gives the
    pose it resolves to): read back, the robot and its placement are the run's."""
    sc = parse_scenario(_holding(robots__b={"place": {"relative_to": "a", "distance": 0.23, "facing": True},
                                            "controlled": False}), file="p.yaml")
    text = sc.to_yaml()
    assert text.startswith(f"# robots.b.place resolves to x 0.23, y 0.0, yaw {math.pi!r}\n")
    data = yaml.safe_load(text)
    assert data["robots"]["b"]["place"] == {"relative_to": "a", "distance": 0.23, "bearing": 0.0, "facing": True}
    assert not {"x", "y", "yaw"} & set(data["robots"]["b"])
    again = parse_scenario(data, file="p.yaml")
    assert again.robot("b") == sc.robot("b") and again.robot("b").yaw == math.pi and again.placements == sc.placements


def test_a_peer_moving_the_reference_robot_moves_the_placed_one_in_scenario_yaml_too():
    """A peer's overrides act on scenario.yaml as on the file: robots.a.x moves b, placed
    relative to a, with it (scenario.yaml held b's resolved x, so the rerun's peer left b
    where it was: another peer, another result), and robots.b.place.distance stays settable
    (it was refused: 'robots.b.place.relative_to: missing')."""
    peers = {"peers": {"moved": {"overrides": {"robots.a.x": -0.03}},
                       "farther": {"overrides": {"robots.b.place.distance": 0.19}}}}
    sc = parse_scenario(_holding(robots__b={"place": {"relative_to": "a", "distance": 0.17}, "controlled": False},
                                 comparison=peers), file="p.yaml")
    again = parse_scenario(yaml.safe_load(sc.to_yaml()), file="scenario.yaml")
    for first, second in zip(sc.peers, again.peers):
        assert first.name == second.name and first.scenario.robots == second.scenario.robots
    moved = {p.name: p.scenario for p in again.peers}
    assert moved["moved"].robot("b").x == pytest.approx(0.14) and moved["farther"].robot("b").x == pytest.approx(0.19)


def test_an_overlap_says_the_distance_that_clears_it(tmp_path):
    from topo_nao.sim.simulation import Simulation

    def placed(distance):
        return parse_scenario(_holding(robots__b={"place": {"relative_to": "a", "distance": distance,
                                                            "facing": True}, "controlled": False}), file="p.yaml")

    with pytest.raises(ScenarioError) as info:
        Simulation(placed(0.12))
    line, = info.value.problems
    clear = float(re.search(r"robots\.b\.place\.distance: ([0-9.]+) or more clears it", line).group(1))
    Simulation(placed(clear))  # clears
    with pytest.raises(ScenarioError):
        Simulation(placed(clear - 0.001))  # the smallest, to the millimetre


def test_a_sweep_varies_a_placement(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"base": "holding", "overrides": {"robots.b.x": None, "robots.b.y": None,
                                                                     "robots.b.yaw": None,
                                                                     "robots.b.place.relative_to": "a"},
                                    "grid": {"robots.b.place.distance": [0.17, 0.2]}}))
    runs = expand_sweep(load_sweep(path))
    assert [parse_scenario(r.data, file="r.yaml").robot("b").x for r in runs] == [0.17, 0.2]


@pytest.mark.slow
def test_a_placed_scenario_runs_identically_to_the_same_scene_in_x_y_yaw(tmp_path):
    from topo_nao.app.run import run_scenario

    def run(robot_b, out):
        sc = parse_scenario(_holding(duration=0.6, recording={"enabled": False}, robots__b=robot_b), file="h.yaml")
        run_scenario(sc, tmp_path / out, recording=False, progress=False, log=lambda *a: None)
        metrics = json.loads((tmp_path / out / "metrics.json").read_text())
        for key in ("wall_s", "realtime_factor", "timing_ms", "versions", "started", "finished"):
            metrics.pop(key, None)
        series = (tmp_path / out / "timeseries.csv").read_text().splitlines()
        header = series[0].split(",")
        keep = [i for i, c in enumerate(header) if "time_ms" not in c and "wall" not in c and not c.endswith("_ms")]
        return metrics, [[row.split(",")[i] for i in keep] for row in series], (tmp_path / out / "joints.csv").read_text()

    placed = run({"place": {"relative_to": "a", "distance": 0.17}, "controlled": False}, "placed")
    plain = run({"x": 0.17, "y": 0.0, "yaw": 0.0, "controlled": False}, "plain")
    assert placed[1] == plain[1] and placed[2] == plain[2]
    assert placed[0] == plain[0]
    rerun = load_scenario(tmp_path / "placed" / "scenario.yaml")
    assert rerun.robot("b") == parse_scenario(_holding(robots__b={"x": 0.17, "controlled": False}), file="h.yaml").robot("b")


def test_the_declaration_is_cheap_to_import_and_help_and_list_need_no_pydantic():
    """The declaration needs neither MuJoCo nor numba (the robot models are for the model
    checks); `topo-nao --help` and `list` read no scenario, so pydantic stays unloaded."""
    import subprocess
    import sys

    code = ("import sys; import topo_nao.scenario.schema.scenario_file, topo_nao.scenario.schema.sweep_file; "
            "print(sorted(m for m in ('mujoco', 'numba', 'mink') if m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "[]\n"
    for argv in (["--help"], ["list"]):
        code = (f"import contextlib, io, sys; from topo_nao.app.cli import main\n"
                f"with contextlib.redirect_stdout(io.StringIO()):\n"
                f"    try: main({argv!r})\n"
                f"    except SystemExit: pass\n"
                f"print('pydantic' in sys.modules)")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        assert out == "False\n", (argv, out)


# ----------------------------------------------------------------------------- strands, criteria, variants, numbers

STRANDS = {"duration": 2.0, "mode": "kinematic",
           "robots": {"a": {"model": "strand"}, "b": {"model": "strand", "x": 0.08, "yaw": 1.5708}},
           "pairs": [{"paths": ["a/base-tip", "b/base-tip"],
                      "schedule": [{"time": 0.0, "writhe": 0.3, "center": [0.5, 0.5], "density": 0.0}]}]}


def test_a_strand_takes_its_models_defaults_not_a_naos():
    """A strand not given a keyframe starts straight; a contact hold on strands not given
    bodies holds with the holder's links; a Nao keeps stand and its arms."""
    from topo_nao.scenario.schema.pairs import NAO_ARM_BODIES

    data = copy.deepcopy(STRANDS)
    data["pairs"][0]["contact"] = {"start": 1.0}
    sc = parse_scenario(data, file="st.yaml")
    assert sc.robot("a").keyframe == sc.robot("b").keyframe == "straight"
    assert sc.pairs[0].contact.bodies == tuple(f"link{i}" for i in range(1, 9))
    assert sc.to_dict()["robots"]["a"]["keyframe"] == "straight"
    holding = parse_scenario(_holding(pairs__0__contact={"start": 3.0}), file="h.yaml")
    assert holding.robot("a").keyframe == "stand" and holding.pairs[0].contact.bodies == NAO_ARM_BODIES
    data["robots"]["a"]["keyframe"] = "stand"  # written: still refused
    assert problems_of(data, "st.yaml") == ["st.yaml: robots.a.keyframe: unknown keyframe 'stand' of model strand; "
                                            "available: ['bent', 'straight']"]


def test_an_unknown_joint_of_a_strand_is_told_that_none_takes_a_value():
    data = copy.deepcopy(STRANDS)
    data["robots"]["a"]["joints"] = {"j0": 0.1}
    assert problems_of(data, "st.yaml") == ["st.yaml: robots.a.joints.j0: unknown joint of model strand; none takes "
                                            "a value (its joints are ball joints: set the posture with keyframe)"]
    assert "joints: HeadPitch, HeadYaw, LAnklePitch" in problems_of(_holding(robots__a__joints={"Neck": 0.1}))[0]


def test_a_criterion_the_scene_cannot_judge_is_refused(tmp_path):
    """neck_hold needs a pair on two Naos, holder_tilt_max_rad a controlled Nao, the contact
    criteria a dynamic run; each refused where the scene lacks it, and only there."""
    data = copy.deepcopy(STRANDS)
    data["success"] = {"neck_hold": True, "holder_tilt_max_rad": 0.1, "writhe_error_max": 0.1}
    path = tmp_path / "st.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, _, err = call("validate", path)
    assert code == 2 and err.splitlines() == [
        f"{path}: success.neck_hold: cannot be judged in this scene: it judges a holder Nao's forearms around a "
        "partner Nao's neck, and no entry of pairs has its two paths on two Naos; remove it (success.neck_hold: null in "
        "overrides)",
        f"{path}: success.holder_tilt_max_rad: cannot be judged in this scene: it judges the controlled Naos, and "
        "the scene has none; remove it (success.holder_tilt_max_rad: null in overrides)"]
    contact = ["contact_fraction_min", "contact_force_min", "contact_force_max", "contact_p95_force_max",
               "contact_peak_force_max"]
    lines = problems_of(_holding(mode="kinematic"), "holding.yaml")
    assert [line.split(": ")[1] for line in lines] == [f"success.{c}" for c in contact]
    assert lines[0] == ("holding.yaml: success.contact_fraction_min: cannot be judged in kinematic mode: a kinematic "
                        "run has no contacts nor forces (its contact figures are null); use mode: dynamic or remove "
                        "it (success.contact_fraction_min: null in overrides)")
    load_scenario("holding", {"mode": "kinematic", **{f"success.{c}": None for c in contact}})
    parse_scenario(_holding(), file="holding.yaml")  # dynamic, two Naos: every criterion judged
    # no pair: the coordinates' criteria (the contact's still judge the robots' contact: it is 0, and they fail)
    pair_criteria = ["writhe_min_abs", "writhe_error_max", "center_error_max", "density_error_max"]
    lines = problems_of(_holding(pairs=[]), "holding.yaml")
    assert [line.split(": ")[1] for line in lines] == [f"success.{c}" for c in pair_criteria]
    assert lines[0].endswith("cannot be judged in this scene: it judges the controlled pairs' coordinates, and pairs "
                             "is empty; remove it (success.writhe_min_abs: null in overrides)")
    data = _holding()
    del data["pairs"][0]["contact"]  # without a contact block the contact criteria judge every robot pair
    parse_scenario(data, file="holding.yaml")


def test_a_controlled_strand_in_a_dynamic_run_is_refused_not_run_limp():
    """A strand's ball joints have no servos: in MuJoCo physics its Δq never reaches it (the
    built-in strands, run dynamic, stalled at w 0.02 of 0.8 with a diagnosis naming the joint
    rows). Refused for each controlled strand; a passive one (controlled: false) is physics."""
    data = copy.deepcopy(STRANDS)
    data["mode"] = "dynamic"
    lines = problems_of(data, "st.yaml")
    assert [line.split(": ")[1] for line in lines] == ["robots.a", "robots.b"]
    assert lines[0] == ("st.yaml: robots.a: a controlled strand cannot run in mode dynamic: its joints have no "
                        "servos, so the controller's increments would never move it; use mode: kinematic (or "
                        "controlled: false for a passive chain)")
    data["robots"]["b"]["controlled"] = False
    assert [line.split(": ")[1] for line in problems_of(data, "st.yaml")] == ["robots.a"]
    with pytest.raises(ScenarioError, match="robots.a: a controlled strand cannot run in mode dynamic"):
        load_scenario("strands", {"mode": "dynamic"})
    load_scenario("strands")  # kinematic, as built


def test_a_comparison_criterion_without_its_comparison_is_refused():
    """frozen_min_writhe_error and controlled_writhe_error_max judge the frozen peer, the
    joint_space_* criteria the peer joint_space: without them each was accepted and then
    missed as 'nothing to judge'. A peer run is not judged by them (interpolation's peers)."""
    data = copy.deepcopy(SCENARIOS["partner-moves"])
    del data["comparison"]
    data["success"]["joint_space_min_penetration_m"] = 0.001
    lines = problems_of(data, "pm.yaml")
    assert [line.split(": ")[1] for line in lines] == [
        "success.frozen_min_writhe_error", "success.controlled_writhe_error_max", "success.joint_space_min_penetration_m"]
    assert lines[0] == ("pm.yaml: success.frozen_min_writhe_error: cannot be judged in this scene: it judges the run "
                        "against its frozen peer (comparison.frozen), and the scenario has none; add comparison.frozen "
                        "or remove it (success.frozen_min_writhe_error: null in overrides)")
    assert lines[2].endswith("it judges the peer run joint_space (comparison.peers.joint_space, or "
                             "comparison.joint_space's default peer), and the scenario has none; add "
                             "comparison.joint_space or remove it (success.joint_space_min_penetration_m: null in "
                             "overrides)")
    interpolation = load_scenario("interpolation")  # its peers run without the criteria that judge them
    assert "joint_space_min_penetration_m" in interpolation.success
    assert all("joint_space_min_penetration_m" not in p.scenario.success for p in interpolation.peers)
    with pytest.raises(ScenarioError, match="success.joint_space_min_tangle_jump: cannot be judged"):
        load_scenario("interpolation", {"comparison.peers": {"tracked": {"line": "tracked"}}})


def test_a_tracking_start_at_the_end_and_an_empty_open_window_are_refused_in_yaml_words():
    data = _holding(success={"tracking_writhe_error_max": 0.1, "tracking_start": 8.0})
    assert problems_of(data, "h.yaml") == ["h.yaml: success.tracking_start: 8 s is at or after the end of the run "
                                           "(8 s): tracking_writhe_error_max would judge no frame"]
    parse_scenario(_holding(success={"tracking_writhe_error_max": 0.1, "tracking_start": 7.9}), file="h.yaml")
    assert problems_of(_holding(success={"writhe_error_max": 0.1, "hold_window": [9.0, None]}), "h.yaml") == [
        "h.yaml: success.hold_window: [9, null]: the window is empty (t0 must be before the end, 8 s)"]


def test_validate_names_the_variants_and_peers_problems_in_the_same_pass_as_the_files():
    """Variants' and peers' problems came only once the file's own were fixed (a second
    validate); now in one pass, the file's own problems not repeated under each of them."""
    data = _holding(**{"controller__damping": -1.0})
    data["variants"] = {"big": {"robots": {"b": {"scale": 3.0}}}, "ok": {"robots": {"b": {"scale": 1.1}}},
                        "v2": {"robots": {"b": {"controlled": True}}}}
    data["comparison"] = {"peers": {"bad": {"overrides": {"robots.b.controlled": 3}}}}
    lines = problems_of(data, "h.yaml")
    assert sorted(line.split(": ")[1] for line in lines) == sorted([
        "controller.damping", "variants.big.robots.b.scale", "comparison.peers.bad.overrides.robots.b.controlled"]), \
        lines
    assert sum("controller.damping" in line for line in lines) == 1  # not once more per variant and peer


def test_time_steps_at_their_limits_are_allowed_and_a_fractional_frame_count_refused():
    """1000 substeps and 50000 frames exactly were refused ('is 1000 …; at most 1000': a
    floating-point ratio compared without tolerance); a duration of 1.5 control frames ran
    2 frames, past the duration, while its warnings spoke of the duration asked."""
    from topo_nao.scenario import MAX_FRAMES, MAX_SUBSTEPS

    parse_scenario(_holding(physics_dt=7.0e-05, control_dt=0.07, duration=4.2), file="h.yaml")
    assert MAX_SUBSTEPS == 1000 and abs(0.07 / 7.0e-05 - 1000) > 0  # the floating-point case
    parse_scenario(_holding(physics_dt=0.0002, control_dt=0.072, duration=3600.0, success={}), file="h.yaml")
    assert MAX_FRAMES == 50000 and 3600.0 / 0.072 > 50000
    assert problems_of(_holding(duration=0.9, control_dt=0.6), "h.yaml") == [
        "h.yaml: duration: 0.9 s is 1.5 control frames of 0.6 s; a run simulates whole frames: give a whole "
        "multiple of control_dt (0.6 or 1.2)"]
    parse_scenario(_holding(duration=8.0), file="h.yaml")  # 399.99999999999994 frames in floating point


def test_a_motion_faster_than_the_frames_and_a_push_shorter_than_a_step_are_refused():
    """A scripted sine of period 0.001 s, set once a 0.02 s frame, never moved the joint
    (its runs were bit-identical to no motion); a 0.1 ms push acted for no step or for a
    whole 2 ms one (20 times its impulse)."""
    data = copy.deepcopy(SCENARIOS["partner-moves"])
    data["partner_motion"]["b"][0]["period"] = 0.001
    data["disturbances"] = [{"body": "a/torso", "force": [1000.0, 0.0, 0.0], "start": 1.0, "duration": 0.0001}]
    assert problems_of(data, "pm.yaml") == [
        "pm.yaml: partner_motion.b[0].period: 0.001 s is shorter than two control frames (0.04 s): the scripted "
        "target is set once a frame, so a faster sine aliases (a period that divides control_dt never moves the joint)",
        "pm.yaml: disturbances[0].duration: 0.0001 s is shorter than one physics step (0.002 s): a push acts for "
        "whole steps (this one for a whole step or none, by where it starts); give at least physics_dt"]
    data["partner_motion"]["b"][0]["period"] = 0.04
    data["disturbances"][0]["duration"] = 0.002
    parse_scenario(data, file="pm.yaml")


def test_weights_the_qp_cannot_take_are_refused():
    """Measured on holding (2 s): a position target of weight 1e4 made the QP fall back on
    100 of 101 frames (1e3: none), upright_weight 1e4 on 81 and a fell, writhe_weight 1e5 on
    19 and a fell (1e4: none); each field is capped a decade below."""
    target = {"site": "a/l_hand_tip", "position": [0.15, 0.1, 0.25], "weight": 1e4}
    data = _holding(targets=[target], controller={"upright_weight": 1e4, "writhe_weight": 1e5})
    assert problems_of(data, "h.yaml") == [
        "h.yaml: controller.writhe_weight: 100000.0 is out of range; allowed: >= 0.0 and <= 10000.0",
        "h.yaml: controller.upright_weight: 10000.0 is out of range; allowed: >= 0.0 and <= 1000.0",
        "h.yaml: targets[0].weight: 10000.0 is out of range; allowed: > 0.0 and <= 1000.0"]
    parse_scenario(_holding(targets=[{**target, "weight": 1e3}], controller={"upright_weight": 1e3,
                                                                              "writhe_weight": 1e4}), file="h.yaml")


@pytest.mark.parametrize("block, where", [
    ("variants:\n  big: {robots: {b: {x: 0.05}}}\n", "variants.big.robots"),
    ("comparison:\n  peers:\n    close: {overrides: {robots.b.x: 0.05}}\n", "comparison.peers.close.overrides: robots"),
])
def test_an_overlap_in_a_variant_or_peer_is_named_under_it_and_refused_before_the_main_run(block, where, tmp_path):
    """A variant's or a peer's robots inside each other: validate --scene builds its scene, and
    a run is refused (exit 2, nothing written) before its main run (a peer's was: the main run
    written, then 'aborted: ScenarioError ... robots: ...', exit 3)."""
    path = tmp_path / "ov.yaml"
    path.write_text("duration: 2.0\nrobots:\n  a: {}\n  b: {x: 0.3, controlled: false}\n" + block +
                    "success: {upright: true}\n")
    code, _, err = call("validate", "--scene", path)
    assert code == 2 and err.startswith(f"{path}: {where}: a and b overlap by ") and len(err.splitlines()) == 1, err
    out = tmp_path / "run"
    code, _, err = call("run", path, "--no-recording", "--out", out)
    assert code == 2 and f"{where}: a and b overlap" in err and not out.exists(), err


def test_a_field_path_key_in_a_flow_mapping_is_told_to_be_quoted():
    """The docs once wrote grid: {disturbances[0].force: [...]}, which YAML cannot read."""
    from topo_nao.scenario.safe_yaml import parse_yaml_text

    with pytest.raises(ScenarioError) as info:
        parse_yaml_text("grid: {disturbances[0].force: [[1, 0, 0]]}\n", "s.yaml")
    assert info.value.problems == ["s.yaml: line 1, column 20: invalid YAML: expected ',' or '}', but got '[' (a key "
                                   "with [k] in a {...} mapping must be quoted: {\"disturbances[0].force\": ...})"]
    assert parse_yaml_text('grid: {"disturbances[0].force": [[1, 0, 0]]}\n', "s.yaml") == \
        {"grid": {"disturbances[0].force": [[1, 0, 0]]}}


@pytest.mark.parametrize("text, value", [("1e-3", 1e-3), ("1E3", 1e3), ("-2.5e-4", -2.5e-4), ("1e0", 1.0),
                                         ("+1.5E+2", 150.0), (".5e1", 5.0), ("1.0e1", 10.0)])
def test_a_number_in_yaml_1_2_float_syntax_is_a_number(text, value):
    from topo_nao.scenario.safe_yaml import parse_yaml_text

    assert parse_yaml_text(f"x: {text}\ny: '{text}'\n", "n.yaml") == {"x": value, "y": text}


def test_scientific_notation_is_read_where_a_number_is_expected_and_quoted_stays_a_string(tmp_path):
    path = tmp_path / "sci.yaml"
    path.write_text("name: '1e-3'\nduration: 1e0\nphysics_dt: 1e-3\nrobots: {a: {x: 1E-1}}\n"
                    "success: {max_penetration_m: 5e-3}\n")
    code, out, err = call("validate", path)
    assert code == 0 and out.startswith(f"{path}: ok (1e-3, dynamic, 1 s"), err
    sc = load_scenario(path)
    assert (sc.name, sc.duration, sc.physics_dt, sc.robot("a").x) == ("1e-3", 1.0, 1e-3, 0.1)
    assert load_yaml_text(sc.to_yaml())["name"] == "1e-3"  # written back quoted


def load_yaml_text(text):
    from topo_nao.scenario.safe_yaml import parse_yaml_text

    return parse_yaml_text(text, "scenario.yaml")


def test_a_bad_motion_group_is_one_line_with_the_declared_message():
    """`group` is a group name or "": one pattern, so one message (a union gave two, with
    pydantic's internals in the field path and an empty list of allowed values)."""
    data = copy.deepcopy(SCENARIOS["partner-moves"])
    data["partner_motion"]["b"][1]["group"] = "9 bad"
    lines = problems_of(data, "partner-moves.yaml")
    assert lines == ["partner-moves.yaml: partner_motion.b[1].group: '9 bad' is not a group name: letters, digits and _, "
                     "starting with a letter (at most 32), or '' for none"], lines
    data["partner_motion"]["b"][1]["group"] = ""
    parse_scenario(data, file="partner-moves.yaml")  # none: valid


def test_scenario_yaml_writes_a_variant_as_a_file_does_so_overrides_reach_it():
    """The variants of scenario.yaml held every robot in full (a's x, b's resolved pose): a
    sweep over that file moving a moved the main run's b but not the variants' (another
    scene than the file's). They hold what each variant changes now; read back, the same."""
    data = _holding(robots__b={"place": {"relative_to": "a", "distance": 0.23, "facing": True}, "controlled": False},
                    variants={"small": {"robots": {"b": {"scale": 0.9}}}})
    sc = parse_scenario(data, file="p.yaml")
    written = yaml.safe_load(sc.to_yaml())
    assert written["variants"]["small"]["robots"] == {"b": {"scale": 0.9}}
    assert parse_scenario(written, file="p.yaml").variants[0].scenario.robots == sc.variants[0].scenario.robots
    written["robots"]["a"]["x"] = 0.05  # what a sweep's override of robots.a.x does
    moved = parse_scenario(written, file="p.yaml")
    assert moved.variants[0].scenario.robot("b").x == pytest.approx(0.28) == moved.robot("b").x


@pytest.mark.parametrize("name, value, what", [
    ("contact_fraction_min", 80, "allowed: >= 0.0 and <= 1.0 (a share of the hold window's frames, 0–1)"),
    ("center_error_max", 1.5, "allowed: >= 0.0 and <= 1.0 (a center error, 0–1, as c lies in [0, 1]²)"),
    ("density_error_max", 2.0, "(a density error [rad] modulo π, 0–π/2)"),
    ("holder_tilt_max_rad", 4.0, "(a torso tilt from upright [rad], 0–π)"),
    ("writhe_min_abs", 60, "allowed: >= 0.0 and <= 50.0 (a writhe |w|, 0–50)"),
    ("frozen_min_writhe_error", 101, "allowed: >= 0.0 and <= 100.0 (a writhe error |w − w*|, 0–100, as w and w* "
                                     "lie within ±50)"),
    ("joint_space_min_tangle_jump", 500, "(a writhe change |Δw| in one frame, 0–100, as w lies within ±50)"),
    ("contact_force_min", -1, "allowed: >= 0.0 and <= 1000000.0 (a force [N])"),
])
def test_a_criterion_outside_what_it_judges_is_refused_saying_what_it_is(name, value, what):
    """``contact_fraction_min: 80`` validated (every threshold took [0, 1e6]) though a share
    is at most 1, so the run could never pass: each criterion has the range of what it
    judges, in validate's line (saying what the quantity is) and the JSON Schema alike."""
    data = copy.deepcopy(SCENARIOS["holding"])
    data["success"][name] = value
    problems = problems_of(data)
    [line] = [p for p in problems if p.startswith(f"s.yaml: success.{name}: ")]
    assert line.startswith(f"s.yaml: success.{name}: {value} is out of range; allowed: ") and line.endswith(what), line
    assert not SCENARIO_SCHEMA.is_valid(data)
    data["success"][name] = 0.5 if name != "holder_tilt_max_rad" else 0.2  # inside: valid
    assert SCENARIO_SCHEMA.is_valid(data)
