"""Holds with contact in the controller: the approach rows close each limb onto the partner, the
measured force feeds back into the planned depth (short runs of holding), and the neck
criterion tells a hold around the neck from one around the chest."""

from __future__ import annotations


import numpy as np
import pytest

from topo_nao.control.squeeze import RETREAT_DEPTH_M
from topo_nao.scenario import parse_scenario
from topo_nao.sim.simulation import Simulation

from scenario_data import holding_pair as _holding  # noqa: E402


@pytest.fixture(scope="module")
def holding_runs():
    """holding for 6 s with and without its contact block (the hold window is 4-6 s)."""
    out = {}
    for label, contact in (("contact", {"start": 3.0, "force": [0.5, 3.0]}), ("clearance", None)):
        sim = Simulation(parse_scenario(_holding(6.0, contact=contact), file="holding.yaml"))
        status, wall = sim.run()
        out[label] = (sim, sim.results(status, wall))
    return out


def test_hold_with_contact_touches_its_partner_and_the_clearance_hold_does_not(holding_runs):
    _, touching = holding_runs["contact"]
    _, hovering = holding_runs["clearance"]
    c, h = touching["contact"]["a-b"], hovering["contact"]["a-b"]
    assert c["fraction"] >= 0.8 and 0.3 <= c["mean_force_n"] <= 5.0 and touching["max_penetration_m"] < 0.003
    assert h["fraction"] == 0.0 and h["mean_force_n"] == 0.0  # the distance rows keep it 5 mm away
    crit = lambda m, k: m["criteria"][k]["passed"]  # noqa: E731
    assert crit(touching, "contact_fraction_min") and crit(touching, "contact_force_min")
    assert not crit(hovering, "contact_fraction_min") and not crit(hovering, "contact_force_min")
    assert touching["success"] and not hovering["success"]


def test_contact_force_feeds_back_into_the_planned_depth(holding_runs):
    """The squeeze regulator stays inside its range and the force inside (or near) its band:
    the planned depth is a few mm at most, not the 2 cm allowed."""
    sim, metrics = holding_runs["contact"]
    (key, hold), = sim.controller.holds.items()
    assert key == ("a", "b") and -RETREAT_DEPTH_M <= hold.squeeze.depth < 0.005
    assert metrics["contact"]["a-b"]["p95_force_n"] < 6.0


def test_a_squeeze_above_its_band_fails_the_force_criteria():
    """The control of the band criteria: holding asked to squeeze at 8-9 N (its criteria are
    those of its 4-5 N band: p95 of the per-frame means <= 6 N, their largest <= 10 N), with
    the yield off so that nothing caps it, keeps the hold but misses contact_p95_force_max."""
    data = _holding(6.0, contact={"start": 3.0, "force": [8.0, 9.0]})
    data["controller"] = {"hold_yield": False}
    sim = Simulation(parse_scenario(data, file="holding.yaml"))
    metrics = sim.results(*sim.run())
    contact, crit = metrics["contact"]["a-b"], metrics["criteria"]
    assert contact["p95_force_n"] > 6.0 and not crit["contact_p95_force_max"]["passed"]
    assert crit["writhe_error_max"]["passed"] and not metrics["success"]


def test_neck_criterion_rejects_a_hold_around_the_chest(holding_runs):
    """The trunk hold of `holding` is the neck hold's neighbouring behaviour: its wrists stay
    below b's shoulder line and its forearms 0.15 m or more from b's neck axis, so the
    neck_hold criterion fails on it (neck-hold itself passes it: test_runs)."""
    _, metrics = holding_runs["contact"]
    neck = metrics["pairs"][0]["neck"]
    assert neck["min_wrist_height_m"] < -0.05 and neck["max_forearm_radius_m"] > 0.15
    assert not neck["held"] and neck["held_fraction"] == 0.0
    from topo_nao.observe.criteria import evaluate_criteria as judge

    assert not judge({"neck_hold": True}, metrics, holding_runs["contact"][0].observer.summary())["neck_hold"]["passed"]


