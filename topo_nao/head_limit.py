"""The Nao V3.3's HeadYaw-dependent HeadPitch limit, as a tightening of the QP's box bounds.

The head shell hits the shoulders, so HeadPitch's range depends on HeadYaw
(`topo_nao.nao_limits.HEAD_PITCH_LIMITS_DEG`): piecewise linear in |HeadYaw|, with slopes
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

from topo_nao.nao_limits import head_pitch_range, head_pitch_range_over, head_yaw_breakpoints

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
        yaw, pitch = model.joint(f"{robot}/HeadYaw"), model.joint(f"{robot}/HeadPitch")
        self.robot = robot
        self.yaw_qpos, self.pitch_qpos = int(yaw.qposadr[0]), int(pitch.qposadr[0])
        self.yaw_dof, self.pitch_dof = int(yaw.dofadr[0]), int(pitch.dofadr[0])
        self.margin = float(margin)

    def tighten(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Narrow ``lower``/``upper`` (nv,) [rad], the bounds on Δq, in place, at
        configuration ``q`` (nq,)."""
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
