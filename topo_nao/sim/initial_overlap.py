"""Robots placed inside each other at the start: an invalid placement, found before a run
and said with the distance that clears it."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from topo_nao.errors import ScenarioError
from topo_nao.observe.penetration import PenetrationMeter

INITIAL_OVERLAP_M = 0.001
"""Robots overlapping by more than this [m] at the start are rejected as invalid input."""


def check_initial_overlap(model: mujoco.MjModel, data: mujoco.MjData, pairs: Sequence[tuple[str, str]],
                          file: str, placed: set[str] = frozenset(), where: str = "") -> None:
    """Robots that start inside each other are an invalid placement, not a run to judge.
    The line says how far apart their roots must be to clear it (:func:`clearing_distance`;
    for a robot of ``placed``, the one placed with ``robots.<r>.place``, its ``distance``);
    its field paths start with ``where`` (``variants.<name>.`` for a variant's scene).

    Raises:
        ScenarioError: naming the scenario file, the robots, the geoms and the depth.
    """
    problems = []
    for a, b in pairs:
        dist, pair = PenetrationMeter(model, a, b).closest_pair(data)
        if -dist > INITIAL_OVERLAP_M:
            g1, g2 = (model.geom(g).name for g in pair)
            ref, moved = (b, a) if a in placed and b not in placed else (a, b)
            now, clear = clearing_distance(model, data, ref, moved)
            hint = (f"{where}robots.{moved}.place.distance: {clear:.3f} or more clears it" if moved in placed else
                    f"{moved}'s root {clear:.3f} m or more from {ref}'s (now {now:.3f} m, along the line between "
                    "them) clears it")
            problems.append(f"{file}: {where}robots: {a} and {b} overlap by {-dist * 1e3:.1f} mm at the start "
                            f"({g1} and {g2} intersect); place them further apart: {hint}")
    if problems:
        raise ScenarioError(problems)


def _root_qposadr(model: mujoco.MjModel, robot: str) -> int:
    free = [j for j in range(model.njnt)
            if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE) and model.joint(j).name.startswith(robot + "/")]
    return int(model.jnt_qposadr[free[0]])


def clearing_distance(model: mujoco.MjModel, data: mujoco.MjData, ref: str, moved: str) -> tuple[float, float]:
    """(root distance now, smallest root distance that clears the overlap) [m], both in the
    ground plane: ``moved`` slid away from ``ref`` along the line between their roots
    (headings kept) until their closest geoms are no more than INITIAL_OVERLAP_M inside
    each other, to the millimetre (bisection on a copy of the state)."""
    probe = mujoco.MjData(model)
    probe.qpos[:] = data.qpos
    meter = PenetrationMeter(model, ref, moved)
    ra, rb = _root_qposadr(model, ref), _root_qposadr(model, moved)
    origin = probe.qpos[ra:ra + 2].copy()
    offset = probe.qpos[rb:rb + 2] - origin
    now = float(np.hypot(*offset))
    unit = offset / now if now > 1e-9 else np.array([1.0, 0.0])

    def clears(distance: float) -> bool:
        probe.qpos[rb:rb + 2] = origin + distance * unit
        mujoco.mj_kinematics(model, probe)
        return -meter.closest_pair(probe)[0] <= INITIAL_OVERLAP_M

    low, high = now, now + 0.05
    while not clears(high) and high < now + 5.0:
        low, high = high, high + 2 * (high - low)
    for _ in range(30):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if clears(mid) else (mid, high)
    clear = math.ceil(high * 1000) / 1000
    while not clears(clear) and clear < now + 5.0:
        clear += 0.001
    return now, clear
