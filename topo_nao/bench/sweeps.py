"""A small sweep's throughput (``topo-nao batch``, one worker) beside the same run in a
process of its own (``topo-nao run``), both through the command line in fresh processes."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from topo_nao.bench.startup import CLI, wall_s

SWEEP_DURATION_S = 1.0
"""Simulated time of each run of the bench's sweep [s] (holding, recording off)."""


def _sweep_file(path: Path, runs: int) -> Path:
    """Holding with robot b at ``runs`` placements 0.160–0.2 m (1 s each, recording off)."""
    xs = ", ".join(f"{0.16 + 0.04 * k / max(runs - 1, 1):.4f}" for k in range(runs))
    path.write_text(f"name: bench-sweep\nbase: holding\nseed: 0\ntimeout: 300\n"
                    f"overrides: {{duration: {SWEEP_DURATION_S}, recording: {{enabled: false}}}}\n"
                    f"grid:\n  robots.b.x: [{xs}]\n", encoding="utf-8")
    return path


def bench_sweep(quick: bool = False, *, runs: int | None = None, alone_repeats: int | None = None) -> dict:
    """``runs_per_core_minute`` of a sweep of holding runs (6; 12 without ``quick``) on one
    worker, and the same for a process per run: 60 s over the median wall time of
    ``topo-nao run holding --duration 1 --no-recording`` (2 of them; 3). ``vs_process_per_run``
    is their ratio, measured in the same call. ``runs`` and ``alone_repeats`` set the two
    counts instead."""
    runs = runs or (6 if quick else 12)
    alone_repeats = alone_repeats or (2 if quick else 3)
    with tempfile.TemporaryDirectory(prefix="topo-nao-bench-sweep-") as tmp:
        root = Path(tmp)
        alone = [wall_s([*CLI, "run", "holding", "--duration", f"{SWEEP_DURATION_S:g}", "--no-recording", "--quiet",
                         "--out", str(root / f"alone-{i}")])[0] for i in range(alone_repeats)]
        sweep = _sweep_file(root / "bench-sweep.yaml", runs)
        wall, proc = wall_s([*CLI, "batch", str(sweep), "--workers", "1", "--out", str(root / "sweep"), "--quiet"])
        try:
            summary = json.loads((root / "sweep" / "summary.json").read_text())
        except (OSError, ValueError):
            return {"error": f"the sweep exited {proc.returncode} without a summary: {proc.stderr.strip()[-300:]}"}
    per_run_alone = float(np.median(alone))
    alone_rate = 60.0 / per_run_alone
    rate = summary.get("runs_per_core_minute")
    return {
        # finished: the runs that ran to an outcome, as the rate counts them (the bench's 1 s runs are
        # too short for holding's hold window: 'not judged', and finished all the same)
        "runs": summary["runs"], "finished": summary["finished"],
        "workers": summary["workers"],
        "run_duration_s": SWEEP_DURATION_S, "sweep_wall_s": round(summary["wall_s"], 3),
        "command_wall_s": round(wall, 3), "runs_per_core_minute": None if rate is None else round(rate, 2),
        "process_per_run": {"run_wall_s": round(per_run_alone, 3), "runs": alone_repeats,
                            "runs_per_core_minute": round(alone_rate, 2)},
        "vs_process_per_run": None if rate is None else round(rate / alone_rate, 3),
    }
