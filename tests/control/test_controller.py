"""The topology controller: writhe Jacobians through the skeleton, one frame's QP, convergence."""

from __future__ import annotations

import mujoco
import numpy as np
import proxsuite
import pytest

from topo_nao.control.controller import TopologyController
from topo_nao.observe.criteria import DYNAMIC_ONLY
from topo_nao.scenario import (
    ConstraintConfig,
    ControllerConfig,
    CoordinateKeyframe,
    PairConfig,
    PathRef,
    RobotConfig,
    load_scenario,
)
from topo_nao.robots.scene import build_scene, initial_state
from topo_nao.sim.simulation import Simulation
from topo_nao.control.tasks import TreeWrithe, point_polygon_margin, support_polygon
from topo_nao.topology import TopologyCoordinates


PLACEMENTS = [RobotConfig("a"), RobotConfig("b", x=0.17)]


@pytest.fixture(scope="module")
def model():
    return build_scene(PLACEMENTS)


def _perturbed_qpos(model, seed: int = 0, amplitude: float = 0.3) -> np.ndarray:
    """A non-trivial two-robot configuration: both robots' joints and bases moved."""
    q0, _ = initial_state(model, PLACEMENTS, {"a": "stand", "b": "stand"})
    rng = np.random.default_rng(seed)
    v = rng.uniform(-amplitude, amplitude, model.nv)
    q = q0.copy()
    mujoco.mj_integratePos(model, q, v, 1.0)
    return q


def _hold_pair(*, same_robot: bool = False) -> PairConfig:
    second = PathRef("a", "head-l_foot") if same_robot else PathRef("b", "head-l_foot")
    first = PathRef("a", "l_hand-r_hand") if not same_robot else PathRef("a", "l_hand-r_foot")
    return PairConfig("hold", (first, second), 1.0, (CoordinateKeyframe(time=0.0, writhe=-0.5, center=(0.5, 0.25), density=0.75),))


