"""Holds with contact: the normal force between two robots and the squeeze that keeps it.

A hold is more than a pose near the partner: after the wrap, the holder closes its arms
onto the partner and keeps a bounded squeeze. Two pieces, both free of the QP:

- :class:`ContactForceMeter` reads MuJoCo's contacts (``mj_contactForce``) and sums the
  normal force [N] between the geoms of two robots.
- :class:`SqueezeRegulator` turns that measured force into the *depth* [m] by which the
  controller plans the holding geoms into the partner. In dynamic mode the controller
  plans from the servo targets, so a planned depth δ is the position error the arm servos
  push with (force ≈ servo stiffness · δ / lever); the physics stops the arm at the
  partner's surface. An integral law keeps the force inside its band:
  δ ← clip(δ + k_i (f* − f) dt, 0, δ_max), f* the middle of the band.
"""

from __future__ import annotations

import mujoco
import numpy as np


class ContactForceMeter:
    """Total normal contact force [N] between two sets of geoms (two robots' geoms).

    Args:
        model: the scene's MjModel. geoms1, geoms2: geom ids of each side.
    """

    def __init__(self, model: mujoco.MjModel, geoms1, geoms2):
        self.model = model
        self._side = np.zeros(model.ngeom, dtype=np.int8)
        self._side[np.asarray(geoms1, dtype=np.int64)] = 1
        self._side[np.asarray(geoms2, dtype=np.int64)] = 2
        self._force = np.zeros(6)

    def measure(self, data: mujoco.MjData) -> tuple[int, float]:
        """(number of contacts between the two sides, their total normal force [N] ≥ 0).

        Needs the contacts of the current state (after mj_step or mj_collision)."""
        n = data.ncon
        if n == 0:
            return 0, 0.0
        s1 = self._side[data.contact.geom1[:n]]
        s2 = self._side[data.contact.geom2[:n]]
        between = np.flatnonzero((s1 * s2) == 2)  # one geom on each side (1·2)
        total = 0.0
        for i in between.tolist():
            mujoco.mj_contactForce(self.model, data, i, self._force)
            total += max(0.0, float(self._force[0]))  # contact frame: x is the normal
        return len(between), total


class SqueezeRegulator:
    """Planned penetration depth [m] of a hold's contact geoms from the measured force.

    Args:
        force_band: (f_min, f_max) [N]; the regulator aims at their middle.
        max_depth: largest planned depth δ_max [m].
        gain: integral gain k_i [m/(N·s)].
        start: time [s] from which the hold closes (before it, δ = 0 and no contact is
            sought).
    """

    def __init__(self, force_band: tuple[float, float], max_depth: float, gain: float, start: float):
        self.force_min, self.force_max = map(float, force_band)
        self.max_depth = float(max_depth)
        self.gain = float(gain)
        self.start = float(start)
        self.depth = 0.0

    @property
    def force_target(self) -> float:
        """f* [N], the middle of the band."""
        return 0.5 * (self.force_min + self.force_max)

    def active(self, t: float) -> bool:
        return t >= self.start - 1e-9

    def update(self, t: float, force: float, dt: float) -> float:
        """Advance the integral law by ``dt`` [s] with the measured ``force`` [N]; returns δ [m]."""
        if not self.active(t):
            self.depth = 0.0
            return 0.0
        error = self.force_target - float(force)
        if self.force_min <= force <= self.force_max:
            error *= 0.25  # inside the band: settle gently, do not chase the middle
        self.depth = float(np.clip(self.depth + self.gain * error * dt, 0.0, self.max_depth))
        return self.depth
