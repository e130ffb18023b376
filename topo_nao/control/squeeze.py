"""The squeeze of a hold with contact: the depth by which the controller plans the holding
geoms into the partner, from the measured normal force, and how it yields.

In dynamic mode the controller plans from the servo targets, so a planned depth δ is the
position error the arm servos push with (force ≈ servo stiffness · δ / lever); the physics
stops the arm at the partner's surface. An integral law keeps the force inside its band:

    δ ← clip(δ + k (f* − f) dt, −δ_retreat, δ_max),   f* the middle of the band,

with f the frame's mean normal force (:class:`~topo_nao.observe.contact.StepContacts`), k
a quarter of the gain inside the band (settle, do not chase the middle) and
:data:`OVER_FORCE_GAIN` times it above. Below zero the targets sit off the partner's
surface, so a partner pressing into the arms moves them. The band's top comes down to the
force cap of the hold's yield (:mod:`topo_nao.control.hold_yield`), and an opening hold may
plan down to −:data:`OPEN_DEPTH_M`. Above the band the holder's arm servo targets also
move toward the targets that hold the measured arm against gravity (:func:`admittance`,
applied by the simulation, :mod:`topo_nao.sim.arm_admittance`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from topo_nao.control.hold_yield import BalanceReading, HoldYield, YieldState
from topo_nao.control.tasks import ContactApproach, HoldDepth

RETREAT_DEPTH_M = 0.005
"""How far [m] the regulator may plan the holding geoms *off* the partner's surface (a
planned depth below zero): a force above the band pulls the servo targets out until the
force is back inside it, so a partner moving into the arms is followed, not resisted."""

OPEN_DEPTH_M = 0.02
"""How far [m] an opening hold plans its holding geoms off the partner (the hold yields
fully: see :mod:`topo_nao.control.hold_yield`)."""

OVER_FORCE_GAIN = 5.0
"""Above the band the integral gain is this many times larger: the squeeze gives way
faster than it closes (an admittance on the contact normal)."""


def admittance(force: float, top: float) -> float:
    """The share β ∈ [0, 1] by which a holder's arm servo targets move this frame toward
    the targets that hold the measured arm joints against gravity, for the frame's mean
    normal force [N] and the band's top [N]: β = max(0, (f − f_top) / f). Above its band
    the hold stops pressing where the partner pushed the arm; it follows the partner
    instead of springing back against it. The servo error beyond gravity's is the force
    (f ∝ that error), and moving the targets by β of it scales it by 1 − β = f_top / f:
    the force comes back to the band's top, not below it (a larger share overshoots to
    under the band, the squeeze closes again, and the force alternates frame by frame)."""
    if force <= top:
        return 0.0
    return 1.0 if top <= 0.0 else (force - top) / force


class SqueezeRegulator:
    """Planned penetration depth [m] of a hold's contact geoms from the measured force.

    Args:
        force_band: (f_min, f_max) [N]; the regulator aims at their middle.
        max_depth: largest planned depth δ_max [m].
        gain: integral gain k_i [m/(N·s)].
        start: time [s] from which the hold closes (before it, δ = 0 and no contact is
            sought).
        retreat_depth: how far below zero δ may go [m] (:data:`RETREAT_DEPTH_M`).
    """

    def __init__(self, force_band: tuple[float, float], max_depth: float, gain: float, start: float,
                 retreat_depth: float = RETREAT_DEPTH_M):
        self.force_min, self.force_max = map(float, force_band)
        self.max_depth = float(max_depth)
        self.gain = float(gain)
        self.start = float(start)
        self.retreat_depth = float(retreat_depth)
        self.depth = 0.0

    @property
    def force_target(self) -> float:
        """f* [N], the middle of the band."""
        return 0.5 * (self.force_min + self.force_max)

    def active(self, t: float) -> bool:
        return t >= self.start - 1e-9

    def band(self, cap: float = math.inf) -> tuple[float, float]:
        """The band [N] under a force cap: (min(f_min, cap / 2), min(f_max, cap))."""
        return min(self.force_min, 0.5 * cap), min(self.force_max, cap)

    def update(self, t: float, force: float, dt: float, cap: float = math.inf, open_hold: bool = False) -> float:
        """Advance the integral law (the module's) by ``dt`` [s] with the measured ``force``
        [N] under a force ``cap`` [N] (:meth:`band`); ``open_hold``: δ may go down to
        −:data:`OPEN_DEPTH_M`. Returns δ [m]."""
        if not self.active(t):
            self.depth = 0.0
            return 0.0
        low, high = self.band(cap)
        error = 0.5 * (low + high) - float(force)
        if low <= force <= high:
            error *= 0.25  # inside the band: settle gently, do not chase the middle
        elif force > high:
            error *= OVER_FORCE_GAIN
        floor = -(OPEN_DEPTH_M if open_hold else self.retreat_depth)
        self.depth = float(np.clip(self.depth + self.gain * error * dt, floor, self.max_depth))
        return self.depth


class ContactHold(NamedTuple):
    """A hold with contact between two robots: the squeeze that sets its depth, the
    approach that plans its holding geoms into the partner, and its yield to the robots'
    balance (None: the hold ignores balance, ``controller.hold_yield: false``)."""

    squeeze: SqueezeRegulator
    approach: ContactApproach
    yielding: HoldYield | None = None


def hold_depths(holds: Mapping[tuple[str, str], ContactHold], t: float,
                forces: Mapping[tuple[str, str], float] | None, dt: float,
                balance: Mapping[str, BalanceReading] | None = None,
                ) -> tuple[dict[tuple[str, str], HoldDepth | None], dict[tuple[str, str], YieldState]]:
    """Each hold's depth this frame (robot pair → :class:`HoldDepth`, None before it
    closes) and its yield: its squeeze fed the measured normal force [N] between the pair
    over ``dt`` [s] under the cap of its yield, which reads ``balance`` (robot → reading)
    once the hold has closed. ``forces`` None (kinematic synthesis, no physics): the holds
    close until their geoms touch (δ = 0, no slack)."""
    depths, yields = {}, {}
    for key, hold in holds.items():
        state = YieldState()
        if hold.yielding is not None and forces is not None and balance and hold.squeeze.active(t):
            state = hold.yielding.update({r: balance[r] for r in key if r in balance}, forces.get(key, 0.0), dt)
        yields[key] = state
        depth = 0.0 if forces is None else hold.squeeze.update(t, forces.get(key, 0.0), dt, cap=state.force_cap_n,
                                                               open_hold=state.open)
        depths[key] = (hold.approach.depth(depth, touch_only=forces is None, yielding=state.level > 0.0)
                       if hold.squeeze.active(t) else None)
    return depths, yields
