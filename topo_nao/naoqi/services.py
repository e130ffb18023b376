"""The qi service objects of a served Nao: ALMotion, ALMemory, ALRobotPosture, TopoNao.

libqi's Python bindings expose every method of a registered object whose name does not
start with ``__`` (a single underscore is exposed too, checked on qi 3.1.5), with the
signature given by ``qi.bind`` (here the parameter and return signatures of NAOqi 2.x's
ALMotion, ``m`` where it takes "a name, a list or a list of lists"); so these classes hold
the served methods and nothing else, and their state sits in one attribute. Errors reach
the client as a ``RuntimeError`` with the message; a blocking call returns a ``qi.Future``
that the simulation resolves when the motion ends ("Wrapping Asynchronous API", Aldebaran's
"How to write a qimessaging service", doc.aldebaran.com/2-4/dev/libqi/guide/py-service.html),
so a waiting client holds no thread of qi's pool. The classes are ``qi.multiThreaded``:
calls run concurrently (a getAngles while an angleInterpolation runs, as on the robot);
the state they touch is locked (`topo_nao.naoqi.motion`, `topo_nao.naoqi.hub`).

Every argument is checked (`topo_nao.naoqi.arguments`) before it reaches the state; any
other failure is answered with ``"<Service>::<method>: internal error: ..."`` and never
leaves the method. The list of methods, and what each models, is in docs/naoqi.md.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from topo_nao.robots.nao_limits import JOINT_RANGE, JOINT_VMAX
from topo_nao.naoqi import require_qi
from topo_nao.naoqi import names as naoqi_names
from topo_nao.naoqi.arguments import (MAX_ABS_ANGLE, MAX_TIME_S, CallError, boolean, joint_names, keys_per_joint,
                                      number, text, values_per_joint)
from topo_nao.naoqi.hub import WRITHE_BOUND, Hub
from topo_nao.naoqi.motion import MOTOR_INDEX, MOTORS, Completion, MotionState
from topo_nao.topology import TopologyCoordinates

qi = require_qi()

POSTURES = {"Stand": "stand", "Crouch": "crouch"}
"""ALRobotPosture name → the model's keyframe (the only predefined postures served)."""

POSTURE_REACHED_RAD = 0.1
"""goToPosture returns True when every joint ends within this [rad] of the posture."""

WAKE_STIFFNESS_S = 0.5
"""wakeUp/rest: time [s] over which stiffness goes to 1 / 0 (an assumption)."""

POSTURE_SPEED = 0.3
"""wakeUp/rest: fraction of maximum speed to the Stand / Crouch posture (an assumption)."""

HAND_SPEED = 0.5
"""openHand/closeHand: fraction of the hand's maximum speed (an assumption)."""

SENSOR_KEY = "Device/SubDeviceList/{}/Position/Sensor/Value"
ACTUATOR_KEY = "Device/SubDeviceList/{}/Position/Actuator/Value"
HARDNESS_KEY = "Device/SubDeviceList/{}/Hardness/Actuator/Value"
"""ALMemory keys served per joint (Aldebaran's "Actuator & Sensor list",
doc.aldebaran.com/2-1/family/nao_dcm/actuator_sensor_names.html)."""


@dataclass
class ServedRobot:
    """What the services of one served Nao act on.

    Attributes:
        name: the robot. motion: its ALMotion state. hub: the run's shared state.
        max_torque: the model's torque cap per motor (25,) [N m] (getLimits).
        postures: ALRobotPosture name → motor targets (25,).
        calls, errors: counts of answered calls and of calls answered with an error.
    """

    name: str
    motion: MotionState
    hub: Hub
    max_torque: np.ndarray
    postures: dict[str, np.ndarray]
    calls: int = 0
    errors: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


class QiCompletion(Completion):
    """A blocking call's reply as a qi promise (resolved from the simulation thread)."""

    def __init__(self):
        super().__init__()
        self.promise = qi.Promise()

    def resolve(self, value=None) -> None:
        super().resolve(value)
        try:
            self.promise.setValue(value)
        except RuntimeError:  # already set, or the client went away
            pass

    def fail(self, message: str) -> None:
        super().fail(message)
        try:
            self.promise.setError(message)
        except RuntimeError:
            pass


def _failed(message: str):
    promise = qi.Promise()
    promise.setError(message)
    return promise.future()


