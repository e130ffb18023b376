"""The Gymnasium environment's step against the frame it wraps (section ``env``)."""

from __future__ import annotations

import time

import numpy as np

ENV_TARGET_RATIO = 1.3
"""An environment step may cost at most this times the run's frame it wraps (#26): the
control frame, its physics and the observer's measurement of it (`Simulation.step`), which
the observation and the reward are made from; and at most this times the control frame and
its physics alone (``ratio_vs_frame``: the environment's observer measures only what a step
returns, no run record)."""
ROUND = 10
"""Steps per round of the interleaving."""


def bench_env(quick: bool = False) -> dict:
    """``TopologyEnv("holding").step`` (the topology controller's own increments as the
    action, so that it steps the run's states) against the run's frame it wraps, in
    interleaved rounds of 10 steps with a `Simulation` of the same scenario stepped by
    `Simulation.step` (rounds, not single steps: alternating two simulations step by step
    evicts each one's caches and made the environment look 1.5x slower than in blocks).

    Returns:
        ``env_step_ms``: median and p95 of the whole ``env.step`` call (the frame's solve,
        observer, physics, the observation and the reward); ``frame_ms``: the run's control
        frame plus its physics (the peer's `FrameResult` total plus its physics time), and
        ``run_step_ms`` the peer's whole `Simulation.step` (the observer included);
        ``ratio_vs_run_step`` and ``ratio_vs_frame`` (against the solve and the physics
        alone: the measurements the observation is made of and the loop's own work, the
        contact holds' balance and the schedules, are on top of it), both judged against
        :data:`ENV_TARGET_RATIO`;
        ``steps`` per episode and ``episodes``. Skipped without gymnasium.
    """
    try:
        import gymnasium  # noqa: F401, PLC0415
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install 'topo-nao[gym]')"}
    from topo_nao.envs import TopologyEnv  # noqa: PLC0415
    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.sim.simulation import Simulation  # noqa: PLC0415

    duration, episodes = (1.0, 1) if quick else (4.0, 2)
    env = TopologyEnv("holding", duration=duration)
    scenario = load_scenario("holding", {"duration": duration})
    env_ms, frame_ms, step_ms = [], [], []
    for episode in range(episodes):
        env.reset(seed=episode)
        peer = Simulation(scenario)
        for start in range(0, env.frames, ROUND):
            for _ in range(start, min(start + ROUND, env.frames)):
                action = env.controller_action()
                t0 = time.perf_counter()
                env.step(action)
                env_ms.append((time.perf_counter() - t0) * 1e3)
            for _ in range(start, min(start + ROUND, env.frames)):
                t0 = time.perf_counter()
                result = peer.step()
                step_ms.append((time.perf_counter() - t0) * 1e3)
                # the frame's solve and the physics the observer timed (the step before's: same medians)
                frame_ms.append(result.timings_ms["control"] + peer.observer.metrics.timings["physics"][-1])
    env.close()

    def stats(xs):
        return {"median": round(float(np.median(xs)), 4), "p95": round(float(np.percentile(xs, 95)), 4)}

    e, f, s = (float(np.median(x)) for x in (env_ms, frame_ms, step_ms))
    return {"scenario": f"holding (dynamic), {duration:g} s episodes, action: the controller's increments",
            "episodes": episodes, "steps": env.frames, "env_step_ms": stats(env_ms), "frame_ms": stats(frame_ms),
            "run_step_ms": stats(step_ms), "ratio_vs_frame": round(e / f, 3), "ratio_vs_run_step": round(e / s, 3),
            "target_ratio": ENV_TARGET_RATIO}
