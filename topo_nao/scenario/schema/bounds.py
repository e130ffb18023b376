"""The bounds every number, list and name of a scenario or sweep file is checked against,
declared once so that no file can ask for a run that overflows, takes unbounded memory or
places a robot where MuJoCo resets the state, and the field types made from them (names,
``'<robot>/<name>'`` texts, positions, times, forces). New fields reuse them.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import Field, Strict, StringConstraints

from topo_nao.files import RUN_NAME
from topo_nao.observe.criteria import ANY_AMOUNT, WRITHE_LIMIT
from topo_nao.scenario.schema.fields import Expect, Explain, Number, Text, Values

# ----------------------------------------------------------------------------- limits

MAX_ROBOTS = 2
"""Most robots of a scene."""

MAX_SUBDIVIDE = 4
"""Most pieces a skeleton segment is split into (topo_nao.robots.skeleton.MAX_SUBDIVIDE)."""

MAX_DURATION = 3600.0
"""Longest simulated duration [s]."""

MIN_PHYSICS_DT = 1e-5
"""Smallest MuJoCo step [s]."""

MAX_STABLE_PHYSICS_DT = 0.025
"""Largest MuJoCo step [s] of a dynamic run: measured on the easiest scene there is, two Naos
(holding's placement) in their stand keyframe, servos holding it, 3 s: up to 0.029 s they
stand with their feet still (torso 1.7 mm lower, soles 0.3 mm off at most; 0.025 s: 1.2 mm
and 0.23 mm), at 0.03 s the soles slip 5 mm and the torsos tilt 0.08 rad, at 0.04 s 76 mm
and 0.39 rad, at 0.05 s both fall. A coarser step is refused in dynamic mode (no hold can
work where standing does not); kinematic mode has no physics and keeps the field's own
bound."""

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

TIME_S = dict(ge=0.0, le=MAX_DURATION)
"""A time within a run [s]."""

PLACEMENT_M = dict(ge=-10.0, le=10.0)
"""A position in the world [m] (robots, targets): far beyond it MuJoCo's bounds reset the state."""

ANGLE_RAD = dict(ge=-2 * math.pi, le=2 * math.pi)
"""A heading or bearing [rad]."""

TARGET_WRITHE = dict(ge=-WRITHE_LIMIT, le=WRITHE_LIMIT)
"""A keyframe's target writhe (crossings): |T_ij| ≤ ½, so |w| ≤ n1·n2 / 2; no scenario here
comes near (the Gymnasium environment's ``targets`` and ``coordinates`` take it too)."""

TARGET_DENSITY_RAD = dict(ge=-math.pi / 2, le=math.pi / 2)
"""A keyframe's target density [rad] (an angle in (−π/2, π/2])."""

WEIGHT = dict(gt=0.0, le=1e6)
"""A positive weight of a QP term."""

GAIN = dict(ge=0.0, le=1e6)
"""A non-negative weight (0 switches the term off)."""

MAX_WRITHE_WEIGHT = 1e4
"""Largest weight of a writhe-matrix entry's error, ``controller.writhe_weight`` × a pair's
``weight`` (c_p², docs/design.md), each factor's bound too: measured on holding (2 s), 1e4
runs with no fallback, 3e4 (a pair's weight 1000) falls back on 12 frames of 101 and the
holder falls, 1e5 the holder falls, 1e10 falls back on 63 frames."""

MAX_WRITHE_SUM_WEIGHT = 1e6
"""Largest weight of a pair's total writhe error, ``controller.writhe_sum_weight`` × the pair's
``weight`` (c_w²), also ``writhe_sum_weight``'s own bound: measured on holding (2 s), 1e6 runs
with no fallback, 1e7 falls back on 32 frames of 101, 1e8 on 68, 1e12 (both at 1e6, each
valid alone) on every frame."""

THRESHOLD = dict(ge=ANY_AMOUNT[0], le=ANY_AMOUNT[1])
"""A success criterion's threshold whose quantity has no range of its own (a force, a
length; the others: each criterion's ``bounds`` in ``observe/criteria.py``)."""

FORCE_N = dict(ge=-1e4, le=1e4)
"""A push's force [N] or torque [N m] component."""

MAX_LIST = 1000
"""Most entries of a list in a scenario (keyframes of a schedule, ...)."""

MAX_PAIRS = 16
"""Most controlled pairs (each adds writhe-matrix rows to every frame's QP)."""

MAX_TARGETS = 64
"""Most position targets (each adds QP rows)."""

MAX_MOTIONS = 64
"""Most scripted joint motions per robot."""

MAX_RUNS = 100_000
"""Most runs of one sweep."""

MAX_MOTION_SCALE = 3.0
"""Largest factor of a motion group's amplitude and bias."""


# ----------------------------------------------------------------------------- names

PLAIN_NAME_PATTERN = r"^[A-Za-z0-9](?:[A-Za-z0-9_-]|\.(?:[A-Za-z0-9_-]|$))*$"
"""topo_nao.files.is_plain_name as a pattern (tests/scenario/test_schema.py keeps them equal)."""

RUN_NAME_PATTERN = RUN_NAME.pattern
"""topo_nao.files.is_run_name as a pattern: a plain name that may hold characters beyond ASCII
but spaces (tests/scenario/test_schema.py keeps the two equal)."""

ROBOT_NAME = re.compile(r"^[a-z][a-z0-9_]{0,15}$")
VARIANT_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,31}$")
PEER_NAME = re.compile(r"^[A-Za-z0-9_]+$")
GROUP_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}$")


