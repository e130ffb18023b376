"""``topo-nao bench``: the performance of topo-nao beside its peers, as plain JSON-able dicts.

Sections (each a function returning a dict; :func:`run_bench` composes them, prints a table
and writes JSON). Everything is measured in this process, after warm-up, as medians (and
p95) over repeated calls:

- :func:`bench_topology`: the writhe-matrix kernels on two 20-point polylines, against
  ``topoly.gln`` (compiled Gauss linking number of two chains).
- :func:`bench_control_frame`: one control frame of the holding scenario (skeleton, all
  writhe matrices and gradients, QP) and its parts, against the paper's 31 ms.
- :func:`bench_mink_peer`: ``mink.solve_ik`` on the same two-robot model with the plain
  tasks of the same frame (feet, per-robot CoM, posture, joint and velocity limits).
- :func:`bench_rrtconnect`: OMPL's RRT-Connect with MuJoCo collision checking on three
  problems (reaching, re-planning while the partner moves, whole-body with balance and a
  topological goal), against the controller on the same problems.
- :func:`bench_physics`: ``mj_step`` rate of the two-robot scene and the realtime factor
  of dynamic holding runs with and without recording.

Peers that are not installed (``pip install topo-nao[bench]``) are reported as
``{"skipped": reason}``, never as a number.
"""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from datetime import date
from pathlib import Path

import mujoco
import numba
import numpy as np

from topo_nao import topology

PAPER_FRAME_MS = 31.0
"""The paper's time per control frame [ms] (one core of a 2.13 GHz Core2 Duo)."""

TARGETS = {
    "control_frame_ms": ("<=", 1.5),
    "paper_speedup": (">=", 20.0),
    "control_frame_vs_mink": ("<=", 1.0),
    "rrtconnect_replan_vs_frame": (">=", 20.0),
    "realtime_factor_without_recording": (">=", 5.0),
}
"""What a user should see (the bench issue); the reaching ratio has no target."""

def _time_us(fn, repeats: int, warmup: int) -> dict:
    """Median and p95 [µs] of ``repeats`` single calls of ``fn`` after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    samples = np.empty(repeats)
    clock = time.perf_counter_ns
    for k in range(repeats):
        t0 = clock()
        fn()
        samples[k] = clock() - t0
    samples *= 1e-3
    return {
        "median_us": round(float(np.median(samples)), 3),
        "p95_us": round(float(np.percentile(samples, 95)), 3),
        "n": int(repeats),
    }


def _bench_chains(n_points: int, seed: int = 2010) -> tuple[np.ndarray, np.ndarray]:
    """Two smooth interleaved 20-point chains (a loose double helix plus noise)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_points)
    chains = []
    for phase in (0.0, math.pi):
        theta = 3.0 * math.pi * t + phase
        pts = np.stack([0.1 * np.cos(theta), 0.1 * np.sin(theta), t], axis=1)
        chains.append(np.ascontiguousarray(pts + 0.01 * rng.normal(size=pts.shape)))
    return chains[0], chains[1]


