"""The figures and tables of docs/holding.md: the moving partner with its controls, and b's
knee target over 1.2-1.5 rad.

    python docs/make_holding_figures.py [--out docs/img]

Runs `partner-moves` (controlled, its frozen peer, and the yield switched off) and prints the
figures the page quotes; draws `holding-partner-moves.png` (writhe error, contact force per
frame, a's tilt and b's ZMP margin over time, the three runs). Then runs the knee grid (b's
knee target 1.2, 1.3, 1.4, 1.5 rad, its hip and ankle as built) and prints one line each.
About 4 min on this shared 2-core machine.
"""

from __future__ import annotations

import argparse
import copy
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml

KNEES = (1.2, 1.3, 1.4, 1.5)
"""b's knee target [rad] at the bottom of its crouch (bias + amplitude; the built-in: 1.35)."""


def _scenario(label: str, knee: float | None = None):
    from topo_nao.scenario import builtin_scenarios, parse_scenario

    data = yaml.safe_load(builtin_scenarios()["partner-moves"].read_text())
    data["recording"] = {"enabled": False}
    if label != "frozen":
        data.pop("comparison")
        for key in ("frozen_min_writhe_error", "controlled_writhe_error_max"):
            data["success"].pop(key)
    if label == "yield off":
        data.setdefault("controller", {})["hold_yield"] = False
    if knee is not None:
        for motion in data["partner_motion"]["b"]:
            if motion["joint"] in ("LKneePitch", "RKneePitch"):
                motion["amplitude"] = motion["bias"] = knee / 2
    return parse_scenario(copy.deepcopy(data), file="partner-moves.yaml")


def _run(job: tuple[str, float | None]) -> dict:
    from topo_nao.sim.drives import FrozenRobot
    from topo_nao.sim.simulation import Simulation

    label, knee = job
    sc = _scenario(label, knee)
    sim = Simulation(sc, drives=[FrozenRobot(sc.frozen)] if label == "frozen" else ())
    metrics = sim.results(*sim.run())
    columns, table = sim.observer.series_table()
    col = {c: table[:, k] for k, c in enumerate(columns)}
    return {"label": label, "knee": knee, "metrics": metrics, "time": col["time"],
            "writhe_error": np.abs(col["hold/w"] - col["hold/target_w"]), "force": col["contact/a-b/force_n"],
            "a_tilt": col["a/tilt_rad"], "b_zmp_margin": col["b/zmp_margin_m"]}


def _line(r: dict) -> str:
    m = r["metrics"]
    c = m["contact"]["a-b"]
    fell = [name for name, robot in m["robots"].items() if robot["fell"]]
    t = r["time"] >= 3.5
    knee = "" if r["knee"] is None else f" knee {r['knee']:.2f}"
    return (f"{r['label']:>10}{knee}: "
            f"max |w - w_target| from 3.5 s {np.max(r['writhe_error'][t]):.3f}, contact p95 {c['p95_force_n']:.2f} N, "
            f"frame peak {c['frame_peak_force_n']:.2f} N, largest step {c['max_force_n']:.2f} N, "
            f"a's window tilt {m['robots']['a']['window_max_tilt_rad']:.3f} rad, "
            f"b's smallest ZMP margin {1000 * m['robots']['b']['min_zmp_margin_m']:.1f} mm, "
            f"fell {','.join(fell) or 'none'}, criteria {'met' if m['success'] else 'missed: ' + ','.join(k for k, v in m['criteria'].items() if not v['passed'])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "img")
    args = parser.parse_args()
    jobs = [("controlled", None), ("frozen", None), ("yield off", None)] + [("controlled", k) for k in KNEES]
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_run, jobs))
    for r in runs:
        print(_line(r))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for r, colour in zip(runs[:3], ("#1f77b4", "#7f7f7f", "#d62728")):
        axes[0].plot(r["time"], r["writhe_error"], color=colour, label=r["label"])
        axes[1].plot(r["time"], r["force"], color=colour)
        axes[2].plot(r["time"], r["a_tilt"], color=colour)
        axes[3].plot(r["time"], 1000 * r["b_zmp_margin"], color=colour)
    axes[0].axhline(0.1, color="k", lw=0.6, ls="--")
    axes[1].axhspan(0.5, 3.0, color="#2ca02c", alpha=0.15)
    axes[2].axhline(0.15, color="k", lw=0.6, ls="--")
    for ax, label in zip(axes, ("|w − w_target|", "contact force [N]\n(per-frame mean)", "a's tilt [rad]",
                                "b's ZMP margin [mm]")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_ylim(0, 15)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle("partner-moves: the controlled hold, its frozen peer, and the hold with the yield off")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "holding-partner-moves.png", dpi=100)
    print(f"wrote {args.out / 'holding-partner-moves.png'}")


if __name__ == "__main__":
    main()
