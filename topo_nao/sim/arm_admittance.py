"""The arm admittance of contact holds in dynamic mode (docs/holding.md, "The squeeze"):
above a hold's force band, its holders' arm servo targets move toward the targets that
would hold the measured arm joints against gravity alone (q + τ_bias / k_p), so the hold
stops pressing where the partner pushed the arm, and the arm's own weight stays carried.

The share per frame is :func:`~topo_nao.control.squeeze.admittance` of the frame's mean
normal force [N] and the band's top (under the yield's force cap); the targets stay inside
the servos' ranges (a NAOqi export checks them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import mujoco
import numpy as np

from topo_nao.control.squeeze import ContactHold, admittance
from topo_nao.robots import index
from topo_nao.robots.nao_limits import NAO_ARM_JOINTS
from topo_nao.scenario import Scenario
from topo_nao.sim.drives import Servos


class ArmServos(NamedTuple):
    """The holders' controlled arm servos of one robot pair's contact hold.

    Attributes:
        actuators: actuator ids (k,). qposadr, dofadr: their joints' qpos and dof addresses
        (k,). robots: the robot of each (k,). stiffness: each servo's k_p [N m/rad] (its
        actuator's gain; inf where that is not a position servo's: no bias term).
    """

    actuators: np.ndarray
    qposadr: np.ndarray
    dofadr: np.ndarray
    robots: np.ndarray
    stiffness: np.ndarray


class ArmAdmittance:
    """The holders' arm servos of each contact hold of a scenario.

    Attributes:
        servos: per robot pair with a contact hold (in scene order), its :class:`ArmServos`.
    """

    def __init__(self, model: mujoco.MjModel, scenario: Scenario, servos: Servos):
        names = [r.name for r in scenario.robots]
        holders: dict[tuple[str, str], set[str]] = {}
        for p in scenario.pairs:
            if p.contact is not None:
                key = tuple(sorted((p.paths[0].robot, p.paths[1].robot), key=names.index))
                holders.setdefault(key, set()).add(p.paths[0].robot)
        joints = [index.split_scoped(model.joint(j).name) for j in model.actuator_trnid[:, 0]]
        self.ctrl_range = servos.ctrl_range
        self.servos: dict[tuple[str, str], ArmServos] = {}
        for key, robots in holders.items():
            acts = np.array([i for i, (robot, joint) in enumerate(joints) if robot in robots and joint in NAO_ARM_JOINTS
                             and servos.controlled[i]], dtype=np.int64)
            if len(acts):
                gain = model.actuator_gainprm[acts, 0]
                self.servos[key] = ArmServos(acts, servos.qposadr[acts], model.jnt_dofadr[model.actuator_trnid[acts, 0]],
                                             np.array([joints[i][0] for i in acts]), np.where(gain > 0.0, gain, np.inf))

    def comply(self, data: mujoco.MjData, t: float, holds: Mapping[tuple[str, str], ContactHold],
               forces: Mapping[tuple[str, str], float], yields: Mapping, owned: frozenset[str]) -> None:
        """Move the arm servo targets (``data.ctrl``) of each hold that is on at ``t`` [s]
        toward the targets that hold the measured joints against the bias forces
        (q + qfrc_bias / k_p) by the admittance of its frame's mean normal force
        (``forces``, robot pair → [N]) and its band's top under the yield's cap (``yields``,
        robot pair → YieldState); never the targets of the ``owned`` robots (a drive sets
        them, such as the frozen peer's after its freeze)."""
        ctrl, qpos, lo, hi = data.ctrl, data.qpos, self.ctrl_range[:, 0], self.ctrl_range[:, 1]
        for key, arm in self.servos.items():
            hold = holds[key]
            if not hold.squeeze.active(t):
                continue
            state = yields.get(key)
            top = hold.squeeze.band(state.force_cap_n if state is not None else math.inf)[1]
            beta = admittance(forces[key], top)
            if beta > 0.0:
                moving = np.array([r not in owned for r in arm.robots], dtype=bool)
                a = arm.actuators[moving]
                # toward the target that holds the measured pose against gravity (and the
                # other bias forces) alone: the servo error left is the contact's, not the arm's weight
                settled = qpos[arm.qposadr[moving]] + data.qfrc_bias[arm.dofadr[moving]] / arm.stiffness[moving]
                ctrl[a] = np.clip(ctrl[a] + beta * (settled - ctrl[a]), lo[a], hi[a])
