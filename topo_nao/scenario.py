"""Scenario files: schema, loading and strict validation.

A scenario is a YAML mapping (loaded with the safe loader). Every problem found is reported
as one line ``"<file>: <field path>: <what is wrong>"`` and raised together as a
:class:`~topo_nao.errors.ScenarioError`; nothing is run from an invalid file.
The schema, with units and defaults, is documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from topo_nao import safe_yaml
from topo_nao.errors import ScenarioError
from topo_nao.outputs import is_file, is_plain_name, plain_name, shown_path
from topo_nao.skeleton import TREES

MODES = ("dynamic", "kinematic")
ROBOT_NAME = re.compile(r"^[a-z][a-z0-9_]{0,15}$")
MAX_ROBOTS = 2

# ----------------------------------------------------------------------------- limits
# Bounds every number of a scenario is checked against (keyword arguments of
# _Reader.number); new fields should reuse them so that no file can ask for a run that
# overflows, takes unbounded memory or places a robot where MuJoCo resets the state.

MAX_DURATION = 3600.0
"""Longest simulated duration [s]."""

MIN_PHYSICS_DT = 1e-5
"""Smallest MuJoCo step [s]."""

MAX_SUBSTEPS = 1000
"""Most physics steps per control frame (control_dt / physics_dt)."""

MAX_FRAMES = 50_000
"""Most control frames of a run (duration / control_dt): a run keeps about 5-7 kB per frame
(time-series row and metric histories; measured with tracemalloc on 2 s of holding and
mutual-hold), so a run stays under about 400 MB (50 000 frames: 1000 s at 0.02 s)."""

MAX_PHYSICS_STEPS = 20_000_000
"""Most physics steps of a run (frames × substeps)."""

MAX_SEED = 2**32 - 1
"""Largest seed (numpy's legacy seeding accepts up to 2³² − 1)."""

TIME_S = dict(low=0.0, high=MAX_DURATION)
"""A time within a run [s]."""

PLACEMENT_M = dict(low=-10.0, high=10.0)
"""A position in the world [m] (robots, targets): far beyond it MuJoCo's bounds reset the state."""

WEIGHT = dict(low=0.0, low_open=True, high=1e6)
"""A positive weight of a QP term."""

GAIN = dict(low=0.0, high=1e6)
"""A non-negative weight (0 switches the term off)."""

THRESHOLD = dict(low=0.0, high=1e6)
"""A success criterion's threshold."""

MAX_LIST = 1000
"""Most entries of a list in a scenario (keyframes of a schedule, ...)."""

MAX_PAIRS = 16
"""Most controlled pairs (each adds writhe-matrix rows to every frame's QP)."""

MAX_TARGETS = 64
"""Most position targets (each adds QP rows)."""

MAX_MOTIONS = 64
"""Most scripted joint motions per robot."""

COUPLED_JOINTS = {"nao": (("LHipYawPitch", "RHipYawPitch"),)}
"""Model kind → joint pairs one motor drives (the second follows the first)."""


# ----------------------------------------------------------------------------- schema


@dataclass(frozen=True)
class RobotConfig:
    """One robot of the scene.

    Attributes:
        name: prefix of its MJCF names and Rerun entities (``a`` → ``a/LShoulderPitch``).
        model: model kind, ``nao`` or ``strand``.
        x, y: placement of the root [m]; yaw: heading about +z [rad] (0 faces +x).
        scale: uniform body scale (lengths ∝ s, masses ∝ s³).
        keyframe: initial posture, a keyframe of the model (``stand``, ``crouch``).
        joints: joint values overriding the keyframe [rad], by joint name.
        controlled: whether the topology controller moves this robot.
        motion_cost: weight of this robot's ‖Δq‖² in the QP (larger: it moves less).
    """

    name: str
    model: str = "nao"
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    scale: float = 1.0
    keyframe: str = "stand"
    joints: dict[str, float] = field(default_factory=dict)
    controlled: bool = True
    motion_cost: float = 1.0


@dataclass(frozen=True)
class PathRef:
    """A path of one robot's skeleton, written ``"<robot>/<path>"`` (``a/l_hand-r_hand``)."""

    robot: str
    path: str

    def __str__(self) -> str:
        return f"{self.robot}/{self.path}"


@dataclass(frozen=True)
class CoordinateKeyframe:
    """A target of the topology coordinates at a time.

    ``from_current`` keyframes take the coordinates measured when the keyframe's time is
    first reached (the start of a motion); otherwise writhe, center and density are given.
    Writhe is dimensionless (crossings), center is in normalised chain coordinates
    [0, 1]², density in [rad].
    """

    time: float
    writhe: float | None = None
    center: tuple[float, float] | None = None
    density: float | None = None
    from_current: bool = False


@dataclass(frozen=True)
class PairConfig:
    """A controlled path pair: the writhe matrix of ``paths[0]`` against ``paths[1]``.

    Attributes:
        name: label used in metrics and recordings.
        paths: the two paths (usually of two robots; two paths of one robot work too);
            rows of T belong to the first.
        weight: weight of this pair's writhe-matrix error in the QP objective.
        schedule: keyframes of target coordinates, times increasing, linearly
            interpolated, the last one held.
    """

    name: str
    paths: tuple[PathRef, PathRef]
    weight: float
    schedule: tuple[CoordinateKeyframe, ...]


@dataclass(frozen=True)
class ConstraintConfig:
    """Constraint settings of the QP.

    Attributes:
        sigma: bound on |T_ij + ΔT_ij| of controlled pairs (paper eq. 7; 0.2).
        sigma_all_pairs: also bound every close segment pair between two robots.
        com_margin: CoM ground projection kept this far inside the support polygon [m].
        angular_momentum_max: bound on each robot's centroidal angular momentum
            [kg m²/s] per axis.
        collision_distance: minimum distance kept between the two robots' geoms [m].
        feet_fixed: keep each foot's pose on the floor (6 rows per foot).
    """

    sigma: float = 0.2
    sigma_all_pairs: bool = True
    com_margin: float = 0.01
    angular_momentum_max: float = 0.05
    collision_distance: float = 0.005
    feet_fixed: bool = True


@dataclass(frozen=True)
class ControllerConfig:
    """Weights and rates of the topology controller.

    Attributes:
        writhe_gain: fraction of the writhe-matrix error removed per frame (0, 1].
        writhe_weight: weight of the writhe-matrix error (times each pair's weight).
        writhe_sum_weight: weight of the total writhe's error (times each pair's weight).
        posture_weight: weight pulling joints to the initial posture [1/rad].
        damping: weight of ‖Δq‖² (times each robot's motion_cost).
        iterations: QP solves per control frame in kinematic mode (dynamic uses one).
        inertia_weighted: weigh ‖Δq‖² by the joint-space inertia M(q) (kinetic energy of
            the step), so that moving the trunk and legs costs more than moving the arms.
        upright_weight: weight keeping each controlled Nao's torso orientation [1/rad].
        leg_posture_weight: posture weight of the Nao's leg joints [1/rad] (legs carry
            the balance; the arms do the holding).
    """

    writhe_gain: float = 0.5
    writhe_weight: float = 30.0
    writhe_sum_weight: float = 10.0
    posture_weight: float = 0.05
    damping: float = 3.0
    iterations: int = 1
    inertia_weighted: bool = True
    upright_weight: float = 1.0
    leg_posture_weight: float = 3.0


@dataclass(frozen=True)
class PositionTarget:
    """A soft task moving a site toward a world point.

    Attributes:
        site: ``"<robot>/<site>"``.
        position: target [m], shape (3,).
        weight: task weight [1/m].
        start, end: active from ``start`` to ``end`` [s] (``end`` None: until the end).
    """

    site: str
    position: tuple[float, float, float]
    weight: float = 1.0
    start: float = 0.0
    end: float | None = None


@dataclass(frozen=True)
class JointSine:
    """Scripted partner motion of one joint:
    q0 + ramp(t)·(bias + amplitude·sin(2π(t−start)/period + phase)).

    q0 is the joint's initial value; ramp(t) rises from 0 to 1 over ``ramp`` seconds after
    ``start``; ``bias`` shifts the swing (bias = amplitude gives a one-sided motion from q0,
    e.g. a crouch that never over-straightens the knee). Units: amplitude, bias, phase
    [rad]; period, start, ramp [s].
    """

    joint: str
    amplitude: float
    period: float
    phase: float = 0.0
    start: float = 0.0
    ramp: float = 1.0
    bias: float = 0.0


@dataclass(frozen=True)
class RecordingConfig:
    """Recording options: ``enabled`` writes recording.rrd; log every ``every``-th frame;
    ``tree_tangles`` logs the writhe of all path pairs of the two robots each logged frame."""

    enabled: bool = True
    every: int = 1
    tree_tangles: bool = True


@dataclass(frozen=True)
class JointSpaceComparison:
    """The peer of a topology-coordinate interpolation (paper Fig. 8): the same motion as a
    linear interpolation of one robot's joints, run kinematically next to the main run.

    Attributes:
        robot: the robot whose joints are interpolated (the others hold still).
        to: joint values [rad] reached at ``end`` (from: the robot's initial posture).
        start, end: interpolation window [s].
    """

    robot: str
    to: dict[str, float]
    start: float
    end: float


CRITERIA: dict[str, str] = {
    "upright": "true: no robot falls (torso height and tilt stay within bounds)",
    "max_foot_slip_m": "largest horizontal foot displacement [m] allowed",
    "max_penetration_m": "largest robot–robot penetration depth [m] allowed",
    "max_self_penetration_m": "largest penetration [m] of a Nao's limbs into its own body allowed",
    "writhe_error_max": "final |w − w_target| allowed, every pair",
    "center_error_max": "final |c − c_target| (max of both components) allowed, every pair",
    "density_error_max": "final |d − d_target| [rad] allowed, every pair",
    "writhe_min_abs": "final |w| required, every pair",
    "max_writhe_jump": "largest per-frame |Δw| allowed (a pass-through jumps by ≈ 1)",
    "no_fallback_after": "no QP fallback after this time [s]",
    "tracking_writhe_error_max": "|w − w_target| allowed at every frame after tracking_start",
    "tracking_start": "time [s] from which tracking_writhe_error_max applies",
    "max_tangle_jump": "largest per-frame |Δw| allowed over all path pairs of the two robots",
    "joint_space_min_penetration_m": "comparison: the joint-space run must penetrate at least this [m]",
    "joint_space_min_tangle_jump": "comparison: the joint-space run must jump at least this in writhe",
}
"""Success criteria a scenario may set, with their meaning."""


@dataclass(frozen=True)
class Scenario:
    """A whole scenario (see docs/scenarios.md for the YAML form).

    Times in [s]: ``duration`` simulated, ``physics_dt`` MuJoCo step, ``control_dt`` the
    controller's period (a multiple of physics_dt).
    """

    name: str
    description: str
    mode: str
    duration: float
    physics_dt: float
    control_dt: float
    seed: int
    robots: tuple[RobotConfig, ...]
    pairs: tuple[PairConfig, ...]
    constraints: ConstraintConfig
    controller: ControllerConfig
    targets: tuple[PositionTarget, ...]
    partner_motion: dict[str, tuple[JointSine, ...]]
    success: dict[str, float | bool]
    recording: RecordingConfig
    comparison: JointSpaceComparison | None = None
    source: Path | None = None

    def robot(self, name: str) -> RobotConfig:
        return next(r for r in self.robots if r.name == name)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data with every default filled in (YAML-ready)."""
        return {
            "name": self.name,
            "description": self.description,
            "mode": self.mode,
            "duration": self.duration,
            "physics_dt": self.physics_dt,
            "control_dt": self.control_dt,
            "seed": self.seed,
            "robots": {r.name: _drop(asdict(r), "name") for r in self.robots},
            "pairs": [
                {
                    "name": p.name,
                    "paths": [str(p.paths[0]), str(p.paths[1])],
                    "weight": p.weight,
                    "schedule": [_keyframe_dict(k) for k in p.schedule],
                }
                for p in self.pairs
            ],
            "constraints": asdict(self.constraints),
            "controller": asdict(self.controller),
            "targets": [
                {**asdict(t), "position": list(t.position)} for t in self.targets
            ],
            "partner_motion": {
                robot: [asdict(m) for m in motions] for robot, motions in self.partner_motion.items()
            },
            "success": dict(self.success),
            "recording": asdict(self.recording),
            **({"comparison": {"joint_space": asdict(self.comparison)}} if self.comparison else {}),
        }


def _drop(d: dict, key: str) -> dict:
    d.pop(key)
    return d


def _keyframe_dict(k: CoordinateKeyframe) -> dict[str, Any]:
    if k.from_current:
        return {"time": k.time, "from_current": True}
    return {"time": k.time, "writhe": k.writhe, "center": list(k.center), "density": k.density}


# ----------------------------------------------------------------------------- reading


_MISSING = object()


class _Reader:
    """Walks raw YAML data, converting fields and collecting one line per problem."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[str] = []

    def error(self, path: str, message: str) -> None:
        self.problems.append(f"{self.file}: {path}: {message}" if path else f"{self.file}: {message}")

    def mapping(self, node: Any, path: str, allowed: list[str], required: tuple[str, ...] = ()):
        """``node`` as a dict restricted to ``allowed`` keys, or None after an error."""
        if node is None:
            node = {}
        if not isinstance(node, Mapping):
            self.error(path, f"expected a mapping with keys {allowed}, got {_show(node)}")
            return None
        for key in node:
            if key not in allowed:
                self.error(_join(path, key), f"unknown key; allowed: {', '.join(allowed)}")
        for key in required:
            if key not in node:
                self.error(_join(path, key), "missing (required)")
        return node

    def number(self, node: Mapping, key: str, path: str, default: Any = _MISSING, *,
               low: float | None = None, high: float | None = None,
               low_open: bool = False, integer: bool = False, allow_none: bool = False):
        """A finite number within [low, high] (``low_open``: strictly above low)."""
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if value is None and allow_none:
            return None
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.error(where, f"expected {kind}, got {_show(value)}")
            return default if default is not _MISSING else None
        if isinstance(value, int) and abs(value) > 2**53:
            self.error(where, f"{_show_int(value)} is too large; allowed: "
                       f"{'at most ' + format(high, 'g') if high is not None else 'a number of at most 15 digits'}")
            return default if default is not _MISSING else None
        if integer and not float(value).is_integer():
            self.error(where, f"expected {kind}, got {_show(value)}")
            return default if default is not _MISSING else None
        if not math.isfinite(value):
            self.error(where, f"expected a finite number, got {value}")
            return default if default is not _MISSING else None
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and value > high
        if too_low or too_high:
            lo = "" if low is None else (f"> {low}" if low_open else f">= {low}")
            hi = "" if high is None else f"<= {high}"
            self.error(where, f"{value} is out of range; allowed: {' and '.join(s for s in (lo, hi) if s)}")
            return default if default is not _MISSING else None
        return int(value) if integer else float(value)

    def boolean(self, node: Mapping, key: str, path: str, default: bool) -> bool:
        if key not in node:
            return default
        value = node[key]
        if not isinstance(value, bool):
            self.error(_join(path, key), f"expected true or false, got {_show(value)}")
            return default
        return value

    def string(self, node: Mapping, key: str, path: str, default: Any = _MISSING,
               choices: tuple[str, ...] | None = None) -> Any:
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if not isinstance(value, str):
            self.error(where, f"expected a string, got {_show(value)}")
            return default if default is not _MISSING else None
        if choices is not None and value not in choices:
            self.error(where, f"{value!r} is not allowed; allowed: {', '.join(choices)}")
            return default if default is not _MISSING else None
        return value

    def plain_name(self, node: Mapping, key: str, path: str, default: Any = _MISSING) -> Any:
        """A string usable as a file or directory name (outputs.PLAIN_NAME: letters, digits,
        '.', '_', '-', no path separator, no '..', at most 64 characters)."""
        value = self.string(node, key, path, default)
        if isinstance(value, str) and key in node and not is_plain_name(value):
            self.error(_join(path, key), f"{_show(value)} is not a plain name: use letters, digits, "
                       "'.', '_' or '-' (starting with a letter or digit, at most 64 characters)")
            return default if default is not _MISSING else None
        return value

    def vector(self, node: Mapping, key: str, path: str, length: int, default: Any = _MISSING,
               low: float | None = None, high: float | None = None):
        where = _join(path, key)
        if key not in node:
            if default is _MISSING:
                self.error(where, "missing (required)")
            return default
        value = node[key]
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.error(where, f"expected a list of {length} numbers, got {_show(value)}")
            return None
        items = {i: v for i, v in enumerate(value)}
        out = [self.number(items, i, where, None, low=low, high=high) for i in range(length)]
        return None if any(v is None for v in out) else tuple(out)

    def sequence(self, node: Mapping, key: str, path: str, max_len: int = MAX_LIST) -> list:
        """A list of at most ``max_len`` entries (longer: one problem, nothing read)."""
        value = node.get(key, [])
        if value is None:
            return []
        if not isinstance(value, list):
            self.error(_join(path, key), f"expected a list, got {_show(value)}")
            return []
        if len(value) > max_len:
            self.error(_join(path, key), f"{len(value)} entries; at most {max_len}")
            return []
        return value


def _join(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _show_int(value: int) -> str:
    try:
        digits = len(str(abs(value)))
    except ValueError:  # more digits than Python converts (4300)
        return "an integer of more than 4300 digits"
    return f"an integer of {digits} digits" if digits > 20 else str(value)


def _show(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**20:
        return _show_int(value)
    if isinstance(value, str):
        return repr(value) if len(value) <= 80 else repr(value[:77]) + "..."
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if value is None:
        return "nothing (null)"
    return f"{type(value).__name__} {value!r}"


def _keys(cls) -> list[str]:
    return [f.name for f in fields(cls)]


def _read_robot(r: _Reader, name: str, node: Any, path: str,
                joint_names: Callable[[str], set[str]], keyframes: Callable[[str], set[str]]):
    if not ROBOT_NAME.match(str(name)):
        r.error(path, f"robot name {name!r} must be lowercase letters/digits/_ starting with a letter")
    node = r.mapping(node, path, [k for k in _keys(RobotConfig) if k != "name"])
    if node is None:
        return None
    model = r.string(node, "model", path, "nao", tuple(TREES))
    keyframe = r.string(node, "keyframe", path, "stand")
    if model is not None and keyframe is not None and keyframe not in keyframes(model):
        r.error(_join(path, "keyframe"),
                f"unknown keyframe {keyframe!r} of model {model}; available: {sorted(keyframes(model))}")
    joints = _read_joint_values(r, node.get("joints", {}) or {}, _join(path, "joints"), model, joint_names)
    return RobotConfig(
        name=str(name),
        model=model or "nao",
        x=r.number(node, "x", path, 0.0, **PLACEMENT_M),
        y=r.number(node, "y", path, 0.0, **PLACEMENT_M),
        yaw=r.number(node, "yaw", path, 0.0, low=-2 * math.pi, high=2 * math.pi),
        scale=r.number(node, "scale", path, 1.0, low=0.5, high=2.0),
        keyframe=keyframe or "stand",
        joints=joints,
        controlled=r.boolean(node, "controlled", path, True),
        motion_cost=r.number(node, "motion_cost", path, 1.0, low=1e-3, high=1e3),
    )


def _read_joint_values(r: _Reader, node: Any, path: str, model: str | None, joint_names) -> dict[str, float]:
    """A mapping joint name → value [rad] of a model's 1-dof joints (unknown names
    listed), each within the model's joint range.

    Coupled joints (:data:`COUPLED_JOINTS`, the Nao's LHipYawPitch and RHipYawPitch, one
    motor): a value given for one of them is set for both; both given with different
    values is an error.
    """
    from topo_nao.robots import joint_ranges

    if not isinstance(node, Mapping):
        r.error(path, f"expected a mapping joint name → value [rad], got {_show(node)}")
        return {}
    if model is None:  # the model is already reported as wrong
        return {}
    valid = joint_names(model)
    ranges = joint_ranges(model)
    values: dict[str, float] = {}
    for name in node:
        if name not in valid:
            r.error(_join(path, name), f"unknown joint of model {model}; joints: {', '.join(sorted(valid))}")
            continue
        if name not in ranges:
            r.error(_join(path, name), f"a ball joint of model {model}; only hinge joints take a value "
                    "(set the posture with keyframe)")
            continue
        lo, hi = ranges[name]
        v = r.number(node, name, path, None, low=lo, high=hi)
        if v is not None:
            values[name] = v
    for first, second in COUPLED_JOINTS.get(model, ()):
        if first in values and second in values:
            if not math.isclose(values[first], values[second], abs_tol=1e-9):
                r.error(_join(path, second), f"{values[second]} differs from {first} ({values[first]}); "
                        "one motor drives both: give one of them")
        elif first in values or second in values:
            values[first] = values[second] = values.get(first, values.get(second))
    return values


def _read_path(r: _Reader, value: Any, where: str, robots: dict[str, RobotConfig]):
    if not isinstance(value, str) or value.count("/") != 1:
        r.error(where, f"expected '<robot>/<path>' such as 'a/l_hand-r_hand', got {_show(value)}")
        return None
    robot, path = value.split("/")
    if robot not in robots:
        r.error(where, f"unknown robot {robot!r}; robots: {', '.join(robots)}")
        return None
    tree = TREES[robots[robot].model]
    try:
        tree.path(path)
    except Exception as exc:  # ModelError lists the valid names
        r.error(where, str(exc))
        return None
    return PathRef(robot, path)


def _read_keyframe(r: _Reader, node: Any, path: str):
    node = r.mapping(node, path, ["time", "writhe", "center", "density", "from_current"], ("time",))
    if node is None:
        return None
    time = r.number(node, "time", path, None, **TIME_S)
    if r.boolean(node, "from_current", path, False):
        for key in ("writhe", "center", "density"):
            if key in node:
                r.error(_join(path, key), "not allowed together with from_current: true")
        return None if time is None else CoordinateKeyframe(time=time, from_current=True)
    writhe = r.number(node, "writhe", path, None, low=-50.0, high=50.0)
    center = r.vector(node, "center", path, 2, None, low=0.0, high=1.0)
    density = r.number(node, "density", path, None, low=-math.pi / 2, high=math.pi / 2)
    if None in (time, writhe, center, density):
        return None
    return CoordinateKeyframe(time=time, writhe=writhe, center=center, density=density)


def _read_pair(r: _Reader, k: int, node: Any, robots: dict[str, RobotConfig]):
    path = f"pairs[{k}]"
    node = r.mapping(node, path, ["name", "paths", "weight", "schedule"], ("paths", "schedule"))
    if node is None:
        return None
    name = r.plain_name(node, "name", path, f"pair{k}")
    paths_node = node.get("paths")
    paths = None
    if "paths" in node:
        if not isinstance(paths_node, list) or len(paths_node) != 2:
            r.error(_join(path, "paths"), f"expected a list of two '<robot>/<path>', got {_show(paths_node)}")
        else:
            paths = [_read_path(r, v, f"{path}.paths[{i}]", robots) for i, v in enumerate(paths_node)]
            if None in paths:
                paths = None
            elif paths[0].robot == paths[1].robot and set(paths[0].path.split("-")) == set(paths[1].path.split("-")):
                r.error(_join(path, "paths"), "a path cannot be paired with itself")
                paths = None
    weight = r.number(node, "weight", path, 1.0, **WEIGHT)
    raw_schedule = r.sequence(node, "schedule", path)
    if "schedule" in node and not raw_schedule:
        r.error(_join(path, "schedule"), "needs at least one keyframe")
    schedule = [_read_keyframe(r, kn, f"{path}.schedule[{i}]") for i, kn in enumerate(raw_schedule)]
    times = [kf.time for kf in schedule if kf is not None]
    for i in range(1, len(schedule)):
        if schedule[i] is not None and schedule[i - 1] is not None and schedule[i].time <= schedule[i - 1].time:
            r.error(f"{path}.schedule[{i}].time",
                    f"{schedule[i].time} is not after the previous keyframe's {schedule[i - 1].time}; "
                    "keyframe times must increase")
    del times
    if schedule and schedule[0] is not None and schedule[0].from_current and schedule[0].time > 0:
        r.error(f"{path}.schedule[0].time", f"a first keyframe with from_current must be at time 0, not "
                f"{schedule[0].time:g} (there is no target before it); add {{time: 0, from_current: true}} first")
    if paths is None or None in schedule or name is None or not schedule:
        return None
    return PairConfig(name=name, paths=(paths[0], paths[1]), weight=weight, schedule=tuple(schedule))


def parse_scenario(
    data: Any,
    file: str = "<scenario>",
    source: Path | None = None,
) -> Scenario:
    """Validate raw YAML data and build a :class:`Scenario`.

    Raises:
        ScenarioError: with one line per problem.
    """
    from topo_nao.robots import joint_names, keyframe_names

    r = _Reader(file)
    top_keys = ["name", "description", "mode", "duration", "physics_dt", "control_dt", "seed",
                "robots", "pairs", "constraints", "controller", "targets", "partner_motion",
                "success", "recording", "comparison"]
    node = r.mapping(data, "", top_keys, ("duration", "robots"))
    if node is None:
        raise ScenarioError(r.problems)
    stem = plain_name(Path(file).stem, "scenario") if file not in ("<scenario>", "") else "scenario"
    name = r.plain_name(node, "name", "", stem)
    description = r.string(node, "description", "", "")
    mode = r.string(node, "mode", "", "dynamic", MODES)
    duration = r.number(node, "duration", "", None, low=0.0, low_open=True, high=MAX_DURATION)
    physics_dt = r.number(node, "physics_dt", "", 0.002, low=MIN_PHYSICS_DT, high=0.05)
    control_dt = r.number(node, "control_dt", "", 0.02, low=MIN_PHYSICS_DT, high=1.0)
    seed = r.number(node, "seed", "", 0, low=0, high=MAX_SEED, integer=True)
    check_time_steps(r, duration, physics_dt, control_dt)

    robots: dict[str, RobotConfig] = {}
    robots_node = node.get("robots")
    if "robots" in node:
        if not isinstance(robots_node, Mapping) or not robots_node:
            r.error("robots", f"expected a mapping robot name → settings, got {_show(robots_node)}")
        elif len(robots_node) > MAX_ROBOTS:
            r.error("robots", f"{len(robots_node)} robots given; at most {MAX_ROBOTS} are supported")
        else:
            for rname, rnode in robots_node.items():
                robot = _read_robot(r, rname, rnode, f"robots.{rname}", joint_names, keyframe_names)
                if robot is not None:
                    robots[robot.name] = robot

    pairs = []
    for k, pnode in enumerate(r.sequence(node, "pairs", "", MAX_PAIRS)):
        pair = _read_pair(r, k, pnode, robots)
        if pair is not None:
            pairs.append(pair)
    names = [p.name for p in pairs]
    for dup in {n for n in names if names.count(n) > 1}:
        r.error("pairs", f"pair name {dup!r} is used twice; names must be unique")
    if robots and len(robots) == len(robots_node) and not any(rb.controlled for rb in robots.values()):
        r.error("robots", "no robot is controlled; the topology controller needs at least one "
                "robot with controlled: true")

    constraints = _read_flat(r, node, "constraints", ConstraintConfig, {
        "sigma": dict(low=0.0, low_open=True, high=0.5),
        "com_margin": dict(low=0.0, high=0.05),
        "angular_momentum_max": dict(low=0.0, low_open=True, high=100.0),
        "collision_distance": dict(low=0.0, high=0.1),
    })
    controller = _read_flat(r, node, "controller", ControllerConfig, {
        "writhe_gain": dict(low=0.0, low_open=True, high=1.0),
        "writhe_weight": GAIN,
        "writhe_sum_weight": GAIN,
        "posture_weight": GAIN,
        "damping": WEIGHT,
        "iterations": dict(low=1, high=100, integer=True),
        "upright_weight": GAIN,
        "leg_posture_weight": GAIN,
    })
    targets = [_read_target(r, k, tnode, robots) for k, tnode in enumerate(r.sequence(node, "targets", "", MAX_TARGETS))]
    partner_motion = _read_partner_motion(r, node.get("partner_motion"), robots, joint_names)
    success = _read_success(r, node.get("success"))
    recording = _read_flat(r, node, "recording", RecordingConfig, {"every": dict(low=1, high=MAX_FRAMES, integer=True)})
    comparison = _read_comparison(r, node.get("comparison"), robots, joint_names, duration)

    if r.problems:
        raise ScenarioError(r.problems)
    return Scenario(
        name=name, description=description, mode=mode, duration=duration,
        physics_dt=physics_dt, control_dt=control_dt, seed=seed,
        robots=tuple(robots.values()), pairs=tuple(pairs), constraints=constraints,
        controller=controller, targets=tuple(t for t in targets if t is not None),
        partner_motion=partner_motion, success=success, recording=recording, comparison=comparison,
        source=source,
    )


def check_time_steps(r: _Reader, duration: float | None, physics_dt: float | None,
                     control_dt: float | None) -> None:
    """control_dt a whole multiple of physics_dt, at most MAX_SUBSTEPS of them; at least one
    control frame, at most MAX_FRAMES, and at most MAX_PHYSICS_STEPS physics steps."""
    substeps = None
    if physics_dt and control_dt:
        ratio = control_dt / physics_dt
        if ratio > MAX_SUBSTEPS:
            r.error("control_dt", f"{control_dt:g} is {ratio:.4g} physics steps of {physics_dt:g}; "
                    f"at most {MAX_SUBSTEPS} per control frame")
        elif ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            r.error("control_dt", f"{control_dt} must be a whole multiple of physics_dt ({physics_dt})")
        else:
            substeps = max(1, round(ratio))
    if duration and control_dt:
        if duration < control_dt:
            r.error("duration", f"{duration} is shorter than one control step ({control_dt})")
            return
        frames = duration / control_dt
        if frames > MAX_FRAMES:
            r.error("duration", f"{duration:g} s at control_dt {control_dt:g} s is {frames:.0f} control "
                    f"frames; at most {MAX_FRAMES} (a longer duration needs a longer control_dt)")
        elif substeps is not None and frames * substeps > MAX_PHYSICS_STEPS:
            r.error("duration", f"{duration:g} s at physics_dt {physics_dt:g} s is {frames * substeps:.0f} "
                    f"physics steps; at most {MAX_PHYSICS_STEPS}")


def _read_comparison(r: _Reader, node: Any, robots: dict[str, RobotConfig], joint_names, duration):
    if node is None:
        return None
    node = r.mapping(node, "comparison", ["joint_space"], ("joint_space",))
    if node is None:
        return None
    path = "comparison.joint_space"
    js = r.mapping(node.get("joint_space"), path, ["robot", "to", "start", "end"], ("robot", "to", "end"))
    if js is None:
        return None
    robot = r.string(js, "robot", path, None)
    if robot is not None and robot not in robots:
        r.error(_join(path, "robot"), f"unknown robot {robot!r}; robots: {', '.join(robots)}")
        robot = None
    to = _read_joint_values(r, js.get("to"), _join(path, "to"), robots[robot].model if robot else None, joint_names)
    start = r.number(js, "start", path, 0.0, **TIME_S)
    end = r.number(js, "end", path, None, **TIME_S)
    if start is not None and end is not None and end <= start:
        r.error(_join(path, "end"), f"{end} must be after start ({start})")
    if None in (robot, start, end):
        return None
    return JointSpaceComparison(robot=robot, to=to, start=start, end=end)


def _read_flat(r: _Reader, node: Mapping, key: str, cls, ranges: dict[str, dict]):
    """A flat section of numbers and booleans with the dataclass's defaults."""
    sub = r.mapping(node.get(key), key, _keys(cls))
    if sub is None:
        return cls()
    values = {}
    for f in fields(cls):
        default = f.default
        if isinstance(default, bool):
            values[f.name] = r.boolean(sub, f.name, key, default)
        else:
            got = r.number(sub, f.name, key, default, **ranges.get(f.name, {}))
            values[f.name] = default if got is None else got
    return cls(**values)


def _read_target(r: _Reader, k: int, node: Any, robots: dict[str, RobotConfig]):
    path = f"targets[{k}]"
    node = r.mapping(node, path, _keys(PositionTarget), ("site", "position"))
    if node is None:
        return None
    site = r.string(node, "site", path)
    if site is not None:
        robot, _, site_name = site.partition("/")
        if robot not in robots or not site_name:
            r.error(_join(path, "site"), f"expected '<robot>/<site>' with a robot of {list(robots)}, got {site!r}")
        elif site_name not in TREES[robots[robot].model].nodes:
            r.error(_join(path, "site"), f"unknown site {site_name!r}; sites: {', '.join(TREES[robots[robot].model].nodes)}")
    position = r.vector(node, "position", path, 3, **PLACEMENT_M)
    weight = r.number(node, "weight", path, 1.0, **WEIGHT)
    start = r.number(node, "start", path, 0.0, **TIME_S)
    end = r.number(node, "end", path, None, allow_none=True, **TIME_S)
    if start is not None and end is not None and end <= start:
        r.error(_join(path, "end"), f"{end} must be after start ({start})")
    if None in (site, position, weight, start):
        return None
    return PositionTarget(site=site, position=position, weight=weight, start=start, end=end)


def _read_partner_motion(r: _Reader, node: Any, robots: dict[str, RobotConfig], joint_names):
    from topo_nao.robots import joint_ranges

    out: dict[str, tuple[JointSine, ...]] = {}
    if node is None:
        return out
    if not isinstance(node, Mapping):
        r.error("partner_motion", f"expected a mapping robot name → list of joint motions, got {_show(node)}")
        return out
    for robot, motions in node.items():
        path = f"partner_motion.{robot}"
        if robot not in robots:
            r.error(path, f"unknown robot; robots: {', '.join(robots)}")
            continue
        if robots[robot].controlled:
            r.error(path, "this robot is topology-controlled; scripted motion needs controlled: false")
        if not isinstance(motions, list):
            r.error(path, f"expected a list of joint motions, got {_show(motions)}")
            continue
        if len(motions) > MAX_MOTIONS:
            r.error(path, f"{len(motions)} joint motions; at most {MAX_MOTIONS}")
            continue
        valid = joint_names(robots[robot].model)
        parsed = []
        for i, m in enumerate(motions):
            mp = f"{path}[{i}]"
            m = r.mapping(m, mp, _keys(JointSine), ("joint", "amplitude", "period"))
            if m is None:
                continue
            joint = r.string(m, "joint", mp)
            if joint is not None and joint not in valid:
                r.error(_join(mp, "joint"), f"unknown joint {joint!r}; joints: {', '.join(sorted(valid))}")
                joint = None
            elif joint is not None and joint not in joint_ranges(robots[robot].model):
                r.error(_join(mp, "joint"), f"{joint} is a ball joint; scripted motion needs a hinge joint")
                joint = None
            elif joint is not None and any(joint == second for _, second in
                                           COUPLED_JOINTS.get(robots[robot].model, ())):
                first = next(f for f, s2 in COUPLED_JOINTS[robots[robot].model] if s2 == joint)
                r.error(_join(mp, "joint"), f"{joint} follows {first} (one motor drives both); script {first}")
                joint = None
            sine = dict(
                amplitude=r.number(m, "amplitude", mp, None, low=-3.0, high=3.0),
                period=r.number(m, "period", mp, None, low=1e-3, high=MAX_DURATION),
                phase=r.number(m, "phase", mp, 0.0, low=-100.0, high=100.0),
                start=r.number(m, "start", mp, 0.0, **TIME_S),
                ramp=r.number(m, "ramp", mp, 1.0, **TIME_S),
                bias=r.number(m, "bias", mp, 0.0, low=-3.0, high=3.0),
            )
            if joint is not None and None not in sine.values():
                parsed.append(JointSine(joint=joint, **sine))
        out[robot] = tuple(parsed)
    return out


def _read_success(r: _Reader, node: Any) -> dict[str, float | bool]:
    node = r.mapping(node, "success", list(CRITERIA))
    if node is None:
        return {}
    out: dict[str, float | bool] = {}
    for key in node:
        if key not in CRITERIA:
            continue
        if key == "upright":
            out[key] = r.boolean(node, key, "success", True)
        else:
            v = r.number(node, key, "success", None, **(TIME_S if key == "tracking_start" else THRESHOLD))
            if v is not None:
                out[key] = v
    if "tracking_start" in out and "tracking_writhe_error_max" not in out:
        r.error("success.tracking_start", "only meaningful with tracking_writhe_error_max")
    return out


# ----------------------------------------------------------------------------- files


def scenario_dir() -> Path:
    """The built-in scenarios: the installed copy first, else the repository's."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "scenarios", here.parent / "scenarios"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("built-in scenarios not found next to the package")


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario name → file."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.yaml")) if not p.stem.startswith("sweep")}


def resolve_scenario_path(arg: str) -> Path:
    """An existing path as given, else the built-in of that name (``holding``, ``holding.yaml``).

    Raises:
        ScenarioError: neither exists; lists the built-in names.
    """
    path = Path(arg)
    if is_file(path):
        return path
    builtins = builtin_scenarios()
    stem = path.name[:-5] if path.name.endswith(".yaml") else path.name
    if path.parent == Path(".") and stem in builtins:
        return builtins[stem]
    raise ScenarioError([
        f"{shown_path(arg)}: no such file, and not a built-in scenario; built-ins: {', '.join(builtins)}"
    ])


def load_yaml(path: Path) -> Any:
    """Safe-load one YAML file with limits (topo_nao.safe_yaml: UTF-8, size, depth, aliases,
    duplicate keys); every problem becomes a one-line ScenarioError naming the line."""
    return safe_yaml.load_yaml(path)


def load_scenario(arg: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file (a path, or a built-in name).

    Args:
        arg: path or built-in name.
        overrides: top-level keys replacing the file's (e.g. from command-line flags).

    Raises:
        ScenarioError: the file is missing or invalid.
    """
    path = resolve_scenario_path(str(arg))
    data = load_yaml(path)
    if overrides and isinstance(data, dict):
        data = {**data, **overrides}
    return parse_scenario(data, file=path.name, source=path.resolve())
