"""The frame QP's solve (control.qp): the finite check, the moving dofs as a slice, the ProxQP
backend option, the other backends on the same frame, the closest-feasible retry on a recorded
frame, and the solver table's problem conversion (bench.solvers.reduced_problem)."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nao.control import qp
from topo_nao.control.controller import TopologyController
from topo_nao.errors import ControllerError
from topo_nao.bench.solvers import reduced_problem
from topo_nao.scenario import ConstraintConfig, ControllerConfig, RobotConfig

from test_controller import _hold_pair


def _reference_finite(H, g, A, b, C, lower, upper, box_lo, box_hi) -> bool:
    """The NumPy check the compiled one replaced."""
    arrays = [a for a in (H, g, A, b, C, lower, upper, box_lo, box_hi) if a is not None]
    return not (any(np.isnan(a).any() for a in arrays) or not np.isfinite(H).all())


def test_finite_check_agrees_with_numpy_on_nan_and_inf_anywhere():
    rng = np.random.default_rng(0)
    base = [rng.normal(size=(4, 4)), rng.normal(size=4), rng.normal(size=(2, 4)), rng.normal(size=2),
            rng.normal(size=(3, 4)), np.full(3, -np.inf), np.full(3, np.inf), -np.ones(4), np.ones(4)]
    assert qp._finite_problem(*base)
    cases = 0
    for k in range(len(base)):
        for bad in (np.nan, np.inf, -np.inf):
            arrays = [a.copy() for a in base]
            arrays[k].reshape(-1)[rng.integers(arrays[k].size)] = bad
            assert qp._finite_problem(*arrays) == _reference_finite(*arrays), (k, bad)
            cases += not _reference_finite(*arrays)
        arrays = list(base)
        arrays[2] = arrays[3] = None  # absent equalities
        assert qp._finite_problem(*arrays)
    assert cases == len(base) + 2  # every NaN fails, and an inf only in H
    assert not qp._finite_problem(base[0][:, ::-1].copy() * np.nan, *base[1:])  # also non-contiguous input


def test_contiguous_active_dofs_slice_like_the_index_array(setup):
    model, q0, controller = setup
    act = controller.active_dofs - controller.columns[0]
    assert controller.qp.active_slice == slice(int(act[0]), int(act[-1]) + 1)
    n = controller.columns[1] - controller.columns[0]
    M = np.arange(n * n, dtype=float).reshape(n, n)
    assert np.array_equal(M[controller.qp.active_slice, controller.qp.active_slice], M[np.ix_(act, act)])


def test_qp_backend_names(monkeypatch):
    assert qp.qp_backend("automatic") == "Automatic"
    assert qp.qp_backend(" Primal_Dual ") == "PrimalDualLDLT"
    monkeypatch.delenv(qp.QP_BACKEND_ENV, raising=False)
    assert qp.qp_backend() == "PrimalDualLDLT"  # the default
    monkeypatch.setenv(qp.QP_BACKEND_ENV, "primal")
    assert qp.qp_backend() == "PrimalLDLT"
    with pytest.raises(ControllerError, match="TOPO_NAO_QP_BACKEND: unknown ProxQP dense backend 'ldl'"):
        qp.qp_backend("ldl")
    import importlib.util  # noqa: PLC0415

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "daqp" else real(name, *a))
    with pytest.raises(ControllerError, match="daqp is not installed"):
        qp.qp_backend("daqp")


@pytest.mark.parametrize("backend", ["automatic", "daqp"])
def test_other_backends_solve_the_same_frame_to_the_tolerance(setup, monkeypatch, backend):
    if backend == "daqp":
        pytest.importorskip("daqp")  # an optional solver (mink does not require it)
    model, q0, controller = setup
    from topo_nao.topology import TopologyCoordinates  # noqa: PLC0415

    target = {"hold": TopologyCoordinates(-0.5, (0.5, 0.25), 0.75)}
    monkeypatch.setenv(qp.QP_BACKEND_ENV, backend)
    other = TopologyController(model, [RobotConfig("a"), RobotConfig("b", controlled=False)],
                                   [_hold_pair()], ConstraintConfig(), ControllerConfig(), 0.02, q0)
    assert other.qp_backend == qp.QP_BACKENDS[backend]
    problem = other.build(q0, target)
    dq, solved, status, iterations = other.solve_problem(problem)
    assert status != "PROXQP_SOLVED" if backend == "daqp" else status == "PROXQP_SOLVED"
    dq_ref, solved_ref, _, _ = controller.solve_problem(controller.build(q0, target))
    assert solved and solved_ref
    assert np.abs(dq - dq_ref).max() < 1e-3  # the same optimum, to the solvers' tolerance
    assert iterations > 0
    infeasible = problem._replace(box_lower=problem.box_lower + 1.0)  # lower above upper: no solution
    dq_bad, solved_bad, status_bad, _ = other.solve_problem(infeasible)
    assert not solved_bad and status_bad.startswith("fallback") and not dq_bad.any()
    assert np.abs(dq).max() > 1e-3


def test_reduced_problem_keeps_the_finite_sides_of_the_rows(setup):
    model, q0, controller = setup
    from topo_nao.topology import TopologyCoordinates  # noqa: PLC0415

    problem = controller.build(q0, {"hold": TopologyCoordinates(-0.5, (0.5, 0.25), 0.75)})
    red = reduced_problem(controller, problem)
    n = len(controller.active_dofs)
    assert red["P"].shape == (n, n) and red["A"].shape == (controller.n_eq, n)
    finite = np.isfinite(problem.upper).sum() + np.isfinite(problem.lower).sum()
    assert red["G"].shape == (finite, n) and np.all(np.isfinite(red["h"]))
    dq, solved, _, _ = controller.solve_problem(problem)
    x = dq[controller.active_dofs]
    assert solved and np.all(red["G"] @ x <= red["h"] + 1e-4)  # the controller's Δq satisfies the converted rows


def _recorded_frame(name: str) -> qp.FrameProblem:
    """A frame problem saved from a run (tests/control/data/NAME.npz: its arrays over the moving dofs)."""
    from pathlib import Path
    data = np.load(Path(__file__).parent / "data" / f"{name}.npz")
    return qp.FrameProblem(data["H"], data["g"], data["A"], data["b"], data["C"], data["lower"], data["upper"],
                           data["box_lower"], data["box_upper"], (), 5.12)


def _kkt_residual(problem: qp.FrameProblem, x: np.ndarray, active: float = 1e-7) -> float:
    """How far x is from a KKT point of the (convex) problem: the least ‖H x + g − Aᵀy − Σ…‖ over
    multipliers of the right sign (y free; ≥ 0 on the rows and box bounds x meets within
    ``active``), by non-negative least squares. ≈ 0 proves x optimal."""
    from scipy.optimize import nnls
    H, g, A, b, C, lower, upper, lo, hi = problem[:9]
    Cx, n = C @ x, len(g)
    at_lower, at_upper = np.abs(Cx - lower) < active, np.abs(Cx - upper) < active
    eye = np.eye(n)
    columns = [A.T, -A.T, C[at_lower].T, -C[at_upper].T, eye[:, np.abs(x - lo) < active], -eye[:, np.abs(x - hi) < active]]
    return nnls(np.hstack(columns), H @ x + g, maxiter=10_000)[1]


def test_a_feasible_stepping_frame_is_solved_not_declared_infeasible(monkeypatch):
    """A stepping Nao's frame (an approach sweep's draw at 5.12 s, its weight shifting onto the
    right foot): the feet's equalities ask ~3e-5 m, a self-distance row (head 3 mm from chest)
    sits at its bound, three arm joints at the ends of their ranges. ProxQP declares it primally
    infeasible, warm and fresh (at the certificate tolerances 1e-8 and 1e-12 alike), but it is
    feasible: the closest-feasible retry's answer meets every row and is its optimum (a KKT
    point). Without the retry (the control) the frame falls back, as 17 frames of that run did."""
    problem = _recorded_frame("stepping-false-infeasible")
    solution = _solver_for(problem).solve(problem)
    assert solution.solved and solution.status == "PROXQP_SOLVED (closest-feasible retry)", solution.status
    x = solution.delta_q
    assert qp._largest_violation(x, *problem[2:9]) < 1e-7
    assert _kkt_residual(problem, x) < 1e-6
    assert _kkt_residual(problem, np.zeros_like(x)) > 1e-3  # the check can fail: Δq = 0 is no optimum
    monkeypatch.setattr(qp, "CLOSEST_FEASIBLE_RETRY", False)
    former = _solver_for(problem).solve(problem)
    assert not former.solved and former.status == "fallback: PROXQP_PRIMAL_INFEASIBLE"


def _solver_for(problem: qp.FrameProblem) -> qp.FrameSolver:
    """The default solver of a problem whose every dof moves."""
    n = len(problem.g)
    return qp.FrameSolver(n, np.arange(n), problem.A.shape[0], problem.C.shape[0])
