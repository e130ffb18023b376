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
from topo_nao.outputs import jsonable as _jsonable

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
            "platform": platform.platform(), "python": platform.python_version(), "versions": libs,
            "load_average": [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None}


# ----------------------------------------------------------------------------- control frame


class _StateGrabber:
    """A recorder (observation.Recorder protocol) that keeps, at every frame, the
    configuration the controller planned from (it is called right after the frame's solve),
    the measured configuration, the frame's control time [ms] and the first pair's writhe."""

    def __init__(self, sim):
        self.sim = sim
        self.states: list[tuple[float, np.ndarray]] = []
        self.measured: list[np.ndarray] = []
        self.control_ms: list[float] = []
        self.writhe: list[float] = []

    def start(self, scene) -> None:
        pass

    def log_frame(self, frame) -> None:
        self.states.append((frame.time, self.sim.planned_configuration()))
        self.measured.append(self.sim.data.qpos.copy())
        self.control_ms.append(frame.scalars.get("timing_ms/control", math.nan))
        self.writhe.append(frame.pairs[0].actual.writhe if frame.pairs else math.nan)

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
    parts: dict[str, list[float]] = {}
    solved = 0
    for k in range(repeats):
        t, q, targets = states[k % len(states)]
        r = ctrl.solve(q, targets, t)
        solved += bool(r.solved)
        for key, value in r.timings_ms.items():
            parts.setdefault(key, []).append(value)
    t, q, targets = states[-1]
    same = [ctrl.solve(q, targets, t).timings_ms["total"] for _ in range(max(20, repeats // 4))]
    frame = _stats_ms(parts["total"])
    measured = ctrl.measure(q)
    return {
        "scenario": f"holding (dynamic): the {len(states)} frames of t in (3, 4] s, cycled",
        "control_frame_ms": frame,
        "parts_ms": {key: _stats_ms(v) for key, v in parts.items() if key != "total"},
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


# ----------------------------------------------------------------------------- RRT-Connect peer

ARM_JOINTS = tuple(f"{side}{j}" for side in "LR" for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll"))
"""The 8 arm joints of the reaching and re-planning problems (per robot, Aldebaran names)."""

LEG_WORDS = ("Hip", "Knee", "Ankle")


def _body_ancestors(model: mujoco.MjModel, body: int) -> set[int]:
    out = set()
    while body > 0:
        out.add(body)
        body = int(model.body_parentid[body])
    return out


class RobotValidityChecker:
    """Validity of configurations of some joints of one robot, by MuJoCo collision checks.

    A configuration (values of ``joints``, the rest of the scene from :meth:`set_background`)
    is valid when

    - every geom of the robot that the planned joints move is clear of every geom of the
      partner: ``mj_geomDistance`` > ``clearance`` (after a bounding-sphere pre-check).
      Pairs whose relative pose the planned joints cannot change (a's torso or, in an arm
      query, its feet against b's) are the same in every configuration of a query, so they
      are not part of validity; :attr:`static_clear` says whether they are clear;
    - with ``self_collision``, the robot's geoms that the planned joints move are clear of
      its own other geoms, except pairs on the same or adjacent (parent–child) bodies and
      pairs already penetrating in the reference posture (as MoveIt's "default" collisions);
    - with ``balance``: both soles within ``foot_tolerance`` = (position [m], angle [rad])
      of their reference poses and the robot's CoM ground projection at least
      ``com_margin`` [m] inside the support polygon of its soles.

    Args:
        model: scene model. joints: full joint names (``a/LShoulderPitch``); a coupled
            joint (``a/RHipYawPitch`` when ``a/LHipYawPitch`` is planned) follows its
            master. reference_qpos: the reference posture (nq,) (self-collision filter,
            sole poses). robot, partner: name prefixes.
    """

    def __init__(self, model: mujoco.MjModel, joints: Sequence[str], reference_qpos: np.ndarray,
                 robot: str = "a", partner: str = "b", self_collision: bool = True,
                 balance: bool = False, com_margin: float = 0.01,
                 foot_tolerance: tuple[float, float] = (0.005, 0.05), clearance: float = 0.0):
        from topo_nao.robots import robot_geoms  # noqa: PLC0415

        self.model = model
        self.data = mujoco.MjData(model)
        self._fromto = np.zeros(6)
        self.joints = list(joints)
        ids = [model.joint(n).id for n in self.joints]
        self.qpos_adr = model.jnt_qposadr[ids].astype(np.int64)
        self.lower = model.jnt_range[ids, 0].copy()
        self.upper = model.jnt_range[ids, 1].copy()
        coupled = []
        for i, n in enumerate(self.joints):
            if n.endswith("/LHipYawPitch"):
                coupled.append((i, int(model.joint(n.replace("LHipYawPitch", "RHipYawPitch")).qposadr[0])))
        self.coupled = coupled
        self.clearance = float(clearance)
        # Bodies the planned joints move.
        moving_bodies = set()
        joint_bodies = {int(model.jnt_bodyid[j]) for j in ids}
        for b in range(model.nbody):
            if _body_ancestors(model, b) & joint_bodies:
                moving_bodies.add(b)
        if coupled:
            rb = int(model.jnt_bodyid[model.joint(f"{robot}/RHipYawPitch").id])
            moving_bodies |= {b for b in range(model.nbody) if rb in _body_ancestors(model, b)}
        own, other = robot_geoms(model, robot), robot_geoms(model, partner)
        moving = np.array([model.geom_bodyid[g] in moving_bodies for g in own])
        pairs = np.array([(g1, g2) for g1 in own for g2 in other], dtype=np.int64).reshape(-1, 2)
        pair_moving = np.repeat(moving, len(other))
        self.partner_pairs = pairs[pair_moving]
        self.static_pairs = pairs[~pair_moving]
        self.self_pairs = np.zeros((0, 2), dtype=np.int64)
        self.filtered_self_pairs = 0
        self.data.qpos[:] = reference_qpos
        mujoco.mj_kinematics(model, self.data)
        if self_collision:
            cand = []
            parent = model.body_parentid
            for i, g1 in enumerate(own):
                for j, g2 in enumerate(own):
                    if j <= i or not (moving[i] or moving[j]):
                        continue
                    b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
                    if b1 == b2 or parent[b1] == b2 or parent[b2] == b1:
                        continue
                    if moving[i] and moving[j] and not self._relative(b1, b2, joint_bodies):
                        continue
                    cand.append((g1, g2))
            cand = np.array(cand, dtype=np.int64).reshape(-1, 2)
            keep = [self._distance(g1, g2) > 0.0 for g1, g2 in cand]
            self.filtered_self_pairs = int(len(cand) - sum(keep))
            self.self_pairs = cand[np.array(keep, dtype=bool)] if len(cand) else cand
        self.moving_pairs = np.vstack([self.partner_pairs, self.self_pairs])
        self._rsum = model.geom_rbound[self.moving_pairs[:, 0]] + model.geom_rbound[self.moving_pairs[:, 1]]
        self.balance = balance
        self.com_margin = float(com_margin)
        self.foot_tolerance = (float(foot_tolerance[0]), float(foot_tolerance[1]))
        self.sole_sites = [model.site(f"{robot}/{s}").id for s in ("l_sole", "r_sole")]
        self.sole_geoms = [model.geom(f"{robot}/{s}").id for s in ("l_sole", "r_sole")]
        self.sole_pos = self.data.site_xpos[self.sole_sites].copy()
        self.sole_mat = self.data.site_xmat[self.sole_sites].reshape(-1, 3, 3).copy()
        self.bodies = np.array([b for b in range(model.nbody) if model.body(b).name.startswith(f"{robot}/")])
        self.body_mass = model.body_mass[self.bodies]
        self.static_clear = True
        self.checks = 0
        self.set_background(reference_qpos)

    def _relative(self, b1: int, b2: int, joint_bodies: set[int]) -> bool:
        """Can a planned joint move body b1 relative to body b2?"""
        return bool((_body_ancestors(self.model, b1) ^ _body_ancestors(self.model, b2)) & joint_bodies)

    def _distance(self, g1: int, g2: int, cap: float = 0.05) -> float:
        return mujoco.mj_geomDistance(self.model, self.data, int(g1), int(g2), cap, self._fromto)

    @property
    def dimension(self) -> int:
        return len(self.joints)

    def set_background(self, qpos: np.ndarray) -> None:
        """The rest of the scene (nq,): partner pose, the robot's unplanned joints."""
        self.background = np.array(qpos, dtype=float)
        self.data.qpos[:] = self.background
        mujoco.mj_kinematics(self.model, self.data)
        self.static_clear = self._clear(self.static_pairs)

    def configure(self, values: Sequence[float]) -> mujoco.MjData:
        """Set the planned joints to ``values`` (kinematics updated); returns the MjData."""
        q = self.data.qpos
        q[self.qpos_adr] = values
        for i, adr in self.coupled:
            q[adr] = q[self.qpos_adr[i]]
        mujoco.mj_kinematics(self.model, self.data)
        return self.data

    def _clear(self, pairs: np.ndarray, rsum: np.ndarray | None = None) -> bool:
        if len(pairs) == 0:
            return True
        xpos = self.data.geom_xpos
        diff = xpos[pairs[:, 0]] - xpos[pairs[:, 1]]
        if rsum is None:
            rsum = self.model.geom_rbound[pairs[:, 0]] + self.model.geom_rbound[pairs[:, 1]]
        gap = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - rsum
        for k in np.flatnonzero(gap <= self.clearance):
            if self._distance(pairs[k, 0], pairs[k, 1]) <= self.clearance:
                return False
        return True

    def min_distance(self, values: Sequence[float]) -> float:
        """Smallest signed distance [m] (capped at 0.05) over the pairs validity checks."""
        self.configure(values)
        return min((self._distance(g1, g2) for g1, g2 in self.moving_pairs), default=0.05)

    def balance_margins(self) -> tuple[float, float, float]:
        """(largest sole displacement [m], largest sole rotation [rad], CoM margin [m])
        of the configured state."""
        from topo_nao.tasks import point_polygon_margin, support_polygon  # noqa: PLC0415

        d = self.data
        shift = float(np.max(np.linalg.norm(d.site_xpos[self.sole_sites] - self.sole_pos, axis=1)))
        angle = 0.0
        for k, s in enumerate(self.sole_sites):
            R = self.sole_mat[k].T @ d.site_xmat[s].reshape(3, 3)
            angle = max(angle, math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))))
        com = (self.body_mass @ d.xipos[self.bodies]) / self.body_mass.sum()
        margin = point_polygon_margin(com[:2], support_polygon(self.model, d, self.sole_geoms))
        return shift, angle, margin

    def is_valid(self, values: Sequence[float]) -> bool:
        """Validity of one configuration of the planned joints (see the class)."""
        self.checks += 1
        self.configure(values)
        if self.balance:
            shift, angle, margin = self.balance_margins()
            if shift > self.foot_tolerance[0] or angle > self.foot_tolerance[1] or margin < self.com_margin:
                return False
        return self._clear(self.moving_pairs, self._rsum)

    def __call__(self, state) -> bool:
        """OMPL validity callback (a RealVectorStateSpace state)."""
        return self.is_valid([state[i] for i in range(len(self.joints))])

    def values(self, qpos: np.ndarray) -> np.ndarray:
        """The planned joints' values in a configuration (nq,)."""
        return np.asarray(qpos)[self.qpos_adr].copy()


class HoldWritheProbe:
    """Writhe of the holding pair (a/l_hand-r_hand against b/head-l_foot by default) in
    an MjData with current kinematics, via topo_nao.skeleton and topo_nao.topology."""

    def __init__(self, model: mujoco.MjModel, paths: tuple[str, str] = ("a/l_hand-r_hand", "b/head-l_foot")):
        from topo_nao.skeleton import SkeletonPoints  # noqa: PLC0415

        (self.r1, self.p1), (self.r2, self.p2) = (p.split("/", 1) for p in paths)
        self.skeleton = SkeletonPoints(model, {self.r1: "nao", self.r2: "nao"} if self.r1 != self.r2 else {self.r1: "nao"})

    def __call__(self, data: mujoco.MjData) -> float:
        sk = self.skeleton
        sk.update(data, jacobians=False)
        return float(topology.writhe_matrix(sk.path_points(self.r1, self.p1), sk.path_points(self.r2, self.p2)).sum())


def _topological_goal(si, checker: RobotValidityChecker, probe: HoldWritheProbe, threshold: float,
                      rng: np.random.Generator, deadline: list[float], tries_per_sample: int = 200):
    """An OMPL goal region {q : |w(q)| ≥ threshold} (a GoalSampleableRegion subclass).

    ``distanceGoal`` = max(0, threshold − |w|); ``sampleGoal`` draws configurations
    uniformly in the joint ranges and returns the first of ``tries_per_sample`` that
    passes the threshold (OMPL then discards the invalid ones); if none does, or the
    ``deadline[0]`` (perf_counter) has passed, it returns a state outside the bounds,
    which OMPL skips.
    """
    from ompl import base as ob  # noqa: PLC0415

    class TopologicalGoal(ob.GoalSampleableRegion):
        def __init__(self):
            super().__init__(si)
            self.setThreshold(1e-9)
            self.samples = 0
            self.hits = 0

        def writhe(self, values) -> float:
            return probe(checker.configure(values))

        def distanceGoal(self, state) -> float:  # noqa: N802 - OMPL API
            values = [state[i] for i in range(checker.dimension)]
            return max(0.0, threshold - abs(self.writhe(values)))

        def sampleGoal(self, state) -> None:  # noqa: N802
            for _ in range(tries_per_sample):
                if time.perf_counter() > deadline[0]:
                    break
                values = rng.uniform(checker.lower, checker.upper)
                self.samples += 1
                if abs(self.writhe(values)) >= threshold:
                    self.hits += 1
                    for i, v in enumerate(values):
                        state[i] = float(v)
                    return
            for i in range(checker.dimension):
                state[i] = float(checker.upper[i]) + 1.0

        def maxSampleCount(self) -> int:  # noqa: N802
            return 2**31 - 1

        def couldSample(self) -> bool:  # noqa: N802
            return True

    return TopologicalGoal()


_OMPL_SEED = 2010
_ompl_seeded = False


def _ompl():
    """(ob, og, ou) with OMPL's log quieted and its RNG seeded once per process.

    OMPL seeds all its random generators from one global seed that can be set only before
    the first one is made; the trials of this bench are successive draws after it.
    """
    global _ompl_seeded
    from ompl import base as ob, geometric as og, util as ou  # noqa: PLC0415

    ou.setLogLevel(ou.LOG_NONE)
    if not _ompl_seeded:
        ou.RNG.setSeed(_OMPL_SEED)
        _ompl_seeded = True
    return ob, og, ou


def state_space(checker: RobotValidityChecker):
    """OMPL real-vector space over the checker's joints, bounded by their ranges."""
    ob, _, _ = _ompl()
    n = checker.dimension
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(checker.lower[i]))
        bounds.setHigh(i, float(checker.upper[i]))
    space.setBounds(bounds)
    return space


def plan_rrtconnect(checker: RobotValidityChecker, start: Sequence[float], goal: Sequence[float] | None,
                    budget_s: float, goal_region: Callable | None = None) -> dict:
    """One RRT-Connect query in the joint box of ``checker`` with it as validity checker.

    Args:
        start: start values (dimension,). goal: goal values, or None with ``goal_region``
            (a callable si → OMPL goal) instead.
        budget_s: planning time budget [s].

    Returns:
        {"solved" (exact solution), "time_ms" (wall time of setup + solve), "status",
        "checks" (validity calls), "waypoints"}.
    """
    ob, og, _ = _ompl()
    n = checker.dimension
    space = state_space(checker)
    checks0 = checker.checks
    t0 = time.perf_counter()
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(checker)
    s = space.allocState()
    for i in range(n):
        s[i] = float(start[i])
    keep = []
    if goal is not None:
        g = space.allocState()
        for i in range(n):
            g[i] = float(goal[i])
        ss.setStartAndGoalStates(s, g)
    else:
        ss.setStartState(s)
        region = goal_region(ss.getSpaceInformation())
        keep.append(region)
        ss.setGoal(region)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    status = ss.solve(float(budget_s))
    elapsed = (time.perf_counter() - t0) * 1e3
    solved = bool(ss.haveExactSolutionPath())
    waypoints = int(ss.getSolutionPath().getStateCount()) if solved else 0
    return {"solved": solved, "time_ms": round(elapsed, 3), "status": str(status),
            "checks": checker.checks - checks0, "waypoints": waypoints}


def _clip_into(checker: RobotValidityChecker, values: np.ndarray) -> np.ndarray:
    return np.clip(values, checker.lower, checker.upper)


def _nearest_valid(checker: RobotValidityChecker, values: np.ndarray, rng: np.random.Generator,
                   radii: Sequence[float] = (0.02, 0.05, 0.1, 0.2), attempts: int = 25) -> np.ndarray | None:
    """A valid configuration near ``values`` (MoveIt's FixStartStateCollision: random
    samples in growing boxes around it); ``values`` itself when valid; None if none found."""
    values = _clip_into(checker, values)
    if checker.is_valid(values):
        return values
    for r in radii:
        for _ in range(attempts):
            cand = _clip_into(checker, values + rng.uniform(-r, r, len(values)))
            if checker.is_valid(cand):
                return cand
    return None


def _summarise(trials: list[dict], budget_s: float) -> dict:
    ok = [t["time_ms"] for t in trials if t["solved"]]
    return {"trials": len(trials), "success_rate": round(len(ok) / len(trials), 4) if trials else None,
            "median_ms": _stats_ms(ok)["median"], "p95_ms": _stats_ms(ok)["p95"],
            "median_ms_all": _stats_ms([t["time_ms"] for t in trials])["median"],
            "budget_s": budget_s}


class _KinematicHolding:
    """The holding scenario in kinematic mode (the paper's motion synthesis), stepped here
    frame by frame so that every frame's compute time (solve + integration) and writhe are
    taken."""

    def __init__(self):
        from topo_nao.scenario import load_scenario  # noqa: PLC0415
        from topo_nao.simulation import Simulation  # noqa: PLC0415

        self.sim = Simulation(load_scenario("holding", {"mode": "kinematic"}))
        self.model, self.data = self.sim.model, self.sim.data
        self.qpos0 = self.data.qpos.copy()
        self.k = 0
        self.times: list[float] = []
        self.writhe: list[float] = []
        self.frame_ms: list[float] = []
        self.solved: list[bool] = []

    @property
    def t(self) -> float:
        return self.k * self.sim.scenario.control_dt

    def step(self) -> None:
        sim, m, d = self.sim, self.model, self.data
        dt = sim.scenario.control_dt
        t = self.t
        t0 = time.perf_counter()
        r = sim.controller.solve(d.qpos, sim._targets(t), t)  # noqa: SLF001
        mujoco.mj_integratePos(m, d.qpos, r.delta_q, 1.0)
        for _ in range(sim.scenario.controller.iterations - 1):
            extra = sim.controller.solve(d.qpos, sim._targets(t), t)  # noqa: SLF001
            mujoco.mj_integratePos(m, d.qpos, extra.delta_q, 1.0)
        self.frame_ms.append((time.perf_counter() - t0) * 1e3)
        self.times.append(t)
        self.writhe.append(r.pairs[0].actual.writhe)
        self.solved.append(bool(r.solved))
        self.k += 1
        for adr, _act, value in sim.partner.values(t + dt):
            d.qpos[adr] = value
        mujoco.mj_kinematics(m, d)

    def run_until(self, t_end: float) -> None:
        while self.t < t_end - 1e-9:
            self.step()


def _robot_joints(model: mujoco.MjModel, robot: str, legs: bool) -> list[str]:
    """Hinge joints of a robot, without the coupled RHipYawPitch (it follows LHipYawPitch)."""
    out = []
    for j in range(model.njnt):
        name = model.joint(j).name
        if not name.startswith(f"{robot}/") or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        if name.endswith("RHipYawPitch"):
            continue
        if not legs and any(w in name for w in LEG_WORDS):
            continue
        out.append(name)
    return out


def bench_rrtconnect(quick: bool = False, threshold: float = 0.4) -> dict:
    """RRT-Connect (OMPL) against the topology controller on three problems.

    Validity (all problems): robot a's geoms clear of robot b's (``mj_geomDistance`` > 0),
    a's moving geoms clear of its own other geoms (adjacent bodies and pairs touching in
    the stand posture excepted). The controller's side comes from the holding scenario
    run kinematically here (the paper's motion synthesis; one QP per frame), its compute
    time per frame being solve + integration.

    a. Reaching: a's 8 arm joints from the stand posture to the posture the controller
       reached (final frame), the rest of the scene at that final state. Controller: the
       summed frame times until its writhe first comes within 0.05 of its final value.
    b. Re-planning: in the dynamic partner-moves scenario b sways, swings its arms and
       twists its trunk while a holds it; every 0.25 s from t = 5 s (a re-planning event)
       RRT-Connect plans a's arms from where they were at the previous event to where the
       controller holds them now, against b's new pose (all as measured). A start or goal
       in collision (the partner moved into the arms, or contact) is first moved to a
       nearby valid configuration (MoveIt's FixStartStateCollision), its time included.
       The controller tracks the moving partner with one frame per 20 ms.
    c. Whole body: a's joints (25: 26 hinges, RHipYawPitch coupled) from the stand
       posture; valid also needs balance: both soles within 5 mm / 0.05 rad of their
       initial poses and the CoM ground projection ≥ 1 cm inside the support polygon.
       Simplification: the torso is fixed in the world (no floating base), so moving the
       legs moves the feet, and the feet tolerance makes the legs a closed chain; goal
       given only topologically, |w| ≥ ``threshold`` (a GoalSampleableRegion sampled by
       rejection). ``upper_body`` is the same without the legs (14 joints; legs at the
       stand posture, so the feet hold by construction; balance still checked).
       Controller: frames until |w| ≥ threshold.
       ``whole_body_constrained`` is the same query and budget planned the way closed
       chains are planned (OMPL's constrained planning, :func:`plan_constrained_rrtconnect`):
       RRT-Connect on a ProjectedStateSpace whose constraint is both feet at their start
       poses, with a's floating base added to the space (6 dofs, :data:`BASE_BOUNDS`) so
       that the legs can move as they do under the controller; validity as above.
       ``whole_body_constrained_atlas``: the same on an AtlasStateSpace.

    Returns:
        {"reach", "replan", "whole_body", "whole_body_constrained",
        "whole_body_constrained_atlas", "upper_body"} each with
        success_rate and median_ms (successful trials) and the controller's figures, or
        {"skipped": reason}.
    """
    try:
        _ompl()
    except Exception as exc:  # noqa: BLE001 - ImportError or a broken extension
        return {"skipped": f"ompl not importable: {exc!r}"}
    from importlib import metadata  # noqa: PLC0415

    reach_trials, reach_budget = (3, 2.0) if quick else (10, 5.0)
    events, replan_budget, event_dt = (6, 1.0, 0.25) if quick else (16, 2.0, 0.25)
    wb_trials, wb_budget = (2, 2.0) if quick else (5, 10.0)
    hold_time = 4.0 if quick else 6.0
    rng = np.random.default_rng(2010)
    out: dict = {"ompl": metadata.version("ompl"), "planner": "RRTConnect (OMPL defaults: range 20% of the "
                 "space extent, motion checks at 1% resolution)",
                 "validity": "mj_geomDistance > 0 for a-vs-b geom pairs and a's moving-vs-own geom pairs "
                             "(adjacent bodies and pairs touching at stand excepted); whole body adds balance",
                 "trials_note": "OMPL's RNG is seeded once per process (seed 2010); trials are successive draws"}

    run = _KinematicHolding()
    m = run.model
    run.run_until(hold_time)
    q_hold = run.data.qpos.copy()
    ws, ms = np.array(run.writhe), np.array(run.frame_ms)
    w_final = ws[-1]

    # a. Reaching.
    arm = [f"a/{j}" for j in ARM_JOINTS]
    checker = RobotValidityChecker(m, arm, run.qpos0)
    checker.set_background(q_hold)
    start = checker.values(run.qpos0)
    goal = _nearest_valid(checker, checker.values(q_hold), rng)
    k_reach = int(np.argmax(np.abs(ws - w_final) <= 0.05))
    controller_reach_ms = float(ms[:k_reach].sum())
    reach: dict = {"dof": len(arm), "start_valid": bool(checker.is_valid(start)), "goal_valid": goal is not None,
                   "goal_moved_out_of_collision": bool(goal is not None and not np.array_equal(
                       goal, _clip_into(checker, checker.values(q_hold)))),
                   "controller": {"reach_ms": round(controller_reach_ms, 3), "frames": k_reach,
                                  "writhe_final": round(float(w_final), 4), "hold_time_s": hold_time,
                                  "note": "deterministic: one run"}}
    if goal is not None and reach["start_valid"]:
        trials = [plan_rrtconnect(checker, start, goal, reach_budget) for _ in range(reach_trials)]
        reach.update(_summarise(trials, reach_budget))
        reach["validity_checks_median"] = int(np.median([t["checks"] for t in trials]))
    else:
        reach.update({"skipped": "start or goal posture in collision"})
    reach["ratio_rrtconnect_vs_controller"] = _ratio(reach.get("median_ms"), controller_reach_ms)
    reach["self_pairs_checked"] = int(len(checker.self_pairs))
    reach["self_pairs_excepted_touching_at_stand"] = checker.filtered_self_pairs
    reach["validity_check_us"] = _time_us(lambda: checker.is_valid(start), 200, 20)["median_us"]
    out["reach"] = reach

    # c. Whole body and upper body (from the stand posture, b as in the scenario).
    run_ws = np.abs(ws)
    k_thr = int(np.argmax(run_ws >= threshold)) if np.any(run_ws >= threshold) else None
    controller_wb = {"success_rate": 1.0 if k_thr is not None else 0.0,
                     "time_ms": round(float(ms[:k_thr].sum()), 3) if k_thr is not None else None,
                     "frames": k_thr, "note": "deterministic: one run (all 25 joints, feet and balance rows)"}
    probe = HoldWritheProbe(m)
    for key, legs in (("whole_body", True), ("upper_body", False)):
        joints = _robot_joints(m, "a", legs)
        wb = RobotValidityChecker(m, joints, run.qpos0, balance=True,
                                  com_margin=run.sim.scenario.constraints.com_margin)
        wb.set_background(run.qpos0)
        start = wb.values(run.qpos0)
        entry: dict = {"dof": len(joints), "threshold_abs_writhe": threshold, "start_valid": bool(wb.is_valid(start)),
                       "start_writhe": round(probe(wb.configure(start)), 4)}
        trials, samples, hits = [], 0, 0
        for _ in range(wb_trials):
            deadline = [0.0]
            goals = []

            def region(si, wb=wb, deadline=deadline, goals=goals):
                g = _topological_goal(si, wb, probe, threshold, rng, deadline)
                goals.append(g)
                return g

            deadline[0] = time.perf_counter() + wb_budget
            trials.append(plan_rrtconnect(wb, start, None, wb_budget, goal_region=region))
            samples += goals[0].samples
            hits += goals[0].hits
        entry.update(_summarise(trials, wb_budget))
        uniform = [wb.is_valid(rng.uniform(wb.lower, wb.upper)) for _ in range(300 if quick else 3000)]
        entry["uniform_samples_valid_fraction"] = round(float(np.mean(uniform)), 5)
        entry["goal_samples"] = samples
        entry["goal_samples_topological_hits"] = hits
        entry["controller"] = controller_wb
        out[key] = entry
    out["whole_body"]["simplification"] = (
        "torso fixed in the world (no floating base); the legs are in the space and the feet must stay "
        "within 5 mm / 0.05 rad of their initial poses (a closed chain that uniform sampling almost never "
        "meets), CoM projection >= com_margin inside the support polygon")
    out["upper_body"]["simplification"] = "legs held at the stand posture (out of the space); balance still checked"
    out["whole_body_constrained"] = bench_whole_body_constrained(
        m, run.qpos0, run.sim.scenario.constraints.com_margin, probe, threshold, rng, wb_trials, wb_budget)
    out["whole_body_constrained"]["controller"] = controller_wb
    out["whole_body_constrained_atlas"] = bench_whole_body_constrained(
        m, run.qpos0, run.sim.scenario.constraints.com_margin, probe, threshold, rng, wb_trials, wb_budget,
        atlas=True)
    out["whole_body_constrained_atlas"]["controller"] = controller_wb

    # b. Re-planning while the partner moves (the built-in partner-moves scenario).
    out["replan"] = _bench_replan(checker, probe, threshold, rng, quick, events, event_dt, replan_budget)
    return out


# ----------------------------------------------------------------------------------------
# c'. Whole body on the feet-planted manifold: OMPL's constrained planning
# ----------------------------------------------------------------------------------------


BASE_BOUNDS = np.array([[-0.08, 0.08], [-0.08, 0.08], [-0.12, 0.01],
                        [-0.4, 0.4], [-0.4, 0.4], [-0.4, 0.4]])
"""Bounds of the floating base's offset from the reference: x, y, z [m] (world frame),
rotation vector r [rad] (body frame; torso orientation = reference ⊗ exp(r))."""


def _right_jacobian_so3(r: np.ndarray) -> np.ndarray:
    """J_r(r) (3, 3): body angular velocity of R0·exp([r]×) is ω = J_r(r) ṙ,
    J_r = I − (1 − cos θ)/θ² [r]× + (θ − sin θ)/θ³ [r]×² (θ = |r|)."""
    x, y, z = float(r[0]), float(r[1]), float(r[2])
    t2 = x * x + y * y + z * z
    if t2 < 1e-16:
        a, b = 0.5, 1.0 / 6.0
    else:
        t = math.sqrt(t2)
        a, b = (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / (t2 * t)
    # [r]×² = r rᵀ − θ² I
    return np.array([[1.0 + b * (x * x - t2), a * z + b * x * y, -a * y + b * x * z],
                     [-a * z + b * x * y, 1.0 + b * (y * y - t2), a * x + b * y * z],
                     [a * y + b * x * z, -a * x + b * y * z, 1.0 + b * (z * z - t2)]])


class FloatingBaseChecker(RobotValidityChecker):
    """:class:`RobotValidityChecker` whose configuration also moves the robot's floating
    base, so that the legs can move with both feet planted (a closed chain with 5 free
    dofs, the controller's situation) instead of being locked by a torso fixed in the world.

    Values: (dx, dy, dz [m], r [rad] (3), joints...) of length 6 + len(joints); the base
    offsets are bounded by :data:`BASE_BOUNDS`. Every geom of the robot now moves, so all
    of its geom pairs with the partner are checked (none is static). Balance as in the
    parent class (feet within tolerance of their reference poses, CoM margin).
    """

    def __init__(self, model: mujoco.MjModel, joints: Sequence[str], reference_qpos: np.ndarray,
                 robot: str = "a", **kwargs):
        self._configured = None
        super().__init__(model, joints, reference_qpos, robot=robot, **kwargs)
        self._configured = None
        root = model.joint(f"{robot}/root")
        self.root_qadr, self.root_dadr = int(root.qposadr[0]), int(root.dofadr[0])
        ref = np.asarray(reference_qpos, dtype=float)
        self.base_pos0 = ref[self.root_qadr:self.root_qadr + 3].copy()
        self.base_quat0 = ref[self.root_qadr + 3:self.root_qadr + 7].copy()
        self.joint_dofs = model.jnt_dofadr[[model.joint(n).id for n in self.joints]].astype(np.int64)
        self.coupled_dofs = [(i, int(model.jnt_dofadr[model.jnt_qposadr.tolist().index(adr)]))
                             for i, adr in self.coupled]
        self.lower = np.concatenate([BASE_BOUNDS[:, 0], self.lower])
        self.upper = np.concatenate([BASE_BOUNDS[:, 1], self.upper])
        self.partner_pairs = np.vstack([self.partner_pairs, self.static_pairs])
        self.static_pairs = np.zeros((0, 2), dtype=np.int64)
        self.moving_pairs = np.vstack([self.partner_pairs, self.self_pairs])
        self._rsum = model.geom_rbound[self.moving_pairs[:, 0]] + model.geom_rbound[self.moving_pairs[:, 1]]
        self._quat = np.zeros(4)
        self._quat_buf, self._vel_buf = np.zeros(4), np.zeros(3)
        self._jacp, self._jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    @property
    def dimension(self) -> int:
        return 6 + len(self.joints)

    def set_background(self, qpos: np.ndarray) -> None:
        self._configured = None
        super().set_background(qpos)

    def configure(self, values: Sequence[float]) -> mujoco.MjData:
        values = np.asarray(values, dtype=float)
        if self._configured is not None and np.array_equal(values, self._configured):
            return self.data  # OMPL's projection asks F and J at the same point in turn
        self._configured = values.copy()
        q = self.data.qpos
        q[self.root_qadr:self.root_qadr + 3] = self.base_pos0 + values[:3]
        self._quat[:] = self.base_quat0
        mujoco.mju_quatIntegrate(self._quat, values[3:6], 1.0)
        q[self.root_qadr + 3:self.root_qadr + 7] = self._quat
        return super().configure(values[6:])

    def __call__(self, state) -> bool:
        return self.is_valid([state[i] for i in range(self.dimension)])

    def values(self, qpos: np.ndarray) -> np.ndarray:
        """Values of a configuration (nq,) whose base is at the reference (offsets 0)."""
        return np.concatenate([np.zeros(6), np.asarray(qpos)[self.qpos_adr]])

    def feet_residual(self, values: Sequence[float]) -> np.ndarray:
        """(12,): per sole, position − reference [m] and the rotation vector of
        R·R_refᵀ [rad] (world frame)."""
        d = self.configure(values)
        out = np.empty(12)
        quat, vel = self._quat_buf, self._vel_buf
        for k, s in enumerate(self.sole_sites):
            out[6 * k:6 * k + 3] = d.site_xpos[s] - self.sole_pos[k]
            err = d.site_xmat[s].reshape(3, 3) @ self.sole_mat[k].T
            mujoco.mju_mat2Quat(quat, err.ravel())
            mujoco.mju_quat2Vel(vel, quat, 1.0)
            out[6 * k + 3:6 * k + 6] = vel
        return out

    def feet_jacobian(self, values: Sequence[float]) -> np.ndarray:
        """(12, dimension) Jacobian of :meth:`feet_residual` (the rotation rows to first
        order in the residual: the soles' angular Jacobians)."""
        values = np.asarray(values, dtype=float)
        m, d = self.model, self.configure(values)
        mujoco.mj_comPos(m, d)
        jacp, jacr = self._jacp, self._jacr
        Jr = _right_jacobian_so3(values[3:6])
        out = np.empty((12, self.dimension))
        for k, s in enumerate(self.sole_sites):
            mujoco.mj_jacSite(m, d, jacp, jacr, s)
            for rows, jac in ((slice(6 * k, 6 * k + 3), jacp), (slice(6 * k + 3, 6 * k + 6), jacr)):
                out[rows, 0:3] = jac[:, self.root_dadr:self.root_dadr + 3]
                out[rows, 3:6] = jac[:, self.root_dadr + 3:self.root_dadr + 6] @ Jr
                cols = jac[:, self.joint_dofs].copy()
                for i, dof in self.coupled_dofs:
                    cols[:, i] += jac[:, dof]
                out[rows, 6:] = cols
        return out


def _feet_constraint(checker: FloatingBaseChecker):
    """An ``ompl.base.Constraint`` F(x) = feet residual (12 rows) on the checker's values."""
    ob, _, _ = _ompl()

    class FeetPlanted(ob.Constraint):
        def __init__(self):
            super().__init__(checker.dimension, 12)

        def function(self, x, out):
            out[:] = checker.feet_residual(x)

        def jacobian(self, x, out):
            out[:, :] = checker.feet_jacobian(x)

    return FeetPlanted()


def plan_constrained_rrtconnect(checker: FloatingBaseChecker, start: Sequence[float], budget_s: float,
                                probe: HoldWritheProbe, threshold: float, rng: np.random.Generator,
                                tries_per_sample: int = 200, goal_sigma: float = 0.1,
                                prefilter_margin: float = 0.1, atlas: bool = False) -> dict:
    """RRT-Connect on OMPL's ProjectedStateSpace of the feet-planted manifold.

    Ambient space: the checker's values (floating base offsets and joints) in their bounds;
    constraint: both soles at their reference poses (:func:`_feet_constraint`, 12 rows,
    analytic Jacobian, OMPL's projection tolerance 1e-4); validity: the checker (collisions,
    feet tolerance, CoM margin). Goal: |w| ≥ ``threshold``, a GoalSampleableRegion that
    draws ambient configurations (arm and head joints uniform in their ranges; base and leg
    values from N(start, ``goal_sigma``²), clipped: uniform legs project mostly out of
    bounds or off balance), projects them onto the manifold and returns the first of
    ``tries_per_sample`` in bounds that passes (OMPL discards the invalid ones). Draws
    whose writhe before projection is below ``threshold − prefilter_margin`` are not
    projected (the projection moves base and legs, the writhe is mostly the arms').

    Returns:
        as :func:`plan_rrtconnect`, plus "goal_samples" and "goal_hits".
    """
    ob, og, _ = _ompl()
    n = checker.dimension
    start = np.asarray(start, dtype=float)
    near = np.array([True] * 6 + [any(w in j for w in LEG_WORDS) for j in checker.joints])
    ambient = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(checker.lower[i]))
        bounds.setHigh(i, float(checker.upper[i]))
    ambient.setBounds(bounds)
    constraint = _feet_constraint(checker)
    checks0 = checker.checks
    t0 = time.perf_counter()
    deadline = t0 + budget_s
    space = ob.AtlasStateSpace(ambient, constraint) if atlas else ob.ProjectedStateSpace(ambient, constraint)
    si = ob.ConstrainedSpaceInformation(space)
    ss = og.SimpleSetup(si)
    ss.setStateValidityChecker(checker)
    s = space.allocState()
    s.copy([float(v) for v in start])
    if atlas:
        space.anchorChart(s)
    ss.setStartState(s)
    counts = {"samples": 0, "hits": 0}

    class TopologicalGoal(ob.GoalSampleableRegion):
        def __init__(self):
            super().__init__(si)
            self.setThreshold(1e-9)

        def distanceGoal(self, state) -> float:  # noqa: N802 - OMPL API
            return max(0.0, threshold - abs(probe(checker.configure([state[i] for i in range(n)]))))

        def sampleGoal(self, state) -> None:  # noqa: N802
            for _ in range(tries_per_sample):
                if time.perf_counter() > deadline:
                    break
                x = rng.uniform(checker.lower, checker.upper)
                x[near] = start[near] + rng.normal(0.0, goal_sigma, int(near.sum()))
                x = np.ascontiguousarray(np.clip(x, checker.lower, checker.upper))
                counts["samples"] += 1
                # the writhe is mostly the arms': filter before the (20x dearer) projection
                if abs(probe(checker.configure(x))) < threshold - prefilter_margin:
                    continue
                if not constraint.project(x) or np.any(x < checker.lower) or np.any(x > checker.upper):
                    continue
                if abs(probe(checker.configure(x))) >= threshold:
                    counts["hits"] += 1
                    state.copy([float(v) for v in x])
                    return
            state.copy([float(u) + 1.0 for u in checker.upper])

        def maxSampleCount(self) -> int:  # noqa: N802
            return 2**31 - 1

        def couldSample(self) -> bool:  # noqa: N802
            return True

    goal = TopologicalGoal()
    ss.setGoal(goal)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(float(budget_s))
    elapsed = (time.perf_counter() - t0) * 1e3
    solved = bool(ss.haveExactSolutionPath())
    out = {"solved": solved, "time_ms": round(elapsed, 3), "status": str(status),
           "checks": checker.checks - checks0, "waypoints": 0,
           "goal_samples": counts["samples"], "goal_hits": counts["hits"]}
    if solved:  # check the answer independently of OMPL: on the manifold, valid, at the goal
        path = ss.getSolutionPath()
        states = [[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())]
        checks = checker.checks
        out["waypoints"] = len(states)
        out["path_max_feet_residual"] = float(max(np.abs(checker.feet_residual(x)).max() for x in states))
        out["path_states_valid"] = bool(all(checker.is_valid(x) for x in states))
        out["path_final_writhe"] = round(probe(checker.configure(states[-1])), 4)
        checker.checks = checks
    return out


def bench_whole_body_constrained(model: mujoco.MjModel, qpos0: np.ndarray, com_margin: float,
                                 probe: HoldWritheProbe, threshold: float, rng: np.random.Generator,
                                 trials: int, budget_s: float, atlas: bool = False) -> dict:
    """Problem c on the manifold: a's 25 joints plus its floating base, both feet planted
    (the constraint), the balance condition as validity, the same start, goal and budget
    as ``whole_body``; OMPL's ProjectedStateSpace, or with ``atlas`` its AtlasStateSpace
    (charts anchored at the start). {"success_rate", "median_ms", ...}."""
    joints = _robot_joints(model, "a", True)
    checker = FloatingBaseChecker(model, joints, qpos0, balance=True, com_margin=com_margin)
    checker.set_background(qpos0)
    start = checker.values(qpos0)
    entry: dict = {"dof": checker.dimension, "joints": len(joints), "floating_base_dof": 6,
                   "space": "AtlasStateSpace" if atlas else "ProjectedStateSpace",
                   "constraint": "both soles at their start poses (12 rows, analytic Jacobian), "
                                 "projection tolerance 1e-4",
                   "manifold_dimension": checker.dimension - 12,
                   "validity": "collisions as whole_body, feet within 5 mm / 0.05 rad, CoM >= com_margin "
                               "inside the support polygon",
                   "threshold_abs_writhe": threshold, "start_valid": bool(checker.is_valid(start)),
                   "start_feet_residual": float(np.abs(checker.feet_residual(start)).max()),
                   "base_bounds": BASE_BOUNDS.tolist()}
    runs = [plan_constrained_rrtconnect(checker, start, budget_s, probe, threshold, rng, atlas=atlas)
            for _ in range(trials)]
    entry.update(_summarise(runs, budget_s))
    entry["goal_samples"] = int(sum(r["goal_samples"] for r in runs))
    entry["goal_samples_projected_hits"] = int(sum(r["goal_hits"] for r in runs))
    entry["validity_checks_median"] = int(np.median([r["checks"] for r in runs]))
    solved = [r for r in runs if r["solved"]]
    if solved:
        entry["solutions_max_feet_residual"] = max(r["path_max_feet_residual"] for r in solved)
        entry["solutions_all_states_valid"] = all(r["path_states_valid"] for r in solved)
        entry["solutions_final_writhe"] = [r["path_final_writhe"] for r in solved]
    return entry


def _bench_replan(checker: RobotValidityChecker, probe: HoldWritheProbe, threshold: float,
                  rng: np.random.Generator, quick: bool, events: int, event_dt: float, budget_s: float) -> dict:
    """RRT-Connect re-planning a's arms at events ``event_dt`` apart of the dynamic
    partner-moves scenario (b sways, swings its arms, twists its trunk; a holds it).

    At event k: the scene as measured at event k (b's new pose) is the background; start =
    a's arm joints as measured at event k − 1, goal = as measured at event k (where the
    controller now holds them). Starts and goals in collision are first moved to a nearby
    valid configuration (:func:`_nearest_valid`), its time included. The same events are
    also planned with the goal given only topologically (|w| ≥ threshold).
    """
    from topo_nao.errors import ScenarioError  # noqa: PLC0415
    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.simulation import Simulation  # noqa: PLC0415

    first_event = 5.0
    try:
        sc = load_scenario("partner-moves")
    except ScenarioError as exc:
        return {"skipped": f"no partner-moves scenario: {exc}"}
    duration = min(sc.duration, first_event + events * event_dt + 0.1)
    sc = load_scenario("partner-moves", {"duration": duration})
    motion_start = min((m.start for ms in sc.partner_motion.values() for m in ms), default=0.0)
    sim = Simulation(sc)
    grab = _StateGrabber(sim)
    status, wall = sim.run([grab])
    metrics = sim.results(status, wall)
    times = np.array([t for t, _ in grab.states])
    moving = times >= motion_start - 1e-9
    motion_ms = np.array(grab.control_ms)[moving]
    motion_w = np.abs(np.array(grab.writhe)[moving])
    event_states = []
    for k in range(events + 1):
        i = int(np.argmin(np.abs(times - (first_event + k * event_dt))))
        event_states.append(grab.measured[i])
    checker.set_background(event_states[0])
    trials, topo_trials, min_dist = [], [], []
    fixed_start = fixed_goal = unfixable = static_contact = 0
    for k in range(1, len(event_states)):
        checker.set_background(event_states[k])
        static_contact += not checker.static_clear
        min_dist.append(checker.min_distance(checker.values(event_states[k])))
        t0 = time.perf_counter()
        s_raw, g_raw = checker.values(event_states[k - 1]), checker.values(event_states[k])
        s = _nearest_valid(checker, s_raw, rng)
        s_ms = (time.perf_counter() - t0) * 1e3
        g = _nearest_valid(checker, g_raw, rng)
        fix_ms = (time.perf_counter() - t0) * 1e3
        fixed_start += s is not None and not np.array_equal(s, _clip_into(checker, s_raw))
        fixed_goal += g is not None and not np.array_equal(g, _clip_into(checker, g_raw))
        if s is None or g is None:
            unfixable += 1
            trials.append({"solved": False, "time_ms": fix_ms, "status": "start or goal not fixable"})
        else:
            r = plan_rrtconnect(checker, s, g, budget_s)
            r["time_ms"] = round(r["time_ms"] + fix_ms, 3)
            trials.append(r)
        # The same event with the goal given only topologically (|w| ≥ threshold against
        # b's new pose): not handed the controller's posture.
        if s is None:
            topo_trials.append({"solved": False, "time_ms": s_ms, "status": "start not fixable"})
            continue
        deadline = [time.perf_counter() + budget_s]
        r = plan_rrtconnect(checker, s, None, budget_s,
                            goal_region=lambda si, d=deadline: _topological_goal(si, checker, probe, threshold, rng, d))
        r["time_ms"] = round(r["time_ms"] + s_ms, 3)
        topo_trials.append(r)
    frame = _stats_ms(motion_ms)
    replan = {"dof": checker.dimension, "events": len(trials), "event_interval_s": event_dt,
              "first_event_s": first_event, **_summarise(trials, budget_s),
              "starts_moved_out_of_collision": int(fixed_start), "goals_moved_out_of_collision": int(fixed_goal),
              "unfixable": unfixable,
              "events_with_unplanned_geoms_touching": static_contact,
              "scenario": f"partner-moves (dynamic), run for {duration:g} s; b's motion from {motion_start:g} s",
              "controller": {"frame_ms": frame, "frames": int(moving.sum()),
                             "min_abs_writhe": round(float(motion_w.min()), 4),
                             "min_distance_at_events_m": round(float(min(min_dist)), 5),
                             "max_penetration_m": metrics["max_penetration_m"], "status": status}}
    replan["ratio_rrtconnect_vs_frame"] = _ratio(replan["median_ms"], frame["median"], 2)
    replan["topological_goal"] = {**_summarise(topo_trials, budget_s), "threshold_abs_writhe": threshold}
    replan["topological_goal"]["ratio_rrtconnect_vs_frame"] = _ratio(
        replan["topological_goal"]["median_ms"], frame["median"], 2)
    return replan


# ----------------------------------------------------------------------------- physics


def bench_physics(quick: bool = False) -> dict:
    """``mj_step`` rate of the two-robot holding scene and realtime factors of runs.

    The step rate is measured from the holding state at t = 4 s (robot a holding b, feet
    on the floor: contacts present), in blocks of 100 steps. The realtime factors are
    those of :func:`topo_nao.simulation.run_scenario` on the dynamic holding scenario
    (8 s; 2 s with ``quick``) written to a temporary directory, with and without the Rerun
    recording (metrics ``realtime_factor``: simulated time over the loop's wall time).
    """
    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.simulation import run_scenario  # noqa: PLC0415

    blocks = 20 if quick else 100
    sim, _, _ = _holding_state(4.0)
    m = sim.model
    d = mujoco.MjData(m)
    mujoco.mj_copyData(d, m, sim.data)
    mujoco.mj_step(m, d, nstep=100)
    samples = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=100)
        samples.append((time.perf_counter() - t0) / 100)
    step = float(np.median(samples))
    out: dict = {"mj_step_per_s": round(1.0 / step, 1), "mj_step_us": round(step * 1e6, 2),
                 "contacts": int(d.ncon), "timestep_s": float(m.opt.timestep),
                 "physics_realtime_factor": round(float(m.opt.timestep) / step, 2)}
    duration, repeats = (2.0, 1) if quick else (None, 3)
    overrides = {"duration": duration} if duration else {}
    runs: dict[str, list[dict]] = {"without_recording": [], "with_recording": []}
    with tempfile.TemporaryDirectory(prefix="topo-nao-bench-") as tmp:
        for i in range(repeats):  # interleaved, so that a change of machine load hits both
            for key, recording in (("without_recording", False), ("with_recording", True)):
                run_dir = Path(tmp) / f"{key}-{i}"
                mt = run_scenario(load_scenario("holding", overrides), run_dir, recording=recording,
                                  progress=False, log=lambda *a, **k: None).metrics
                entry = {"realtime_factor": mt["realtime_factor"], "wall_s": mt["wall_s"],
                         "duration_s": mt["duration_s"], "status": mt["status"], "success": mt["success"]}
                rrd = run_dir / "recording.rrd"
                if rrd.exists():
                    entry["recording_bytes"] = rrd.stat().st_size
                runs[key].append(entry)
    for key, entries in runs.items():
        factors = [e["realtime_factor"] for e in entries]
        out[key] = {"realtime_factor": round(float(np.median(factors)), 3), "runs": len(entries),
                    "realtime_factors": [round(f, 3) for f in factors],
                    "duration_s": entries[0]["duration_s"], "all_completed": all(e["status"] == "completed" for e in entries),
                    "all_success": all(e["success"] for e in entries)}
        if "recording_bytes" in entries[0]:
            out[key]["recording_bytes"] = entries[0]["recording_bytes"]
    return out


