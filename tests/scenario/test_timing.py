"""What a scenario's times mean for a run (topo_nao/scenario/timing.py): a hold window
judged over at least 25 control frames, and nothing timed that starts after the end
dropped in silence."""

from __future__ import annotations

import pytest

from topo_nao.errors import ScenarioError
from topo_nao.observe.criteria import MIN_WINDOW_FRAMES
from topo_nao.scenario import builtin_scenarios, load_scenario, parse_scenario
from topo_nao.scenario.timing import frames_in, hold_window_frames, timing_warnings


def test_frames_in_counts_the_control_frames_of_a_window():
    assert frames_in(4.0, 8.0, 8.0, 0.02) == 201  # 4.00, 4.02, ..., 8.00
    assert frames_in(4.0, 4.0, 4.0, 0.02) == 1
    assert frames_in(4.0, 4.48, 8.0, 0.02) == 25
    assert frames_in(4.0, 4.47, 8.0, 0.02) == 24
    assert frames_in(9.0, 10.0, 8.0, 0.02) == 0


def test_every_builtin_and_every_builtin_sweep_run_is_judged_over_a_real_window():
    from topo_nao.sweep import expand_sweep, load_sweep

    for name in builtin_scenarios():
        sc = load_scenario(name)
        assert hold_window_frames(sc) >= MIN_WINDOW_FRAMES and not timing_warnings(sc), name
    for sweep_name in ("sweep-holding", "sweep-push"):
        sweep = load_sweep(sweep_name)
        for spec in expand_sweep(sweep):
            sc = parse_scenario(spec.data, file=sweep_name)
            assert hold_window_frames(sc) >= MIN_WINDOW_FRAMES and not timing_warnings(sc), (sweep_name, spec.name)


def test_a_short_run_says_what_it_cannot_do():
    """holding cut to 2 s: the window [2, 2] holds one frame, the contact block and the
    target keyframe come at 3 s — each said; the API's load_scenario does the same."""
    warnings = timing_warnings(load_scenario("holding", {"duration": 2.0}))
    assert warnings == [
        "the hold window 2-2 s holds 1 control frame(s), fewer than 25 (0.5 s): its hold criteria are not judged "
        "and the run cannot succeed (lengthen the run, or set success.hold_window)",
        "pairs[0].contact starts at 3 s, at or after the end of the run (2 s): it does nothing",
        "pairs[0].schedule[1] is at 3 s, after the end of the run (2 s): its target is never reached",
    ]


def test_pushes_and_partner_motions_after_the_end_are_said():
    """(A frozen peer after the end is refused already: comparison.frozen.start must be
    before the end of the run.)"""
    import yaml

    data = yaml.safe_load(builtin_scenarios()["partner-moves"].read_text())
    del data["comparison"]
    data.update(duration=3.4, success={"max_penetration_m": 0.01},
                disturbances=[{"body": "b/torso", "force": [5.0, 0.0, 0.0], "start": 3.4, "duration": 0.2}])
    text = "\n".join(timing_warnings(parse_scenario(data, file="moves.yaml")))
    assert "disturbances[0] starts at 3.4 s, at or after the end of the run (3.4 s): it does nothing" in text
    assert "partner_motion.b[0] starts at 3.5 s" in text
    assert "the hold window" not in text  # no criterion of the window is set
    with pytest.raises(ScenarioError, match="comparison.frozen.start: 3.5 is not before the end of the run"):
        load_scenario("partner-moves", {"duration": 3.4})


def test_an_explicit_window_of_fewer_than_25_frames_is_refused():
    with pytest.raises(ScenarioError) as err:
        load_scenario("holding", {"success": {"hold_window": [4.0, 4.46]}})
    assert err.value.problems == [
        "holding.yaml: success.hold_window: [4.0, 4.46] holds 24 control frame(s) of this run; a hold is judged "
        "over at least 25 (0.5 s)"]
    assert hold_window_frames(load_scenario("holding", {"success": {"hold_window": [4.0, 4.48]}})) == 25


def test_a_hold_window_past_the_end_is_said_and_judged_to_the_end():
    sc = load_scenario("holding", {"success.hold_window": [4.0, 10.0]})
    assert timing_warnings(sc) == ["success.hold_window ends at 10 s, after the end of the run (8 s): the hold is "
                                   "judged to the end, over [4, 8] s"]
    assert not timing_warnings(load_scenario("holding", {"success.hold_window": [4.0, 8.0]}))