COMMANDS = {"angleInterpolation", "angleInterpolationWithSpeed", "setAngles", "changeAngles", "setStiffnesses",
            "stiffnessInterpolation", "wakeUp", "rest", "openHand", "closeHand", "goToPosture", "setTarget"}
"""The served methods that command a robot (the others read); with ``--speed max`` time
starts with the first one answered without an error."""


def _serve(robot: ServedRobot, service: str, method: str, body):
    """Run ``body()``: its value (a `QiCompletion`'s future for a blocking call), or an
    error future ``"<service>::<method>: <problem>"``; nothing raised leaves."""
    try:
        value = body()
        ok = True
        if method in COMMANDS:
            robot.hub.touch()
    except CallError as exc:
        value, ok = _failed(f"{service}::{method}: {exc.problem}"), False
    except Exception as exc:  # noqa: BLE001 - a served call never raises into qi or the loop
        value, ok = _failed(f"{service}::{method}: internal error: {type(exc).__name__}: {str(exc)[:200]}"), False
    with robot.lock:
        robot.calls += 1
        robot.errors += 0 if ok else 1
    return value.promise.future() if isinstance(value, QiCompletion) else value


def _one_name(method: str, x, what: str = "names") -> list[str]:
    if not isinstance(x, str):
        raise CallError(method, f"{what}: expected a name (a string), got {x!r:.60}")
    return joint_names(method, x, what)


def _fractions(method: str, x, n: int) -> np.ndarray:
    return values_per_joint(method, "fractionMaxSpeed", x, n, 0.0, 1.0, low_open=True)


