"""Other QP solvers on the controller's recorded frame problems (issue 13, the solver table).

The controller solves every frame with a persistent dense ProxQP
(:class:`topo_nao.control.qp.FrameSolver`). This module records the
:class:`~topo_nao.control.controller.FrameProblem` of each frame of an established hold, together
with the controller's own Δq and solve time, and solves the same problems, one-shot, with
every solver that ``qpsolvers`` finds installed (proxqp, daqp, quadprog, piqp, osqp,
clarabel, …), reporting each solver's median time and the largest difference of its Δq
from the controller's.

It only measures: nothing here changes how a run solves its QPs.

``topo-nao bench`` runs both tables as its ``qp_solvers`` section (:func:`bench_solvers`:
``sections.qp_solvers.solvers`` and ``sections.qp_solvers.proxqp_settings``), on the
holding frames the other sections measure (``hold_frames``).
"""

from __future__ import annotations

import time

import numpy as np

from topo_nao.bench.holding import hold_frames


def reduced_problem(controller, problem) -> dict:
    """The frame problem over the controller's moving dofs in ``qpsolvers`` form:
    ``P`` (n, n), ``q`` (n,), ``A``/``b`` (equalities), ``G``/``h`` (the double-sided rows
    l ≤ C Δq ≤ u as [C; −C] Δq ≤ [u; −l], infinite sides dropped), ``lb``/``ub`` (n,)."""
    H, g, A, b, C, lower, upper, lo, hi = controller.qp.reduce(problem)
    out = {"P": np.ascontiguousarray(H), "q": g.copy(),
           "lb": lo.copy(), "ub": hi.copy(), "A": None, "b": None, "G": None, "h": None}
    if A is not None:
        out["A"], out["b"] = np.ascontiguousarray(A), b.copy()
    if C is not None:
        Ca = C
        up, low = np.isfinite(upper), np.isfinite(lower)
        G = np.vstack([Ca[up], -Ca[low]])
        if len(G):
            out["G"], out["h"] = G, np.concatenate([upper[up], -lower[low]])
    return out


def record_frames(quick: bool = False, hold: tuple | None = None) -> tuple:
    """(controller, [(problem, Δq (nv,), solve ms)]) of the frames of an established hold,
    solved in order by the run's own controller after one warm-up pass.

    hold: (simulation, [(t, q, targets, holds)]) as the bench's ``hold_frames`` returns them
    (default: it is called, the dynamic holding run's last second before t = 4 s)."""
    if hold is None:
        hold = hold_frames()[:2]
    sim, states = hold[:2]
    ctrl = sim.controller
    for t, q, targets, holds in states:  # warm-up pass: the solver's state carries over from the previous frame
        ctrl.solve(q, targets, t, holds)
    frames = []
    for t, q, targets, holds in states if not quick else states[:25]:
        problem = ctrl.build(q, targets, t, holds)
        t0 = time.perf_counter()
        dq, solved, _, _ = ctrl.solve_problem(problem)
        ms = (time.perf_counter() - t0) * 1e3
        if solved:
            frames.append((problem, dq, ms))
    return ctrl, frames


def bench_qp_solvers(quick: bool = False, solvers: list[str] | None = None, repeats: int | None = None,
                     hold: tuple | None = None) -> dict:
    """Solve the recorded frame problems with each installed ``qpsolvers`` solver.

    Returns ``{"frames": n, "controller_proxqp_warm_ms": median, "solvers": {name:
    {"median_ms", "p95_ms", "max_dq_diff", "solved_fraction"}}}``: times [ms] of one
    one-shot ``qpsolvers.solve_qp`` call on the reduced problem (conversion excluded),
    and max |Δq − Δq_controller| [rad, m] over the frames."""
    import qpsolvers  # noqa: PLC0415

    repeats = repeats or (3 if quick else 10)
    ctrl, frames = record_frames(quick, hold)
    reduced = [reduced_problem(ctrl, p) for p, _, _ in frames]
    act = ctrl.active_dofs
    names = solvers or sorted(qpsolvers.available_solvers)
    out = {}
    for name in names:
        times, diffs, ok = [], [], 0
        for red, (_, dq, _) in zip(reduced, frames):
            best = np.inf
            x = None
            for _ in range(repeats):
                t0 = time.perf_counter()
                try:
                    x = qpsolvers.solve_qp(**red, solver=name, **_settings(name))
                except Exception:  # noqa: BLE001 - a solver that fails on a frame counts as unsolved
                    x = None
                best = min(best, (time.perf_counter() - t0) * 1e3)
            times.append(best)
            if x is not None and np.all(np.isfinite(x)):
                ok += 1
                diffs.append(float(np.max(np.abs(x - dq[act]))))
        out[name] = {"median_ms": round(float(np.median(times)), 4),
                     "p95_ms": round(float(np.percentile(times, 95)), 4),
                     "max_dq_diff": float(max(diffs)) if diffs else None,
                     "solved_fraction": round(ok / len(frames), 4)}
    return {"frames": len(frames),
            "variables": int(len(act)),
            "controller_proxqp_warm_ms": round(float(np.median([ms for *_, ms in frames])), 4),
            "timing": f"best of {repeats} one-shot solve_qp calls per frame, median over frames",
            "solvers": out}


