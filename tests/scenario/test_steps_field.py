"""``robots.<r>.steps`` in scenario files: each problem one line ``<file>: <field path>:
<problem>`` and exit 2 (a step not on a controlled Nao, in a kinematic run, overlapping, too
long, not over by the end, during a contact hold), the JSON Schema and the field reference
carry it, and a file without steps reads and writes as before."""

from __future__ import annotations

import copy

import jsonschema
import pytest
import yaml

from cli_inputs import HOLDING, call, write
from topo_nao.scenario import steps as fs
from topo_nao.errors import ScenarioError
from topo_nao.scenario import parse_scenario
from topo_nao.scenario.reference import json_schema
from topo_nao.scenario.schema.robots import STEP_FORWARD_MAX_M

TWO = [{"foot": "right", "forward": 0.02}, {"foot": "left", "forward": 0.02}]


def holding(steps=TWO, duration=20.0, contact_start=9.0, **changes) -> dict:
    """The holding scenario, a stepping before its hold closes."""
    data = copy.deepcopy(HOLDING)
    data["duration"] = duration
    data["robots"]["a"]["steps"] = steps
    data["pairs"][0]["contact"]["start"] = contact_start
    data.update(changes)
    return data


def problems(data) -> list[str]:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(data, file="s.yaml")
    return str(caught.value).splitlines()


def test_steps_are_read_with_their_defaults_and_written_back():
    sc = parse_scenario(holding(), file="s.yaml")
    steps = sc.robot("a").steps
    assert [(s.foot, s.forward, s.lift, s.start) for s in steps] == [("right", 0.02, 0.012, None),
                                                                    ("left", 0.02, 0.012, None)]
    again = parse_scenario(yaml.safe_load(sc.to_yaml()), file="s.yaml")
    assert again.robot("a").steps == steps
    assert "steps" not in sc.to_dict()["robots"]["b"]  # none: not written (scenario.yaml as before)


@pytest.mark.parametrize("change, line", [
    ({"robots.b.steps": TWO}, "s.yaml: robots.b.steps: the robot is not controlled (controlled: false)"),
    ({"mode": "kinematic"}, "s.yaml: robots.a.steps: steps need physics (mode is 'kinematic'"),
    ({"constraints": {"feet_fixed": False}}, "s.yaml: robots.a.steps: steps need constraints.feet_fixed: true"),
    ({"controller": {"upright_weight": 0.0}}, "s.yaml: robots.a.steps: steps need controller.upright_weight > 0"),
    ({"steps": [{"foot": "right", "forward": 0.05}]}, "s.yaml: robots.a.steps[0].forward: 0.05 is out of range; "
                                                       "allowed: >= 0.0 and <= 0.03"),
    ({"steps": [{"foot": "right", "forward": -0.01}]}, "s.yaml: robots.a.steps[0].forward: -0.01 is out of range"),
    ({"steps": [{"foot": "up", "forward": 0.01}]}, "s.yaml: robots.a.steps[0].foot: 'up' is not allowed; allowed: "
                                                   "left, right"),
    ({"steps": [{"foot": "left"}]}, "s.yaml: robots.a.steps[0].forward: missing"),
    ({"steps": [{"foot": "left", "forward": 0.01, "lift": 0.03}]}, "s.yaml: robots.a.steps[0].lift: 0.03 is out of "
                                                                   "range"),
    ({"steps": [TWO[0], {"foot": "left", "forward": 0.02, "start": 2.0}]},
     "s.yaml: robots.a.steps[1].start: starts at 2 s, before steps[0] ends (3.2 s): steps do not overlap"),
    ({"steps": [TWO[0], {"foot": "left", "forward": 0.02, "start": 4.0}]},
     "s.yaml: robots.a.steps[1].start: starts at 4 s, while the robot is still coming back to stand"),
    ({"duration": 8.0}, "s.yaml: duration: robots.a.steps[1]: the robot stands again and hands back at 9 s, after the end of "
                        "the run (8 s)"),
    ({"contact_start": 3.0}, "s.yaml: robots.a.steps: the robot steps until 9 s (its last step, back to standing "
                             "and the hand-back), after pairs[0].contact.start (3 s)"),
])
def test_each_bad_step_is_one_line_naming_its_field(change, line):
    change = dict(change)
    kwargs = {k: change.pop(k) for k in ("steps", "duration", "contact_start") if k in change}
    data = holding(**kwargs)
    for key, value in change.items():
        if key == "robots.b.steps":
            data["robots"]["b"]["steps"] = value
            data["robots"]["a"].pop("steps")
        else:
            data[key] = value
    lines = problems(data)
    assert any(l.startswith(line) for l in lines), lines


