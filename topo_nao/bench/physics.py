"""``mj_step`` rate of the two-robot scene and realtime factors of dynamic holding runs."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from topo_nao.bench.holding import holding_state
from topo_nao.sim.stop_signals import raise_if_stopped


def bench_physics(quick: bool = False, *, repeats: int = 3) -> dict:
    """``mj_step`` rate of the two-robot holding scene and realtime factors of runs.

    The step rate is measured from the holding state at t = 4 s (robot a holding b, feet
    on the floor: contacts present), in blocks of 100 steps. The realtime factors are
    those of :func:`topo_nao.app.run.run_scenario` on the dynamic holding scenario
    (8 s; 4 s with ``quick``) written to a temporary directory, with and without the Rerun
    recording (metrics ``realtime_factor``: simulated time over the loop's wall time),
    ``repeats`` (three) of each, interleaved: one short run's factor spreads by ±25 % on this machine;
    ``recording_ms_per_frame``, the median over the pairs of a recorded run's frame loop
    (metrics ``wall_s``: the recorder's close, which sends the buffered frames, is in it;
    its start — the scene's static geometry, logged before the first frame — is not, nor
    the wait for the SDK's file writer, done once the results are written) per control
    frame over that of the unrecorded run before it (#23: ≤ 0.1 ms);
    ``recording_whole_ms_per_frame``, the same for the whole ``run_scenario`` call (the
    recorder's start and what is left of the writer's wait included: what a recording
    costs a run of this length).
    """
    from topo_nao.scenario import load_scenario  # noqa: PLC0415
    from topo_nao.app.run import run_scenario  # noqa: PLC0415

    blocks = 20 if quick else 100
    sim, _, _ = holding_state(4.0)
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
    duration = 4.0 if quick else None
    overrides = {"duration": duration} if duration else {}
    runs: dict[str, list[dict]] = {"without_recording": [], "with_recording": []}
    with tempfile.TemporaryDirectory(prefix="topo-nao-bench-") as tmp:
        for i in range(repeats):  # interleaved, so that a change of machine load hits both
            for key, recording in (("without_recording", False), ("with_recording", True)):
                run_dir = Path(tmp) / f"{key}-{i}"
                scenario = load_scenario("holding", overrides)
                t0 = time.perf_counter()
                mt = run_scenario(scenario, run_dir, recording=recording, progress=False,
                                  log=lambda *a, **k: None).metrics
                whole_s = time.perf_counter() - t0
                raise_if_stopped(mt.get("reason"))  # a stop signal stops the bench, not only this run
                frames = max(1, mt["frames"])
                entry = {"realtime_factor": mt["realtime_factor"], "wall_s": mt["wall_s"],
                         "duration_s": mt["duration_s"], "status": mt["status"], "success": mt["success"],
                         "frame_ms": mt["wall_s"] / frames * 1e3, "whole_ms": whole_s / frames * 1e3}
                rrd = run_dir / "recording.rrd"
                if rrd.exists():
                    entry["recording_bytes"] = rrd.stat().st_size
                runs[key].append(entry)
    # the recording's cost per control frame: each recorded run against the unrecorded one
    # before it (the same moment's load): in the frame loop (its close included), and over
    # the whole run (its start too: the blueprint and the meshes of the static geometry)
    pairs = list(zip(runs["without_recording"], runs["with_recording"]))
    out["recording_ms_per_frame"] = round(float(np.median([w["frame_ms"] - wo["frame_ms"] for wo, w in pairs])), 4)
    out["recording_whole_ms_per_frame"] = round(float(np.median([w["whole_ms"] - wo["whole_ms"] for wo, w in pairs])), 4)
    for key, entries in runs.items():
        factors = [e["realtime_factor"] for e in entries]
        out[key] = {"realtime_factor": round(float(np.median(factors)), 3), "runs": len(entries),
                    "realtime_factors": [round(f, 3) for f in factors],
                    "duration_s": entries[0]["duration_s"], "all_completed": all(e["status"] == "completed" for e in entries),
                    "all_success": all(e["success"] for e in entries)}
        if "recording_bytes" in entries[0]:
            out[key]["recording_bytes"] = entries[0]["recording_bytes"]
    return out