def test_contact_approach_relaxes_only_the_holding_pairs_and_closes_each_limb():
    """ContactApproach.adjust on a two-Nao scene, given the frame's depth δ: the holding pairs'
    clearance rows allow δ + slack of depth, every other pair keeps its row; one approach row per holder limb,
    its closest pair, asking for −δ (at most one step per frame)."""
    from topo_nao.robots.index import robot_geoms
    from topo_nao.scenario import RobotConfig
    from topo_nao.robots.scene import build_scene
    from topo_nao.control.tasks import ContactApproach

    model = build_scene([RobotConfig("a"), RobotConfig("b", x=0.17)])
    arms = {model.body(f"a/{b}").id for b in ("LForeArm", "LWrist", "RForeArm", "RWrist")}
    holding = [g for g in robot_geoms(model, "a") if model.geom_bodyid[g] in arms]
    other_a = next(g for g in robot_geoms(model, "a") if model.geom_bodyid[g] not in arms)
    left, right = (next(g for g in holding if model.body(model.geom_bodyid[g]).name == f"a/{s}ForeArm") for s in "LR")
    partner = robot_geoms(model, "b")[0]
    approach = ContactApproach(model, holding, max_depth=0.02, step=0.002, slack=0.002)
    pairs = np.array([[left, partner], [right, partner], [other_a, partner], [left, partner + 1]])
    distances = np.array([0.001, 0.010, 0.001, 0.003])  # sorted per limb: left's closest is row 0
    rows = np.arange(4)
    C = np.arange(4 * model.nv, dtype=float).reshape(4, model.nv)
    lower = np.minimum(0.005 - distances, 0.0)  # the clearance rows as RobotDistanceLimit sets them
    keep, before = approach.adjust(pairs, distances, rows, C, lower.copy(), None)  # before the hold closes
    assert keep.all() and not len(before.wanted)  # nothing changes
    new_lower = lower.copy()
    keep, (C_rows, wanted) = approach.adjust(pairs, distances, rows, C, new_lower, approach.depth(0.003))
    allowed = 0.003 + 0.002
    np.testing.assert_allclose(new_lower[[0, 1, 3]], np.minimum(-allowed - distances[[0, 1, 3]], 0.0))
    assert new_lower[2] == lower[2]  # a's other geom keeps its 5 mm clearance
    assert keep.tolist() == [False, False, True, False]  # holding pairs get no push-apart
    assert len(wanted) == 2  # one row per limb (left, right forearm chains), each its closest pair
    np.testing.assert_array_equal(C_rows[0], C[0])
    np.testing.assert_array_equal(C_rows[1], C[1])
    np.testing.assert_allclose(wanted, [-0.002, -0.002])  # −δ − d clipped to one 2 mm step


def test_a_clear_body_keeps_the_holding_geoms_at_its_clearance():
    """ContactApproach.adjust with ``clear`` and a ``clearance`` of 3 cm: a holding geom
    4 cm from the clear geom may approach it by 1 cm; one 1 cm from it must move the 2 cm
    out of it within the frame (not one 2 mm step: the partner's head moves up to 3 mm a
    frame toward the hand), or by one 2 mm step while the hold yields to a robot's balance;
    with no clearance (the robots' 5 mm), only the pair inside the 5 mm moves away, by one
    step. A pair kept clear gets no approach row."""
    from topo_nao.robots.index import robot_geoms
    from topo_nao.scenario import RobotConfig
    from topo_nao.robots.scene import build_scene
    from topo_nao.control.tasks import ContactApproach

    model = build_scene([RobotConfig("a"), RobotConfig("b", x=0.17)])
    left = model.geom("a/l_hand").id
    head = model.geom("b/head").id
    chest = model.geom("b/chest").id
    pairs = np.array([[left, head], [left, head], [left, chest]])
    distances = np.array([0.04, 0.01, 0.002])
    rows = np.arange(3)
    C = np.ones((3, model.nv))
    base = np.minimum(0.005 - distances, 0.0)
    for clearance, yielding, expected in ((0.03, False, [-0.01, 0.02]), (0.03, True, [-0.01, 0.002]),
                                          (0.0, False, [base[0], base[1]])):
        approach = ContactApproach(model, [left], max_depth=0.02, step=0.002, slack=0.002, clear=[head],
                                   clearance=clearance)
        lower = base.copy()
        keep, soft = approach.adjust(pairs, distances, rows, C, lower, approach.depth(0.0, yielding=yielding))
        np.testing.assert_allclose(lower[:2], expected)
        assert len(soft.wanted) == 1  # the chest pair's approach row only


def test_a_frame_whose_hold_yields_tells_the_clear_rows_so():
    """squeeze.hold_depths hands the yield to the distance rows: with both robots well
    inside their polygons the frame's HoldDepth is not yielding (a hand inside the head's
    clearance leaves it within the frame); with b at its edge because of the contact it is
    (the hand leaves by one step)."""
    from topo_nao.control.hold_yield import BalanceReading, HoldYield
    from topo_nao.control.squeeze import ContactHold, SqueezeRegulator, hold_depths
    from topo_nao.control.tasks import ContactApproach
    from topo_nao.robots.scene import build_scene
    from topo_nao.scenario import RobotConfig

    model = build_scene([RobotConfig("a"), RobotConfig("b", x=0.17)])
    hold = ContactHold(SqueezeRegulator((0.5, 3.0), 0.02, 0.002, start=0.0),
                       ContactApproach(model, [model.geom("a/l_hand").id], max_depth=0.02,
                                       clear=[model.geom("b/head").id], clearance=0.03),
                       HoldYield(yield_margin=0.025, open_margin=0.01))
    key = ("a", "b")

    def reading(margin, free):
        return BalanceReading(margin, free, free - margin, np.zeros(2), np.zeros(2))

    calm = {"a": reading(0.06, 0.06), "b": reading(0.05, 0.05)}
    depths, yields = hold_depths({key: hold}, 1.0, {key: 2.0}, 0.02, calm)
    assert yields[key].level == 0.0 and depths[key].yielding is False
    edge = {"a": reading(0.06, 0.06), "b": reading(0.015, 0.035)}  # the contact takes 20 mm of b's margin
    depths, yields = hold_depths({key: hold}, 1.02, {key: 2.0}, 0.02, edge)
    assert yields[key].level > 0.0 and depths[key].yielding is True