# ----------------------------------------------------------------------------- composition


def _num(section: dict, *keys):
    """section[k1][k2]... if every step exists and the leaf is a number, else None."""
    x = section
    for k in keys:
        if not isinstance(x, dict) or k not in x:
            return None
        x = x[k]
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def _skip_reason(section: dict, default: str) -> str:
    if isinstance(section, dict):
        for key in ("skipped", "error"):
            if key in section:
                return str(section[key])
    return default


def _or_skipped(value, reason: str):
    return value if value is not None else {"skipped": reason}


def compose(sections: dict) -> dict:
    """Top-level summary keys (control_frame_ms, parts_ms, ratios, rrtconnect,
    realtime_factor, targets) from the sections' dicts."""
    topo, frame = sections.get("topology", {}), sections.get("control_frame", {})
    mink, rrt, phys = sections.get("mink", {}), sections.get("rrtconnect", {}), sections.get("physics", {})
    frame_ms = _num(frame, "control_frame_ms", "median")
    out: dict = {
        "control_frame_ms": _or_skipped(
            {"median": frame_ms, "p95": _num(frame, "control_frame_ms", "p95")} if frame_ms is not None else None,
            _skip_reason(frame, "control frame not measured")),
        "paper_ms": PAPER_FRAME_MS,
        "parts_ms": _or_skipped(
            {k: {"median": _num(frame, "parts_ms", k, "median"), "p95": _num(frame, "parts_ms", k, "p95")}
             for k in frame.get("parts_ms", {})} if frame_ms is not None else None,
            _skip_reason(frame, "control frame not measured")),
    }
    mink_ms = _num(mink, "proxqp", "median")
    mink_daqp = _num(mink, "daqp", "median")
    topoly_us = _num(topo, "topoly", "median_us")
    reach, replan = rrt.get("reach", {}), rrt.get("replan", {})
    rrt_reason = _skip_reason(rrt, "RRT-Connect solved no trial within its budget")
    out["ratios"] = {
        "control_frame_vs_mink": _or_skipped(_ratio(frame_ms, mink_ms), _skip_reason(mink.get("proxqp", mink), "mink not measured")),
        "control_frame_vs_mink_daqp": _or_skipped(_ratio(frame_ms, mink_daqp), _skip_reason(mink.get("daqp", mink), "daqp not measured")),
        "paper_vs_control_frame": _or_skipped(_ratio(PAPER_FRAME_MS, frame_ms, 2), "control frame not measured"),
        "rrtconnect_reach_vs_controller": _or_skipped(_num(reach, "ratio_rrtconnect_vs_controller"), rrt_reason),
        "rrtconnect_replan_vs_frame": _or_skipped(_num(replan, "ratio_rrtconnect_vs_frame"), rrt_reason),
        "rrtconnect_replan_topological_goal_vs_frame": _or_skipped(
            _num(replan, "topological_goal", "ratio_rrtconnect_vs_frame"), rrt_reason),
        "writhe_vs_topoly": _or_skipped(_ratio(_num(topo, "writhe_numba", "median_us"), topoly_us),
                                        _skip_reason(topo.get("topoly", topo), "topoly not measured")),
    }
    if "skipped" in rrt or "error" in rrt:
        out["rrtconnect"] = {k: {"skipped": rrt_reason} for k in ("reach", "replan", "whole_body", "whole_body_constrained")}
    else:
        out["rrtconnect"] = {k: {"success_rate": _num(rrt, k, "success_rate"), "median_ms": _num(rrt, k, "median_ms")}
                             for k in ("reach", "replan", "whole_body", "whole_body_constrained",
                                       "whole_body_constrained_atlas", "upper_body")}
        for k, v in out["rrtconnect"].items():
            if v["median_ms"] is None:
                v["median_ms"] = {"skipped": "no trial solved within the budget"}
    out["realtime_factor"] = {k: _or_skipped(_num(phys, k, "realtime_factor"), _skip_reason(phys, "physics not measured"))
                              for k in ("with_recording", "without_recording")}
    values = {"control_frame_ms": frame_ms, "paper_speedup": _ratio(PAPER_FRAME_MS, frame_ms, 2),
              "control_frame_vs_mink": _ratio(frame_ms, mink_ms),
              "rrtconnect_replan_vs_frame": _num(replan, "ratio_rrtconnect_vs_frame"),
              "realtime_factor_without_recording": _num(phys, "without_recording", "realtime_factor")}
    out["targets"] = {}
    for name, (op, bound) in TARGETS.items():
        v = values[name]
        met = None if v is None else (v <= bound if op == "<=" else v >= bound)
        out["targets"][name] = {"target": f"{op} {bound:g}", "value": v, "met": met}
    return out


