"""Skeleton trees with subdivided segments: the same body through a finer skeleton."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from topo_nao import topology
from topo_nao.scenario import RobotConfig
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.robots.skeleton import NAO_TREE, SkeletonPoints, subdivided_tree


@pytest.fixture(scope="module")
def posed():
    """Two Naos, a in a random posture (joint values within a quarter of each range)."""
    robots = [RobotConfig("a"), RobotConfig("b", x=0.3)]
    model = build_scene(robots)
    data = mujoco.MjData(model)
    data.qpos[:], _ = initial_state(model, robots, {})
    rng = np.random.default_rng(5)
    for j in range(model.njnt):
        if model.joint(j).name.startswith("a/") and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo + 0.375 * (hi - lo), hi - 0.375 * (hi - lo))
    mujoco.mj_forward(model, data)
    return model, data


def test_subdivided_tree_has_k_times_the_segments():
    tree = subdivided_tree("nao", 3)
    assert subdivided_tree("nao", 1) is NAO_TREE and subdivided_tree("nao", 3) is tree
    assert len(tree.edges) == 3 * len(NAO_TREE.edges) and tree.path_names == NAO_TREE.path_names
    for name in NAO_TREE.path_names:
        assert tree.path(name).num_segments == 3 * NAO_TREE.path(name).num_segments
        assert tree.nodes[tree.path(name).nodes[0]] == NAO_TREE.nodes[NAO_TREE.path(name).nodes[0]]
    assert NAO_TREE.path("l_hand-r_hand").num_segments == 8  # the cache keeps the trees apart
    with pytest.raises(ValueError, match=r"\[1, 4\]"):
        subdivided_tree("nao", 5)


def test_interpolated_points_and_jacobians(posed):
    model, data = posed
    tree = subdivided_tree("nao", 2)
    sk = SkeletonPoints(model, {"a": tree, "b": "nao"})
    sk.update(data)
    a = sk.robots["a"]
    node = a.node_index("l_elbow>l_wrist:1")
    mid = 0.5 * (data.site("a/l_elbow").xpos + data.site("a/l_wrist").xpos)
    np.testing.assert_allclose(sk.points[node], mid, atol=1e-15)
    np.testing.assert_allclose(sk.points[a.node_index("l_elbow")], data.site("a/l_elbow").xpos, atol=0)
    # the interpolated node's Jacobian against finite differences of its position
    d2 = mujoco.MjData(model)
    for dof in (model.joint("a/LShoulderPitch").dofadr[0], model.joint("a/LElbowRoll").dofadr[0], 3):
        pts = []
        for h in (1e-6, -1e-6):
            d2.qpos[:] = data.qpos
            v = np.zeros(model.nv)
            v[dof] = h
            mujoco.mj_integratePos(model, d2.qpos, v, 1.0)
            mujoco.mj_kinematics(model, d2)
            pts.append(0.5 * (d2.site("a/l_elbow").xpos + d2.site("a/l_wrist").xpos))
        np.testing.assert_allclose(sk.jacobians[node][:, dof], (pts[0] - pts[1]) / 2e-6, atol=1e-8)
    assert np.abs(sk.jacobians[node]).max() > 0.01


def test_subdivided_writhe_matrix_splits_blocks(posed):
    """Splitting segments splits the writhe matrix exactly (ref §2): the subdivided path
    pair's 2×1 blocks sum to the plain matrix, and the writhe is unchanged."""
    model, data = posed
    fine = SkeletonPoints(model, {"a": subdivided_tree("nao", 2), "b": "nao"})
    plain = SkeletonPoints(model, {"a": "nao", "b": "nao"})
    fine.update(data, jacobians=False)
    plain.update(data, jacobians=False)
    T_fine = topology.writhe_matrix(fine.path_points("a", "l_hand-r_hand"), fine.path_points("b", "head-l_foot"))
    T = topology.writhe_matrix(plain.path_points("a", "l_hand-r_hand"), plain.path_points("b", "head-l_foot"))
    assert T_fine.shape == (16, T.shape[1]) and abs(T.sum()) > 1e-3
    np.testing.assert_allclose(T_fine[0::2] + T_fine[1::2], T, atol=1e-12)


def test_point_and_jacobian_kernels_give_the_numpy_interpolation_bit_for_bit(posed):
    """SkeletonPoints.update's compiled gather and interpolation (subdivided ×3: chained
    nodes) equal the numpy expression it replaced, to the bit."""
    model, data = posed
    sk = SkeletonPoints(model, {"a": subdivided_tree("nao", 3), "b": "nao"})
    sk.update(data)
    iv, t = sk._interp_nodes, sk._interp_t
    assert len(iv) > 0
    points = data.site_xpos[sk.site_ids].copy()
    points[iv] = (1.0 - t)[:, None] * points[sk._interp_from] + t[:, None] * points[sk._interp_to]
    assert np.array_equal(sk.points, points)
    jac = sk.jacobians.copy()
    jac[iv] = 0.0
    jac[iv] = (1.0 - t)[:, None, None] * jac[sk._interp_from] + t[:, None, None] * jac[sk._interp_to]
    assert np.array_equal(sk.jacobians, jac)
    assert np.abs(jac[iv]).max() > 0.01