def _settings(name: str) -> dict:
    """Tolerances comparable to the controller's ProxQP (eps_abs 1e-5)."""
    return {"proxqp": {"eps_abs": 1e-5, "eps_rel": 0.0},
            "osqp": {"eps_abs": 1e-5, "eps_rel": 0.0, "max_iter": 20000, "polishing": True},
            "piqp": {"eps_abs": 1e-5, "eps_rel": 0.0},
            "clarabel": {}}.get(name, {})


PROXQP_VARIANTS = {
    "controller (as run)": {},
    "dense_backend=PrimalLDLT": {"dense_backend": "PrimalLDLT"},
    "warm start from the previous result": {"initial_guess": "WARM_START_WITH_PREVIOUS_RESULT"},
    "former call (PrimalLDLT, warm start, preconditioner every 50 frames, eps_abs 1e-5)": {
        "dense_backend": "PrimalLDLT", "initial_guess": "WARM_START_WITH_PREVIOUS_RESULT", "refresh": 50,
        "settings": {"eps_abs": 1e-5}},
    "preconditioner every frame": {"refresh": 1},
    "preconditioner never refreshed": {"refresh": 0},
    "fresh solver every frame": {"cold": True},
    "nb_iterative_refinement=1": {"settings": {"nb_iterative_refinement": 1}},
}
"""ProxQP call variants replayed by :func:`bench_proxqp_settings` (keys: how it differs
from the controller's call)."""


def bench_proxqp_settings(quick: bool = False, rounds: int | None = None, hold: tuple | None = None) -> dict:
    """Replay the recorded frame problems in order through a fresh dense ProxQP per variant
    of :data:`PROXQP_VARIANTS` (the controller's own call otherwise: init, then update),
    and compare each variant's Δq with the controller's own call under the same replay and
    with each frame's exact optimum.

    Returns ``{variant: {"median_ms", "mean_iterations", "max_dq_diff", "bit_identical",
    "max_dq_from_optimum"}}``
    (median over frames of update + solve [ms], best of ``rounds`` replays)."""
    import proxsuite  # noqa: PLC0415

    from topo_nao.control import qp as frame_qp  # noqa: PLC0415

    rounds = rounds or (2 if quick else 5)
    ctrl, frames = record_frames(quick, hold)
    act = ctrl.active_dofs
    problems = []
    for p, _, _ in frames:
        problems.append(tuple(np.array(a) if a is not None else None for a in ctrl.qp.reduce(p)))
    dense = proxsuite.proxqp.dense
    optimum = [_optimum(prob, len(act), ctrl.n_eq, ctrl.n_in) for prob in problems]
    ref = None
    out = {}
    for name, variant in PROXQP_VARIANTS.items():
        best, xs, iters = None, None, None
        for _ in range(rounds):
            backend = getattr(dense.DenseBackend, variant.get("dense_backend", ctrl.qp_backend))
            guess = getattr(proxsuite.proxqp.InitialGuess, variant.get("initial_guess", "EQUALITY_CONSTRAINED_INITIAL_GUESS"))
            qp = None
            times, sol, its = [], [], []
            for k, prob in enumerate(problems):
                t0 = time.perf_counter()
                if qp is None or variant.get("cold"):
                    qp = dense.QP(len(act), ctrl.n_eq, ctrl.n_in, True, dense.HessianType.Dense, backend)
                    s = qp.settings
                    s.eps_abs, s.eps_rel = frame_qp.QP_EPS_ABS, 0.0
                    s.eps_primal_inf = s.eps_dual_inf = 1e-8
                    s.max_iter, s.max_iter_in = frame_qp.MAX_QP_ITERATIONS, frame_qp.MAX_QP_INNER_ITERATIONS
                    s.initial_guess = guess
                    for key, value in variant.get("settings", {}).items():
                        setattr(s, key, value)
                    qp.init(*prob)
                else:
                    refresh = variant.get("refresh", frame_qp.PRECONDITIONER_REFRESH)
                    qp.update(*prob, update_preconditioner=bool(refresh) and k % refresh == 0)
                qp.solve()
                times.append((time.perf_counter() - t0) * 1e3)
                sol.append(qp.results.x.copy())
                its.append(qp.results.info.iter)
            median = float(np.median(times))
            if best is None or median < best:
                best, xs, iters = median, np.array(sol), its
        if ref is None:
            ref = xs
        out[name] = {"median_ms": round(best, 4), "mean_iterations": round(float(np.mean(iters)), 2),
                     "max_dq_diff": float(np.max(np.abs(xs - ref))), "bit_identical": bool(np.array_equal(xs, ref)),
                     "max_dq_from_optimum": float(np.max(np.abs(xs - np.array(optimum))))}
    return {"frames": len(problems), "timing": f"update + solve per frame, median over frames, best of {rounds} replays",
            "optimum": "each frame solved by a fresh ProxQP to eps_abs 1e-10",
            "variants": out}


def _optimum(problem: tuple, n: int, n_eq: int, n_in: int) -> np.ndarray:
    """The frame's exact optimum (a fresh ProxQP, eps_abs 1e-10, no iteration caps)."""
    import proxsuite  # noqa: PLC0415

    qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in, True)
    qp.settings.eps_abs, qp.settings.eps_rel = 1e-10, 0.0
    qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12
    qp.init(*problem)
    qp.solve()
    return qp.results.x.copy()


def bench_solvers(quick: bool = False) -> dict:
    """The bench section: the other solvers and the ProxQP call variants on the same
    recorded holding frames."""
    hold = hold_frames()[:2]
    return {"solvers": bench_qp_solvers(quick, hold=hold), "proxqp_settings": bench_proxqp_settings(quick, hold=hold)}
