"""The arm admittance of a contact hold (sim.arm_admittance): above the band, the holder's
arm servo targets move toward the targets that hold the measured arm against gravity, so
that the servo error left is the contact's and the arm does not sag onto the partner."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from topo_nao.control.squeeze import admittance as share
from topo_nao.scenario.files import load_scenario
from topo_nao.sim.simulation import Simulation


def _arm_drift(model, data, steps: int, qpos_adr) -> float:
    """The largest change [rad] of the arm joints over ``steps`` physics steps from ``data``."""
    d = mujoco.MjData(model)
    mujoco.mj_copyData(d, model, data)
    start = d.qpos[qpos_adr].copy()
    drift = 0.0
    for _ in range(steps):
        mujoco.mj_step(model, d)
        drift = max(drift, float(np.abs(d.qpos[qpos_adr] - start).max()))
    return drift


def test_a_full_share_holds_the_measured_arm_where_it_is_and_the_measured_pose_alone_lets_it_sag():
    sim = Simulation(load_scenario("holding", {"recording": {"enabled": False}, "robots.b.x": 1.0}))
    model, data = sim.model, sim.data
    mujoco.mj_forward(model, data)  # the stand keyframe, at rest: qfrc_bias is the arms' gravity
    admittance = sim.arm_admittance
    (key, arm), = admittance.servos.items()
    acts, adr = arm.actuators, arm.qposadr
    hold = sim.controller.holds[key]
    t = hold.squeeze.start + 1.0
    force = 1e6  # far above the band: a share of 1 − top / f
    expected = data.qpos[adr] + data.qfrc_bias[arm.dofadr] / arm.stiffness
    before = data.ctrl[acts].copy()
    admittance.comply(data, t, sim.controller.holds, {key: force}, {}, frozenset())
    lo, hi = admittance.ctrl_range[acts, 0], admittance.ctrl_range[acts, 1]
    beta = share(force, hold.squeeze.band(math.inf)[1])
    np.testing.assert_allclose(data.ctrl[acts], np.clip(before + beta * (expected - before), lo, hi), atol=1e-12)
    assert np.abs(expected - data.qpos[adr]).max() > 5e-3  # gravity is a servo error of several mrad
    held = _arm_drift(model, data, 100, adr)
    data.ctrl[acts] = data.qpos[adr]  # the measured pose as the target: the arm's weight unbalanced
    sagged = _arm_drift(model, data, 100, adr)
    assert sagged > 5e-3 and held < 0.25 * sagged, (held, sagged)
