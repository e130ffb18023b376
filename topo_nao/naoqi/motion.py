"""One served Nao's ALMotion: motion tasks, servo targets and stiffness (no qi, no MuJoCo).

The service objects (`topo_nao.naoqi.services`, on qi's threads) call the command methods
of a `MotionState` with checked arguments; the simulation (`topo_nao.naoqi.drives`) calls
`MotionState.cycle` once per ALMotion cycle (20 ms: "ALMotion runs at 50Hz", Aldebaran's
ALMotion overview) and `MotionState.sense` with the measured joints. One lock guards the
state; completions (the blocking calls' replies) are resolved after it is released.

What is modelled, after Aldebaran's documentation (docs/naoqi.md has the list and links):

- **Motion tasks** ("Motion task", doc.aldebaran.com/2-4/naoqi/motion/tools-motion-task.html):
  each interpolation books the motors it moves; a task whose motors are booked waits
  ("the second one is postponed until the resource is freed") and starts at the first
  cycle where they are free, in call order. Stiffness tasks book stiffness the same way.
  Reactive commands (``setAngles``, ``changeAngles``, ``setStiffnesses``) are not tasks:
  they take the motors they name from a running task at once (an assumption; the task
  carries on with its other motors and completes on time).
- **Timing**: a task starts at the next cycle after the call; the servo targets of a cycle
  are its value at the cycle's end, and the drive joins consecutive cycles linearly over
  the physics steps (the DCM's timed commands do the same between ALMotion's commands);
  a blocking call completes at the first cycle at or after its last key.
- **Limits** on every target, every cycle: the V3.3 joint range, HeadPitch within its
  HeadYaw-dependent range, and at most the motor's no-load speed times the cycle
  (`topo_nao.robots.nao_limits`); RHipYawPitch drives the one HipYawPitch motor, LHipYawPitch
  winning when both are given ("In case of conflicting orders, LHipYawPitch always takes
  the priority").
- **Stiffness** in [0, 1] scales each servo's torque cap (0: the joint is limp).
- At most `MAX_TASKS` tasks running or waiting per robot; one more is an error.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from topo_nao.robots.nao_limits import ACTUATED_JOINT_NAMES, JOINT_RANGE, JOINT_VMAX, head_pitch_range
from topo_nao.naoqi import names as naoqi_names
from topo_nao.naoqi.arguments import MAX_TIME_S, CallError
from topo_nao.naoqi.interpolation import KeyCurve

CYCLE_S = 0.02
"""ALMotion's cycle [s] (50 Hz)."""

MAX_TASKS = 32
"""Motion tasks running or waiting per robot; a call that would add one more is refused."""

MOTORS = ACTUATED_JOINT_NAMES
"""The 25 motors in the model's actuator order (RHipYawPitch has none)."""

MOTOR_INDEX = {name: MOTORS.index(naoqi_names.MOTOR_OF.get(name, name)) for name in naoqi_names.BODY}
"""NAOqi joint name → its motor's index (RHipYawPitch → LHipYawPitch's)."""

LOWER = np.array([JOINT_RANGE[n][0] for n in MOTORS])
UPPER = np.array([JOINT_RANGE[n][1] for n in MOTORS])
VMAX = np.array([JOINT_VMAX[n] for n in MOTORS])
_YAW, _PITCH = MOTORS.index("HeadYaw"), MOTORS.index("HeadPitch")


class Completion:
    """The reply to a blocking call, resolved from the simulation thread. A plain one
    (here) records it; the service layer's resolves a qi promise."""

    def __init__(self):
        self.done = threading.Event()
        self.value = None
        self.error: str | None = None

    def resolve(self, value=None) -> None:
        self.value = value
        self.done.set()

    def fail(self, message: str) -> None:
        self.error = message
        self.done.set()


def motors_of(joints: Sequence[str]) -> list[int]:
    """Motor indices of NAOqi joint names (RHipYawPitch → the HipYawPitch motor; given
    with LHipYawPitch, LHipYawPitch's entry wins)."""
    return [MOTOR_INDEX[j] for j in joints]


def _priority(joints: Sequence[str], values: Sequence) -> tuple[list[int], list]:
    """(motors, values) with one entry per motor: the last entry for a motor wins, except
    that an RHipYawPitch entry never overrides an LHipYawPitch one."""
    chosen: dict[int, tuple[bool, object]] = {}
    for j, v in zip(joints, values):
        m = MOTOR_INDEX[j]
        is_left = j != "RHipYawPitch"
        if m in chosen and chosen[m][0] and not is_left:
            continue
        chosen[m] = (is_left, v)
    motors = sorted(chosen)
    return motors, [chosen[m][1] for m in motors]