def _f(x, fmt: str = "{:.3g}", unit: str = "") -> str:
    if isinstance(x, dict) or x is None:
        return "skipped" if isinstance(x, dict) and "skipped" in x else "–"
    return fmt.format(x) + unit


def format_table(result: dict) -> str:
    """The bench result as a Markdown table (as printed and as in the README)."""
    s = result["sections"]
    topo, frame, mink = s.get("topology", {}), s.get("control_frame", {}), s.get("mink", {})
    rrt, phys, ratios, tg = s.get("rrtconnect", {}), s.get("physics", {}), result["ratios"], result["targets"]

    def met(name):
        t = tg[name]
        return f"{t['target']} ({'met' if t['met'] else 'missed' if t['met'] is not None else '–'})"

    def rrt_cell(entry):
        if not isinstance(entry, dict) or "success_rate" not in entry:
            return _skip_reason(entry, "skipped")
        med = entry.get("median_ms")
        return (f"{_f(med, '{:.1f}', ' ms') if med is not None else 'no solution'} "
                f"({entry['success_rate'] * 100:.0f}% of {entry['trials']} in {entry['budget_s']:g} s)")

    rows = [("Measured item", "topo-nao", "peer", "ratio", "target")]
    rows.append(("Writhe matrix 19×19, two 20-point polylines",
                 _f(_num(topo, "writhe_numba", "median_us"), "{:.1f}", " µs"),
                 f"topoly.gln (total only): {_f(_num(topo, 'topoly', 'median_us'), '{:.1f}', ' µs')}",
                 _f(ratios["writhe_vs_topoly"], "{:.3f}"), "–"))
    rows.append(("Writhe matrix + gradient, same chains",
                 _f(_num(topo, "writhe_gradient_numba", "median_us"), "{:.1f}", " µs"), "–", "–", "–"))
    fm = result["control_frame_ms"]
    rows.append(("Control frame, holding (median / p95)",
                 f"{_f(_num(fm, 'median'), '{:.2f}')} / {_f(_num(fm, 'p95'), '{:.2f}')} ms",
                 f"paper: {PAPER_FRAME_MS:g} ms", f"{_f(ratios['paper_vs_control_frame'], '{:.1f}')}× faster",
                 f"{met('control_frame_ms')}; {met('paper_speedup')}"))
    parts = result["parts_ms"]
    if "skipped" not in parts:
        rows.append(("… skeleton / writhe / QP (medians)",
                     " / ".join(_f(parts[k]["median"], "{:.3f}") for k in ("skeleton", "writhe", "qp")) + " ms",
                     "–", "–", "–"))
        if "qp_build" in parts and "qp_solve" in parts:
            rows.append(("… QP: building the rows / ProxQP solve (medians)",
                         f"{_f(parts['qp_build']['median'], '{:.3f}')} / {_f(parts['qp_solve']['median'], '{:.3f}')} ms",
                         "–", "–", "–"))
    rows.append(("… whole 4 s run's frames (median, start-up included)",
                 _f(_num(frame, "run_ms", "median"), "{:.2f}", " ms"), "–", "–", "–"))
    rows.append(("Plain IK frame (feet, CoM, posture, limits; no topology)", "–",
                 f"mink solve_ik proxqp: {_f(_num(mink, 'proxqp', 'median'), '{:.2f}', ' ms')}; "
                 f"daqp: {_f(_num(mink, 'daqp', 'median'), '{:.2f}', ' ms')}",
                 f"{_f(ratios['control_frame_vs_mink'], '{:.2f}')} (daqp {_f(ratios['control_frame_vs_mink_daqp'], '{:.2f}')})",
                 met("control_frame_vs_mink")))
    reach = rrt.get("reach", {})
    rows.append(("a. Reaching, a's 8 arm joints: stand → hold",
                 f"{_f(_num(reach, 'controller', 'reach_ms'), '{:.0f}', ' ms')} ({_f(_num(reach, 'controller', 'frames'), '{:.0f}')} frames)",
                 f"RRT-Connect: {rrt_cell(reach)}", _f(ratios["rrtconnect_reach_vs_controller"], "{:.3f}"), "none"))
    replan = rrt.get("replan", {})
    rows.append(("b. Re-plan, partner-moves, every 0.25 s (goal: controller's posture)",
                 f"1 frame: {_f(_num(replan, 'controller', 'frame_ms', 'median'), '{:.2f}', ' ms')}",
                 f"RRT-Connect: {rrt_cell(replan)}", _f(ratios["rrtconnect_replan_vs_frame"], "{:.1f}"),
                 met("rrtconnect_replan_vs_frame")))
    rows.append(("… same events, goal only topological (abs(w) ≥ 0.4)", "1 frame",
                 f"RRT-Connect: {rrt_cell(replan.get('topological_goal', {}))}",
                 _f(ratios["rrtconnect_replan_topological_goal_vs_frame"], "{:.1f}"), "–"))
    for key, label in (("whole_body", "c. Whole body, 25 joints, balance, goal abs(w) ≥ 0.4"),
                       ("whole_body_constrained", "… same, feet-planted manifold + floating base (OMPL projected)"),
                       ("whole_body_constrained_atlas", "… same, OMPL atlas"),
                       ("upper_body", "… upper body only, 14 joints (legs fixed)")):
        e = rrt.get(key, {})
        c = e.get("controller", {}) if isinstance(e, dict) else {}
        ctrl = (f"{c.get('success_rate', 0) * 100:.0f}% (deterministic), {_f(c.get('time_ms'), '{:.0f}', ' ms')}"
                if c else "–")
        rows.append((label, ctrl, f"RRT-Connect: {rrt_cell(e)}", "–", "–"))
    rows.append(("mj_step, two-robot scene with contacts",
                 f"{_f(_num(phys, 'mj_step_per_s'), '{:,.0f}')} steps/s ({_f(_num(phys, 'contacts'), '{:.0f}')} contacts)",
                 "–", "–", "–"))
    rows.append(("Dynamic holding run, realtime factor",
                 f"{_f(_num(phys, 'without_recording', 'realtime_factor'), '{:.1f}')}× without recording, "
                 f"{_f(_num(phys, 'with_recording', 'realtime_factor'), '{:.1f}')}× with",
                 "–", "–", met("realtime_factor_without_recording")))
    ob = s.get("observers", {})
    if "per_frame_ms" in ob:
        pf = ob["per_frame_ms"]
        rows.append(("Per frame outside the controller: observers / physics (holding run)",
                     f"{_f(pf.get('observe'), '{:.3f}')} / {_f(pf.get('physics'), '{:.3f}')} ms "
                     f"(controller {_f(pf.get('controller'), '{:.3f}')} ms)", "–", "–", "–"))
    sc = s.get("scaling", {})
    if "exponent" in sc:
        seg = "/".join(_f(v["control_frame_ms"]["median"], "{:.2f}") for v in sc["segments"])
        prs = "/".join(_f(v["control_frame_ms"]["median"], "{:.2f}") for v in sc["pairs"])
        b = sc["exponent"]
        rows.append(("Scaling: frame vs segments per path ×1/×2/×4; vs pairs 1/2/4",
                     f"{seg} ms (∝ n^{_f(b['segments'], '{:.2f}')}); {prs} ms (∝ n^{_f(b['pairs'], '{:.2f}')})",
                     "–", "–", "–"))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = []
    for k, r in enumerate(rows):
        lines.append("| " + " | ".join(c.ljust(widths[i]) for i, c in enumerate(r)) + " |")
        if k == 0:
            lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- observers


