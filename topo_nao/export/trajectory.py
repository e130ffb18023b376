"""Joint trajectories a Nao V3.3 can play, and the check of every limit (pure: no I/O).

A `Trajectory` is what NAOqi's ``ALMotion.angleInterpolation(names, angleLists,
timeLists, isAbsolute=True)`` takes: per joint (NAOqi name) a list of key times [s],
strictly increasing from > 0 (the robot's pose at 0 is where it starts), and the angles
[rad; LHand/RHand: 0 closed – 1 open] at those times. Each joint has its own times, as in
NAOqi. `check_trajectory` returns every violation of the V3.3 limits, earliest first:

- ``times``: key times not strictly increasing from > 0 or past `MAX_MOTION_S` (3600 s, the
  bound ``topo-nao serve`` puts on one call's key times), or angles not finite;
- ``range``: the joint range (`nao_limits.JOINT_RANGE`);
- ``velocity``: the speed between consecutive keys (and from ``start`` at t = 0 to the
  first key, when given) above the joint's maximum (`nao_limits.JOINT_VMAX`). NAOqi
  interpolates smoothly between keys; with 20 ms keys its peak speed differs little from
  the chord's, which is what is checked;
- ``head``: HeadPitch outside its HeadYaw-dependent range
  (`nao_limits.HEAD_PITCH_LIMITS_DEG`), HeadYaw taken linearly between its own keys at
  HeadPitch's keys and the other way round; a file without HeadYaw is checked against the
  range valid at every HeadYaw;
- ``coupling``: RHipYawPitch different from LHipYawPitch (one motor drives both; a file
  may leave RHipYawPitch out, as `from_frames` does).

Every check allows ``tolerance`` (rad, or rad per key interval for speeds), so that the
controller's solver tolerance does not fail a trajectory that is inside its limits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from topo_nao.robots.nao_limits import (ACTUATED_JOINT_NAMES, JOINT_RANGE, JOINT_VMAX, MAX_MOTION_S, NAO_COUPLED,
                                       head_pitch_range)

TOLERANCE_RAD = 1e-4
"""Default slack of every check [rad]."""

NAOQI_MOTORS = ACTUATED_JOINT_NAMES
"""The 25 NAOqi joint names a trajectory of a Nao V3.3 sets (RHipYawPitch follows
LHipYawPitch and is left out)."""


@dataclass(frozen=True)
class Trajectory:
    """Per-joint key times and angles (NAOqi's angleInterpolation arguments).

    Attributes:
        names: NAOqi joint names (J,).
        times: per joint, key times (K_j,) [s], strictly increasing from > 0.
        angles: per joint, angles (K_j,) [rad; LHand/RHand 0–1].
        start: optional angles at t = 0 (J,) (where the robot starts); the speed to the
            first key is checked from it.
    """

    names: tuple[str, ...]
    times: tuple[np.ndarray, ...]
    angles: tuple[np.ndarray, ...]
    start: np.ndarray | None = None

    def to_naoqi(self) -> dict:
        """The JSON-ready dict: ``names``, ``angleLists``, ``timeLists``, ``isAbsolute``
        (True) and, when known, ``start`` (angles at t = 0, for moving the robot there first)."""
        out = {"names": list(self.names),
               "angleLists": [[float(v) for v in a] for a in self.angles],
               "timeLists": [[float(v) for v in t] for t in self.times],
               "isAbsolute": True}
        if self.start is not None:
            out["start"] = [float(v) for v in self.start]
        return out


HANDS = ("LHand", "RHand")
"""The joints NAOqi drives in its own 0–1 units (open to closed), not radians."""

@dataclass(frozen=True)
class Violation:
    """One broken limit: ``kind`` (times, range, velocity, head, coupling), the joint, the
    key time [s], the value [rad or rad/s] and the limit it breaks (text)."""

    kind: str
    joint: str
    time: float
    value: float
    limit: str

    def __str__(self) -> str:
        return self.text()

    def text(self, start: float = 0.0) -> str:
        """The message; ``start`` [s]: where the trajectory's t = 0 is on the clock of the run
        it comes from (a part of a served run), named beside the key's own time when not 0."""
        at = f"t = {self.time:.3f} s" + (f" ({start + self.time:.3f} s on the served run's clock)" if start else "")
        if self.kind == "times":
            return f"{self.joint} at {at}: {self.limit}"
        velocity = self.kind == "velocity"
        unit = ("/s" if velocity else "") if self.joint in HANDS else (" rad/s" if velocity else " rad")
        return f"{self.joint} at {at}: {self.value:.4f}{unit} breaks the {self.kind} limit ({self.limit})"


class TrajectoryError(ValueError):
    """A trajectory that cannot be read as one: ``field`` and ``problem`` say where and what."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem


def from_frames(names: Sequence[str], times: np.ndarray, frames: np.ndarray) -> Trajectory:
    """A trajectory with common key times from sampled frames.

    Args:
        names: NAOqi joint names (J,).
        times: frame times (K,) [s]; the first must be 0 (it becomes ``start``).
        frames: angles (K, J) [rad].
    """
    times = np.asarray(times, dtype=float)
    frames = np.asarray(frames, dtype=float)
    if times.ndim != 1 or frames.shape != (len(times), len(names)) or len(times) < 2:
        raise TrajectoryError("frames", f"expected (K >= 2, {len(names)}) angles for {len(times)} times, "
                                        f"got {frames.shape}")
    return Trajectory(tuple(names), tuple(times[1:].copy() for _ in names),
                      tuple(frames[1:, j].copy() for j in range(len(names))), frames[0].copy())


TRAJECTORY_KEYS = ("names", "angleLists", "timeLists", "isAbsolute", "start")
"""The keys of a NAOqi trajectory file (`Trajectory.to_naoqi`): isAbsolute (true when absent)
and start (the pose at t = 0) optional."""


def from_naoqi(data: Mapping) -> Trajectory:
    """Read the dict of a NAOqi trajectory file (`Trajectory.to_naoqi`'s keys).

    ``angleLists[j]`` and ``timeLists[j]`` may be a single number, as NAOqi accepts; one
    ``timeLists`` entry (a list of numbers) serves every joint.

    Raises:
        TrajectoryError: a missing or unknown key, an unknown or repeated joint, lengths that
            differ.
    """
    if not isinstance(data, Mapping):
        raise TrajectoryError("(top level)", "expected an object with names, angleLists, timeLists")
    unknown_keys = [k for k in data if k not in TRAJECTORY_KEYS]
    if unknown_keys:  # a misspelt start or isAbsolute would be dropped without a word
        raise TrajectoryError(str(unknown_keys[0]), f"unknown key; keys: {', '.join(TRAJECTORY_KEYS)}")
    for key in ("names", "angleLists", "timeLists"):
        if key not in data:
            raise TrajectoryError(key, "missing")
    names = data["names"]
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise TrajectoryError("names", "expected a non-empty list of NAOqi joint names")
    unknown = [n for n in names if n not in JOINT_RANGE]
    if unknown:
        raise TrajectoryError("names", f"{unknown[0]!r} is not a Nao V3.3 joint")
    repeated = [n for n in names if names.count(n) > 1]
    if repeated:
        raise TrajectoryError("names", f"{repeated[0]!r} appears more than once")
    angles, times = data["angleLists"], data["timeLists"]
    if len(names) == 1 and isinstance(angles, list) and all(_is_number(a) for a in angles):
        angles, times = [angles], [times]  # one joint: flat lists, as NAOqi takes them
    angles = _lists(angles, len(names), "angleLists")
    if isinstance(times, list) and times and all(_is_number(t) for t in times) and len(names) > 1:
        times = [times] * len(names)
    times = _lists(times, len(names), "timeLists")
    for j, name in enumerate(names):
        if len(angles[j]) != len(times[j]):
            raise TrajectoryError(f"angleLists[{j}]", f"{name}: {len(angles[j])} angles for {len(times[j])} times")
        if not len(times[j]):
            raise TrajectoryError(f"timeLists[{j}]", f"{name}: no keys")
    start = data.get("start")
    if start is not None:
        start = _numbers(start, "start")
        if len(start) != len(names):
            raise TrajectoryError("start", f"{len(start)} angles for {len(names)} names")
    if data.get("isAbsolute", True) is not True:
        raise TrajectoryError("isAbsolute", "only absolute angles (true) are read: a relative trajectory's angles "
                              "depend on the pose it starts from")
    return Trajectory(tuple(names), tuple(times), tuple(angles), start)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(x, field: str) -> np.ndarray:
    if _is_number(x):
        x = [x]
    if not isinstance(x, list) or not all(_is_number(v) for v in x):
        raise TrajectoryError(field, "expected a number or a list of numbers")
    return np.array(x, dtype=float)


def _lists(x, n: int, field: str) -> list[np.ndarray]:
    if not isinstance(x, list) or len(x) != n:
        raise TrajectoryError(field, f"expected a list of {n} entries (one per name)")
    return [_numbers(v, f"{field}[{j}]") for j, v in enumerate(x)]


def check_trajectory(traj: Trajectory, tolerance: float = TOLERANCE_RAD) -> list[Violation]:
    """Every violation of the Nao V3.3 limits (see the module), earliest first (ties in
    the order of the checks above, then of ``traj.names``)."""
    found: list[tuple[float, int, int, Violation]] = []
    index = {n: j for j, n in enumerate(traj.names)}

    def add(order: int, j: int, v: Violation) -> None:
        found.append((v.time, order, j, v))

    for j, name in enumerate(traj.names):
        t, q = traj.times[j], traj.angles[j]
        bad_t = np.flatnonzero(~np.isfinite(t) | (np.diff(np.concatenate([[0.0], t])) <= 0) | (t > MAX_MOTION_S))
        if len(bad_t):
            k = bad_t[0]
            late = bool(np.isfinite(t[k]) and t[k] > MAX_MOTION_S and (k == 0 or t[k] > t[k - 1]))
            add(0, j, Violation("times", name, float(t[k]), float(t[k]),
                                f"key time {t[k]:g} is outside (0, {MAX_MOTION_S:g}] s (the longest motion "
                                "topo-nao serve accepts in one call)" if late
                                else "key times must increase strictly from > 0 s"))
            continue  # its other checks need valid times
        bad_q = np.flatnonzero(~np.isfinite(q))
        if len(bad_q):
            add(0, j, Violation("times", name, float(t[bad_q[0]]), float(q[bad_q[0]]), "the angle is not a finite number"))
            continue
        if traj.start is not None:  # the start pose is checked too (at t = 0)
            tt, qq = np.concatenate([[0.0], t]), np.concatenate([[traj.start[j]], q])
        else:
            tt, qq = t, q
        lo, hi = JOINT_RANGE[name]
        out = np.flatnonzero(~np.isfinite(qq) | (qq < lo - tolerance) | (qq > hi + tolerance))
        if len(out):
            k = out[0]
            unit = ", NAOqi's 0–1 hand units" if name in HANDS else " rad"
            add(1, j, Violation("range", name, float(tt[k]), float(qq[k]), f"[{lo:.4f}, {hi:.4f}]{unit}"))
        if len(tt) > 1:
            dt = np.diff(tt)
            fast = np.flatnonzero(np.abs(np.diff(qq)) > JOINT_VMAX[name] * dt + tolerance)
            if len(fast):
                k = fast[0]
                add(2, j, Violation("velocity", name, float(tt[k + 1]), float(np.diff(qq)[k] / dt[k]),
                                    f"|speed| <= {JOINT_VMAX[name]:.3f}"
                                    f"{' /s, in 0–1 hand units' if name in HANDS else ' rad/s'}"))
    valid = {v.joint for _, _, _, v in found if v.kind == "times"}

    if "HeadPitch" in index and "HeadPitch" not in valid and "HeadYaw" not in valid:
        jp = index["HeadPitch"]
        tp, pitch = traj.times[jp], traj.angles[jp]
        if "HeadYaw" in index:
            jy = index["HeadYaw"]
            ty, yaw = traj.times[jy], traj.angles[jy]
            t_all = np.union1d(np.union1d(tp, ty), [0.0] if traj.start is not None else [])
            p_all, y_all = _at(t_all, tp, pitch, traj, jp), _at(t_all, ty, yaw, traj, jy)
            lo, hi = head_pitch_range(y_all)
            where = "at HeadYaw {:.4f}"
        else:
            t_all = np.union1d(tp, [0.0] if traj.start is not None else [])
            p_all, y_all = _at(t_all, tp, pitch, traj, jp), np.full(len(t_all), np.nan)
            every = head_pitch_range(np.linspace(-2.0857, 2.0857, 4001))
            lo, hi = np.full(len(t_all), every[0].max()), np.full(len(t_all), every[1].min())
            where = "at every HeadYaw (HeadYaw not in the trajectory)"
        out = np.flatnonzero((p_all < lo - tolerance) | (p_all > hi + tolerance))
        if len(out):
            k = out[0]
            add(3, jp, Violation("head", "HeadPitch", float(t_all[k]), float(p_all[k]),
                                 f"[{lo[k]:.4f}, {hi[k]:.4f}] rad " + where.format(y_all[k])))

    leader, follower = NAO_COUPLED
    if {leader, follower} <= set(index) and not ({leader, follower} & valid):
        jl, jr = index[leader], index[follower]
        t_all = np.union1d(np.union1d(traj.times[jl], traj.times[jr]), [0.0] if traj.start is not None else [])
        ql = _at(t_all, traj.times[jl], traj.angles[jl], traj, jl)
        qr = _at(t_all, traj.times[jr], traj.angles[jr], traj, jr)
        out = np.flatnonzero(np.abs(qr - ql) > tolerance)
        if len(out):
            k = out[0]
            add(4, jr, Violation("coupling", follower, float(t_all[k]), float(qr[k]),
                                 f"= {leader}, {ql[k]:.4f} rad (one motor)"))
    found.sort(key=lambda item: item[:3])
    return [v for *_, v in found]


def _at(t: np.ndarray, keys: np.ndarray, values: np.ndarray, traj: Trajectory, j: int) -> np.ndarray:
    """A joint's angle at times ``t``, linear between its keys (from ``start`` at 0 when
    given; held before the first key otherwise and after the last)."""
    if traj.start is not None:
        keys, values = np.concatenate([[0.0], keys]), np.concatenate([[traj.start[j]], values])
    return np.interp(t, keys, values)
