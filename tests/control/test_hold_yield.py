"""The yield of a contact hold to both robots' balance (control.hold_yield) on known
readings, and the balance reading itself (observe.meters.HoldBalance): the ZMP a robot
would have without its partner's contact, from the measured contact wrench."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from topo_nao.control.hold_yield import (CAP_RECOVERY_N_PER_S, YIELD_RELEASE_S, BalanceReading, HoldYield)
from topo_nao.control.tasks import GRAVITY
from topo_nao.observe.contact import FloorSupport, PairContact
from topo_nao.observe.meters import HoldBalance

DT = 0.02


def _reading(margin: float, free: float) -> BalanceReading:
    return BalanceReading(margin, free, free - margin, np.zeros(2), np.zeros(2))


def test_a_partner_at_its_edge_by_its_own_motion_is_no_reason_to_yield():
    law = HoldYield(yield_margin=0.025, open_margin=0.01)
    state = law.update({"b": _reading(0.005, 0.005)}, force_n=2.0, dt=DT)  # the contact takes nothing
    assert state.level == 0.0 and state.force_cap_n == math.inf and not state.open


def test_a_contact_that_takes_the_margin_is_capped_to_what_the_margin_allows():
    law = HoldYield(yield_margin=0.025, open_margin=0.01)
    state = law.update({"a": _reading(0.06, 0.06), "b": _reading(0.020, 0.035)}, force_n=3.0, dt=DT)
    # b: 15 mm of its margin is the contact's; the shift is proportional to the force, so
    # 3 N · (35 − 25) / 15 = 2 N keep b 25 mm inside; level (25 − 20) / 15, the shift ≥ 5 mm
    assert state.force_cap_n == pytest.approx(2.0)
    assert state.level == pytest.approx(5 / 15) and state.limiting == "b" and not state.open
    state = law.update({"b": _reading(0.008, 0.020)}, force_n=3.0, dt=DT)  # at the open margin
    assert state.force_cap_n == 0.0 and state.level == 1.0 and state.open


def test_a_robot_the_contact_holds_up_is_not_let_go():
    """A pushed holder whose hold anchors it, or a partner leaning on the arms: the contact
    helps (harm < 0) a robot that would be at its edge without it. Nothing caps the squeeze
    and the level stays 0: the hold keeps holding it up. Only the margin the contact takes
    counts: the same robot with the contact taking 10 mm of it yields."""
    law = HoldYield(yield_margin=0.025, open_margin=0.01)
    state = law.update({"a": _reading(0.012, 0.002)}, force_n=4.5, dt=DT)
    assert state.force_cap_n == math.inf and state.level == 0.0 and not state.open
    state = law.update({"a": _reading(0.012, 0.022)}, force_n=4.5, dt=DT)
    assert state.level == pytest.approx(13 / 15) and state.force_cap_n < 4.5


def test_the_level_falls_back_slowly_and_the_cap_rises_slowly():
    law = HoldYield(yield_margin=0.025, open_margin=0.01)
    law.update({"b": _reading(0.005, 0.020)}, force_n=3.0, dt=DT)
    calm = {"b": _reading(0.06, 0.06)}
    levels, caps = [], []
    for _ in range(25):  # 0.5 s of calm
        state = law.update(calm, force_n=1.0, dt=DT)
        levels.append(state.level)
        caps.append(state.force_cap_n)
    assert levels[-1] == pytest.approx(math.exp(-25 * DT / YIELD_RELEASE_S))
    assert caps[-1] == pytest.approx(25 * DT * CAP_RECOVERY_N_PER_S) and np.all(np.diff(caps) > 0)


def test_the_free_zmp_is_the_measured_one_without_the_contact_wrench():
    """A horizontal push f_x on b at height h, measured at b's ZMP p with R_z = m g, moved
    b's ZMP by h f_x / (m g): the reading's free ZMP takes it back; a gets the opposite."""
    from topo_nao.robots.scene import build_scene, initial_state
    from topo_nao.scenario import RobotConfig

    robots = [RobotConfig("a"), RobotConfig("b", x=0.17, controlled=False)]
    model = build_scene(robots)
    data = mujoco.MjData(model)
    data.qpos[:], _ = initial_state(model, robots, {"a": "stand", "b": "stand"})
    mujoco.mj_forward(model, data)
    soles = {r: [model.geom(f"{r}/{g}").id for g in ("l_sole", "r_sole")] for r in "ab"}
    meter = HoldBalance(model, {r: (model.body(f"{r}/torso").id, soles[r]) for r in "ab"})
    mg = {r: meter.mass[r] * GRAVITY for r in "ab"}
    fx, h = 3.0, 0.35
    point = np.array([0.1, 0.0, h])
    force = np.array([fx, 0.0, 0.0])  # on b (the pair's second robot)
    contact = PairContact(1, fx, fx, force, np.cross(point, force))
    feet = {r: data.geom_xpos[soles[r], :2].mean(axis=0) for r in "ab"}
    floor = {r: FloorSupport(mg[r], feet[r] + np.array([(1 if r == "b" else -1) * h * fx / mg[r], 0.0])) for r in "ab"}
    readings = meter.read(data, floor, {("a", "b"): contact})
    for r in "ab":
        np.testing.assert_allclose(readings[r].free_zmp, feet[r], atol=1e-12)
    # both ZMPs left the middle of their feet, b's toward its toes, a's toward its heels:
    # the contact took margin from both, 2.1 cm's worth (h f_x / (m g))
    for r in "ab":
        assert readings[r].harm_m == pytest.approx(h * fx / mg[r], abs=1e-9)