def _text(pattern: str, explain: str, expect: str | None = None, max_length: int | None = None) -> Any:
    return Annotated[str, StringConstraints(strict=True, pattern=pattern, max_length=max_length), Explain(explain),
                     *([Expect(expect)] if expect else [])]


PlainName = _text(PLAIN_NAME_PATTERN, "is not a plain name: use letters, digits, '.', '_' or '-' "
                  "(starting with a letter or digit, at most 64 characters)", max_length=64)
RunName = _text(RUN_NAME_PATTERN, "is not a plain name: use letters and digits (of any script), '.', '_' or '-', "
                "no spaces (starting with a letter or digit, at most 64 characters)", max_length=64)
"""A scenario's or sweep's ``name``, which names its directory (the default, the file's name,
keeps a non-ASCII name readable: ``hält-ü``, ``拥抱``)."""
RobotName = _text(ROBOT_NAME.pattern, "is not a robot name: lowercase letters, digits and _, starting with a "
                  "letter (at most 16)")
VariantName = _text(VARIANT_NAME.pattern, "is not a variant name: lowercase letters, digits, '_', '.', '-' "
                    "(at most 32)")
PeerName = _text(PEER_NAME.pattern, "is not a run name: letters, digits and _")
GroupName = _text(GROUP_NAME.pattern, "is not a group name: letters, digits and _, starting with a letter (at most 32)")
GroupNameOrNone = _text(r"^(?:[A-Za-z][A-Za-z0-9_]{0,31})?$", "is not a group name: letters, digits and _, starting "
                        "with a letter (at most 32), or '' for none")
"""A motion's ``group``: a :data:`GroupName` or ``""`` (one pattern, so that a bad name gets one
message, not one per alternative of a union)."""
PathText = _text(r"^[^/]+/[^/]+$", "is not '<robot>/<path>' such as 'a/l_hand-r_hand'",
                 "'<robot>/<path>' such as 'a/l_hand-r_hand'")
SiteText = _text(r"^[^/]+/[^/]+$", "is not '<robot>/<site>' such as 'a/l_hand_tip'",
                 "'<robot>/<site>' such as 'a/l_hand_tip'")
BodyText = _text(r"^[^/]+/[^/]+$", "is not '<robot>/<body>' such as 'a/torso'", "'<robot>/<body>' such as 'a/torso'")
FieldPath = Annotated[str, Strict(), Expect("a field path (robots.b.x, pairs[0].weight)")]


# ----------------------------------------------------------------------------- values

Position = Annotated[float, Field(strict=True, allow_inf_nan=False, **PLACEMENT_M)]
Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1.0)]
Time = Annotated[float, Field(strict=True, allow_inf_nan=False, **TIME_S)]
ForceComponent = Annotated[float, Field(strict=True, allow_inf_nan=False, **FORCE_N)]
SqueezeForce = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=100.0)]
JointValues = Annotated[Values(Text, Number), Expect("a mapping joint name → value [rad]")]
Vector3 = tuple[ForceComponent, ForceComponent, ForceComponent]
MotionFactor = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=MAX_MOTION_SCALE)]