def test_validate_exits_2_with_the_line(tmp_path):
    bad = write(tmp_path / "bad.yaml", holding(steps=[{"foot": "right", "forward": 0.04}]))
    code, out, err = call("validate", bad)
    assert code == 2 and "robots.a.steps[0].forward: 0.04 is out of range" in err + out
    good = write(tmp_path / "good.yaml", holding())
    code, out, err = call("validate", good)
    assert code == 0, err


def test_the_json_schema_takes_steps_and_refuses_bad_ones():
    schema = jsonschema.Draft202012Validator(json_schema("scenario"))
    assert not list(schema.iter_errors(holding()))
    for steps in ([{"foot": "right", "forward": 0.04}], [{"foot": "up", "forward": 0.01}], [{"forward": 0.01}],
                  [{"foot": "left", "forward": 0.01, "when": 1.0}], [{"foot": "left", "forward": 0.01}] * 21):
        assert list(schema.iter_errors(holding(steps=steps))), steps


def test_the_declared_bound_is_the_controls_and_the_reference_documents_the_step():
    assert STEP_FORWARD_MAX_M == fs.MAX_FORWARD_M
    from topo_nao.scenario.reference import DOCS
    text = DOCS.read_text(encoding="utf-8")
    assert "#### `robots.<name>.steps[i]`" in text and "## Footsteps" in text


def test_flags_that_cut_or_unphysic_the_steps_are_named(tmp_path):
    """``run --duration 8`` and ``--mode kinematic`` of a stepping file blamed the file's
    ``robots.a.steps`` (``s.yaml: robots.a.steps[1]: … after the end of the run (8 s)``): the
    flag is named, one line, exit 2; ``--duration 8.99`` (not whole frames) is its one line,
    not that and the steps' too; ``TopologyEnv(duration=5.0)`` names the duration."""
    from topo_nao.envs.topology_env import TopologyEnv

    file = write(tmp_path / "s.yaml", holding(duration=20.0))
    code, out, err = call("run", file, "--duration", "8", "--no-recording", "--out", str(tmp_path / "r1"))
    assert code == 2 and err.strip().splitlines() == [
        "--duration: robots.a.steps[1]: the robot stands again and hands back at 9 s, after the end of the run (8 s): "
        "a step needs 3 s from the middle (4 s more for each next one) and 1.8 s to come back; make duration at "
        "least 9"], err
    code, out, err = call("run", file, "--duration", "8.99", "--no-recording", "--out", str(tmp_path / "r2"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("--duration: 8.99 s is 449.5"), err
    code, out, err = call("run", file, "--mode", "kinematic", "--no-recording", "--out", str(tmp_path / "r3"))
    assert code == 2 and err.strip().splitlines() == [
        f"--mode kinematic: {file} has robots.a.steps (scripted footsteps: a weight shift on the floor), which only "
        "MuJoCo physics carries out; run it in its own mode (dynamic)"], err
    assert not any((tmp_path / r).exists() for r in ("r1", "r2", "r3"))
    with pytest.raises(ScenarioError) as caught:
        TopologyEnv(file, duration=5.0)
    assert str(caught.value).startswith("s.yaml: duration: robots.a.steps[1]: the robot stands again and hands "
                                        "back at 9 s, after the end of the run (5 s)")


def test_the_reference_and_the_criterion_line_say_what_steps_change():
    """``steps[i].lift``'s row said "measured: 1.0–1.5 cm all work" below its 0.008 bound
    (0.8 cm was measured too); ``max_foot_slip_m``'s row and the run's criterion line did not
    say that a stepping Nao's slip is measured from its planned footholds."""
    from topo_nao.app.commands.terminal import summary_lines
    from topo_nao.observe.criteria import REGISTRY
    from topo_nao.scenario.schema.robots import Footstep

    assert "0.8" in Footstep.model_fields["lift"].description
    assert "planned footholds" in REGISTRY["max_foot_slip_m"].description
    metrics = {"success": True, "status": "completed", "duration_s": 9.5, "wall_s": 1.0, "realtime_factor": 9.5,
               "pairs": [], "qp": {"fallback": 0}, "max_penetration_m": 0.0, "timing_ms": {},
               "criteria": {"max_foot_slip_m": {"value": 0.0018, "threshold": 0.01, "passed": True}},
               "robots": {"a": {"footholds": {"l_sole": {}}}, "b": {"footholds": None}}}
    assert summary_lines(metrics)[-1].endswith("(of a from the planned footholds: it steps)")
    metrics["robots"]["a"]["footholds"] = None  # no steps: the line as before
    assert summary_lines(metrics)[-1] == "  [ok  ] max_foot_slip_m: largest 0.0018 m ≤ 0.01"
