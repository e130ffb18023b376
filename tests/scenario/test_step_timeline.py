"""The step timeline of scripted footsteps (topo_nao/scenario/steps.py): its phases and their
times, sequences, its problems, the min-jerk and swing profiles (pure Python)."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nao.scenario import steps as fs

TWO = [fs.Step("right", 0.02), fs.Step("left", 0.02)]


def test_min_jerk_runs_from_0_to_1_with_flat_ends():
    assert fs.min_jerk(-1.0) == 0.0 and fs.min_jerk(0.0) == 0.0 and fs.min_jerk(1.0) == 1.0 and fs.min_jerk(2.0) == 1.0
    assert fs.min_jerk(0.5) == pytest.approx(0.5)
    h = 1e-5
    for s in (0.0, 1.0):
        assert abs(fs.min_jerk(s + h) - fs.min_jerk(s - h)) / (2 * h) < 1e-6  # no velocity at the ends
    assert all(fs.min_jerk(a) < fs.min_jerk(a + 0.01) for a in np.linspace(0.0, 0.98, 50))


def test_two_steps_make_the_prototypes_timeline_and_hand_back_at_9_s():
    phases = fs.timeline(TWO)
    kinds = [(p.kind, p.swing) for p in phases if p.kind != "lead"]
    assert kinds == [("shift", "right"), ("settle", "right"), ("lift", "right"), ("forward", "right"),
                     ("hold", "right"), ("down", "right"), ("load", "right"),
                     ("shift", "left"), ("settle", "left"), ("lift", "left"), ("forward", "left"),
                     ("hold", "left"), ("down", "left"), ("load", "left"),
                     ("center", None), ("stand", None), ("release", None)]
    at = {(p.kind, p.step): (round(p.t0, 6), round(p.t1, 6)) for p in phases}
    assert at[("shift", 0)] == (0.2, 1.2) and at[("lift", 0)] == (1.5, 1.8) and at[("down", 0)] == (2.4, 2.9)
    assert at[("shift", 1)] == (3.2, 5.2) and at[("lift", 1)] == (5.5, 5.8) and at[("load", 1)] == (6.9, 7.2)
    assert phases[-1].kind == "release" and phases[-1].t1 == pytest.approx(9.0)
    assert [p.stance for p in phases if p.kind == "lift"] == ["left", "right"]
    assert fs.phase_at(phases, 0.1) is None and fs.phase_at(phases, 1.6).kind == "lift"
    assert fs.phase_at(phases, 9.0) is None
    assert fs.fade_in(phases, 0.2) == 0.0 and fs.fade_in(phases, 0.3) == pytest.approx(0.5) and fs.fade_in(phases, 1.0) == 1.0


def test_a_later_start_begins_a_new_sequence_and_one_equal_to_the_end_steps_on():
    on = fs.step_starts([fs.Step("right", 0.02, start=1.0), fs.Step("left", 0.02, start=4.0)])
    assert on == [(1.0, True), (4.0, False)]
    later = fs.step_starts([fs.Step("right", 0.02), fs.Step("left", 0.02, start=6.0)])
    assert later == [(0.2, True), (6.0, True)]
    kinds = [p.kind for p in fs.timeline([fs.Step("right", 0.02), fs.Step("left", 0.02, start=6.0)])]
    assert kinds.count("lead") == 2 and kinds.count("release") == 2


def test_the_timeline_problems_name_the_step_and_what_to_give():
    assert fs.timeline_problems(TWO, 9.0) == []
    (k, field, message), = fs.timeline_problems(TWO, 8.9)
    assert (k, field) == (1, None) and "hands back at 9 s" in message and "at least 9" in message
    (k, field, message), = fs.timeline_problems([fs.Step("right", 0.02), fs.Step("left", 0.02, start=2.0)], 20)
    assert (k, field) == (1, "start") and "before steps[0] ends (3.2 s)" in message
    (k, field, message), = fs.timeline_problems([fs.Step("right", 0.02), fs.Step("left", 0.02, start=4.0)], 20)
    assert (k, field) == (1, "start") and "until 5 s" in message


def test_the_swing_foot_lifts_moves_on_and_ends_below_the_floor():
    phases = {p.kind: p for p in fs.timeline(TWO[:1])}
    lift, fwd, hold, down = (phases[k] for k in ("lift", "forward", "hold", "down"))
    assert fs.swing_offset(lift, lift.t0, 0.02, 0.012) == (0.0, 0.0)
    assert fs.swing_offset(lift, lift.t1, 0.02, 0.012) == (0.0, 0.012)
    assert fs.swing_offset(fwd, fwd.t1, 0.02, 0.012) == (0.02, 0.012)
    assert fs.swing_offset(hold, hold.t0, 0.02, 0.012) == (0.02, 0.012)
    f, z = fs.swing_offset(down, down.t1, 0.02, 0.012)
    assert f == 0.02 and z == pytest.approx(-fs.PRESS_M)
    lateral, crouch = fs.com_progress(phases["shift"], phases["shift"].t1)
    assert lateral == 1.0 and crouch == 1.0
    assert fs.com_progress(phases["center"], phases["center"].t1) == (1.0, 0.0)