@dataclass
class _Task:
    """A blocking motion: booked motors (angles or stiffness), per-motor curves built when
    it starts, and its completion."""

    kind: str  # "angles" or "stiffness"
    motors: list[int]
    build: Callable[["MotionState"], list[KeyCurve]]
    done: Completion
    result: Callable[["MotionState"], object] = lambda state: None
    start: float | None = None
    curves: list[KeyCurve] = field(default_factory=list)
    end: float = 0.0
    then: list["_Task"] = field(default_factory=list)  # what a script does next

    def books(self) -> set[tuple[str, int]]:
        resources = {(self.kind, m) for m in self.motors}
        for t in self.then:
            resources |= t.books()
        return resources


class MotionState:
    """ALMotion for one served Nao (see the module).

    Args:
        initial: servo targets at the start (25,) [rad], the robot's initial pose.
        sensors: measured joints at the start (26,), NAOqi Body order.
        postures: posture name → motor targets (25,) (``Stand``, ``Crouch``).
        vmax: the motors' speed limits (25,) [rad/s] (default V3.3's).
        stiffness: initial stiffness (the served robot starts awake, 1.0).
    """

    def __init__(self, initial: np.ndarray, sensors: np.ndarray, postures: dict[str, np.ndarray],
                 vmax: np.ndarray | None = None, stiffness: float = 1.0):
        self.lock = threading.Lock()
        self.command = np.clip(np.asarray(initial, dtype=float).copy(), LOWER, UPPER)
        self.stiffness = np.full(len(MOTORS), float(stiffness))
        self.sensors = np.asarray(sensors, dtype=float).copy()
        self.postures = {k: np.asarray(v, dtype=float) for k, v in postures.items()}
        self.vmax = VMAX.copy() if vmax is None else np.asarray(vmax, dtype=float)
        self.time = 0.0
        self.tasks: list[_Task] = []  # running and waiting, in call order
        self.reactive_target = np.full(len(MOTORS), np.nan)
        self.reactive_speed = np.zeros(len(MOTORS))
        self.stiffness_target = np.full(len(MOTORS), np.nan)
        self.calls = 0

    # ------------------------------------------------------------------ commands (qi threads)

    def _add(self, task: _Task) -> Completion:
        with self.lock:
            if len(self.tasks) >= MAX_TASKS:
                raise CallError("", f"{len(self.tasks)} motion tasks are running or waiting; "
                                    f"at most {MAX_TASKS}")
            self.tasks.append(task)
            self.calls += 1
        return task.done

    def interpolate(self, joints: Sequence[str], keys: Sequence[tuple[np.ndarray, np.ndarray]],
                    absolute: bool, done: Completion, kind: str = "cubic") -> Completion:
        """``angleInterpolation``: per joint (times, angles) keys; relative keys are added to
        the joint's target when the task starts."""
        motors, chosen = _priority(joints, keys)

        def build(state: MotionState) -> list[KeyCurve]:
            return [KeyCurve(state.command[m], t, q if absolute else q + state.command[m], kind)
                    for m, (t, q) in zip(motors, chosen)]
        return self._add(_Task("angles", motors, build, done))

    def interpolate_with_speed(self, joints: Sequence[str], targets: np.ndarray, fraction: float,
                               done: Completion, result: Callable[["MotionState"], object] | None = None,
                               then: list[_Task] | None = None) -> Completion:
        """``angleInterpolationWithSpeed``: every joint to its target, the slowest joint at
        ``fraction`` of its maximum speed, the others timed to arrive with it."""
        return self._add(self.speed_task(joints, targets, fraction, done, result, then))

    def speed_task(self, joints, targets, fraction, done, result=None, then=None) -> _Task:
        """The task of `interpolate_with_speed` (not added).

        Raises:
            CallError: a fraction at which some joint's whole range would take longer than
                MAX_TIME_S (the bound of every motion; the distance is only known when
                the task starts, so the longest move is what is checked).
        """
        motors, chosen = _priority(joints, list(targets))
        longest = speed_duration(LOWER[motors], UPPER[motors], fraction * self.vmax[motors])
        if longest > MAX_TIME_S:
            span = 1.5 * (UPPER[motors] - LOWER[motors]) / self.vmax[motors]
            joint = MOTORS[motors[int(np.argmax(span))]]
            raise CallError("", f"maxSpeedFraction: {fraction:g} is too slow: {joint}'s whole range would take "
                                f"{longest:.4g} s, and a motion lasts at most {MAX_TIME_S:g} s "
                                f"(give at least {_round_up(float(np.max(span)) / MAX_TIME_S)} for these joints)")
        goal = np.clip(np.array(chosen, dtype=float), LOWER[motors], UPPER[motors])

        def build(state: MotionState) -> list[KeyCurve]:
            duration = speed_duration(state.command[motors], goal, fraction * state.vmax[motors])
            return [KeyCurve(state.command[m], [duration], [g]) for m, g in zip(motors, goal)]
        return _Task("angles", motors, build, done, result or (lambda s: None), then=then or [])

    def interpolate_stiffness(self, joints: Sequence[str], keys, done: Completion) -> Completion:
        """``stiffnessInterpolation``: linear between the keys from the current stiffness."""
        motors, chosen = _priority(joints, keys)

        def build(state: MotionState) -> list[KeyCurve]:
            return [KeyCurve(state.stiffness[m], t, s, "linear") for m, (t, s) in zip(motors, chosen)]
        return self._add(_Task("stiffness", motors, build, done))

    def stiffness_task(self, motors: list[int], value: float, duration: float, then=None) -> _Task:
        def build(state: MotionState) -> list[KeyCurve]:
            return [KeyCurve(state.stiffness[m], [duration], [value], "linear") for m in motors]
        return _Task("stiffness", motors, build, Completion(), then=then or [])

    def script(self, first: _Task, done: Completion, result=None) -> Completion:
        """A blocking sequence (wakeUp, rest, goToPosture, openHand, closeHand): ``first``
        and, in order, its ``then`` tasks; ``done`` when the last one is."""
        task = _Task(first.kind, first.motors, first.build, done, result or first.result, then=first.then)
        return self._add(task)

    def set_angles(self, joints: Sequence[str], angles: np.ndarray, fractions: np.ndarray,
                   relative: bool = False) -> None:
        """``setAngles`` / ``changeAngles``: move toward the targets (or by the changes,
        from the current target) at ``fractions`` (per joint) of the maximum speed, from
        the next cycle; the named motors leave any task moving them."""
        motors, chosen = _priority(joints, list(zip(angles, fractions)))
        with self.lock:
            self.calls += 1
            for m, (v, f) in zip(motors, chosen):
                base = self.reactive_target[m] if relative and np.isfinite(self.reactive_target[m]) else self.command[m]
                self.reactive_target[m] = np.clip(base + v if relative else v, LOWER[m], UPPER[m])
                self.reactive_speed[m] = f * self.vmax[m]
            self._release(motors, "angles")

    def set_stiffnesses(self, joints: Sequence[str], values: np.ndarray) -> None:
        """``setStiffnesses``: from the next cycle; the named motors leave stiffness tasks."""
        motors, chosen = _priority(joints, list(values))
        with self.lock:
            self.calls += 1
            self.stiffness_target[motors] = chosen
            self._release(motors, "stiffness")

    def _release(self, motors: list[int], kind: str) -> None:
        """Running tasks of ``kind`` stop moving ``motors`` (their curves for them dropped)."""
        drop = set(motors)
        for task in self.tasks:
            if task.start is None or task.kind != kind:
                continue
            keep = [k for k, m in enumerate(task.motors) if m not in drop]
            if len(keep) < len(task.motors):
                task.motors = [task.motors[k] for k in keep]
                task.curves = [task.curves[k] for k in keep]

    # ------------------------------------------------------------------ readings (any thread)

    def read(self, joints: Sequence[str], use_sensors: bool) -> list[float]:
        """``getAngles``: measured (sensors) or commanded angles of the joints."""
        with self.lock:
            if use_sensors:
                return [float(self.sensors[naoqi_names.BODY.index(j)]) for j in joints]
            return [float(self.command[MOTOR_INDEX[j]]) for j in joints]

    def read_stiffness(self, joints: Sequence[str]) -> list[float]:
        with self.lock:
            return [float(self.stiffness[MOTOR_INDEX[j]]) for j in joints]

    def awake(self) -> bool:
        """``robotIsWakeUp``: every leg motor has stiffness ("when its leg joints are
        stiffnessed", Aldebaran's Stiffness control page)."""
        legs = motors_of(naoqi_names.CHAINS["LLeg"] + naoqi_names.CHAINS["RLeg"])
        with self.lock:
            return bool(np.all(self.stiffness[legs] > 0.0))

    # ------------------------------------------------------------------ the simulation side

    def sense(self, t: float, sensors: np.ndarray) -> None:
        """The measured joints (26,) [rad], NAOqi Body order, at time ``t`` [s]."""
        with self.lock:
            self.sensors[:] = sensors
            self.time = float(t)

    def cycle(self, t: float, dt: float = CYCLE_S) -> tuple[np.ndarray, np.ndarray, list]:
        """One ALMotion cycle from ``t`` to ``t + dt`` [s]: completes the tasks that ended by
        ``t``, starts those whose motors are free, and returns (servo targets (25,) [rad],
        stiffness (25,)) for ``t + dt`` and the completions to resolve (call `resolve`
        with them once the lock is released, i.e. after this returns)."""
        finished = []
        with self.lock:
            self.time = float(t)
            for task in [task for task in self.tasks if task.start is not None and t >= task.start + task.end - 1e-9]:
                self.tasks.remove(task)
                if task.then:  # a script: its next stage takes its place, at the front
                    nxt = task.then[0]
                    follow = _Task(nxt.kind, nxt.motors, nxt.build, task.done, task.result, then=task.then[1:] + nxt.then)
                    self.tasks.insert(0, follow)
                else:
                    finished.append(task)
            booked: set[tuple[str, int]] = set()
            for task in self.tasks:  # call order: a waiting task keeps later ones off its motors
                mine = {(task.kind, m) for m in task.motors}
                if task.start is None and not (mine & booked):
                    self._start(task, t)
                booked |= mine
            t_next = t + dt
            desired = self.command.copy()
            moving = ~np.isnan(self.reactive_target)
            for task in self.tasks:
                if task.start is None:
                    continue
                tau = t_next - task.start
                for m, curve in zip(task.motors, task.curves):
                    if task.kind == "angles":
                        desired[m] = curve(tau)
                        moving[m] = False
                        self.reactive_target[m] = np.nan
                    else:
                        self.stiffness[m] = curve(tau)
                        self.stiffness_target[m] = np.nan
            react = moving & ~np.isnan(self.reactive_target)
            if np.any(react):
                gap = self.reactive_target[react] - self.command[react]
                step = self.reactive_speed[react] * dt
                desired[react] = self.command[react] + np.clip(gap, -step, step)
                reached = np.abs(gap) <= step
                idx = np.flatnonzero(react)[reached]
                self.reactive_target[idx] = np.nan
            fixed = ~np.isnan(self.stiffness_target)
            self.stiffness[fixed] = self.stiffness_target[fixed]
            self.stiffness_target[fixed] = np.nan
            np.clip(self.stiffness, 0.0, 1.0, out=self.stiffness)
            self.command = limit_command(self.command, desired, self.vmax * dt)
            results = [(task.done, task.result(self)) for task in finished]
            return self.command.copy(), self.stiffness.copy(), results

    def _start(self, task: _Task, t: float) -> None:
        task.start = t
        task.curves = task.build(self)
        task.end = max((c.end for c in task.curves), default=0.0)

    @staticmethod
    def resolve(results: list) -> None:
        """Resolve the completions `cycle` returned (outside the lock)."""
        for done, value in results:
            done.resolve(value)

    def fail_all(self, message: str) -> None:
        """Answer every waiting and running call with an error (the server is stopping)."""
        with self.lock:
            tasks, self.tasks = self.tasks, []
        for task in tasks:
            task.done.fail(message)


def _round_up(x: float) -> float:
    """``x`` > 0 rounded up to two significant digits."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return round(math.ceil(x / scale) * scale, 12)


def speed_duration(start: np.ndarray, goal: np.ndarray, speed: np.ndarray) -> float:
    """Duration [s] of a move from ``start`` to ``goal`` (k,) whose cubic curve's peak
    speed (1.5 × the mean for a rest-to-rest cubic) stays within ``speed`` (k,) [rad/s];
    at least one cycle."""
    if len(start) == 0:
        return CYCLE_S
    return max(CYCLE_S, float(np.max(1.5 * np.abs(goal - start) / speed)))


def limit_command(previous: np.ndarray, desired: np.ndarray, max_step: np.ndarray) -> np.ndarray:
    """``desired`` servo targets (25,) within the V3.3 ranges, HeadPitch within its
    HeadYaw-dependent range, and within ``max_step`` (25,) [rad] of ``previous``."""
    out = np.clip(desired, LOWER, UPPER)
    out = previous + np.clip(out - previous, -max_step, max_step)
    lo, hi = head_pitch_range(float(out[_YAW]))
    out[_PITCH] = min(hi, max(lo, out[_PITCH]))
    return out