@qi.multiThreaded()
class ALMotion:
    """NAOqi's ALMotion, the served subset (docs/naoqi.md)."""

    def __init__(self, robot: ServedRobot):
        self.served = robot

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Dynamic, qi.Bool])
    def angleInterpolation(self, names, angleLists, timeLists, isAbsolute):
        def body():
            m = "angleInterpolation"
            joints = joint_names(m, names)
            absolute = boolean(m, "isAbsolute", isAbsolute)
            keys = keys_per_joint(m, angleLists, timeLists, len(joints), -MAX_ABS_ANGLE, MAX_ABS_ANGLE)
            return self.served.motion.interpolate(joints, keys, absolute, QiCompletion())
        return _serve(self.served, "ALMotion", "angleInterpolation", body)

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Float])
    def angleInterpolationWithSpeed(self, names, targetAngles, maxSpeedFraction):
        def body():
            m = "angleInterpolationWithSpeed"
            joints = joint_names(m, names)
            targets = values_per_joint(m, "targetAngles", targetAngles, len(joints), -MAX_ABS_ANGLE, MAX_ABS_ANGLE)
            fraction = number(m, "maxSpeedFraction", maxSpeedFraction, 0.0, 1.0, low_open=True)
            return self.served.motion.interpolate_with_speed(joints, targets, fraction, QiCompletion())
        return _serve(self.served, "ALMotion", "angleInterpolationWithSpeed", body)

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Dynamic])
    def setAngles(self, names, angles, fractionMaxSpeed):
        def body():
            joints = joint_names("setAngles", names)
            values = values_per_joint("setAngles", "angles", angles, len(joints), -MAX_ABS_ANGLE, MAX_ABS_ANGLE)
            self.served.motion.set_angles(joints, values, _fractions("setAngles", fractionMaxSpeed, len(joints)))
        return _serve(self.served, "ALMotion", "setAngles", body)

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Float])
    def changeAngles(self, names, changes, fractionMaxSpeed):
        def body():
            joints = joint_names("changeAngles", names)
            values = values_per_joint("changeAngles", "changes", changes, len(joints), -MAX_ABS_ANGLE, MAX_ABS_ANGLE)
            self.served.motion.set_angles(joints, values, _fractions("changeAngles", fractionMaxSpeed, len(joints)),
                                          relative=True)
        return _serve(self.served, "ALMotion", "changeAngles", body)

    @qi.bind(qi.List(qi.Float), [qi.Dynamic, qi.Bool])
    def getAngles(self, names, useSensors):
        def body():
            joints = joint_names("getAngles", names)
            return self.served.motion.read(joints, boolean("getAngles", "useSensors", useSensors))
        return _serve(self.served, "ALMotion", "getAngles", body)

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic])
    def setStiffnesses(self, names, stiffnesses):
        def body():
            joints = joint_names("setStiffnesses", names)
            values = values_per_joint("setStiffnesses", "stiffnesses", stiffnesses, len(joints), 0.0, 1.0)
            self.served.motion.set_stiffnesses(joints, values)
        return _serve(self.served, "ALMotion", "setStiffnesses", body)

    @qi.bind(qi.List(qi.Float), [qi.Dynamic])
    def getStiffnesses(self, jointName):
        def body():
            return self.served.motion.read_stiffness(joint_names("getStiffnesses", jointName, "jointName"))
        return _serve(self.served, "ALMotion", "getStiffnesses", body)

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Dynamic])
    def stiffnessInterpolation(self, names, stiffnessLists, timeLists):
        def body():
            m = "stiffnessInterpolation"
            joints = joint_names(m, names)
            keys = keys_per_joint(m, stiffnessLists, timeLists, len(joints), 0.0, 1.0, values_name="stiffnessLists")
            return self.served.motion.interpolate_stiffness(joints, keys, QiCompletion())
        return _serve(self.served, "ALMotion", "stiffnessInterpolation", body)

    @qi.bind(qi.Void, [])
    def wakeUp(self):
        def body():
            state, stand = self.served.motion, self.served.postures["Stand"]
            all_motors = list(range(len(MOTORS)))
            then = []
            with state.lock:
                away = float(np.max(np.abs(state.command - stand)))
            if away > 0.05:  # "go to initial position if needed"
                then.append(state.speed_task(MOTORS, stand, POSTURE_SPEED, Completion()))
            first = state.stiffness_task(all_motors, 1.0, WAKE_STIFFNESS_S, then=then)
            return state.script(first, QiCompletion())
        return _serve(self.served, "ALMotion", "wakeUp", body)

    @qi.bind(qi.Void, [])
    def rest(self):
        def body():
            state = self.served.motion
            off = state.stiffness_task(list(range(len(MOTORS))), 0.0, WAKE_STIFFNESS_S)
            first = state.speed_task(MOTORS, self.served.postures["Crouch"], POSTURE_SPEED, Completion(), then=[off])
            return state.script(first, QiCompletion())
        return _serve(self.served, "ALMotion", "rest", body)

    @qi.bind(qi.Bool, [])
    def robotIsWakeUp(self):
        return _serve(self.served, "ALMotion", "robotIsWakeUp", self.served.motion.awake)

    @qi.bind(qi.List(qi.String), [qi.Dynamic])
    def getBodyNames(self, name):
        return _serve(self.served, "ALMotion", "getBodyNames", lambda: _one_name("getBodyNames", name, "name"))

    @qi.bind(qi.Dynamic, [qi.Dynamic])
    def getLimits(self, name):
        def body():
            joints = _one_name("getLimits", name, "name")
            torque = self.served.max_torque
            return [[float(JOINT_RANGE[j][0]), float(JOINT_RANGE[j][1]), float(JOINT_VMAX[j]),
                     float(torque[MOTOR_INDEX[j]])] for j in joints]
        return _serve(self.served, "ALMotion", "getLimits", body)

    @qi.bind(qi.Void, [qi.String])
    def openHand(self, handName):
        return _serve(self.served, "ALMotion", "openHand", lambda: self._hand("openHand", handName, 1.0))

    @qi.bind(qi.Void, [qi.String])
    def closeHand(self, handName):
        return _serve(self.served, "ALMotion", "closeHand", lambda: self._hand("closeHand", handName, 0.0))

    @qi.nobind
    def _hand(self, method: str, hand, value: float):
        """Stiffen the hand, move it to ``value`` (1 open, 0 closed), cut its stiffness
        ("NAO stiffens the motors of desired hand. Then, he opens the hand, then cuts motor
        current to conserve energy. This is a blocking call.")."""
        hand = text(method, "handName", hand, naoqi_names.HANDS)
        state, motor = self.served.motion, [MOTOR_INDEX[hand]]
        off = state.stiffness_task(motor, 0.0, 0.1)
        move = state.speed_task([hand], np.array([value]), HAND_SPEED, Completion(), then=[off])
        return state.script(state.stiffness_task(motor, 1.0, 0.1, then=[move]), QiCompletion())