def bench_topology(quick: bool = False) -> dict:
    """Time the writhe-matrix kernels on two 20-point polylines (19×19 segment pairs).

    Compares the vectorised numpy reference (:func:`topology.gli`,
    :func:`topology.gli_gradient`) with the numba kernels (:func:`topology.writhe_matrix`,
    :func:`topology.writhe_matrix_and_gradient`) and, if importable, ``topoly.gln`` on the
    same chains (it returns only the sum). Also times :func:`topology.desired_writhe_matrix`
    for an 8×6 matrix whose (c, d) change slightly every call (the controller's 50 Hz
    interpolation case) and :func:`topology.topology_coordinates`. Kernels are compiled
    by :func:`topology.warm_up` and every function is called before timing.

    Args:
        quick: fewer repetitions (a smoke run, for tests).

    Returns:
        JSON-able dict; each timing is ``{"median_us", "p95_us", "n"}``; ``"topoly"`` is
        ``{"skipped": reason}`` when topoly cannot be imported, and
        ``"ratio_numba_writhe_over_topoly"`` (median over median) is then None.
    """
    t0 = time.perf_counter()
    topology.warm_up()
    warm_up_s = time.perf_counter() - t0
    n_fast, n_slow, warm = (200, 30, 20) if quick else (5000, 500, 200)

    P, Q = _bench_chains(20)
    p1, p2, p3, p4 = P[:-1, None], P[1:, None], Q[None, :-1], Q[None, 1:]
    result: dict = {
        "chains": {"points": [int(P.shape[0]), int(Q.shape[0])], "segments": [19, 19]},
        "numba": numba.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "warm_up_s": round(warm_up_s, 3),
    }

    T_numba = topology.writhe_matrix(P, Q)
    T_numpy = topology.gli(p1, p2, p3, p4)
    _, dP, dQ = topology.writhe_matrix_and_gradient(P, Q)
    G_numpy = topology.gli_gradient(p1, p2, p3, p4)
    result["max_abs_diff_numba_vs_numpy"] = {
        "writhe": float(np.abs(T_numba - T_numpy).max()),
        "gradient": float(
            max(np.abs(dP - G_numpy[:, :, :2]).max(), np.abs(dQ - G_numpy[:, :, 2:]).max())
        ),
    }
    result["writhe_sum"] = float(T_numba.sum())

    result["writhe_numpy"] = _time_us(lambda: topology.gli(p1, p2, p3, p4), n_slow, warm // 10)
    result["writhe_gradient_numpy"] = _time_us(
        lambda: topology.gli_gradient(p1, p2, p3, p4), n_slow, warm // 10
    )
    result["writhe_numba"] = _time_us(lambda: topology.writhe_matrix(P, Q), n_fast, warm)
    result["writhe_gradient_numba"] = _time_us(
        lambda: topology.writhe_matrix_and_gradient(P, Q), n_fast, warm
    )
    sa, ea, sb, eb = P[:-1], P[1:], Q[:-1], Q[1:]
    result["gli_matrix_numba"] = _time_us(lambda: topology.gli_matrix(sa, ea, sb, eb), n_fast, warm)
    result["gli_matrix_gradient_numba"] = _time_us(
        lambda: topology.gli_matrix_and_gradient(sa, ea, sb, eb), n_fast, warm
    )

    try:
        import topoly  # noqa: PLC0415 - optional (`bench` extra)
    except Exception as exc:  # ImportError, or a broken compiled extension
        result["topoly"] = {"skipped": f"topoly not importable: {exc!r}"}
        result["ratio_numba_writhe_over_topoly"] = None
    else:
        P_list, Q_list = P.tolist(), Q.tolist()
        gln = float(topoly.gln(P_list, Q_list, precision_output=12))
        timing = _time_us(
            lambda: topoly.gln(P_list, Q_list, precision_output=12), n_slow, warm // 10
        )
        timing["gln"] = gln
        timing["abs_diff_to_writhe_sum"] = abs(gln - result["writhe_sum"])
        timing["version"] = getattr(topoly, "__version__", "unknown")
        result["topoly"] = timing
        result["ratio_numba_writhe_over_topoly"] = round(
            result["writhe_numba"]["median_us"] / timing["median_us"], 5
        )

    result["desired_writhe_8x6"] = _bench_desired(n_fast)
    T = np.ascontiguousarray(topology.desired_writhe_matrix(8, 6, 1.5, (0.5, 0.5), 0.3))
    result["topology_coordinates_8x6"] = _time_us(
        lambda: topology.topology_coordinates(T), n_fast, warm
    )
    return result


def _bench_desired(calls: int) -> dict:
    """desired_writhe_matrix(8, 6, ...) with (c, d) moving slightly every call (cache
    misses, warm-started fixed point), like interpolating coordinates at 50 Hz."""
    topology._normalised_desired.cache_clear()  # noqa: SLF001 - measure misses, not hits
    c1 = np.linspace(0.40, 0.60, calls)
    c2 = np.linspace(0.60, 0.45, calls)
    d = np.linspace(-0.6, 0.6, calls)
    samples = np.empty(calls)
    iterations = np.empty(calls)
    clock = time.perf_counter_ns
    topology.desired_writhe_matrix_info(8, 6, 2.0, (c1[0], c2[0]), d[0])
    for k in range(calls):
        t0 = clock()
        info = topology.desired_writhe_matrix_info(8, 6, 2.0, (c1[k], c2[k]), d[k])
        samples[k] = clock() - t0
        iterations[k] = info.iterations
    samples *= 1e-3
    return {
        "median_us": round(float(np.median(samples)), 3),
        "p95_us": round(float(np.percentile(samples, 95)), 3),
        "n": int(calls),
        "mean_iterations": round(float(iterations.mean()), 2),
        "max_iterations": int(iterations.max()),
    }


# ----------------------------------------------------------------------------- helpers


def _stats_ms(samples_ms: Sequence[float]) -> dict:
    """{"median", "p95", "n"} [ms] of a sample (NaN-free; empty → None values)."""
    a = np.asarray([s for s in samples_ms if s is not None and math.isfinite(s)], dtype=float)
    if a.size == 0:
        return {"median": None, "p95": None, "n": 0}
    return {"median": round(float(np.median(a)), 4), "p95": round(float(np.percentile(a, 95)), 4),
            "n": int(a.size)}


def _ratio(numerator: float | None, denominator: float | None, digits: int = 4) -> float | None:
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return round(float(numerator) / float(denominator), digits)


def machine_info() -> dict:
    """CPU model, core count, Python and library versions of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    from topo_nao.simulation import versions  # noqa: PLC0415 - keeps `import bench` light

    libs = versions()
    from importlib import metadata  # noqa: PLC0415

    for key, dist in (("ompl", "ompl"), ("topoly", "topoly"), ("qpsolvers", "qpsolvers"), ("daqp", "daqp")):
        try:
            libs[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            libs[key] = "not installed"
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    return {"cpu": cpu, "cores": os.cpu_count(), "cores_usable": affinity,
            "platform": platform.platform(), "python": platform.python_version(), "versions": libs}


# ----------------------------------------------------------------------------- control frame


class _StateGrabber:
    """A recorder (observation.Recorder protocol) that keeps the configuration the
    controller planned from at every frame (it is called right after the frame's solve)."""

    def __init__(self, sim):
        self.sim = sim
        self.states: list[tuple[float, np.ndarray]] = []

    def start(self, scene) -> None:
        pass

    def log_frame(self, frame) -> None:
        self.states.append((frame.time, self.sim.planned_configuration()))

    def close(self) -> None:
        pass


@functools.lru_cache(maxsize=2)
def _holding_state(hold_time: float) -> tuple:
    """The dynamic holding scenario run for ``hold_time`` s.

    Returns (simulation, [(t [s], planned configuration (nq,)) per frame], run metrics).
    Cached: the control-frame, mink and physics sections measure the same states.
    """
    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.simulation import Simulation  # noqa: PLC0415

    sim = Simulation(load_scenario("holding", {"duration": hold_time}))
    grabber = _StateGrabber(sim)
    status, wall = sim.run([grabber])
    metrics = sim.results(status, wall)
    return sim, grabber.states, metrics


def _hold_frames(hold_time: float = 4.0, last_s: float = 1.0) -> tuple:
    """(simulation, [(t, q, targets)] of the frames of the last ``last_s`` s, metrics)."""
    sim, frames, metrics = _holding_state(hold_time)
    states = [(t, q, sim._targets(t)) for t, q in frames if t > hold_time - last_s + 1e-9]  # noqa: SLF001
    return sim, states, metrics


def bench_control_frame(quick: bool = False) -> dict:
    """Time ``TopologyController.solve`` on the frames of an established hold.

    The dynamic holding scenario is run to t = 4 s; the configurations its controller
    planned from during the last second (the hold established, 50 frames) are kept and
    solved again in order, cyclically, by the same controller: each warm start comes from
    the previous frame's solution, as in the run. Also reported: one state solved
    repeatedly (warm start from its own solution, a lower bound) and the median over all
    frames of the 4 s run itself (metrics ``timing_ms.control``, start-up included).

    Returns:
        ``control_frame_ms`` and ``parts_ms`` (skeleton, writhe, qp) {median, p95, n} [ms],
        ``same_state_ms``, ``run_ms``, ``paper_ms`` and ``paper_speedup`` (31 / median).
    """
    repeats, warm = (150, 20) if quick else (2000, 100)
    sim, states, metrics = _hold_frames()
    ctrl = sim.controller
    for k in range(warm):
        t, q, targets = states[k % len(states)]
        ctrl.solve(q, targets, t)
    parts = {"skeleton": [], "writhe": [], "qp": [], "total": []}
    solved = 0
    for k in range(repeats):
        t, q, targets = states[k % len(states)]
        r = ctrl.solve(q, targets, t)
        solved += bool(r.solved)
        for key in parts:
            parts[key].append(r.timings_ms[key])
    t, q, targets = states[-1]
    same = [ctrl.solve(q, targets, t).timings_ms["total"] for _ in range(max(20, repeats // 4))]
    frame = _stats_ms(parts["total"])
    measured = ctrl.measure(q)
    return {
        "scenario": f"holding (dynamic): the {len(states)} frames of t in (3, 4] s, cycled",
        "control_frame_ms": frame,
        "parts_ms": {key: _stats_ms(parts[key]) for key in ("skeleton", "writhe", "qp")},
        "same_state_ms": _stats_ms(same),
        "run_ms": {k: round(metrics["timing_ms"]["control"][k], 4) for k in ("median", "p95")},
        "solved_fraction": round(solved / repeats, 4),
        "state": {"t_s": t, "writhe": {n: round(p.actual.writhe, 4) for n, p in measured.items()}},
        "paper_ms": PAPER_FRAME_MS,
        "paper_speedup": _ratio(PAPER_FRAME_MS, frame["median"], 2),
    }


# ----------------------------------------------------------------------------- mink peer


def _subtree_com_task_class():
    import mink  # noqa: PLC0415

    class SubtreeComTask(mink.Task):
        """CoM of one robot's subtree (mink's ComTask follows only the first robot):
        error c − c_target (3,) [m], Jacobian from ``mj_jacSubtreeCom`` on its root body."""

        k = 3

        def __init__(self, model: mujoco.MjModel, root_body: str, cost: float = 1.0):
            super().__init__(cost=np.full(3, float(cost)), gain=1.0)
            self.model = model
            self.body = model.body(root_body).id
            self.target: np.ndarray | None = None
            self._jac = np.zeros((3, model.nv))

        def set_target_from_configuration(self, configuration) -> None:
            self.target = configuration.data.subtree_com[self.body].copy()

        def compute_error(self, configuration) -> np.ndarray:
            return configuration.data.subtree_com[self.body] - self.target

        def compute_jacobian(self, configuration) -> np.ndarray:
            mujoco.mj_jacSubtreeCom(self.model, configuration.data, self._jac, self.body)
            return self._jac.copy()

    return SubtreeComTask


def bench_mink_peer(quick: bool = False) -> dict:
    """Time ``mink.solve_ik`` on the holding scene with the plain tasks of a frame.

    Same model and state as :func:`bench_control_frame`. Tasks: per robot (a and b) both
    soles as FrameTask equality constraints (4), a subtree-CoM task on its torso, a
    PostureTask; mink's EqualityConstraintTask for the HipYawPitch coupling as a
    constraint; limits ConfigurationLimit and VelocityLimit (the Nao's joint speeds). No
    topology. Solvers: proxqp (the controller's solver, here one-shot through
    qpsolvers) and daqp, where installed.

    Returns:
        per solver {median, p95, n} [ms] or {"skipped": reason}; ``tasks`` (a description).
    """
    try:
        import mink  # noqa: PLC0415
        import qpsolvers  # noqa: PLC0415
    except Exception as exc:  # noqa: BLE001
        return {"skipped": f"mink/qpsolvers not importable: {exc!r}"}
    from topo_nao.nao_limits import JOINT_VMAX  # noqa: PLC0415

    repeats, warm = (100, 10) if quick else (1000, 50)
    sim, frames, _ = _hold_frames()
    states = [q for _, q, _ in frames]
    q = states[-1]
    model = sim.model
    dt = sim.scenario.control_dt
    cfg = mink.Configuration(model)
    cfg.update(q)
    SubtreeComTask = _subtree_com_task_class()
    robots = [r.name for r in sim.scenario.robots]
    feet, tasks = [], []
    for r in robots:
        for site in ("l_sole", "r_sole"):
            task = mink.FrameTask(f"{r}/{site}", "site", position_cost=1.0, orientation_cost=1.0)
            task.set_target_from_configuration(cfg)
            feet.append(task)
        com = SubtreeComTask(model, f"{r}/torso", cost=1.0)
        com.set_target_from_configuration(cfg)
        tasks.append(com)
    posture = mink.PostureTask(model, cost=0.05)
    posture.set_target(q)
    tasks.append(posture)
    constraints = list(feet)
    if model.neq:
        constraints.append(mink.EqualityConstraintTask(model, cost=1.0))
    velocities = {}
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            name = model.joint(j).name
            velocities[name] = JOINT_VMAX.get(name.split("/", 1)[-1], 4.0)
    limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, velocities)]
    out: dict = {
        "tasks": f"{len(feet)} sole FrameTasks as equality constraints, {len(robots)} per-robot "
                 "subtree-CoM tasks, PostureTask, HipYawPitch EqualityConstraintTask; "
                 "ConfigurationLimit + VelocityLimit; no topology",
        "nv": int(model.nv),
    }
    for solver in ("proxqp", "daqp"):
        if solver not in qpsolvers.available_solvers:
            out[solver] = {"skipped": f"{solver} not installed for qpsolvers"}
            continue
        samples = []
        for k in range(warm + repeats):
            cfg.update(states[k % len(states)])
            t0 = time.perf_counter()
            v = mink.solve_ik(cfg, tasks, dt, solver, damping=1e-3, limits=limits, constraints=constraints)
            el = (time.perf_counter() - t0) * 1e3
            if k >= warm:
                samples.append(el)
        out[solver] = _stats_ms(samples)
        out[solver]["finite"] = bool(np.all(np.isfinite(v)))
    return out
