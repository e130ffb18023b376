"""The Nao V3.3's HeadYaw-dependent HeadPitch limit, as a tightening of the QP's box bounds.

The head shell hits the shoulders, so HeadPitch's range depends on HeadYaw
(`topo_nao.robots.nao_limits.HEAD_PITCH_LIMITS_DEG`): piecewise linear in |HeadYaw|, with slopes
that change sign and convexity from one piece to the next (and a peak at HeadYaw = 0).
MuJoCo cannot express it, and one linearised row ``pitch + Δp ≤ p_max(yaw) + s·Δyaw``
about the current HeadYaw is exact only on the current piece: across a breakpoint where
the upper limit bends down (|HeadYaw| = 0, 27.85°, 43.32°, 62.45°) or the lower one bends
up (27.85°, 43.32°) the row lets the head through, and at HeadYaw = 0 no single row is
right for both directions.

So this limit works on the box bounds of the two head dofs, and is exact for the whole
step the box allows:

1. HeadYaw may move only over the interval around its current value on which the current
   HeadPitch is inside the range (found piece by piece, where both bounds are linear);
2. HeadPitch may move only within the range valid at every HeadYaw of that interval
   (`nao_limits.head_pitch_range_over`).

Then every (yaw + Δyaw, pitch + Δpitch) the box admits is inside the limit, and Δq = 0
stays feasible (as every other limit keeps it). The price is at most one frame of delay
when the head slides along the boundary (pitch first, yaw the frame after). A head already
outside the limit (a scenario's initial pose) keeps its HeadYaw and may not pitch further
out, as `tasks.joint_box` treats a joint outside its range.
"""

from __future__ import annotations

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots import index
from topo_nao.robots.nao_limits import (
    _HEAD_PITCH_MAX,
    _HEAD_PITCH_MIN,
    _HEAD_YAW_ROWS,
    head_pitch_range,
    head_pitch_range_over,
    head_yaw_breakpoints,
    interp_one,
)

MARGIN_RAD = 2e-4
"""The controller keeps this far [rad] inside the limit, so that the QP's tolerance
(1e-5 rad) never takes a commanded pose outside it."""


def legal_yaw_interval(yaw: float, pitch: float, yaw_lo: float, yaw_hi: float,
                       margin: float = 0.0) -> tuple[float, float]:
    """The largest interval [a, b] ⊂ [yaw_lo, yaw_hi] containing ``yaw`` on which ``pitch``
    is inside the HeadPitch range shrunk by ``margin`` (all in rad). Assumes it is at yaw."""

    def legal(y: float) -> bool:
        lo, hi = head_pitch_range(y)
        return lo + margin <= pitch <= hi - margin

    def walk(end: float) -> float:
        """From yaw toward ``end``, piece by piece; where the pitch leaves the range."""
        direction = 1.0 if end > yaw else -1.0
        stops = [b for b in head_yaw_breakpoints() if (b - yaw) * direction > 0 and (end - b) * direction > 0]
        stops = sorted(stops, key=lambda b: (b - yaw) * direction) + [end]
        start = yaw
        for stop in stops:
            if legal(stop):
                start = stop
                continue
            # both bounds are linear on [start, stop]: where the first one is crossed
            (lo0, hi0), (lo1, hi1) = head_pitch_range(start), head_pitch_range(stop)
            fractions = [1.0]
            for f0, f1, sign in ((hi0 - margin, hi1 - margin, 1.0), (lo0 + margin, lo1 + margin, -1.0)):
                g0, g1 = sign * (f0 - pitch), sign * (f1 - pitch)  # >= 0 inside
                if g1 < 0 <= g0:
                    fractions.append(g0 / (g0 - g1))
            s = min(fractions)
            return start + s * (stop - start)
        return end

    return walk(yaw_lo), walk(yaw_hi)


