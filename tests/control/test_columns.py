"""The frame's rows over the moving dofs alone (#23): every task and limit formed over the
controlled robots' columns gives the same numbers, bit for bit, as the same rows formed
over every dof of the model and then restricted to those columns, and the rows of the full
form are zero outside them (nothing the reduced form leaves out is ever non-zero).

The states are the recorded frames of a dynamic holding run (its contact hold closing and
established: robot–robot and self distance rows active, the hold's relaxed and approach
rows, the σ rows), replayed through two controllers in lockstep (their stateful rows —
the ZMP's previous frame, the row slots — see the same frames): one with the default
columns, one with every dof (``set_columns(None)``)."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from topo_nao.control.controller import TopologyController
from topo_nao.control.tasks import WritheTask
from topo_nao.scenario.schema.scenario_file import PositionTarget

ARRAYS = ("H", "g", "A", "b", "C", "lower", "upper", "box_lower", "box_upper")


@pytest.fixture(scope="module")
def recorded():
    """(simulation, [(t, q, targets, holds)]) of holding's first 4 s (bench.holding)."""
    from topo_nao.bench.holding import holding_state

    sim, states, _ = holding_state(4.0)
    return sim, states


def _controllers(sim, mover: str, zmp: bool, extra: bool) -> tuple[TopologyController, TopologyController]:
    """(default columns, every dof) controllers of the run's scene with only ``mover``
    controlled; ``zmp``: eq. 9's rows on; ``extra``: a position target on the mover's hand
    (FrameRows) and a mink FrameTask among the objective's extra tasks (mink's generic
    assembly), so that every kind of task and limit has rows."""
    sc = sim.scenario
    robots = [r.model_copy(update={"controlled": r.name == mover}) for r in sc.robots]
    constraints = sc.constraints.model_copy(update={"zmp": zmp})
    targets = [PositionTarget(site=f"{mover}/l_hand_tip", position=(0.1, 0.0, 0.3), weight=2.0)] if extra else []
    out = []
    for _ in range(2):
        ctrl = TopologyController(sim.model, robots, sc.pairs, constraints, sc.controller, sc.control_dt,
                                  sim.qpos0, targets=targets, feet_feedback=False)
        if extra:
            task = mink.FrameTask(f"{mover}/r_hand_tip", "site", position_cost=1.5, orientation_cost=0.0)
            task.set_target(mink.SE3.from_translation(np.array([0.1, -0.1, 0.3])))
            ctrl.objective.extra_tasks.append(task)
        out.append(ctrl)
    out[1].set_columns(None)
    return out[0], out[1]


@pytest.mark.parametrize(("mover", "zmp", "extra"), [("a", False, False), ("a", True, True), ("b", True, True)],
                         ids=["holding as built (a moves)", "a moves, ZMP rows and more tasks",
                              "b moves (columns from 32), ZMP rows and more tasks"])
def test_rows_over_moving_dofs_equal_full_rows_restricted(recorded, mover, zmp, extra):
    sim, states = recorded
    nv = sim.model.nv
    reduced, full = _controllers(sim, mover, zmp, extra)
    first, end = reduced.columns
    assert (first, end) == ((0, nv // 2) if mover == "a" else (nv // 2, nv))
    assert full.columns == (0, nv)
    outside = np.ones(nv, dtype=bool)
    outside[first:end] = False
    kinds = {type(limit).__name__ for limit in reduced.inequalities.limits}
    assert {"WritheBoundLimit", "SupportPolygonLimit", "AngularMomentumLimit", "RobotDistanceLimit"} <= kinds
    assert (not zmp or "ZmpLimit" in kinds) and (mover != "a" or "TiltLimit" in kinds)  # the holder's tilt
    frames = states[::2]
    active_distance = closing = 0
    for t, q, targets, holds in frames:
        small, big = reduced.build(q, targets, t, holds), full.build(q, targets, t, holds)
        assert small.columns == (first, end) and len(small.g) == end - first
        assert small.H.shape == (end - first, end - first) and small.C.shape == (reduced.n_in, end - first)
        for name in ARRAYS:
            a, b = getattr(small, name), getattr(big, name)
            if name == "H":
                b = b[first:end, first:end]
            elif name in ("g", "box_lower", "box_upper"):
                b = b[first:end]
            elif name in ("A", "C"):
                assert np.all(b[:, outside] == 0.0), name  # no row depends on a frozen dof
                b = b[:, first:end]
            assert np.array_equal(a, b), (t, name)
        assert np.all(big.box_lower[outside] == 0.0) and np.all(big.box_upper[outside] == 0.0)
        # the writhe gradient the stall diagnosis reads is over every dof either way
        for ts, tb in zip(reduced.objective.writhe_tasks, full.objective.writhe_tasks):
            assert np.array_equal(ts.writhe_gradient(), tb.writhe_gradient())
        solved_small, solved_big = reduced.solve_problem(small), full.solve_problem(big)
        assert solved_small.solved and solved_big.solved
        assert np.array_equal(solved_small.delta_q, solved_big.delta_q), t  # the same QP: the same Δq
        active_distance += small.active_rows["distance"]
        closing += any(depth is not None for depth in holds.values())
    assert active_distance > 0  # distance rows were formed (the hold touches)
    assert closing > 10  # and the contact hold closed on many of the frames (its relaxed and approach rows)


def test_mink_forms_stay_over_every_dof(recorded):
    """What mink's own solver reads (``compute_qp_inequalities``, ``compute_qp_objective``)
    is over every dof whatever the controller's columns: zeros outside them."""
    sim, states = recorded
    reduced, full = _controllers(sim, "a", True, False)
    t, q, targets, holds = states[-1]
    reduced.build(q, targets, t, holds)
    full.build(q, targets, t, holds)
    nv = sim.model.nv
    for small, big in zip(reduced.inequalities.balance_limits, full.inequalities.balance_limits):
        if type(small).__name__ == "ZmpLimit":
            continue  # it keeps the previous frame: a second call differs by design
        rs = small.compute_rows(reduced.configuration, reduced.dt)
        rb = big.compute_rows(full.configuration, full.dt)
        assert rs.C.shape == (small.num_rows, nv)
        assert np.array_equal(rs.C, rb.C) and np.array_equal(rs.upper, rb.upper), type(small).__name__
    task = reduced.objective.writhe_tasks[0]
    assert isinstance(task, WritheTask)
    Ht, gt = task.compute_qp_objective(reduced.configuration)
    Hb, gb = full.objective.writhe_tasks[0].compute_qp_objective(full.configuration)
    assert Ht.shape == (nv, nv) and np.array_equal(Ht, Hb) and np.array_equal(gt, gb)


def test_columns_must_hold_every_moving_dof(recorded):
    sim, _ = recorded
    reduced, _ = _controllers(sim, "a", False, False)
    with pytest.raises(ValueError, match="leave out moving dofs"):
        reduced.set_columns((1, sim.model.nv))
