"""Scenario files: schema, loading and strict validation.

A scenario is a YAML mapping (loaded with the safe loader). Every problem found is reported
as one line ``"<file>: <field path>: <what is wrong>"`` and raised together as a
:class:`~topo_nao.errors.ScenarioError`; nothing is run from an invalid file.
The schema, with units and defaults, is documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from topo_nao import safe_yaml
from topo_nao.criteria import REGISTRY
from topo_nao.errors import ScenarioError
from topo_nao.outputs import is_file, is_plain_name, plain_name, shown_path
from topo_nao.skeleton import MAX_SUBDIVIDE, TREES, SkeletonTree, subdivided_tree

MODES = ("dynamic", "kinematic")
HOLD_SETTLE_S = 1.0
"""Settling time [s] after the last schedule keyframe before the default hold window."""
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
        proportions: per-part size factors of a Nao on top of ``scale``, part →
            factor in [0.5, 2] for parts ``arms``, ``legs``, ``trunk``, ``head`` (unlisted
            parts 1; see topo_nao.scene).
        skeleton_subdivide: every skeleton segment split into this many (1-4): the same
            body with k times as many segments per path (topo_nao.skeleton.subdivided_tree).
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
    proportions: dict[str, float] = field(default_factory=dict)
    skeleton_subdivide: int = 1

    def skeleton_tree(self) -> SkeletonTree:
        """This robot's skeleton tree (its model's, subdivided when asked)."""
        return subdivided_tree(self.model, self.skeleton_subdivide)


PROPORTION_PARTS = ("arms", "legs", "trunk", "head")
"""Nao parts that ``robots.<r>.proportions`` scales (topo_nao.scene.PROPORTION_PARTS)."""


@dataclass(frozen=True)
class Variant:
    """One more body of the same scenario (``variants.<name>``), run after the main one
    and judged by the same criteria.

    Attributes:
        name: its key. description: one line.
        scenario: the whole scenario with the variant's robot fields replaced.
    """

    name: str
    description: str
    scenario: "Scenario"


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


NAO_ARM_BODIES = ("LBicep", "LElbow", "LForeArm", "LWrist", "LGripper",
                  "RBicep", "RElbow", "RForeArm", "RWrist", "RGripper")
"""A Nao's arm bodies below the shoulders: the default holding bodies of a contact hold."""


