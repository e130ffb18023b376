"""The pure checks of topo_nao/trajectory.py on trajectories made here (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nao.robots.nao_limits import JOINT_VMAX, head_pitch_range
from topo_nao.export.trajectory import (NAOQI_MOTORS, TrajectoryError, Violation, check_trajectory, from_frames,
                                 from_naoqi)


def test_a_still_pose_passes_and_round_trips():
    times = 0.02 * np.arange(11)
    traj = from_frames(NAOQI_MOTORS, times, np.full((11, 25), 0.0) + [0.0 if n not in ("LElbowRoll", "RElbowRoll")
                                                                      else (-0.5 if n[0] == "L" else 0.5)
                                                                      for n in NAOQI_MOTORS])
    assert check_trajectory(traj) == []
    back = from_naoqi(traj.to_naoqi())
    assert back.names == traj.names and all(np.array_equal(a, b) for a, b in zip(back.angles, traj.angles))


def test_the_head_limit_depends_on_head_yaw():
    pitch = 0.4  # inside HeadPitch's range (0.5149), outside its range at |HeadYaw| >= ~0.75
    for yaw, bad in ((0.0, False), (0.5, False), (1.0, True), (-1.0, True)):
        traj = from_naoqi({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[yaw], [pitch]],
                           "timeLists": [[1.0], [1.0]]})
        found = check_trajectory(traj)
        assert bool(found) == bad, (yaw, found)
        if bad:
            assert found[0].kind == "head" and found[0].limit.startswith(f"[{head_pitch_range(yaw)[0]:.4f}")


def test_head_yaw_between_its_keys_is_interpolated():
    # yaw keys at 0.5 s and 2 s only: at pitch's key 1.5 s yaw is 1.5 (0.5 + 1.0 * 1/1.5 * 1.5)
    traj = from_naoqi({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.0, 2.0], [0.1, 0.3]],
                       "timeLists": [[0.5, 2.0], [1.0, 1.5]]})
    found = check_trajectory(traj)
    assert [v.kind for v in found] == ["head"] and found[0].time == 1.5


def test_pitch_without_yaw_is_checked_at_every_yaw():
    ok = from_naoqi({"names": "HeadPitch", "angleLists": [0.1, 0.15], "timeLists": [1.0, 2.0]})
    bad = from_naoqi({"names": "HeadPitch", "angleLists": [0.1, 0.25], "timeLists": [1.0, 2.0]})
    assert check_trajectory(ok) == []
    (v,) = check_trajectory(bad)
    assert v.kind == "head" and "every HeadYaw" in v.limit and v.time == 2.0


def test_speed_from_the_start_pose_and_between_keys():
    vmax = JOINT_VMAX["LShoulderPitch"]
    traj = from_naoqi({"names": ["LShoulderPitch"], "angleLists": [[0.9 * vmax * 0.1]], "timeLists": [[0.1]],
                       "start": [0.0]})
    assert check_trajectory(traj) == []
    fast = from_naoqi({"names": ["LShoulderPitch"], "angleLists": [[1.2 * vmax * 0.1]], "timeLists": [[0.1]],
                       "start": [0.0]})
    (v,) = check_trajectory(fast)
    assert v.kind == "velocity" and v.value == pytest.approx(1.2 * vmax)


def test_violations_come_earliest_first_with_a_one_line_reason():
    traj = from_naoqi({"names": ["RKneePitch", "LKneePitch"], "angleLists": [[0.0, 3.0], [2.5, 2.5]],
                       "timeLists": [[1.0, 5.0], [1.0, 2.0]]})
    found = check_trajectory(traj)
    assert [(v.joint, v.kind, v.time) for v in found] == [("LKneePitch", "range", 1.0), ("RKneePitch", "range", 5.0)]
    text = str(found[0])
    assert text == "LKneePitch at t = 1.000 s: 2.5000 rad breaks the range limit ([-0.0923, 2.1126] rad)"
    assert isinstance(found[0], Violation)


def test_key_times_past_the_served_bound_are_refused():
    """A key past MAX_MOTION_S (3600 s) is a ``times`` violation, as ``serve`` refuses the
    call (one bound for both: nao_limits.MAX_MOTION_S); 3600 s itself is accepted."""
    late = from_naoqi({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.1, 0.0], [0.0]],
                       "timeLists": [[1.0, 100000.0], [3600.0]]})
    found = check_trajectory(late)
    assert [(v.kind, v.joint, v.time) for v in found] == [("times", "HeadYaw", 100000.0)]
    assert str(found[0]) == ("HeadYaw at t = 100000.000 s: key time 100000 is outside (0, 3600] s (the longest "
                             "motion topo-nao serve accepts in one call)")
    assert check_trajectory(from_naoqi({"names": ["HeadYaw"], "angleLists": [[0.0]], "timeLists": [[3600.0]]})) == []
    inverted = from_naoqi({"names": ["HeadYaw"], "angleLists": [[0.0, 0.0]], "timeLists": [[5000.0, 4000.0]]})
    assert "outside (0, 3600] s" in str(check_trajectory(inverted)[0])  # the first bad key: 5000 s
    from topo_nao.naoqi import arguments
    from topo_nao.robots import nao_limits

    assert arguments.MAX_TIME_S is nao_limits.MAX_MOTION_S == 3600.0  # what serve's calls are checked against


def test_tolerance():
    edge = from_naoqi({"names": ["HeadYaw"], "angleLists": [[2.0857 + 5e-5]], "timeLists": [[1.0]]})
    assert check_trajectory(edge) == [] and check_trajectory(edge, tolerance=0.0)


@pytest.mark.parametrize("data, field", [
    ({"angleLists": [[0.0]], "timeLists": [[1.0]]}, "names"),
    ({"names": ["HeadYaw", "HeadYaw"], "angleLists": [[0], [0]], "timeLists": [[1], [1]]}, "names"),
    ({"names": ["HeadYaw"], "angleLists": [[0.0, 0.1]], "timeLists": [[1.0]]}, "angleLists[0]"),
    ({"names": ["HeadYaw"], "angleLists": [["x"]], "timeLists": [[1.0]]}, "angleLists[0]"),
    ({"names": ["HeadYaw"], "angleLists": [[0.0]], "timeLists": [[1.0]], "isAbsolute": False}, "isAbsolute"),
    ([1, 2], "(top level)"),
])
def test_unreadable_trajectories(data, field):
    with pytest.raises(TrajectoryError) as info:
        from_naoqi(data)
    assert info.value.field == field


def test_the_checks_are_pure():
    """trajectory.py (and the limits it reads) do no I/O and import no simulator: numpy
    (numba for nao_limits' one-float interpolation, as in the topology package), the
    standard library's typing helpers, topo_nao.robots.nao_limits and topo_nao.compiled (the
    package's numba decorator) only."""
    import ast
    from pathlib import Path

    package = Path(__file__).resolve().parents[2] / "topo_nao"
    allowed = {"__future__", "collections", "dataclasses", "functools", "typing", "math", "numpy", "numba", "topo_nao"}
    for name in ("export/trajectory.py", "robots/nao_limits.py"):
        tree = ast.parse((package / name).read_text())
        imports = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        imports |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        assert {m.split(".")[0] for m in imports} <= allowed, (name, imports)
        assert {m for m in imports if m.startswith("topo_nao")} <= {"topo_nao.robots.nao_limits", "topo_nao.compiled"}, (name, imports)


def test_a_hands_violation_is_in_naoqis_hand_units_not_radians():
    """LHand and RHand move in NAOqi's 0–1 units: a violation said '1.5000 rad'."""
    hand = check_trajectory(from_naoqi({"names": ["LHand"], "angleLists": [[1.5]], "timeLists": [[1.0]]}))
    assert [str(v) for v in hand] == ["LHand at t = 1.000 s: 1.5000 breaks the range limit ([0.0000, 1.0000], NAOqi's "
                                      "0–1 hand units)"]
    head = check_trajectory(from_naoqi({"names": ["HeadYaw"], "angleLists": [[2.5]], "timeLists": [[1.0]]}))
    assert str(head[0]).startswith("HeadYaw at t = 1.000 s: 2.5000 rad breaks the range limit (")
    assert str(head[0]).endswith(" rad)")


def test_an_unknown_key_of_a_trajectory_file_is_refused():
    """A misspelt optional key ('Start', 'isabsolute') was dropped without a word."""
    from topo_nao.export.trajectory import TrajectoryError

    base = {"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[1.0]]}
    with pytest.raises(TrajectoryError, match=r"Start: unknown key; keys: names, angleLists, timeLists, isAbsolute, start"):
        from_naoqi({**base, "Start": [0.0]})
    with pytest.raises(TrajectoryError, match="isAbsolute: only absolute angles"):
        from_naoqi({**base, "isAbsolute": False})
    assert from_naoqi({**base, "start": [0.0], "isAbsolute": True}).start.tolist() == [0.0]
