"""What is particular to the Aldebaran Nao H25 V3.3: its joint limits (keyed by Aldebaran
joint name), its coupled HipYawPitch joints, the sites and bodies the controller and the
meters use, and the one check of whether a robot kind is a Nao (:func:`is_nao`).

Source: the naoV33 URDF of ros-naoqi/nao_robot (nao_description, BSD-3), cross-checked with
Aldebaran's "Joints" and "Motors" documentation; transcribed in `docs/nao-v33.md`
("Joints"). `models/nao/nao.xml` uses the same ranges and `tests/robots/test_model.py`
checks that the two agree.

- `JOINT_RANGE[name] = (lower, upper)` [rad]. Leg ranges are asymmetric left/right.
  HeadPitch is further limited as a function of HeadYaw (shell collision), which MuJoCo
  cannot express; see `HEAD_PITCH_LIMITS_DEG`.
- `JOINT_VMAX[name]` [rad/s]: motor no-load speed at the joint. MuJoCo does not enforce it;
  the controller rate-limits its targets (|delta q| <= vmax * dt). For a robot scaled by
  s (topo_nao.scenario.RobotConfig.scale, Froude scaling) the matching speed is
  vmax / sqrt(s).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Final

NAO: Final = "nao"
"""The model kind of a Nao (``RobotConfig.model``)."""


def is_nao(kind: str) -> bool:
    """Whether a robot of model kind ``kind`` is a Nao: it stands on two feet (feet, balance
    and upright rows), has the coupled HipYawPitch joints, the head limit and the meters of
    a Nao."""
    return kind == NAO


NAO_COUPLED: Final[tuple[str, str]] = ("LHipYawPitch", "RHipYawPitch")
"""One motor drives both HipYawPitch joints: (leader, follower), q_follower = q_leader. The
follower has no actuator; an equality constraint of the MJCF couples it."""

COUPLED_JOINTS: Final[dict[str, tuple[tuple[str, str], ...]]] = {NAO: (NAO_COUPLED,)}
"""Model kind → its (leader, follower) joint pairs (one motor each)."""

NAO_FEET: Final[tuple[str, str]] = ("l_sole", "r_sole")
"""The sole sites (centres of the soles): the feet rows keep their pose, the meters their slip."""

NAO_SOLE_GEOMS: Final[tuple[str, str]] = ("l_sole", "r_sole")
"""The sole box geoms: the corners of the support polygon."""

NAO_SWINGING_BODIES: Final = frozenset({"Neck", "Head"} | {f"{s}{b}" for s in "LR" for b in (
    "Shoulder", "Bicep", "Elbow", "ForeArm", "Wrist", "Gripper")})
"""The bodies of the arms and head: the limbs that can swing into the Nao's own body (its
self-distance rows pair their geoms with the rest of the robot)."""

NAO_ARM_JOINTS: Final = frozenset(f"{side}{j}" for side in "LR" for j in (
    "ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw"))
"""The arm joints (the hand's grip left out): the joints a contact hold squeezes with, whose
servo targets the hold's admittance relaxes (topo_nao.control.squeeze)."""

NAO_LEG_JOINTS: Final = frozenset(f"{side}{j}" for side in "LR" for j in (
    "HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll"))
"""The leg joints (their posture weight is ``leg_posture_weight``)."""

PROPORTION_PARTS: Final = ("arms", "legs", "trunk", "head")
"""The body parts of a Nao that ``RobotConfig.proportions`` scales separately
(:class:`topo_nao.robots.scene.Proportions`)."""

NAO_PART_ROOTS: Final = {"Neck": "head", "LShoulder": "arms", "RShoulder": "arms", "LPelvis": "legs", "RPelvis": "legs"}
"""Nao body → part of its whole subtree; every other body (the torso) is ``trunk``."""

_JOINT_PART_WORDS = (("Head", "head"), ("Shoulder", "arms"), ("Elbow", "arms"), ("Wrist", "arms"),
                     ("Hand", "arms"), ("Hip", "legs"), ("Knee", "legs"), ("Ankle", "legs"))


def joint_part(name: str) -> str:
    """The part (``arms``, ``legs``, ``head``; ``trunk`` otherwise) whose bodies a Nao joint
    (Aldebaran name, e.g. ``LElbowRoll``) moves, as :class:`~topo_nao.robots.scene.Proportions`
    scales them."""
    return next((part for word, part in _JOINT_PART_WORDS if word in name), "trunk")


JOINT_RANGE: Final[dict[str, tuple[float, float]]] = {
    "HeadYaw": (-2.0857, 2.0857),
    "HeadPitch": (-0.6720, 0.5149),
    "LShoulderPitch": (-2.0857, 2.0857),
    "LShoulderRoll": (-0.3142, 1.3264),
    "LElbowYaw": (-2.0857, 2.0857),
    "LElbowRoll": (-1.5446, -0.0349),
    "LWristYaw": (-1.8239, 1.8239),
    "LHand": (0.0, 1.0),
    "RShoulderPitch": (-2.0857, 2.0857),
    "RShoulderRoll": (-1.3264, 0.3142),
    "RElbowYaw": (-2.0857, 2.0857),
    "RElbowRoll": (0.0349, 1.5446),
    "RWristYaw": (-1.8239, 1.8239),
    "RHand": (0.0, 1.0),
    "LHipYawPitch": (-1.1453, 0.7407),
    "LHipRoll": (-0.3794, 0.7905),
    "LHipPitch": (-1.5359, 0.4840),
    "LKneePitch": (-0.0923, 2.1126),
    "LAnklePitch": (-1.1894, 0.9226),
    "LAnkleRoll": (-0.3978, 0.7690),
    "RHipYawPitch": (-1.1453, 0.7407),
    "RHipRoll": (-0.7905, 0.3794),
    "RHipPitch": (-1.5359, 0.4840),
    "RKneePitch": (-0.0923, 2.1126),
    "RAnklePitch": (-1.1863, 0.9320),
    "RAnkleRoll": (-0.7690, 0.3978),
}
"""Joint position range (lower, upper) [rad] per Aldebaran joint name (26 joints)."""

JOINT_VMAX: Final[dict[str, float]] = {
    "HeadYaw": 8.268,
    "HeadPitch": 7.194,
    "LShoulderPitch": 8.268,
    "LShoulderRoll": 7.194,
    "LElbowYaw": 8.268,
    "LElbowRoll": 7.194,
    "LWristYaw": 24.62,
    "LHand": 8.33,
    "RShoulderPitch": 8.268,
    "RShoulderRoll": 7.194,
    "RElbowYaw": 8.268,
    "RElbowRoll": 7.194,
    "RWristYaw": 24.62,
    "RHand": 8.33,
    "LHipYawPitch": 4.162,
    "LHipRoll": 4.162,
    "LHipPitch": 6.402,
    "LKneePitch": 6.402,
    "LAnklePitch": 6.402,
    "LAnkleRoll": 4.162,
    "RHipYawPitch": 4.162,
    "RHipRoll": 4.162,
    "RHipPitch": 6.402,
    "RKneePitch": 6.402,
    "RAnklePitch": 6.402,
    "RAnkleRoll": 4.162,
}
"""Maximum joint speed [rad/s] (motor no-load speed at the joint) per Aldebaran joint name."""

HEAD_PITCH_LIMITS_DEG: Final[tuple[tuple[float, float, float], ...]] = (
    (0.0, -38.5, 29.51),
    (27.85, -38.5, 24.18),
    (43.32, -31.40, 21.20),
    (51.74, -27.50, 18.91),
    (62.45, -24.64, 17.19),
    (87.49, -18.91, 11.46),
    (119.52, -25.73, 18.91),
)
"""HeadPitch range as a function of |HeadYaw|: rows (|yaw|, pitch_min, pitch_max) [deg]
(Aldebaran "Joints" documentation). Not enforced by MuJoCo; for a controller that moves the
head (interpolate linearly between rows). :func:`head_pitch_range` interpolates it,
`topo_nao.control.head_limit` enforces it in the controller and `topo_nao.export.trajectory` checks it."""

_HEAD_ROW_NAMES: Final = ("_HEAD_YAW_ROWS", "_HEAD_PITCH_MIN", "_HEAD_PITCH_MAX")
"""The columns of `HEAD_PITCH_LIMITS_DEG` in radians, shape (7,) each: module attributes made
on first use (:func:`_head_rows`), so that importing this module loads no NumPy (the scenario
checks of ``topo-nao validate`` import it)."""


@lru_cache(maxsize=None)
def _head_rows() -> dict:
    """``_HEAD_YAW_ROWS``, ``_HEAD_PITCH_MIN``, ``_HEAD_PITCH_MAX`` [rad] (``np.radians`` of
    the table's columns)."""
    import numpy as np  # noqa: PLC0415

    return {name: np.radians([row[i] for row in HEAD_PITCH_LIMITS_DEG]) for i, name in enumerate(_HEAD_ROW_NAMES)}


def head_pitch_range(head_yaw):
    """HeadPitch range [rad] at HeadYaw ``head_yaw`` [rad] (scalar or array of any shape).

    Linear in |HeadYaw| between the rows of `HEAD_PITCH_LIMITS_DEG`, held beyond the last
    row. Returns (pitch_min, pitch_max), each of ``head_yaw``'s shape (floats for a scalar).
    """
    rows = _head_rows()
    yaws, pitch_min, pitch_max = (rows[name] for name in _HEAD_ROW_NAMES)
    if isinstance(head_yaw, (float, int)) and not isinstance(head_yaw, bool):
        y = abs(float(head_yaw))
        interp = _compiled_interp_one()
        return interp(y, yaws, pitch_min), interp(y, yaws, pitch_max)
    import numpy as np  # noqa: PLC0415

    y = np.abs(np.asarray(head_yaw, dtype=float))
    lo = np.interp(y, yaws, pitch_min)
    hi = np.interp(y, yaws, pitch_max)
    if lo.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


def _interp_one(x, xp, fp):  # pragma: no cover - compiled
    """``np.interp(x, xp, fp)`` for one float ``x`` (``xp`` ascending), by NumPy's own
    arithmetic (the same float operations, so the same bits) without its per-call overhead:
    the controller evaluates the head limit ~10 times a frame, and its kernels call this.
    Compiled as ``interp_one`` on first use (:func:`_compiled_interp_one`)."""
    if x != x:  # NaN
        return x
    j = -1  # the last row at or below x
    for i in range(xp.shape[0]):
        if xp[i] <= x:
            j = i
    if j < 0:
        return fp[0]
    if j >= xp.shape[0] - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if value != value:
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if value != value and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


_COMPILED: dict[str, object] = {}


def _compiled_interp_one():
    """The numba-compiled :func:`_interp_one`, made on first use: importing this module
    (the scenario schema does, for ``topo-nao list`` and ``validate``) loads no numba."""
    compiled = _COMPILED.get("interp_one")
    if compiled is None:
        from topo_nao.compiled import njit  # noqa: PLC0415 - deferred: numba costs ~0.4 s to import

        compiled = _COMPILED["interp_one"] = njit(cache=True)(_interp_one)
    return compiled


def __getattr__(name: str):
    """``interp_one``: the compiled kernel (``from topo_nao.robots.nao_limits import
    interp_one`` in the controller's kernels), and the head limit's rows in radians
    (:data:`_HEAD_ROW_NAMES`), made when first asked for."""
    if name == "interp_one":
        return _compiled_interp_one()
    if name in _HEAD_ROW_NAMES:
        return _head_rows()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def head_yaw_breakpoints() -> tuple[float, ...]:
    """HeadYaw values [rad] where the HeadPitch range changes slope: 0 and ± every row."""
    return _head_yaw_breakpoints()


@lru_cache(maxsize=None)
def _head_yaw_breakpoints() -> tuple[float, ...]:
    yaws = _head_rows()["_HEAD_YAW_ROWS"]
    return tuple(sorted([-float(y) for y in yaws[1:]] + [0.0] + [float(y) for y in yaws[1:]]))


def head_pitch_range_over(yaw_lo: float, yaw_hi: float) -> tuple[float, float]:
    """The HeadPitch range [rad] valid at every HeadYaw in [yaw_lo, yaw_hi] [rad]:
    (max of pitch_min, min of pitch_max) over the interval, exact for the piecewise-linear
    limit (its extremes lie at the interval's ends or at breakpoints inside it)."""
    ys = [yaw_lo, yaw_hi] + [b for b in head_yaw_breakpoints() if yaw_lo < b < yaw_hi]
    ranges = [head_pitch_range(float(y)) for y in ys]
    return max(lo for lo, _ in ranges), min(hi for _, hi in ranges)

JOINT_NAMES: Final[tuple[str, ...]] = tuple(JOINT_RANGE)
"""The 26 Aldebaran joint names in the model's tree order (head, left arm, right arm, left
leg, right leg)."""

ACTUATED_JOINT_NAMES: Final[tuple[str, ...]] = tuple(n for n in JOINT_NAMES if n != NAO_COUPLED[1])
"""The 25 actuated joints, in actuator order (the follower of :data:`NAO_COUPLED` has no
actuator)."""

MAX_MOTION_S: Final = 3600.0
"""Longest motion [s] of the NAOqi tooling — not a V3.3 limit (Aldebaran documents none):
the latest key time of one ``angleInterpolation`` call and the longest
``angleInterpolationWithSpeed`` that ``topo-nao serve`` accepts, and the latest key time of
a trajectory file that ``export --check``, ``play`` and ``dry-run`` accept (one definition
for all of them)."""
