"""One control frame of an established hold and its parts, against the paper's 31 ms."""

from __future__ import annotations

from topo_nao.bench.holding import hold_frames, run_control_ms
from topo_nao.bench.timing import PAPER_FRAME_MS, ratio, stats_ms


def bench_control_frame(quick: bool = False) -> dict:
    """Time ``TopologyController.solve`` on the frames of an established hold.

    The dynamic holding scenario is run to t = 4 s; the configurations its controller
    planned from during the last second (the hold established, 50 frames) are kept and
    solved again in order, cyclically, by the same controller (its solver's state, e.g.
    ProxQP's preconditioner, carries over from the previous frame, as in the run). Also
    reported: one state solved repeatedly (the same problem again, a lower bound) and the
    median over all frames of the 4 s run itself (metrics ``timing_ms.control``, start-up
    included), and the run's own solve time of the same 50 frames, in place (between the
    physics and the observer), against this replay: ``in_run_vs_replay`` (#23: ≤ 1.15).

    Returns:
        ``control_frame_ms`` and ``parts_ms`` (skeleton, topology, writhe = their sum,
        qp_build, qp_solve, qp = their sum) {median, p95, n} [ms],
        ``same_state_ms``, ``run_ms``, ``in_run_ms`` (the same frames in the run),
        ``in_run_vs_replay`` (its median over ``control_frame_ms``'s), ``after_physics_ms``
        (the replay with a frame's 10 physics steps of a copy of the scene before each solve)
        and ``after_physics_vs_replay`` (what the physics alone does to the controller's
        caches), ``paper_ms`` and
        ``paper_speedup`` (31 / median).
    """
    repeats, warm = (150, 20) if quick else (2000, 100)
    sim, states, metrics = hold_frames()
    ctrl = sim.controller
    for k in range(warm):
        t, q, targets, holds = states[k % len(states)]
        ctrl.solve(q, targets, t, holds)
    parts: dict[str, list[float]] = {}
    solved = 0
    for k in range(repeats):
        t, q, targets, holds = states[k % len(states)]
        r = ctrl.solve(q, targets, t, holds)
        solved += bool(r.solved)
        for key, value in r.timings_ms.items():
            parts.setdefault(key, []).append(value)
    # the same replay with 10 physics steps of the scene (a frame's) between the solves:
    # what the run's physics does to the controller's caches (#23's in-run ratio)
    import mujoco  # noqa: PLC0415

    data = mujoco.MjData(sim.model)
    mujoco.mj_copyData(data, sim.model, sim.data)
    after = []
    for k in range(repeats // 2):
        t, q, targets, holds = states[k % len(states)]
        mujoco.mj_step(sim.model, data, nstep=10)
        after.append(ctrl.solve(q, targets, t, holds).timings_ms["control"])
    after_physics = stats_ms(after)
    t, q, targets, holds = states[-1]
    same = [ctrl.solve(q, targets, t, holds).timings_ms["control"] for _ in range(max(20, repeats // 4))]
    frame = stats_ms(parts["control"])
    in_run = stats_ms(run_control_ms())
    measured = ctrl.measure(q)
    return {
        "scenario": f"holding (dynamic): the {len(states)} frames of t in (3, 4] s, cycled",
        "control_frame_ms": frame,
        "parts_ms": {key: stats_ms(v) for key, v in parts.items() if key != "control"},
        "same_state_ms": stats_ms(same),
        "run_ms": {k: round(metrics["timing_ms"]["control"][k], 4) for k in ("median", "p95")},
        "in_run_ms": in_run,
        "in_run_vs_replay": ratio(in_run["median"], frame["median"], 3),
        "after_physics_ms": after_physics,
        "after_physics_vs_replay": ratio(after_physics["median"], frame["median"], 3),
        "solved_fraction": round(solved / repeats, 4),
        "state": {"t_s": t, "writhe": {n: round(p.actual.writhe, 4) for n, p in measured.items()}},
        "paper_ms": PAPER_FRAME_MS,
        "paper_speedup": ratio(PAPER_FRAME_MS, frame["median"], 2),
    }