@qi.multiThreaded()
class ALMemory:
    """ALMemory.getData for the joints' sensor, actuator and hardness (stiffness) keys."""

    def __init__(self, robot: ServedRobot):
        self.served = robot

    @qi.bind(qi.Dynamic, [qi.Dynamic])
    def getData(self, key):
        def body():
            k = text("getData", "key", key)
            parts = k.split("/")
            if len(parts) == 6 and parts[:2] == ["Device", "SubDeviceList"] and parts[2] in naoqi_names.BODY \
                    and parts[5] == "Value":
                joint, what = parts[2], tuple(parts[3:5])
                state = self.served.motion
                if what == ("Position", "Sensor"):
                    return state.read([joint], True)[0]
                if what == ("Position", "Actuator"):
                    return state.read([joint], False)[0]
                if what == ("Hardness", "Actuator"):
                    return state.read_stiffness([joint])[0]
            raise CallError("getData", f"key: {k[:80]!r} is not served; keys: {SENSOR_KEY.format('<Joint>')}, "
                                       f"{ACTUATOR_KEY.format('<Joint>')}, {HARDNESS_KEY.format('<Joint>')}")
        return _serve(self.served, "ALMemory", "getData", body)


@qi.multiThreaded()
class ALRobotPosture:
    """ALRobotPosture.goToPosture to the model's Stand and Crouch keyframes."""

    def __init__(self, robot: ServedRobot):
        self.served = robot

    @qi.bind(qi.Bool, [qi.String, qi.Float])
    def goToPosture(self, postureName, maxSpeedFraction):
        def body():
            name = text("goToPosture", "postureName", postureName, tuple(POSTURES))
            fraction = number("goToPosture", "maxSpeedFraction", maxSpeedFraction, 0.0, 1.0, low_open=True)
            goal = self.served.postures[name]
            body_goal = np.array([goal[MOTOR_INDEX[j]] for j in naoqi_names.BODY])

            def reached(state: MotionState) -> bool:
                return bool(np.max(np.abs(state.sensors - body_goal)) < POSTURE_REACHED_RAD)
            return self.served.motion.interpolate_with_speed(MOTORS, goal, fraction, QiCompletion(), result=reached)
        return _serve(self.served, "ALRobotPosture", "goToPosture", body)


@qi.multiThreaded()
class TopoNao:
    """The project's own service: the topology coordinates of the scenario's pairs, targets
    for the pairs the controller still moves, the run's metrics and simulated time."""

    def __init__(self, robot: ServedRobot):
        self.served = robot

    @qi.bind(qi.List(qi.Float), [qi.Dynamic])
    def getCoordinates(self, pair):
        return _serve(self.served, "TopoNao", "getCoordinates",
                      lambda: self.served.hub.read_coordinates("getCoordinates", pair))

    @qi.bind(qi.Void, [qi.Dynamic, qi.Float, qi.Dynamic, qi.Float, qi.Float])
    def setTarget(self, pair, writhe, center, density, duration):
        def body():
            m = "setTarget"
            w = number(m, "writhe", writhe, -WRITHE_BOUND, WRITHE_BOUND)
            if not isinstance(center, (list, tuple)):
                raise CallError(m, f"center: expected [x, y], each in [0, 1], got {center!r:.60}")
            if len(center) != 2:
                raise CallError(m, f"center: expected 2 values [x, y], got {len(center)}")
            c = [number(m, f"center[{k}]", v, 0.0, 1.0) for k, v in enumerate(center)]
            d = number(m, "density", density, -math.pi / 2, math.pi / 2)
            t = number(m, "duration", duration, 0.0, MAX_TIME_S)
            self.served.hub.set_target(m, pair, TopologyCoordinates(w, (float(c[0]), float(c[1])), d), t)
        return _serve(self.served, "TopoNao", "setTarget", body)

    @qi.bind(qi.String, [])
    def getMetrics(self):
        return _serve(self.served, "TopoNao", "getMetrics",
                      lambda: self.served.hub.request_metrics("getMetrics", QiCompletion()))

    @qi.bind(qi.Float, [])
    def getTime(self):
        return _serve(self.served, "TopoNao", "getTime", lambda: float(self.served.hub.time))


SERVICES = {"ALMotion": ALMotion, "ALMemory": ALMemory, "ALRobotPosture": ALRobotPosture, "TopoNao": TopoNao}
"""Service name → class, as each served endpoint registers them."""


def metrics_text(metrics: dict) -> str:
    """getMetrics' reply: the run's metrics as JSON (NaN as null)."""
    from topo_nao.files import jsonable

    return json.dumps(jsonable(metrics))