def test_pairs_kept_clear_are_ranked_by_their_distance_to_the_clearance():
    """With fewer rows than nearby pairs, RobotDistanceLimit keeps the pairs closest to their
    own bounds: the hand's pair with a clear geom (b's head), farther than its pair with b's
    nearest other geom, takes the one row once the clearance makes it the nearer to its bound
    (d − clearance < d' − 5 mm); with no clearance the nearest pair takes it."""
    import mujoco
    import mink
    from topo_nao.robots.index import robot_geoms
    from topo_nao.scenario import RobotConfig
    from topo_nao.robots.scene import build_scene
    from topo_nao.control.tasks import ContactApproach, RobotDistanceLimit

    model = build_scene([RobotConfig("a"), RobotConfig("b", x=0.17)])
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    head, hand = model.geom("b/head").id, model.geom("a/l_hand").id
    ft = np.zeros(6)
    dist = {g: mujoco.mj_geomDistance(model, data, hand, g, 1.0, ft) for g in robot_geoms(model, "b")}
    nearest = min(dist, key=dist.get)
    assert nearest != head and dist[head] > dist[nearest]
    clearance = dist[head] - dist[nearest] + 0.005 + 0.001
    for clear_by, picked in ((clearance, head), (0.0, nearest)):
        approach = ContactApproach(model, [hand], max_depth=0.02, clear=[head], clearance=clear_by)
        limit = RobotDistanceLimit(model, [hand], list(dist), num_rows=1, moving=(True, False), min_distance=0.005,
                                   detection_distance=max(dist.values()) + 0.01, hold=approach)
        cfg = mink.Configuration(model)
        cfg.update(data.qpos.copy())
        C, lower, upper = np.zeros((1, model.nv)), np.zeros(1), np.zeros(1)
        limit.fill_clearance_rows(cfg, 0.02, C, lower, upper)
        assert limit.pairs[limit._selected[0]].tolist() == [hand, picked]


@pytest.mark.parametrize("speed, control_dt, step", [(None, 0.02, 0.002), (0.2, 0.02, 0.004), (0.2, 0.01, 0.002)])
def test_the_approach_closes_at_most_approach_speed_times_control_dt_a_frame(speed, control_dt, step):
    """contact.approach_speed [m/s] (default 0.1) times the control period is the largest
    approach a frame of each limb's approach row (and a clear body's move-away)."""
    contact = {"start": 3.0, "force": [4.0, 5.0]} | ({} if speed is None else {"approach_speed": speed})
    data = _holding(1.0, contact=contact) | {"control_dt": control_dt}
    sim = Simulation(parse_scenario(data, file="holding.yaml"))
    assert sim.controller.holds[("a", "b")].approach.step == step


def test_a_neck_hold_s_approach_rows_ask_at_most_the_step():
    """neck-hold (approach_speed 0.2 m/s) on the frame its hold closes: each limb's row onto
    b's head asks a change of its distance within ±4 mm, and the limbs still 4 mm or more
    from the head are asked the whole 4 mm."""
    import yaml as _yaml
    from topo_nao.scenario import builtin_scenarios

    data = _yaml.safe_load(builtin_scenarios()["neck-hold"].read_text())
    data.update(duration=8.04, recording={"enabled": False})
    sim = Simulation(parse_scenario(data, file="neck-hold.yaml"))
    while sim.time < 8.02 - 1e-9:  # the frame at 8 s closed the hold
        sim.step()
    approach = sim.controller.holds[("a", "b")].approach
    assert approach.step == pytest.approx(0.004, abs=1e-15)
    rows = approach.approach_onto(sim.data, (True, False), sim.hold_depths[("a", "b")])
    assert len(rows.wanted) == 2 and np.all(np.abs(rows.wanted) <= 0.004 + 1e-15)
    wanted = rows.wanted
    far = wanted[wanted <= -0.004 + 1e-15]
    assert len(far) >= 1  # a forearm still closing at full speed when the hold closes


@pytest.mark.slow
def test_a_force_band_beyond_the_squeezes_depth_is_named_as_what_limited_the_hold(holding_runs):
    """A band the squeeze cannot reach within contact.max_depth (15-20 N) misses its force
    criterion, and the warning says the squeeze sat at its full depth (before, it named only
    an elbow at its range); the control, the built-in's band, does not."""
    data = _holding(6.0, contact={"start": 3.0, "force": [15.0, 20.0]})
    data["success"]["contact_force_min"] = 15.0
    sim = Simulation(parse_scenario(data, file="holding.yaml"))
    status, wall = sim.run()
    metrics = sim.results(status, wall)
    assert not metrics["criteria"]["contact_force_min"]["passed"]
    assert metrics["robots"]["a"]["reach_limits"]["squeeze_at_max_depth"] >= 0.5
    assert any("its squeeze at contact.max_depth" in w for w in metrics["warnings"]), metrics["warnings"]
    _, control = holding_runs["contact"]
    assert control["robots"]["a"]["reach_limits"]["squeeze_at_max_depth"] < 0.2
