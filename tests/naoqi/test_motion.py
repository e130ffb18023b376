"""The NAOqi layer without qi: names, argument checking, the key interpolation, ALMotion's
state (motion tasks, limits, stiffness) and the hub. Each test states a known value or an
invariant; the qi tests are in naoqi/test_serve.py."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from topo_nao.robots.nao_limits import ACTUATED_JOINT_NAMES, JOINT_RANGE, JOINT_VMAX, head_pitch_range
from topo_nao.naoqi import names as naoqi_names
from topo_nao.naoqi.arguments import (MAX_KEYS, MAX_TIME_S, CallError, joint_names, keys_per_joint, number,
                                      values_per_joint)
from topo_nao.naoqi.hub import Hub
from topo_nao.naoqi.interpolation import KeyCurve
from topo_nao.naoqi.motion import CYCLE_S, MAX_TASKS, MOTOR_INDEX, MOTORS, Completion, MotionState
from topo_nao.topology import TopologyCoordinates


def test_body_order_and_chains_are_aldebarans():
    """Body is Head + LArm + LLeg + RLeg + RArm (Aldebaran's chain table), 26 joints, each
    a model joint; the groups have 26, 24 and 2 names."""
    assert naoqi_names.BODY[:2] == ("HeadYaw", "HeadPitch")
    assert naoqi_names.BODY[2:8] == naoqi_names.CHAINS["LArm"]
    assert naoqi_names.BODY[8:14] == naoqi_names.CHAINS["LLeg"]
    assert naoqi_names.BODY[14:20] == naoqi_names.CHAINS["RLeg"]
    assert naoqi_names.BODY[20:] == naoqi_names.CHAINS["RArm"]
    assert sorted(naoqi_names.BODY) == sorted(JOINT_RANGE)
    assert len(naoqi_names.GROUPS["JointActuators"]) == 26
    assert "LHand" not in naoqi_names.GROUPS["Joints"] and len(naoqi_names.GROUPS["Joints"]) == 24
    assert naoqi_names.GROUPS["Actuators"] == ("LHand", "RHand")
    assert naoqi_names.expand(["Head", "RHand"]) == ["HeadYaw", "HeadPitch", "RHand"]
    assert naoqi_names.expand(["larm"]) is None  # case-sensitive


def test_argument_forms():
    """A name, a chain, a list; a number for every joint, a flat list, a list of lists; a
    shared time list."""
    assert joint_names("m", "LArm") == list(naoqi_names.CHAINS["LArm"])
    assert joint_names("m", ["HeadYaw", "Head"]) == ["HeadYaw", "HeadYaw", "HeadPitch"]
    assert list(values_per_joint("m", "s", 1.0, 3, 0.0, 1.0)) == [1.0, 1.0, 1.0]
    one = keys_per_joint("m", [0.1, 0.2], [0.5, 1.0], 1, -10, 10)
    assert [list(x) for x in one[0]] == [[0.5, 1.0], [0.1, 0.2]]
    each = keys_per_joint("m", [0.1, 0.2], [1.0, 2.0], 2, -10, 10)  # one key per joint
    assert [list(t) for t, _ in each] == [[1.0], [2.0]] and [list(q) for _, q in each] == [[0.1], [0.2]]
    shared = keys_per_joint("m", [[0.1, 0.2], [0.3, 0.4]], [0.5, 1.0], 2, -10, 10)
    assert [list(t) for t, _ in shared] == [[0.5, 1.0], [0.5, 1.0]]
    lists = keys_per_joint("m", [[1.0, 0.0], [-0.5, 0.5, 0.0]], [[1.0, 2.0], [1.0, 2.0, 3.0]], 2, -10, 10)
    assert [len(t) for t, _ in lists] == [2, 3]


@pytest.mark.parametrize("call, message", [
    (lambda: joint_names("m", "Foo"), "'Foo' is not a joint"),
    (lambda: joint_names("m", []), "empty list"),
    (lambda: joint_names("m", ["HeadYaw", 3]), "expected names"),
    (lambda: joint_names("m", 3.0), "expected a name or a list"),
    (lambda: joint_names("m", ["HeadYaw"] * 65), "at most 64"),
    (lambda: number("m", "x", True), "expected a number"),
    (lambda: number("m", "x", float("nan")), "not a finite number"),
    (lambda: number("m", "x", 10**400), "too large"),
    (lambda: number("m", "x", 2.0, 0.0, 1.0), "outside [0, 1]"),
    (lambda: number("m", "x", 0.0, 0.0, 1.0, low_open=True), "outside (0, 1]"),
    (lambda: values_per_joint("m", "angles", [1.0, 2.0], 3, -1, 1), "2 values for 3 joints"),
    (lambda: keys_per_joint("m", [[0.1], [0.2]], [[1.0]], 2, -1, 1), "1 lists for 2 joints"),
    (lambda: keys_per_joint("m", [0.1, 0.2, 0.3], [1.0, 2.0], 2, -1, 1), "3 values for 2 joints"),
    (lambda: keys_per_joint("m", [[0.1, 0.2]], [[1.0]], 1, -1, 1), "2 values for 1 times"),
    (lambda: keys_per_joint("m", [0.1, 0.2], [1.0, 1.0], 1, -1, 1), "increase strictly"),
    (lambda: keys_per_joint("m", [0.1], [0.0], 1, -1, 1), "outside (0, 3600]"),
    (lambda: keys_per_joint("m", [0.1] * (MAX_KEYS + 1), [1.0] * (MAX_KEYS + 1), 1, -1, 1), "keys in one call"),
    (lambda: keys_per_joint("m", "x", 1.0, 1, -1, 1), "expected a number, a list"),
])
def test_bad_arguments_are_call_errors(call, message):
    """Each malformed argument is a CallError naming it (never a TypeError or a value let through)."""
    with pytest.raises(CallError) as info:
        call()
    assert message in str(info.value)


def test_cubic_curve_through_keys_at_rest_at_both_ends():
    curve = KeyCurve(0.2, [0.5, 1.0, 2.0], [1.0, 0.4, 0.9])
    assert curve(0.0) == pytest.approx(0.2) and curve(0.5) == pytest.approx(1.0)
    assert curve(1.0) == pytest.approx(0.4) and curve(2.0) == pytest.approx(0.9)
    assert curve(5.0) == pytest.approx(0.9) and curve(-1.0) == pytest.approx(0.2)
    h = 1e-6
    assert abs(curve(h) - curve(0.0)) / h < 1e-3  # at rest at the start ...
    assert abs(curve(2.0) - curve(2.0 - h)) / h < 1e-3  # ... and at the last key
    assert abs(curve(0.5 + h) - curve(0.5 - h)) / (2 * h) < 1e-3  # a turning key is flat
    # C1 at a key between two rising chords: left and right slopes agree
    rising = KeyCurve(0.0, [1.0, 2.0, 3.0], [1.0, 3.0, 3.5])
    left = (rising(2.0) - rising(2.0 - h)) / h
    right = (rising(2.0 + h) - rising(2.0)) / h
    assert left == pytest.approx(right, rel=1e-3) and left > 0
    assert KeyCurve(0.2, [0.5, 1.0], [1.0, 0.4], "linear")(0.75) == pytest.approx(0.7)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=8), st.lists(st.floats(0.01, 1.0), min_size=8, max_size=8),
       st.floats(-2.0, 2.0))
def test_cubic_curve_never_leaves_the_keys_envelope(values, steps, start):
    """Monotone slopes: between two knots the curve stays between their values (so a
    trajectory inside the joint limits is played inside them)."""
    times = np.cumsum(steps[:len(values)])
    curve = KeyCurve(start, times, values)
    knots_t, knots_q = np.concatenate([[0.0], times]), np.concatenate([[start], values])
    for k in range(len(knots_t) - 1):
        tau = np.linspace(knots_t[k], knots_t[k + 1], 23)
        q = curve(tau)
        lo, hi = min(knots_q[k], knots_q[k + 1]), max(knots_q[k], knots_q[k + 1])
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)


def _state(**kw) -> MotionState:
    stand = np.zeros(len(MOTORS))
    return MotionState(np.zeros(len(MOTORS)), np.zeros(26), {"Stand": stand, "Crouch": stand}, **kw)


def _run(state: MotionState, seconds: float, t0: float = 0.0) -> list[np.ndarray]:
    commands = []
    for k in range(round(seconds / CYCLE_S)):
        command, _, done = state.cycle(t0 + k * CYCLE_S)
        MotionState.resolve(done)
        commands.append(command)
    return commands


def test_interpolation_reaches_its_keys_and_completes_at_its_end():
    """A 1 s key reached at t = 1 s; the blocking call's completion at the first cycle at or
    after it, not before."""
    state, yaw = _state(), MOTOR_INDEX["HeadYaw"]
    done = state.interpolate(["HeadYaw"], [(np.array([0.5, 1.0]), np.array([0.3, 0.5]))], True, Completion())
    commands = _run(state, 0.98)  # cycles from 0 to 0.96 s, targets for 0.02 ... 0.98 s
    assert not done.done.is_set()
    assert commands[24][yaw] == pytest.approx(0.3)  # the value at t = 0.5 s (cycle 24 ends there)
    assert _run(state, CYCLE_S, 0.98)[0][yaw] == pytest.approx(0.5)
    assert not done.done.is_set()
    _run(state, CYCLE_S, 1.0)
    assert done.done.is_set() and done.error is None


def test_relative_keys_add_to_the_target():
    state, yaw = _state(), MOTOR_INDEX["HeadYaw"]
    state.command[yaw] = 0.2
    state.interpolate(["HeadYaw"], [(np.array([0.2]), np.array([0.1]))], False, Completion())
    assert _run(state, 0.4)[-1][yaw] == pytest.approx(0.3)


def test_second_task_on_the_same_joint_waits_another_joint_does_not():
    """Aldebaran's motion tasks: a task whose motors are booked is postponed until they are
    free; a task on other motors runs at once."""
    state, yaw, pitch = _state(), MOTOR_INDEX["HeadYaw"], MOTOR_INDEX["HeadPitch"]
    first = state.interpolate(["HeadYaw"], [(np.array([0.4]), np.array([0.4]))], True, Completion())
    second = state.interpolate(["HeadYaw"], [(np.array([0.4]), np.array([-0.4]))], True, Completion())
    other = state.interpolate(["HeadPitch"], [(np.array([0.4]), np.array([0.2]))], True, Completion())
    commands = _run(state, 0.4)
    assert commands[-1][yaw] == pytest.approx(0.4) and commands[-1][pitch] == pytest.approx(0.2)
    commands = _run(state, 0.4, 0.4)  # cycles from 0.4 to 0.78 s
    assert first.done.is_set() and other.done.is_set() and not second.done.is_set()
    assert commands[-1][yaw] == pytest.approx(-0.4)  # the second ran from 0.4 s to 0.8 s
    assert commands[4][yaw] > 0.2  # it started from 0.4 rad, where the first ended
    _run(state, CYCLE_S, 0.8)
    assert second.done.is_set()


def test_a_speed_fraction_too_slow_for_the_time_bound_is_refused():
    """angleInterpolationWithSpeed (and goToPosture) at a fraction so small that a joint's
    whole range would take longer than MAX_TIME_S is refused before anything is booked
    (1e-9 on HeadYaw would book it for years); the least fraction the message names is
    accepted and its longest move stays within the bound."""
    state = _state()
    with pytest.raises(CallError) as info:
        state.interpolate_with_speed(["HeadYaw"], np.array([0.2]), 1e-9, Completion())
    assert info.value.problem.startswith("maxSpeedFraction: 1e-09 is too slow: HeadYaw's whole range")
    assert "at most 3600 s" in info.value.problem and not state.tasks
    least = float(re.search(r"give at least ([0-9.e-]+)", info.value.problem).group(1))
    lo, hi = JOINT_RANGE["HeadYaw"]
    assert least == pytest.approx(1.5 * (hi - lo) / (JOINT_VMAX["HeadYaw"] * MAX_TIME_S), rel=0.05)
    with pytest.raises(CallError, match="too slow"):
        state.interpolate_with_speed(MOTORS, np.zeros(len(MOTORS)), least / 2, Completion())
    state.command[MOTOR_INDEX["HeadYaw"]] = lo
    done = state.interpolate_with_speed(["HeadYaw"], np.array([hi]), least, Completion())  # the whole range
    _run(state, CYCLE_S)
    assert state.tasks[0].done is done and state.tasks[0].end <= MAX_TIME_S


def test_reactive_commands_move_at_the_fraction_of_the_maximum_speed():
    state, roll = _state(), MOTOR_INDEX["LShoulderRoll"]
    state.set_angles(["LShoulderRoll"], np.array([1.0]), np.array([0.1]))
    commands = _run(state, 0.1)
    step = 0.1 * JOINT_VMAX["LShoulderRoll"] * CYCLE_S
    assert np.diff([0.0] + [c[roll] for c in commands]) == pytest.approx(step)
    state.set_angles(["LShoulderRoll"], np.array([-0.1]), np.array([1.0]), relative=True)
    target = 1.0 - 0.1
    assert _run(state, 1.0, 0.1)[-1][roll] == pytest.approx(target)


def test_every_target_is_clipped_to_the_v33_limits():
    """Range, speed and HeadPitch(HeadYaw), whatever the client asks."""
    state = _state()
    state.interpolate(["LShoulderRoll", "HeadYaw", "HeadPitch"],
                      [(np.array([0.02]), np.array([50.0])), (np.array([1.0]), np.array([1.5])),
                       (np.array([1.0]), np.array([0.5]))], True, Completion())
    commands = np.array(_run(state, 2.0))
    roll, yaw, pitch = MOTOR_INDEX["LShoulderRoll"], MOTOR_INDEX["HeadYaw"], MOTOR_INDEX["HeadPitch"]
    assert commands[-1, roll] == pytest.approx(JOINT_RANGE["LShoulderRoll"][1])
    steps = np.abs(np.diff(np.vstack([np.zeros(len(MOTORS)), commands]), axis=0))
    vmax = np.array([JOINT_VMAX[n] for n in MOTORS])
    assert np.all(steps <= vmax * CYCLE_S + 1e-12)
    lo, hi = head_pitch_range(1.5)
    assert commands[-1, yaw] == pytest.approx(1.5) and commands[-1, pitch] == pytest.approx(hi)
    assert hi < 0.5


def test_hip_yaw_pitch_one_motor_left_wins():
    """RHipYawPitch moves the one HipYawPitch motor; given with LHipYawPitch, the left wins."""
    state, hip = _state(), MOTOR_INDEX["LHipYawPitch"]
    assert MOTOR_INDEX["RHipYawPitch"] == hip and "RHipYawPitch" not in ACTUATED_JOINT_NAMES
    state.set_angles(["LHipYawPitch", "RHipYawPitch"], np.array([-0.2, -0.5]), np.array([1.0, 1.0]))
    assert _run(state, 0.5)[-1][hip] == pytest.approx(-0.2)
    state.set_angles(["RHipYawPitch"], np.array([-0.3]), np.array([1.0]))
    assert _run(state, 0.5, 0.5)[-1][hip] == pytest.approx(-0.3)


def test_reactive_command_takes_a_motor_from_a_running_task():
    state, yaw, pitch = _state(), MOTOR_INDEX["HeadYaw"], MOTOR_INDEX["HeadPitch"]
    done = state.interpolate(["HeadYaw", "HeadPitch"], [(np.array([1.0]), np.array([1.0])),
                                                       (np.array([1.0]), np.array([0.3]))], True, Completion())
    _run(state, 0.2)
    state.set_angles(["HeadYaw"], np.array([-0.2]), np.array([1.0]))
    commands = _run(state, 1.0, 0.2)
    assert commands[-1][yaw] == pytest.approx(-0.2) and commands[-1][pitch] == pytest.approx(0.3)
    assert done.done.is_set()


def test_stiffness_interpolation_and_wake_state():
    state = _state()
    legs = [MOTOR_INDEX[j] for j in naoqi_names.CHAINS["LLeg"]]
    done = state.interpolate_stiffness(list(naoqi_names.CHAINS["LLeg"]), [(np.array([0.5]), np.array([0.0]))] * 6,
                                       Completion())
    assert state.awake()
    stiffness = [state.cycle(k * CYCLE_S)[1] for k in range(30)]
    assert stiffness[11][legs] == pytest.approx(1.0 - 0.24 / 0.5, abs=1e-9)  # linear, 1 → 0 over 0.5 s
    assert np.all(stiffness[-1][legs] == 0.0) and not state.awake()
    state.set_stiffnesses(list(naoqi_names.BODY), np.full(26, 0.7))
    assert state.cycle(0.6)[1] == pytest.approx(0.7)
    assert state.awake()


def test_task_limit_and_fail_all():
    state = _state()
    pending = [state.interpolate(["HeadYaw"], [(np.array([1.0]), np.array([0.1]))], True, Completion())
               for _ in range(MAX_TASKS)]
    with pytest.raises(CallError, match="at most"):
        state.interpolate(["HeadYaw"], [(np.array([1.0]), np.array([0.1]))], True, Completion())
    state.fail_all("stopping")
    assert all(p.done.is_set() and p.error == "stopping" for p in pending)


def test_hub_targets_move_linearly_from_the_current_target():
    hub = Hub({"hold": True, "watch": False})
    start = TopologyCoordinates(-0.45, (0.5, 0.3), 0.6)

    class Pair:
        name, actual, target = "hold", TopologyCoordinates(-0.4, (0.5, 0.3), 0.5), start
    hub.observe(2.0, [Pair()])
    hub.set_target("setTarget", "hold", TopologyCoordinates(-0.25, (0.5, 0.3), 0.6), 1.0)
    assert hub.targets_at(2.5)["hold"].writhe == pytest.approx(-0.35)
    assert hub.targets_at(4.0)["hold"].writhe == pytest.approx(-0.25)
    assert hub.read_coordinates("getCoordinates", "hold") == pytest.approx([-0.4, 0.5, 0.3, 0.5])
    with pytest.raises(CallError, match="is topology controlled"):
        hub.set_target("setTarget", "watch", start, 1.0)
    with pytest.raises(CallError, match="not a pair"):
        hub.read_coordinates("getCoordinates", "nope")
    waiting = hub.request_metrics("getMetrics", Completion())
    assert hub.metrics_due(0.0)
    hub.answer_metrics(0.0, "{}")
    assert waiting.value == "{}" and not hub.metrics_due(0.1)
    later = hub.request_metrics("getMetrics", Completion())
    assert not hub.metrics_due(0.4) and hub.metrics_due(0.5)  # at most one computation per 0.5 s
    hub.close("ended")
    assert later.error == "ended" and math.isnan(float("nan"))