@pytest.mark.parametrize("same_robot", [False, True], ids=["two robots", "one robot (shared floating base)"])
def test_writhe_jacobian_matches_finite_differences(model, same_robot):
    """∂vec(T)/∂q assembled from GLI gradients and site Jacobians equals central differences
    of T(q) (tangent-space perturbations via mj_integratePos, floating bases included)."""
    pair = _hold_pair(same_robot=same_robot)
    tw = TreeWrithe(model, {"a": "nao", "b": "nao"}, self_pairs=("a",) if same_robot else ())
    data = mujoco.MjData(model)
    args = (pair.paths[0].robot, pair.paths[0].path, pair.paths[1].robot, pair.paths[1].path)

    def writhe_at(q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        tw.update(data, force=True)
        return tw.path_pair_matrix(*args).ravel()

    q = _perturbed_qpos(model, seed=1)
    writhe_at(q)
    jac = tw.path_pair_jacobian(*args)
    eps = 1e-6
    fd = np.zeros_like(jac)
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        qp, qm = q.copy(), q.copy()
        mujoco.mj_integratePos(model, qp, dv, 1.0)
        mujoco.mj_integratePos(model, qm, -dv, 1.0)
        fd[:, k] = (writhe_at(qp) - writhe_at(qm)) / (2 * eps)
    assert np.abs(jac).max() > 1e-3  # the configuration is not degenerate
    np.testing.assert_allclose(jac, fd, atol=2e-7, rtol=1e-5)
    base_a = np.abs(jac[:, :6]).max()
    if same_robot:
        # Both paths ride on a's floating base: their two terms cancel (writhe is invariant
        # under rigid motions), and b's dofs do not enter at all.
        assert base_a < 1e-9
        assert np.abs(jac[:, 32:]).max() == 0.0
    else:
        assert base_a > 1e-3 and np.abs(jac[:, 32:38]).max() > 1e-3


def _controller(model, q0, **constraints) -> TopologyController:
    robots = [RobotConfig("a"), RobotConfig("b", controlled=False)]
    return TopologyController(model, robots, [_hold_pair()], ConstraintConfig(**constraints), ControllerConfig(),
                              0.02, q0, feet_feedback=True)


def test_one_frame_reduces_error_and_satisfies_its_rows(model):
    q0, _ = initial_state(model, PLACEMENTS, {"a": "stand", "b": "stand"})
    ctl = _controller(model, q0)
    target = TopologyCoordinates(-0.5, (0.5, 0.25), 0.75)
    result = ctl.solve(q0, {"hold": target})
    assert result.solved, result.status
    Td = result.pairs[0].desired_matrix
    before = np.linalg.norm(result.pairs[0].writhe_matrix - Td)
    q1 = q0.copy()
    mujoco.mj_integratePos(model, q1, result.delta_q, 1.0)
    after = np.linalg.norm(ctl.measure(q1)["hold"].writhe_matrix - Td)
    assert after < before - 1e-4

    # Rebuild this frame's problem at q0 and check the solution against its rows.
    problem = ctl.build(q0, {"hold": target})
    first, end = ctl.columns
    assert (first, end) == (0, model.nv // 2)  # a's dofs alone: b is not controlled
    assert problem.A.shape == (ctl.n_eq, end - first) and problem.C.shape == (ctl.n_in, end - first)
    problem = problem.over_every_dof(model.nv)
    A, b, C, lower, upper = problem.A, problem.b, problem.C, problem.lower, problem.upper
    assert A.shape == (ctl.n_eq, model.nv) and C.shape == (ctl.n_in, model.nv)
    assert np.all(problem.box_lower <= 0.0) and np.all(problem.box_upper >= 0.0)  # Δq = 0 is always feasible
    assert np.all(lower <= 1e-12) and np.all(upper >= -1e-12)
    dq = result.delta_q
    np.testing.assert_allclose(A @ dq, b, atol=2e-5)  # feet (6 rows each) and HipYawPitch
    Cx = C @ dq
    assert np.all(Cx >= lower - 2e-5) and np.all(Cx <= upper + 2e-5)  # σ, CoM, momentum, distance
    box = ctl.box
    assert np.all(dq[box.frozen] == 0.0)  # b is not controlled
    limited = box.dof_limited & ~box.frozen
    qd = q1[model.jnt_qposadr[model.dof_jntid]]
    assert np.all(qd[limited] >= box.dof_range[limited, 0] - 2e-5)
    assert np.all(qd[limited] <= box.dof_range[limited, 1] + 2e-5)
    assert np.all(np.abs(dq) <= box.vmax * ctl.dt + 2e-5)  # ProxQP eps_abs = 1e-5
    # the CoM stays inside the support polygon shrunk by the margin
    data = ctl.configuration.data
    ctl.configuration.update(q1)
    torso = model.body("a/torso").id
    hull = support_polygon(model, data, [model.geom("a/l_sole").id, model.geom("a/r_sole").id])
    assert point_polygon_margin(data.subtree_com[torso, :2], hull) >= ctl.constraints.com_margin - 1e-4


def test_kinematic_convergence_to_a_hold():
    """From upright postures, repeated frames reach the holding target's writhe within 0.05
    with no robot–robot penetration and the feet unmoved."""
    sc = load_scenario("holding", {"mode": "kinematic", "duration": 6.0, "recording": {"enabled": False},
                                   **{f"success.{name}": None for name in DYNAMIC_ONLY}})
    sim = Simulation(sc)
    status, _ = sim.run()
    metrics = sim.results(status, 1.0)
    pair = metrics["pairs"][0]
    assert status == "completed"
    assert pair["writhe_error"] < 0.05, pair
    assert abs(pair["final"]["writhe"]) > 0.4
    assert metrics["max_penetration_m"] < 1e-3
    assert metrics["robots"]["a"]["max_foot_slip_m"] < 1e-3
    assert metrics["qp"]["fallback"] == 0


def test_infeasible_frame_falls_back_and_next_frame_recovers(model):
    q0, _ = initial_state(model, PLACEMENTS, {"a": "stand", "b": "stand"})
    ctl = _controller(model, q0)
    target = {"hold": TopologyCoordinates(-0.5, (0.5, 0.25), 0.75)}
    foot = ctl.equalities.feet_tasks[0]
    original = foot.transform_target_to_world
    # Ask the left foot to be 0.5 m away in one frame: the feet equality rows cannot be met
    # within the velocity bounds.
    import mink

    foot.set_target(mink.SE3.from_translation(original.translation() + np.array([0.5, 0.0, 0.0])))
    bad = ctl.solve(q0, target)
    assert not bad.solved and bad.status.startswith("fallback")
    assert np.all(bad.delta_q == 0.0)
    assert ctl.fallback_count == 1
    foot.set_target(original)
    good = ctl.solve(q0, target)
    assert good.solved, good.status
    assert ctl.fallback_count == 1 and ctl.solved_count >= 1
    # a non-finite state falls back too, and is counted
    q_nan = q0.copy()
    q_nan[10] = np.nan
    assert not ctl.solve(q_nan, target).solved
    assert ctl.fallback_count == 2
    assert ctl.solve(q0, target).solved


def test_position_target_pulls_a_hand_toward_a_point():
    """A soft position target (scenario `targets`) moves the site toward the point, and only
    while it is active."""
    from topo_nao.scenario import parse_scenario

    point = [0.15, 0.1, 0.3]
    sc = parse_scenario({
        "mode": "kinematic", "duration": 2.0,
        "robots": {"a": {}, "b": {"x": 0.5, "controlled": False}},
        "targets": [{"site": "a/l_hand_tip", "position": point, "weight": 5.0, "start": 0.5}],
    }, file="reach.yaml")
    sim = Simulation(sc)
    site = sim.model.site("a/l_hand_tip").id
    distances = {}

    class Distance:
        def start(self, scene):
            pass

        def log_frame(self, frame):
            distances[round(frame.time, 2)] = float(np.linalg.norm(sim.data.site_xpos[site] - point))

        def close(self):
            pass

    status, _ = sim.run([Distance()])
    assert status == "completed"
    assert distances[0.5] == pytest.approx(distances[0.0], abs=1e-3)  # inactive before start
    assert distances[2.0] < 0.3 * distances[0.5]


def test_a_failed_solve_keeps_its_problem_and_holds_the_targets(monkeypatch):
    """As pink's NoSolutionFound: a frame that falls back returns Δq = 0 and carries the
    problem it could not solve, for the report; the next frame solves again."""
    model = build_scene(PLACEMENTS)
    q0, _ = initial_state(model, PLACEMENTS, {"a": "stand", "b": "stand"})
    ctl = _controller(model, q0)
    target = TopologyCoordinates(-0.5, (0.5, 0.25), 0.75)
    assert ctl.solve(q0, {"hold": target}).failed_problem is None
    real = ctl.qp._run_solver

    class Unsolved:
        status = proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED
        iter = 50

    monkeypatch.setattr(ctl.qp, "_run_solver", lambda arrays: (Unsolved(), np.zeros(len(ctl.active_dofs))))
    failed = ctl.solve(q0, {"hold": target})
    assert not failed.solved and failed.status == "fallback: PROXQP_MAX_ITER_REACHED"
    assert np.all(failed.delta_q == 0.0) and ctl.fallback_count == 1
    problem = failed.failed_problem
    n = ctl.columns[1] - ctl.columns[0]
    assert problem is not None and problem.H.shape == (n, n) and problem.pairs[0].target == target
    monkeypatch.setattr(ctl.qp, "_run_solver", real)
    assert ctl.solve(q0, {"hold": target}).solved
