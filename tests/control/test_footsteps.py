"""The pure parts of scripted footsteps (topo_nao/control/footsteps.py): the step timeline
and its problems, the min-jerk and swing profiles, the load share, and the static gravity
torques checked against MuJoCo (qfrc_bias at rest, and a finite difference of the potential
energy for the joints that carry the body from the stance foot); and the two controller
switches the footsteps use: per-foot row gains, the support polygon on one sole."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from topo_nao.control import footsteps as fs
from topo_nao.control.tasks import SupportPolygonLimit, support_polygon
from topo_nao.robots import index
from topo_nao.robots.nao_limits import NAO_LEG_JOINTS
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.scenario import RobotConfig

TWO = [fs.Step("right", 0.02), fs.Step("left", 0.02)]


def test_min_jerk_runs_from_0_to_1_with_flat_ends():
    assert fs.min_jerk(-1.0) == 0.0 and fs.min_jerk(0.0) == 0.0 and fs.min_jerk(1.0) == 1.0 and fs.min_jerk(2.0) == 1.0
    assert fs.min_jerk(0.5) == pytest.approx(0.5)
    h = 1e-5
    for s in (0.0, 1.0):
        assert abs(fs.min_jerk(s + h) - fs.min_jerk(s - h)) / (2 * h) < 1e-6  # no velocity at the ends
    assert all(fs.min_jerk(a) < fs.min_jerk(a + 0.01) for a in np.linspace(0.0, 0.98, 50))


def test_two_steps_make_the_prototypes_timeline_and_hand_back_at_9_s():
    phases = fs.timeline(TWO)
    kinds = [(p.kind, p.swing) for p in phases if p.kind != "lead"]
    assert kinds == [("shift", "right"), ("settle", "right"), ("lift", "right"), ("forward", "right"),
                     ("hold", "right"), ("down", "right"), ("load", "right"),
                     ("shift", "left"), ("settle", "left"), ("lift", "left"), ("forward", "left"),
                     ("hold", "left"), ("down", "left"), ("load", "left"),
                     ("center", None), ("stand", None), ("release", None)]
    at = {(p.kind, p.step): (round(p.t0, 6), round(p.t1, 6)) for p in phases}
    assert at[("shift", 0)] == (0.2, 1.2) and at[("lift", 0)] == (1.5, 1.8) and at[("down", 0)] == (2.4, 2.9)
    assert at[("shift", 1)] == (3.2, 5.2) and at[("lift", 1)] == (5.5, 5.8) and at[("load", 1)] == (6.9, 7.2)
    assert phases[-1].kind == "release" and phases[-1].t1 == pytest.approx(9.0)
    assert [p.stance for p in phases if p.kind == "lift"] == ["left", "right"]
    assert fs.phase_at(phases, 0.1) is None and fs.phase_at(phases, 1.6).kind == "lift"
    assert fs.phase_at(phases, 9.0) is None
    assert fs.fade_in(phases, 0.2) == 0.0 and fs.fade_in(phases, 0.3) == pytest.approx(0.5) and fs.fade_in(phases, 1.0) == 1.0


def test_a_later_start_begins_a_new_sequence_and_one_equal_to_the_end_steps_on():
    on = fs.step_starts([fs.Step("right", 0.02, start=1.0), fs.Step("left", 0.02, start=4.0)])
    assert on == [(1.0, True), (4.0, False)]
    later = fs.step_starts([fs.Step("right", 0.02), fs.Step("left", 0.02, start=6.0)])
    assert later == [(0.2, True), (6.0, True)]
    kinds = [p.kind for p in fs.timeline([fs.Step("right", 0.02), fs.Step("left", 0.02, start=6.0)])]
    assert kinds.count("lead") == 2 and kinds.count("release") == 2


def test_the_timeline_problems_name_the_step_and_what_to_give():
    assert fs.timeline_problems(TWO, 9.0) == []
    (k, field, message), = fs.timeline_problems(TWO, 8.9)
    assert (k, field) == (1, None) and "hands back at 9 s" in message and "at least 9" in message
    (k, field, message), = fs.timeline_problems([fs.Step("right", 0.02), fs.Step("left", 0.02, start=2.0)], 20)
    assert (k, field) == (1, "start") and "before steps[0] ends (3.2 s)" in message
    (k, field, message), = fs.timeline_problems([fs.Step("right", 0.02), fs.Step("left", 0.02, start=4.0)], 20)
    assert (k, field) == (1, "start") and "until 5 s" in message


def test_the_swing_foot_lifts_moves_on_and_ends_below_the_floor():
    phases = {p.kind: p for p in fs.timeline(TWO[:1])}
    lift, fwd, hold, down = (phases[k] for k in ("lift", "forward", "hold", "down"))
    assert fs.swing_offset(lift, lift.t0, 0.02, 0.012) == (0.0, 0.0)
    assert fs.swing_offset(lift, lift.t1, 0.02, 0.012) == (0.0, 0.012)
    assert fs.swing_offset(fwd, fwd.t1, 0.02, 0.012) == (0.02, 0.012)
    assert fs.swing_offset(hold, hold.t0, 0.02, 0.012) == (0.02, 0.012)
    f, z = fs.swing_offset(down, down.t1, 0.02, 0.012)
    assert f == 0.02 and z == pytest.approx(-fs.PRESS_M)
    lateral, crouch = fs.com_progress(phases["shift"], phases["shift"].t1)
    assert lateral == 1.0 and crouch == 1.0
    assert fs.com_progress(phases["center"], phases["center"].t1) == (1.0, 0.0)


def test_the_load_share_follows_the_com_between_the_soles():
    left, right = np.array([0.03, 0.05]), np.array([0.05, -0.05])
    assert fs.load_share(0.5 * (left + right), left, right) == pytest.approx(0.5)
    assert fs.load_share(left, left, right) == pytest.approx(1.0)
    assert fs.load_share(right + [0.0, -0.1], left, right) == 0.0  # clipped
    assert fs.load_share(np.zeros(2), left, left) == 0.5


@pytest.fixture(scope="module")
def nao():
    robots = [RobotConfig("a")]
    model = build_scene(robots)
    q0, _ = initial_state(model, robots, {"a": "stand"})
    q0 = q0.copy()
    for name, value in (("LHipRoll", 0.1), ("RKneePitch", 0.4), ("LAnklePitch", -0.2), ("RHipPitch", -0.3)):
        q0[index.qpos_address(model, "a", name)] = value  # a pose off the keyframe
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    joints = np.array([index.joint_id(model, "a", j) for j in sorted(NAO_LEG_JOINTS)])
    in_subtree = np.zeros((len(joints), model.nbody), dtype=bool)
    for k, j in enumerate(joints):
        top = int(model.jnt_bodyid[j])
        for b in range(1, model.nbody):
            x = b
            while x not in (0, top):
                x = int(model.body_parentid[x])
            in_subtree[k, b] = x == top
    return model, data, joints, in_subtree


def _torques(model, data, joints, in_subtree, on_chain):
    return fs.gravity_torques(data.xipos, model.body_mass, data.xanchor[joints], data.xaxis[joints], in_subtree,
                              on_chain, model.opt.gravity)


def test_the_swing_side_gravity_torques_are_mujocos_bias_forces_at_rest(nao):
    model, data, joints, in_subtree = nao
    tau = _torques(model, data, joints, in_subtree, np.zeros(len(joints), dtype=bool))
    bias = data.qfrc_bias[model.jnt_dofadr[joints]]  # qvel = 0: gravity alone
    assert np.abs(bias).max() > 0.05
    np.testing.assert_allclose(tau, bias, atol=1e-9)


def test_the_stance_chain_torques_are_the_potential_energys_slope_with_the_foot_fixed(nao):
    """A joint between the stance foot and the torso holds the rest of the body: turning the
    body outside its subtree by φ about its axis (the foot still) changes the potential energy
    V(φ); the torque the joint must give is −dV/dφ, here by central differences."""
    model, data, joints, in_subtree = nao
    tau = _torques(model, data, joints, in_subtree, np.ones(len(joints), dtype=bool))
    g = model.opt.gravity
    h = 1e-6
    for k, j in enumerate(joints):
        rest = ~in_subtree[k]
        rest[0] = False  # the world body
        p, a = data.xanchor[j], data.xaxis[j]

        def energy(phi):
            c = data.xipos[rest] - p
            rotated = c * np.cos(phi) + np.cross(a, c) * np.sin(phi) + np.outer(c @ a, a) * (1 - np.cos(phi))
            return float(-(model.body_mass[rest] * ((rotated + p) @ g)).sum())

        slope = (energy(h) - energy(-h)) / (2 * h)
        assert tau[k] == pytest.approx(-slope, abs=1e-6)
    assert np.abs(tau).max() > 0.5  # the body's weight is carried through the stance leg


def test_a_foot_gain_feeds_its_error_back_and_none_drops_its_rows(setup):
    model, q0, controller = setup
    eq, cfg = controller.equalities, controller.configuration
    cfg.update(q0)
    left, right = eq.feet_tasks[0], eq.feet_tasks[1]
    A0, b0 = eq.rows(model, cfg, feet_feedback=True)
    try:
        eq.foot_gains = {id(left): 0.2, id(right): None}
        A, b = eq.rows(model, cfg, feet_feedback=True)
    finally:
        eq.foot_gains = None
    np.testing.assert_array_equal(A[:6], A0[:6])
    np.testing.assert_allclose(b[:6], 0.2 * b0[:6])
    assert not A[6:12].any() and not b[6:12].any()
    np.testing.assert_array_equal(A[12:], A0[12:])


def test_the_support_polygon_can_be_one_sole(setup):
    model, q0, controller = setup
    limit = next(l for l in controller.inequalities.balance_limits if isinstance(l, SupportPolygonLimit))
    both, margin = list(limit.sole_geoms), limit.margin
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    cfg = controller.configuration
    cfg.update(q0)
    first, end = limit.column_range(model.nv)
    C, lo, up = (np.zeros((8, end - first)), np.zeros(8), np.zeros(8))
    try:
        limit.set_soles([both[0], both[0]], 0.02)
        limit.fill_rows(cfg, 0.02, C, lo, up)
        normals, offsets = limit.halfplanes
        corners = support_polygon(model, data, [both[0]])
        assert len(normals) == 4
        inside = corners.mean(axis=0)
        assert np.all(normals @ inside <= offsets)  # the left sole's centre is inside, shrunk by 2 cm
        np.testing.assert_allclose(np.sort(offsets - normals @ inside), np.sort(np.r_[
            np.ptp(corners[:, 0]) / 2 - 0.02, np.ptp(corners[:, 0]) / 2 - 0.02,
            np.ptp(corners[:, 1]) / 2 - 0.02, np.ptp(corners[:, 1]) / 2 - 0.02]), atol=2e-3)
        with pytest.raises(ValueError):
            limit.set_soles([both[0]], 0.02)
    finally:
        limit.set_soles(both, margin)