class HeadPitchBox:
    """Tightens the Δq box of one Nao's HeadYaw and HeadPitch dofs (see the module).

    Args:
        model: the scene.
        robot: the Nao's name (joints ``<robot>/HeadYaw``, ``<robot>/HeadPitch``).
        margin: distance kept from the limit [rad].
    """

    def __init__(self, model: mujoco.MjModel, robot: str, margin: float = MARGIN_RAD):
        yaw, pitch = model.joint(index.scoped(robot, "HeadYaw")), model.joint(index.scoped(robot, "HeadPitch"))
        self.robot = robot
        self.yaw_qpos, self.pitch_qpos = int(yaw.qposadr[0]), int(pitch.qposadr[0])
        self.yaw_dof, self.pitch_dof = int(yaw.dofadr[0]), int(pitch.dofadr[0])
        self.margin = float(margin)

    def tighten(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Narrow ``lower``/``upper`` (nv,) [rad], the bounds on Δq, in place, at
        configuration ``q`` (nq,): :meth:`tighten_python`'s arithmetic, compiled
        (:func:`_tighten_kernel`, the same bits)."""
        _tighten_kernel(q, self.yaw_qpos, self.pitch_qpos, self.yaw_dof, self.pitch_dof, self.margin, lower, upper,
                        _YAW_ROWS, _PITCH_MIN, _PITCH_MAX, _BREAKPOINTS)

    def tighten_python(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """:meth:`tighten` in Python (the reference the kernel is tested against)."""
        y, p = float(q[self.yaw_qpos]), float(q[self.pitch_qpos])
        dy, dp = self.yaw_dof, self.pitch_dof
        lo, hi = head_pitch_range(y)
        m = self.margin
        if not lo + m <= p <= hi - m:  # outside already: keep yaw, do not pitch further out
            lower[dy] = upper[dy] = 0.0
            if p > hi - m:
                upper[dp] = min(upper[dp], 0.0)
            else:
                lower[dp] = max(lower[dp], 0.0)
            return
        a, b = legal_yaw_interval(y, p, y + lower[dy], y + upper[dy], m)
        lower[dy], upper[dy] = a - y, b - y
        plo, phi = head_pitch_range_over(a, b)
        # p is inside the range over [a, b] by construction: 0 stays admitted (up to rounding)
        lower[dp] = max(lower[dp], min(plo + m - p, 0.0))
        upper[dp] = min(upper[dp], max(phi - m - p, 0.0))


_YAW_ROWS = np.ascontiguousarray(_HEAD_YAW_ROWS, dtype=float)
_PITCH_MIN = np.ascontiguousarray(_HEAD_PITCH_MIN, dtype=float)
_PITCH_MAX = np.ascontiguousarray(_HEAD_PITCH_MAX, dtype=float)
_BREAKPOINTS = np.array(head_yaw_breakpoints(), dtype=float)


@njit(cache=True)
def _py_min(a, b):  # pragma: no cover - compiled
    return b if b < a else a  # Python's min(a, b)


@njit(cache=True)
def _py_max(a, b):  # pragma: no cover - compiled
    return b if b > a else a  # Python's max(a, b)


@njit(cache=True)
def _range(y, xp, fmin, fmax):  # pragma: no cover - compiled
    """``head_pitch_range`` of a float."""
    a = abs(y)
    return interp_one(a, xp, fmin), interp_one(a, xp, fmax)


@njit(cache=True)
def _walk(yaw, pitch, end, margin, xp, fmin, fmax, breakpoints):  # pragma: no cover - compiled
    """``legal_yaw_interval``'s walk from yaw toward ``end``, piece by piece."""
    direction = 1.0 if end > yaw else -1.0
    n = breakpoints.shape[0]
    start = yaw
    for k in range(n + 1):  # the breakpoints strictly between, nearest first, then end
        if k < n:
            b = breakpoints[k] if direction > 0 else breakpoints[n - 1 - k]
            if not ((b - yaw) * direction > 0 and (end - b) * direction > 0):
                continue
            stop = b
        else:
            stop = end
        lo, hi = _range(stop, xp, fmin, fmax)
        if lo + margin <= pitch <= hi - margin:
            start = stop
            continue
        lo0, hi0 = _range(start, xp, fmin, fmax)
        lo1, hi1 = lo, hi
        s = 1.0
        for side in range(2):
            f0, f1, sign = (hi0 - margin, hi1 - margin, 1.0) if side == 0 else (lo0 + margin, lo1 + margin, -1.0)
            g0, g1 = sign * (f0 - pitch), sign * (f1 - pitch)
            if g1 < 0 <= g0:
                s = _py_min(s, g0 / (g0 - g1))
        return start + s * (stop - start)
    return end


@njit(cache=True)
def _tighten_kernel(q, yaw_qpos, pitch_qpos, dy, dp, m, lower, upper, xp, fmin, fmax,
                    breakpoints):  # pragma: no cover - compiled
    """:meth:`HeadPitchBox.tighten_python` compiled, operation for operation."""
    y, p = q[yaw_qpos], q[pitch_qpos]
    lo, hi = _range(y, xp, fmin, fmax)
    if not lo + m <= p <= hi - m:  # outside already: keep yaw, do not pitch further out
        lower[dy] = 0.0
        upper[dy] = 0.0
        if p > hi - m:
            upper[dp] = _py_min(upper[dp], 0.0)
        else:
            lower[dp] = _py_max(lower[dp], 0.0)
        return
    a = _walk(y, p, y + lower[dy], m, xp, fmin, fmax, breakpoints)
    b = _walk(y, p, y + upper[dy], m, xp, fmin, fmax, breakpoints)
    lower[dy], upper[dy] = a - y, b - y
    plo, phi = _range(a, xp, fmin, fmax)
    lo_b, hi_b = _range(b, xp, fmin, fmax)
    plo, phi = _py_max(plo, lo_b), _py_min(phi, hi_b)
    for k in range(breakpoints.shape[0]):
        bp = breakpoints[k]
        if a < bp < b:
            lo_k, hi_k = _range(bp, xp, fmin, fmax)
            plo, phi = _py_max(plo, lo_k), _py_min(phi, hi_k)
    lower[dp] = _py_max(lower[dp], _py_min(plo + m - p, 0.0))
    upper[dp] = _py_min(upper[dp], _py_max(phi - m - p, 0.0))


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`_tighten_kernel` with the argument types
    :meth:`HeadPitchBox.tighten` passes (q (nq,), the bounds (nv,), float64; ints; a float)."""
    box = object.__new__(HeadPitchBox)
    box.yaw_qpos, box.pitch_qpos, box.yaw_dof, box.pitch_dof, box.margin = 0, 1, 0, 1, MARGIN_RAD
    box.tighten(np.zeros(2), np.full(2, -0.1), np.full(2, 0.1))
