"""The yield of a contact hold to the balance of both its robots (docs/holding.md).

A squeeze is a horizontal force at chest height, and at a Nao's chest 10 N moves the ZMP
about 7 cm — its whole margin. Each control frame the hold reads, for each of its Naos,
:class:`BalanceReading` (measured by :class:`~topo_nao.observe.meters.HoldBalance`): the
margin of its ZMP to its support polygon, and the margin it would have without the
partner's contact; ``harm = free margin − margin`` is what the contact takes (negative:
the contact helps, as a hold that anchors a pushed holder does). :class:`HoldYield` turns
those readings into the hold's :class:`YieldState`:

- a level y ∈ [0, 1] that rises as a robot's margin falls from ``yield_margin`` to
  ``open_margin``, weighted by how much of it the contact takes (full from
  :data:`SHIFT_REFERENCE_M`): a partner near its edge by its own motion is no reason to
  let go, nor is one the contact holds up (a partner leaning on the arms);
- a force cap, the largest normal force that keeps each robot the contact harms
  ``yield_margin`` inside its polygon (the shift grows with the force, so
  cap = f · (free margin − yield_margin) / harm), recovering at :data:`CAP_RECOVERY_N_PER_S`;
- open: a harmed robot at or below ``open_margin``.

The controller lets the writhe target follow the measured writhe by the level (the hold's
writhe gain times 1 − y), lowers the squeeze's band to the cap, and opens the hold (the
planned depth below zero) when asked (:mod:`topo_nao.control.squeeze`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

YIELD_RELEASE_S = 0.5
"""Time constant [s] with which the yield level falls back once the margins recover (it
rises at once): the hold does not chase again on the first frame the partner is steady."""

HARM_TOLERANCE_M = 0.002
"""A contact that takes less than this [m] of a robot's ZMP margin does not cap the squeeze
(the estimate's noise)."""

SHIFT_REFERENCE_M = 0.005
"""A contact that takes this much [m] of a robot's ZMP margin (or more) counts fully toward
the yield: a robot near its edge by its own motion, the contact taking a millimetre of it,
is no reason to stop holding."""

MIN_FORCE_N = 0.3
"""Below this normal force [N] the contact's share of the margin is not estimated."""

CAP_RECOVERY_N_PER_S = 2.0
"""How fast [N/s] the force cap rises again once no robot is harmed: the hold closes in
again gently."""


@dataclass(frozen=True)
class BalanceReading:
    """One robot's balance in one frame.

    Attributes:
        margin_m: signed distance [m] of its ZMP (the frame's centre of pressure) to the
            edge of its support polygon, positive inside; −inf without floor contact.
        free_margin_m: the same for the ZMP it would have without the partner's contact.
        harm_m: ``free_margin_m − margin_m``: the margin the contact takes (< 0: it helps).
        zmp, free_zmp: the two points (2,) [m] (NaN without floor contact).
    """

    margin_m: float
    free_margin_m: float
    harm_m: float
    zmp: np.ndarray
    free_zmp: np.ndarray


@dataclass(frozen=True)
class YieldState:
    """What a hold's yield asks this frame.

    Attributes:
        level: y ∈ [0, 1] (0: hold as planned; 1: the writhe target follows the measured one).
        force_cap_n: the largest normal force [N] the harmed robots' margins allow (inf: no cap).
        open: open the hold (the planned depth below zero).
        limiting: the robot whose margin sets the level ("" at level 0).
    """

    level: float = 0.0
    force_cap_n: float = math.inf
    open: bool = False
    limiting: str = ""


class HoldYield:
    """The yield of one contact hold between two robots, from their balance readings.

    Args:
        yield_margin: ZMP margin [m] below which the hold yields.
        open_margin: ZMP margin [m] at which it yields fully (and opens, if the contact
            harms that robot).
    """

    def __init__(self, yield_margin: float, open_margin: float):
        self.yield_margin = float(yield_margin)
        self.open_margin = float(open_margin)
        self.level = 0.0
        self.cap = math.inf
        self.state = YieldState()

    def update(self, readings: Mapping[str, BalanceReading], force_n: float, dt: float) -> YieldState:
        """Advance one frame of ``dt`` [s] with the hold's robots' readings and the frame's
        mean normal force [N]: the level rises at once and falls back with the time
        constant :data:`YIELD_RELEASE_S`; the cap drops at once and rises at
        :data:`CAP_RECOVERY_N_PER_S`."""
        span = max(self.yield_margin - self.open_margin, 1e-6)
        wanted, limiting, cap, opening = 0.0, "", math.inf, False
        for name, r in readings.items():
            # only a contact that takes a robot's margin raises the level: one that holds a
            # robot up (harm < 0, a partner leaning on the arms) is no reason to let go of it
            level = min(1.0, max(0.0, (self.yield_margin - r.margin_m) / span))
            level *= min(1.0, max(0.0, r.harm_m) / SHIFT_REFERENCE_M)
            if level > wanted:
                wanted, limiting = level, name
            if r.harm_m > HARM_TOLERANCE_M and r.margin_m < self.yield_margin and force_n > MIN_FORCE_N:
                cap = min(cap, max(0.0, force_n * (r.free_margin_m - self.yield_margin) / r.harm_m))
                opening |= r.margin_m <= self.open_margin
        self.level = max(wanted, self.level * math.exp(-dt / YIELD_RELEASE_S))
        self.cap = min(cap, self.cap + CAP_RECOVERY_N_PER_S * dt)
        self.state = YieldState(self.level, self.cap, opening, limiting if self.level > 0 else "")
        return self.state