@dataclass(frozen=True)
class ContactConfig:
    """A hold with contact: from ``start`` on, the holder (the robot of the pair's first
    path) closes the geoms of ``bodies`` onto the partner (the robot of the second path)
    and keeps the total normal force between the two robots inside ``force``.

    Attributes:
        bodies: the holder's bodies that may touch the partner (names without prefix).
        onto: the partner's bodies the holder closes onto (empty: whichever is closest);
            the holder may touch the rest of the partner too.
        start: time [s] from which the hold closes (after the wrap).
        force: (f_min, f_max) band of the squeeze [N].
        max_depth: largest depth [m] by which the controller plans the holding geoms into
            the partner (the servo position error that makes the squeeze).
    """

    bodies: tuple[str, ...] = NAO_ARM_BODIES
    onto: tuple[str, ...] = ()
    start: float = 3.0
    force: tuple[float, float] = (0.5, 3.0)
    max_depth: float = 0.02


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
        contact: optional hold with contact (the first path's robot holds the second's).
    """

    name: str
    paths: tuple[PathRef, PathRef]
    weight: float
    schedule: tuple[CoordinateKeyframe, ...]
    contact: ContactConfig | None = None


@dataclass(frozen=True)
class ConstraintConfig:
    """Constraint settings of the QP.

    Attributes:
        sigma: bound on |T_ij + ΔT_ij| of controlled pairs (paper eq. 7; 0.2).
        sigma_all_pairs: true: bound the close segment pairs of every two robots (eq. 7
            extended, so no limb passes through any other); false: bound the entries of
            the controlled pairs' writhe matrices only (eq. 7 as the paper writes it).
        com_margin: CoM ground projection kept this far inside the support polygon [m].
        angular_momentum_max: bound on each robot's centroidal angular momentum
            [kg m²/s] per axis.
        collision_distance: minimum distance kept between the two robots' geoms [m].
        feet_fixed: keep each foot's pose on the floor (6 rows per foot).
        writhe_bound: false: no σ rows at all (neither form of eq. 7).
        robot_distance: the robot–robot distance rows (beyond the paper).
        self_distance: each controlled Nao's self-distance rows (beyond the paper).
        zmp: eq. 9's ZMP rows: each controlled Nao's cart-table ZMP, with the CoM
            acceleration that Δq implies over consecutive frames, inside its support
            polygon shrunk by ``zmp_margin`` (see tasks.ZmpLimit).
        zmp_margin: [m].
    """

    sigma: float = 0.2
    sigma_all_pairs: bool = True
    com_margin: float = 0.01
    angular_momentum_max: float = 0.05
    collision_distance: float = 0.005
    feet_fixed: bool = True
    writhe_bound: bool = True
    robot_distance: bool = True
    self_distance: bool = True
    zmp: bool = False
    zmp_margin: float = 0.005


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
class FrozenComparison:
    """A frozen peer next to the main run: the same scenario with ``robot``'s servo targets
    held from time ``start`` [s] on (its controller stops), to show what the controller
    does while the partner moves. Dynamic mode only."""

    robot: str
    start: float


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


@dataclass(frozen=True)
class Disturbance:
    """An external push on one body (dynamic mode), through MuJoCo's ``xfrc_applied``.

    Attributes:
        body: ``"<robot>/<body>"`` (``a/torso``; body names as in the robot's MJCF).
        force: [N], world frame, applied at the body's centre of mass, shape (3,).
        start: [s]; duration: [s] (> 0): active for start ≤ t < start + duration,
            at physics-step resolution.
        torque: [N m], world frame, shape (3,).
    """

    body: str
    force: tuple[float, float, float]
    start: float
    duration: float
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PeerRun:
    """A run next to the main run, in the same process, judged beside it in
    ``metrics.json`` ``comparison.<name>`` (e.g. an ablation).

    Attributes:
        name: its key in ``comparison``.
        line: ``none`` (the controller, as the main run), ``raw`` (the joint-space line of
            ``comparison.joint_space`` set on the configuration, no controller step: the
            paper's joint-space interpolation; in dynamic mode the line drives the
            servos) or ``tracked`` (the same line as the target of a joint-tracking
            objective in the controller's QP, with whatever constraints the scenario and
            ``overrides`` leave on).
        overrides: field path → value replacing the main scenario's (``constraints.zmp``,
            ``controller.writhe_weight``, ``partner_motion``), as in a sweep's overrides.
        scenario: the peer's scenario (the main one with the overrides applied).
    """

    name: str
    line: str
    overrides: tuple[tuple[str, Any], ...]
    scenario: "Scenario"


PEER_LINES = ("none", "raw", "tracked")

CRITERIA: dict[str, str] = {name: c.description for name, c in REGISTRY.items()}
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
    frozen: FrozenComparison | None = None
    disturbances: tuple[Disturbance, ...] = ()
    peers: tuple[PeerRun, ...] = ()
    main_label: str = "topology"
    variants: tuple[Variant, ...] = ()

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
                    **({"contact": {**asdict(p.contact), "bodies": list(p.contact.bodies),
                                    "onto": list(p.contact.onto), "force": list(p.contact.force)}}
                       if p.contact else {}),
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
            "success": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.success.items()},
            "recording": asdict(self.recording),
            **({"comparison": self._comparison_dict()} if self.comparison or self.peers or self.frozen else {}),
            **({"disturbances": [{**asdict(d), "force": list(d.force), "torque": list(d.torque)}
                                 for d in self.disturbances]} if self.disturbances else {}),
            **({"variants": {v.name: {"description": v.description,
                                      "robots": v.scenario.to_dict()["robots"]} for v in self.variants}}
               if self.variants else {}),
        }

    def _comparison_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.comparison:
            out["joint_space"] = asdict(self.comparison)
        if self.frozen:
            out["frozen"] = asdict(self.frozen)
        if self.peers:
            out["main"] = self.main_label
            out["peers"] = {p.name: {"line": p.line, "overrides": {k: v for k, v in p.overrides}} for p in self.peers}
        return out

    def hold_window(self) -> tuple[float, float]:
        """The window [t0, t1] [s] the hold criteria judge: ``success.hold_window``, or from
        the last schedule keyframe + HOLD_SETTLE_S to the end (the last frame alone if
        that is past the end)."""
        given = self.success.get("hold_window")
        if given is not None:
            t0, t1 = given
            return float(t0), float(self.duration if t1 is None else t1)
        last = max((k.time for p in self.pairs for k in p.schedule), default=0.0)
        return min(last + HOLD_SETTLE_S, self.duration), self.duration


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
    proportions = _read_proportions(r, node, path, model)
    subdivide = r.number(node, "skeleton_subdivide", path, 1, low=1, high=MAX_SUBDIVIDE, integer=True)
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
        proportions=proportions,
        skeleton_subdivide=subdivide if subdivide is not None else 1,
    )


def _read_proportions(r: _Reader, node: Mapping, path: str, model: str | None) -> dict[str, float]:
    """``robots.<r>.proportions``: part → factor in [0.5, 2] (a Nao only)."""
    if "proportions" not in node:
        return {}
    where = _join(path, "proportions")
    value = node["proportions"]
    if model is not None and model != "nao":
        r.error(where, f"proportions apply to a nao only, not to model {model}")
        return {}
    value = r.mapping(value, where, list(PROPORTION_PARTS))
    if value is None:
        return {}
    out = {}
    for part in PROPORTION_PARTS:
        if part in value:
            v = r.number(value, part, where, None, low=0.5, high=2.0)
            if v is not None:
                out[part] = v
    return out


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
    node = r.mapping(node, path, ["name", "paths", "weight", "schedule", "contact"], ("paths", "schedule"))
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
    contact = _read_contact(r, node.get("contact"), _join(path, "contact"), paths, robots) if "contact" in node else None
    if paths is None or None in schedule or name is None or not schedule:
        return None
    return PairConfig(name=name, paths=(paths[0], paths[1]), weight=weight, schedule=tuple(schedule),
                      contact=contact)


def _read_contact(r: _Reader, node: Any, path: str, paths, robots: dict[str, RobotConfig]):
    """A pair's ``contact`` block (see ContactConfig); the holder is the first path's robot."""
    from topo_nao.robots import body_names

    node = r.mapping(node, path, _keys(ContactConfig))
    if node is None:
        return None
    default = ContactConfig()
    holder = partner = None
    if paths is not None:
        holder, partner = robots[paths[0].robot], robots[paths[1].robot]
        if holder.name == partner.name:
            r.error(path, "a contact hold needs the pair's two paths on two different robots")
        elif not holder.controlled:
            r.error(path, f"the holder {holder.name!r} (the first path's robot) must be controlled")
    bodies = default.bodies
    if "bodies" in node:
        raw = node["bodies"]
        if not isinstance(raw, list) or not raw or not all(isinstance(b, str) for b in raw):
            r.error(_join(path, "bodies"), f"expected a non-empty list of body names, got {_show(raw)}")
        else:
            bodies = tuple(raw)
    if holder is not None:
        valid = body_names(holder.model)
        for i, b in enumerate(bodies):
            if b not in valid:
                r.error(f"{path}.bodies[{i}]", f"unknown body {b!r} of model {holder.model}; bodies: {', '.join(sorted(valid))}")
    onto = ()
    if "onto" in node:
        raw = node["onto"]
        if not isinstance(raw, list) or not all(isinstance(b, str) for b in raw):
            r.error(_join(path, "onto"), f"expected a list of the partner's body names, got {_show(raw)}")
        else:
            onto = tuple(raw)
            if partner is not None:
                valid = body_names(partner.model)
                for i, b in enumerate(onto):
                    if b not in valid:
                        r.error(f"{path}.onto[{i}]", f"unknown body {b!r} of model {partner.model}; bodies: {', '.join(sorted(valid))}")
    start = r.number(node, "start", path, default.start, low=0.0)
    force = r.vector(node, "force", path, 2, default.force, low=0.0, high=100.0)
    if force is not None and force[0] > force[1]:
        r.error(_join(path, "force"), f"[{force[0]}, {force[1]}]: the lower bound must not exceed the upper")
    max_depth = r.number(node, "max_depth", path, default.max_depth, low=0.0, low_open=True, high=0.1)
    if None in (start, force, max_depth):
        return None
    return ContactConfig(bodies=bodies, onto=onto, start=start, force=tuple(force), max_depth=max_depth)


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
                "success", "recording", "comparison", "disturbances", "variants"]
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
        "zmp_margin": dict(low=0.0, high=0.05),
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
    frozen = _read_frozen(r, node.get("comparison"), robots, mode, duration)
    hold_window = success.get("hold_window")
    if hold_window is not None and duration is not None and hold_window[0] >= (hold_window[1] or duration):
        r.error("success.hold_window", f"{list(hold_window)}: the window is empty (t0 must be before t1 and the end)")
    disturbances = _read_disturbances(r, node, robots, mode)
    peer_specs, main_label = _read_peer_specs(r, node.get("comparison"), comparison, mode)
    variants = () if r.problems else _read_variants(r, node.get("variants"), node, file, source)

    if r.problems:
        raise ScenarioError(r.problems)
    scenario = Scenario(
        name=name, description=description, mode=mode, duration=duration,
        physics_dt=physics_dt, control_dt=control_dt, seed=seed,
        robots=tuple(robots.values()), pairs=tuple(pairs), constraints=constraints,
        controller=controller, targets=tuple(t for t in targets if t is not None),
        partner_motion=partner_motion, success=success, recording=recording, comparison=comparison,
        source=source, frozen=frozen, disturbances=tuple(disturbances), main_label=main_label,
        variants=variants,
    )
    if not peer_specs:
        return scenario
    peers, problems = [], []
    for peer_name, line, overrides in peer_specs:
        where = f"comparison.peers.{peer_name}.overrides"
        data_peer = copy.deepcopy({k: v for k, v in dict(data).items() if k != "comparison"})
        for pair in data_peer.get("pairs") or []:  # peers compare routes: without contact holds
            if isinstance(pair, dict):
                pair.pop("contact", None)
        try:
            for path_text, value in overrides:
                _set_field(data_peer, path_text, value)
        except (IndexError, KeyError, TypeError, AttributeError):
            problems.append(f"{file}: {where}.{path_text}: cannot be set on this scenario "
                            "(a list index out of range, or a path through a value that is not a mapping)")
            continue
        try:
            peer_scenario = parse_scenario(data_peer, file=file, source=source)
        except ScenarioError as exc:
            keys = {k for k, _ in overrides}
            for problem in exc.problems:
                path, _, what = problem.removeprefix(f"{file}: ").partition(": ")
                problems.append(f"{file}: {where}.{path}: {what}" if path in keys or not what
                                else f"{file}: {where}: {path}: {what} (the scenario with these overrides)")
            continue
        peers.append(PeerRun(peer_name, line, tuple(overrides), peer_scenario))
    if problems:
        raise ScenarioError(problems)
    return dataclasses.replace(scenario, peers=tuple(peers))


_FIELD_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def _set_field(data: dict, path_text: str, value: Any) -> None:
    """Set raw scenario data at a field path (``constraints.zmp``, ``pairs[0].weight``),
    creating missing mappings; list indices must exist (IndexError otherwise)."""
    tokens: list[str | int] = []
    for part in path_text.split("."):
        m = _FIELD_STEP.fullmatch(part)
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    node: Any = data
    for tok, nxt in zip(tokens, tokens[1:]):
        if isinstance(tok, int):
            node = node[tok]
        else:
            if not isinstance(node.get(tok), (dict, list)):
                node[tok] = [] if isinstance(nxt, int) else {}
            node = node[tok]
    node[tokens[-1]] = copy.deepcopy(value)


def _read_peer_specs(r: _Reader, node: Any, comparison, mode: str):
    """(name, line, overrides) of ``comparison.peers`` and the main run's label.

    Without ``peers``, a scenario with ``comparison.joint_space`` has one peer,
    ``joint_space`` (the raw line), as before peers existed."""
    if not isinstance(node, Mapping):
        return [], "topology"
    main = node.get("main", "topology")
    if not isinstance(main, str) or not re.fullmatch(r"[A-Za-z0-9_]+", main):
        r.error("comparison.main", f"expected a name (letters, digits, _), got {_show(main)}")
        main = "topology"
    peers_node = node.get("peers")
    if peers_node is None:
        return ([("joint_space", "raw", [])] if comparison is not None else []), main
    if not isinstance(peers_node, Mapping) or not peers_node:
        r.error("comparison.peers", f"expected a mapping peer name → {{line, overrides}}, got {_show(peers_node)}")
        return [], main
    out = []
    for peer_name, spec in peers_node.items():
        path = f"comparison.peers.{peer_name}"
        if not isinstance(peer_name, str) or not re.fullmatch(r"[A-Za-z0-9_]+", peer_name) or peer_name == main:
            r.error(path, f"a peer needs a name of letters, digits and _ other than the main run's ({main!r})")
            continue
        spec = r.mapping(spec, path, ["line", "overrides"])
        if spec is None:
            continue
        line = r.string(spec, "line", path, "none", PEER_LINES)
        if line in ("raw", "tracked") and comparison is None:
            r.error(_join(path, "line"), f"{line!r} needs comparison.joint_space (the line's end posture)")
            line = None
        overrides = []
        ov = spec.get("overrides") or {}
        if not isinstance(ov, Mapping):
            r.error(_join(path, "overrides"), f"expected a mapping field path → value, got {_show(ov)}")
            continue
        for key, value in ov.items():
            if not isinstance(key, str) or not all(_FIELD_STEP.fullmatch(p) for p in key.split(".")):
                r.error(_join(path, "overrides") + f".{key}", "not a field path (e.g. constraints.zmp)")
                continue
            if key.split(".")[0].split("[")[0] in ("comparison", "name", "mode"):
                r.error(_join(path, "overrides") + f".{key}", "a peer keeps the main run's name, mode and comparison")
                continue
            overrides.append((key, value))
        if line is not None:
            out.append((peer_name, line, overrides))
    return out, main


def _read_disturbances(r: _Reader, node: Mapping, robots: dict[str, RobotConfig], mode: str) -> list[Disturbance]:
    from topo_nao.robots import body_names

    out: list[Disturbance] = []
    raw = r.sequence(node, "disturbances", "")
    if raw and mode != "dynamic":
        r.error("disturbances", f"pushes need physics: mode is {mode!r}, use mode: dynamic")
    for k, dnode in enumerate(raw):
        path = f"disturbances[{k}]"
        dnode = r.mapping(dnode, path, _keys(Disturbance), ("body", "force", "start", "duration"))
        if dnode is None:
            continue
        body = r.string(dnode, "body", path, None)
        if body is not None:
            robot, _, body_name = body.partition("/")
            if robot not in robots or not body_name:
                r.error(_join(path, "body"), f"expected '<robot>/<body>' with a robot of {list(robots)}, got {body!r}")
                body = None
            elif body_name not in body_names(robots[robot].model):
                r.error(_join(path, "body"), f"unknown body {body_name!r} of model {robots[robot].model}; "
                                            f"bodies: {', '.join(sorted(body_names(robots[robot].model)))}")
                body = None
        force = r.vector(dnode, "force", path, 3, None)
        torque = r.vector(dnode, "torque", path, 3, (0.0, 0.0, 0.0))
        start = r.number(dnode, "start", path, None, low=0.0)
        duration = r.number(dnode, "duration", path, None, low=0.0, low_open=True)
        if None not in (body, force, torque, start, duration):
            out.append(Disturbance(body=body, force=force, start=start, duration=duration, torque=torque))
    return out


def _read_frozen(r: _Reader, node: Any, robots: dict[str, RobotConfig], mode: str | None, duration):
    """``comparison.frozen``: {robot, start} (see FrozenComparison)."""
    if not isinstance(node, Mapping) or "frozen" not in node:
        return None
    path = "comparison.frozen"
    fz = r.mapping(node["frozen"], path, ["robot", "start"], ("robot", "start"))
    if fz is None:
        return None
    robot = r.string(fz, "robot", path, None)
    if robot is not None and robot not in robots:
        r.error(_join(path, "robot"), f"unknown robot {robot!r}; robots: {', '.join(robots)}")
        robot = None
    elif robot is not None and not robots[robot].controlled:
        r.error(_join(path, "robot"), f"robot {robot!r} is not controlled; only a controlled robot can be frozen")
        robot = None
    start = r.number(fz, "start", path, None, low=0.0)
    if start is not None and duration is not None and start >= duration:
        r.error(_join(path, "start"), f"{start} is not before the end of the run ({duration})")
    if mode == "kinematic":
        r.error(path, "a frozen peer needs the physics: mode must be dynamic")
    if None in (robot, start):
        return None
    return FrozenComparison(robot=robot, start=start)


VARIANT_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,31}$")


def _read_variants(r: _Reader, node: Any, data: Mapping, file: str, source: Path | None) -> tuple[Variant, ...]:
    """``variants``: name → {description, robots: {robot: fields replacing its own}}; each
    variant is the whole scenario with those robot fields replaced, validated as one
    (its problems reported under ``variants.<name>``)."""
    if node is None:
        return ()
    if not isinstance(node, Mapping) or not node:
        r.error("variants", f"expected a mapping name → {{description, robots}}, got {_show(node)}")
        return ()
    base_robots = data.get("robots") or {}
    out = []
    for vname, vnode in node.items():
        path = f"variants.{vname}"
        if not isinstance(vname, str) or not VARIANT_NAME.match(vname):
            r.error(path, f"variant name {vname!r} must be lowercase letters, digits, '_', '.', '-' (at most 32)")
            continue
        vnode = r.mapping(vnode, path, ["description", "robots"], ("robots",))
        if vnode is None or "robots" not in vnode:
            continue
        description = r.string(vnode, "description", path, "")
        overrides = vnode["robots"]
        if not isinstance(overrides, Mapping) or not overrides:
            r.error(_join(path, "robots"), f"expected a mapping robot → fields to replace, got {_show(overrides)}")
            continue
        robots = {k: dict(v or {}) for k, v in base_robots.items()}
        ok = True
        for rname, fields_ in overrides.items():
            where = f"{path}.robots.{rname}"
            if rname not in robots:
                r.error(where, f"unknown robot; robots: {', '.join(map(str, robots))}")
                ok = False
            elif not isinstance(fields_, Mapping):
                r.error(where, f"expected a mapping of robot fields, got {_show(fields_)}")
                ok = False
            elif "model" in fields_ and fields_["model"] != robots[rname].get("model", "nao"):
                r.error(_join(where, "model"), "a variant cannot change a robot's model")
                ok = False
            else:
                robots[rname].update(fields_)
        if not ok:
            continue
        merged = {k: v for k, v in data.items() if k != "variants"}
        merged["robots"] = robots
        try:
            scenario = parse_scenario(merged, file=file, source=source)
        except ScenarioError as exc:
            head = f"{file}: "
            for line in exc.problems:
                rest = line[len(head):] if line.startswith(head) else line
                r.problems.append(f"{file}: {path}.{rest}")
            continue
        out.append(Variant(vname, description or "", scenario))
    return tuple(out)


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
    node = r.mapping(node, "comparison", ["joint_space", "frozen", "peers", "main"])
    if node is None or "joint_space" not in node:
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
        kind = REGISTRY[key].kind
        if kind == "flag":
            out[key] = r.boolean(node, key, "success", True)
        elif kind == "window":
            raw = node[key]
            if not isinstance(raw, list) or len(raw) != 2:
                r.error("success.hold_window", f"expected [t0, t1] in seconds (t1 may be null: the end), got {_show(raw)}")
                continue
            items = {i: v for i, v in enumerate(raw)}
            t0 = r.number(items, 0, "success.hold_window", None, low=0.0)
            t1 = r.number(items, 1, "success.hold_window", None, low=0.0, allow_none=True)
            if t0 is not None and (t1 is not None or raw[1] is None):
                out[key] = (t0, t1)
        else:
            v = r.number(node, key, "success", None, **(TIME_S if kind == "time" else THRESHOLD))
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
