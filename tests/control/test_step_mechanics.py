"""The mechanics of scripted footsteps (topo_nao/control/footsteps.py): the load share, and
the static gravity torques checked against MuJoCo (qfrc_bias at rest, and a finite difference of the potential
energy for the joints that carry the body from the stance foot); and the two controller
switches the footsteps use: per-foot row gains, the support polygon on one sole."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from topo_nao.control.footsteps import gravity_torques, load_share
from topo_nao.control.tasks import SupportPolygonLimit, support_polygon
from topo_nao.robots import index
from topo_nao.robots.nao_limits import NAO_LEG_JOINTS
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.scenario import RobotConfig

def test_the_load_share_follows_the_com_between_the_soles():
    left, right = np.array([0.03, 0.05]), np.array([0.05, -0.05])
    assert load_share(0.5 * (left + right), left, right) == pytest.approx(0.5)
    assert load_share(left, left, right) == pytest.approx(1.0)
    assert load_share(right + [0.0, -0.1], left, right) == 0.0  # clipped
    assert load_share(np.zeros(2), left, left) == 0.5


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
    return gravity_torques(data.xipos, model.body_mass, data.xanchor[joints], data.xaxis[joints], in_subtree,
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