def _timed(obj, name: str, acc: dict, label: str) -> None:
    """Shadow ``obj.name`` (a bound method) by a wrapper adding its wall time [s] to acc[label]."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[label] = acc.get(label, 0.0) + time.perf_counter() - t0

    setattr(obj, name, wrapper)


def bench_observers(quick: bool = False) -> dict:
    """Where a dynamic holding run's frame goes outside the controller: the run (8 s; 2 s
    with ``quick``, without recording) with each per-frame observer timed in place.

    Returns:
        ``per_frame_ms``: mean wall time per control frame [ms] of ``controller`` (solve),
        ``physics`` (servo targets, mj_step, kinematics), ``contact_meters`` (the hold's
        force meters, before the solve), ``observe`` (all of the measurements after it),
        and within ``observe``: ``penetration`` (robot–robot and self), ``balance``,
        ``neck``, ``observed_writhe`` (the measured skeleton's GLI matrices) and ``rest``
        (coordinates, tangles, metrics, time-series and joints.csv rows); ``observe_fraction``
        (observe / frame); ``write_outputs_ms`` (the CSVs and metrics.json, once);
        ``realtime_factor``.
    """
    import tempfile as _tempfile  # noqa: PLC0415

    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.simulation import Simulation  # noqa: PLC0415

    duration = 2.0 if quick else 8.0
    sim = Simulation(load_scenario("holding", {"duration": duration}))
    acc: dict[str, float] = {}
    _timed(sim, "_observe", acc, "observe")
    _timed(sim, "_apply_dynamic", acc, "physics")
    _timed(sim.controller, "solve", acc, "controller")
    _timed(sim.observed, "update", acc, "observed_writhe")
    for m in [*sim.penetration, *sim.self_penetration.values()]:
        _timed(m, "depth", acc, "penetration")
    for m in sim.balance.values():
        _timed(m, "measure", acc, "balance")
    for m in sim.neck_meters.values():
        _timed(m, "measure", acc, "neck")
    for m in sim.contact_meters.values():
        _timed(m, "measure", acc, "contact_meters")
    status, wall = sim.run()
    metrics = sim.results(status, wall)
    with _tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sim.write_outputs(Path(tmp), metrics)
        write_ms = (time.perf_counter() - t0) * 1e3
    n = max(1, sim.metrics.frames)
    per = {k: round(v / n * 1e3, 4) for k, v in acc.items()}
    inner = ("penetration", "balance", "neck", "observed_writhe")
    per["rest"] = round(per.get("observe", 0.0) - sum(per.get(k, 0.0) for k in inner), 4)
    frame_ms = wall / n * 1e3
    return {
        "scenario": f"holding (dynamic), {duration:g} s, no recording, {n} frames",
        "per_frame_ms": per,
        "frame_ms": round(frame_ms, 4),
        "observe_fraction": round(per.get("observe", 0.0) / frame_ms, 4) if frame_ms > 0 else None,
        "write_outputs_ms": round(write_ms, 2),
        "realtime_factor": round(metrics["realtime_factor"], 3) if metrics["realtime_factor"] else None,
    }


# ----------------------------------------------------------------------------- scaling

SCALING_EXTRA_PAIRS = (
    ("a/l_hand-r_hand", "b/head-r_foot"),
    ("a/head-l_foot", "b/head-l_foot"),
    ("a/l_hand-r_hand", "b/l_hand-r_hand"),
)
"""Pairs added to holding's ``hold`` for the 2- and 4-pair variants of the scaling section
(each keeps its coordinates: a ``from_current`` schedule)."""


def _scaling_variant(subdivide: int, n_pairs: int, duration: float, skip_s: float) -> dict:
    """One variant of the dynamic holding run: both robots' skeletons subdivided
    ``subdivide`` times, ``n_pairs`` controlled pairs (holding's hold first), run for
    ``duration`` s. Returns the variant's description (segments per path of each pair's
    two paths, writhe entries, run status, solved fraction) and, under ``"_replay"``,
    (simulation, [(t, planned configuration, targets)] of the frames after ``skip_s``)
    for :func:`_replay_round`."""
    from topo_nao.scenario import load_yaml, parse_scenario, resolve_scenario_path  # noqa: PLC0415
    from topo_nao.simulation import Simulation  # noqa: PLC0415

    path = resolve_scenario_path("holding")
    data = load_yaml(path)
    data["duration"] = duration
    for r in data["robots"].values():
        r["skeleton_subdivide"] = subdivide
    for k, (p1, p2) in enumerate(SCALING_EXTRA_PAIRS[: n_pairs - 1]):
        data["pairs"].append({"name": f"extra{k + 1}", "paths": [p1, p2], "schedule": [{"time": 0.0, "from_current": True}]})
    sim = Simulation(parse_scenario(data, file=path.name, source=path.resolve()))
    sk = sim.controller.tree_writhe.skeleton
    segments = [[len(sk.path_edges(pp.robot, pp.path)[0]) for pp in pair.paths] for pair in sim.scenario.pairs]
    grabber = _StateGrabber(sim)
    status, _wall = sim.run([grabber])
    states = [(t, q, sim._targets(t)) for t, q in grabber.states if t > skip_s + 1e-9]  # noqa: SLF001
    return {
        "skeleton_subdivide": subdivide, "pairs": n_pairs, "status": status,
        "segments_per_path": segments,
        "mean_segments_per_path": float(np.mean(segments)),
        "writhe_entries": int(sum(a * b for a, b in segments)),
        "frames": len(states),
        "solved_fraction": round(sim.metrics.solved / max(1, sim.metrics.frames), 4),
        "_replay": (sim, states),
    }


def _replay_round(variant: dict, start: int, count: int, out: dict) -> None:
    """Solve ``count`` of a variant's recorded frames again, in order from ``start``
    (cyclically; each warm start from the previous solve), appending the frame's total,
    skeleton + writhe and QP times [ms] to out["control"], out["skeleton_writhe"], out["qp"]."""
    sim, states = variant["_replay"]
    for k in range(start, start + count):
        t, q, targets = states[k % len(states)]
        r = sim.controller.solve(q, targets, t)
        out.setdefault("control", []).append(r.timings_ms["total"])
        out.setdefault("skeleton_writhe", []).append(r.timings_ms["skeleton"] + r.timings_ms["writhe"])
        out.setdefault("qp", []).append(r.timings_ms["qp"])


def _fit_exponent(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Least-squares slope of log y against log x (y ∝ x^b: b); None with < 2 distinct x."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0) & np.isfinite(y)
    if len(np.unique(x[ok])) < 2:
        return None
    return round(float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0]), 3)


def bench_scaling(quick: bool = False) -> dict:
    """How the control frame's cost grows: the dynamic holding run with its skeletons
    subdivided ×1, ×2, ×4 (segments per path), and with 1, 2, 4 controlled pairs between
    the two robots (:data:`SCALING_EXTRA_PAIRS`).

    Each variant runs 4 s (1.5 s with ``quick``) and keeps the configurations its
    controller planned from after the first 1 s (0.5 s; the start-up excluded). These are
    then solved again by the variant's controller, in order (warm starts as in the run),
    in interleaved rounds of 10 frames per variant (600 solves per variant; 150 with
    ``quick``), so that a change of the machine's load hits every variant alike.
    Holding's schedule is the same in every variant: more segments or pairs, the same motion.

    Returns:
        ``segments`` and ``pairs``: lists of variant rows (see :func:`_scaling_variant`);
        ``exponent``: {"segments": b, "pairs": b}, the fitted slope of log(median) against
        log(mean segments per path) and log(pairs); ``exponent_parts``: the same for the
        frame's skeleton + writhe and QP parts; ``table``: rows (subdivide, pairs, mean
        segments per path, writhe entries, median [ms], p95 [ms]).
    """
    duration, skip, solves = (1.5, 0.5, 150) if quick else (4.0, 1.0, 600)
    factors, counts = (1, 2, 4), (1, 2, 4)
    base = _scaling_variant(1, 1, duration, skip)
    segments = [base] + [_scaling_variant(k, 1, duration, skip) for k in factors[1:]]
    pairs = [base] + [_scaling_variant(1, n, duration, skip) for n in counts[1:]]
    variants = [base, *segments[1:], *pairs[1:]]
    times: list[dict] = [{} for _ in variants]
    for v in variants:  # warm-up: one pass, not timed
        _replay_round(v, 0, len(v["_replay"][1]), {})
    step = 10
    for start in range(0, solves, step):
        for v, out in zip(variants, times):
            _replay_round(v, start, step, out)
    for v, out in zip(variants, times):
        v.pop("_replay")
        v["control_frame_ms"] = _stats_ms(out["control"])
        v["skeleton_writhe_ms"] = _stats_ms(out["skeleton_writhe"])
        v["qp_ms"] = _stats_ms(out["qp"])
    med = lambda v: v["control_frame_ms"]["median"]  # noqa: E731
    exponent = {
        "segments": _fit_exponent([v["mean_segments_per_path"] for v in segments], [med(v) for v in segments]),
        "pairs": _fit_exponent([v["pairs"] for v in pairs], [med(v) for v in pairs]),
    }
    parts = {key: {part: _fit_exponent([v[xkey] for v in rows], [v[f"{part}_ms"]["median"] for v in rows])
                   for part in ("skeleton_writhe", "qp")}
             for key, xkey, rows in (("segments", "mean_segments_per_path", segments), ("pairs", "pairs", pairs))}
    table = [[v["skeleton_subdivide"], v["pairs"], v["mean_segments_per_path"], v["writhe_entries"],
              med(v), v["control_frame_ms"]["p95"]] for v in [base] + segments[1:] + pairs[1:]]
    return {
        "scenario": (f"holding (dynamic), {duration:g} s per variant; its frames after {skip:g} s solved again, "
                     f"{solves} per variant in interleaved rounds"),
        "segments": segments, "pairs": pairs, "exponent": exponent, "exponent_parts": parts,
        "table_columns": ["skeleton_subdivide", "pairs", "mean_segments_per_path", "writhe_entries",
                          "control_frame_median_ms", "control_frame_p95_ms"],
        "table": table,
    }


def plot_scaling(section: dict, path: Path | str) -> Path:
    """A log-log PNG of the scaling section: control-frame median [ms] against mean
    segments per path (left) and controlled pairs (right), with the fitted exponents."""
    import matplotlib  # noqa: PLC0415
    import matplotlib.ticker  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, key, xkey, label in ((axes[0], "segments", "mean_segments_per_path", "segments per path (mean of the pair's two)"),
                                 (axes[1], "pairs", "pairs", "controlled pairs")):
        rows = section[key]
        x = np.array([r[xkey] for r in rows], float)
        y = np.array([r["control_frame_ms"]["median"] for r in rows], float)
        p95 = np.array([r["control_frame_ms"]["p95"] for r in rows], float)
        ax.loglog(x, y, "o-", label="median")
        ax.loglog(x, p95, "s--", alpha=0.6, label="p95")
        b = section["exponent"][key]
        if b is not None:
            c = np.exp(np.mean(np.log(y) - b * np.log(x)))
            ax.loglog(x, c * x ** b, ":", color="k", label=f"fit: ∝ n^{b:.2f}")
        ax.set_xlabel(label)
        ax.set_ylabel("control frame [ms]")
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks(x)
        ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%.1f"))
        ax.yaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%.1f"))
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("topo-nao control frame, holding (dynamic): how the cost grows", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


SECTIONS: dict[str, Callable[[bool], dict]] = {
    "topology": bench_topology,
    "control_frame": bench_control_frame,
    "mink": bench_mink_peer,
    "rrtconnect": bench_rrtconnect,
    "physics": bench_physics,
    "observers": bench_observers,
    "scaling": bench_scaling,
}


def run_bench(quick: bool = False, json_path: Path | str | None = None, log=None,
              plot_path: Path | str | None = None) -> dict:
    """Run every section, compose the summary, print the table, write JSON.

    Args:
        quick: fewer repeats, trials and shorter budgets and runs (about 15 s here).
        json_path: where to write the JSON result (None: not written).
        log: one-line progress notes (default: stderr).
        plot_path: where to write the scaling section's log-log PNG (default: next to
            the JSON, ``<json stem>_scaling.png``; none without either).

    Returns:
        The result: ``command``, ``quick``, ``date``, ``machine``, the summary keys of
        :func:`compose`, ``sections`` (every section's full dict; a section that raised
        holds {"error": message}) and ``wall_s``.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    start = time.perf_counter()
    cpu_start = time.process_time()
    load_start = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    sections: dict = {}
    section_s: dict = {}
    for name, fn in SECTIONS.items():
        log(f"bench: {name} ...")
        t0 = time.perf_counter()
        try:
            sections[name] = fn(quick)
        except Exception as exc:  # noqa: BLE001 - one broken section must not hide the others
            sections[name] = {"error": f"{type(exc).__name__}: {exc}"}
        section_s[name] = round(time.perf_counter() - t0, 2)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    if plot_path is None and json_path is not None:
        plot_path = Path(json_path).with_name(Path(json_path).stem + "_scaling.png")
    scaling = sections.get("scaling", {})
    if plot_path is not None and "segments" in scaling:
        try:
            scaling["plot"] = str(plot_scaling(scaling, plot_path))
        except Exception as exc:  # noqa: BLE001 - the numbers stand without the picture
            scaling["plot"] = {"error": f"{type(exc).__name__}: {exc}"}
    machine = machine_info()
    machine["load_average_at_start"] = load_start
    # Below ~1: this process did not get a whole core for the time it ran (other load).
    machine["process_cpu_over_wall"] = round(cpu / wall, 3) if wall > 0 else None
    result = {"command": "topo-nao bench" + (" --quick" if quick else ""), "quick": bool(quick),
              "date": date.today().isoformat(), "machine": machine, **compose(sections),
              "sections": sections, "section_wall_s": section_s, "wall_s": round(wall, 2)}
    if json_path is not None:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    return result
